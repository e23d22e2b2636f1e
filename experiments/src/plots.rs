//! SVG plots (plotters): RMSE over time per motion (the paper's Figs. 1 and 2), translation error
//! per axis, and one run's estimate error with its 3-sigma bounds.

use crate::aggregate::{by_cell, rmse_over_time, Cell};
use crate::consistency::{anees_band, anees_over_time, NeesBlock};
use crate::result::{JobResult, Series};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;
use vicalib_shared::atomic::write_atomic;

/// plotters measures text with ab_glyph; it needs a font registered once (no system fonts).
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; registration only fails for an invalid font file.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One named line of a plot.
pub struct Line {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Dashed lines (bounds) are drawn thinner and lighter.
    pub dashed: bool,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws `lines` into an SVG file at `path`.
pub fn line_plot(path: &Path, title: &str, y_label: &str, lines: &[Line]) -> Result<(), String> {
    register_font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let finite = lines
        .iter()
        .flat_map(|l| l.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in finite {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return Err(err(&"nothing to plot"));
    }
    let pad = ((y1 - y0) * 0.05).max(1e-12);
    let mut svg = String::new();
    draw(
        &mut svg,
        title,
        y_label,
        lines,
        (x0, x1, y0 - pad, y1 + pad),
    )
    .map_err(|e| err(&e))?;
    write_atomic(path, svg.as_bytes()).map_err(|e| err(&e))
}

/// Renders the plot into `svg` over the box `(x0, x1, y0, y1)`.
fn draw(
    svg: &mut String,
    title: &str,
    y_label: &str,
    lines: &[Line],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_label)
        .draw()?;
    for (k, line) in lines.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let style = if line.dashed {
            color.mix(0.5).stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        chart
            .draw_series(LineSeries::new(
                line.points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite()),
                style,
            ))?
            .label(line.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

type Pick = fn(&Series) -> Vec<f64>;

/// The quantities plotted as RMSE over time: file stem, axis label, extractor.
const RMSE_QUANTITIES: [(&str, &str, Pick); 5] = [
    ("position", "IMU position RMSE (m)", |s| s.position.clone()),
    ("orientation", "IMU orientation RMSE (deg)", |s| {
        s.orientation_deg.clone()
    }),
    ("calib-rotation", "extrinsic rotation RMSE (deg)", |s| {
        s.calib_rotation_deg.clone()
    }),
    ("calib-translation", "extrinsic translation RMSE (m)", |s| {
        s.calib_translation
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
            .collect()
    }),
    ("time-offset", "time offset RMSE (s)", |s| {
        s.time_offset.clone()
    }),
];

fn cell_name(c: &Cell) -> String {
    format!("{} {} {}", c.motion, c.sensing.name(), c.estimator)
}

/// Writes every plot of a study into `dir` and returns the files written.
///
/// - `rmse-<quantity>-<sensing>-<estimator>.svg`: RMSE over seeds against time, one line per motion;
/// - `translation-axes-<motion>-<sensing>-<estimator>.svg`: per-axis extrinsic translation RMSE;
/// - `bounds-<motion>-<sensing>-<estimator>.svg`: the first seed's translation and time-offset errors with
///   their 3-sigma bounds;
/// - `anees-<block>-<sensing>-<estimator>.svg`: the NEES averaged over seeds against time with its 95%
///   band, one line per motion.
pub fn write_plots(results: &[JobResult], dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let cells = by_cell(results);
    let mut written = Vec::new();
    // Cells grouped by (sensing, estimator): one RMSE plot per group, a line per motion.
    type Group<'a> = Vec<(&'a Cell, &'a Vec<&'a JobResult>)>;
    let mut groups: std::collections::BTreeMap<(String, String), Group> = Default::default();
    for (cell, records) in &cells {
        groups
            .entry((
                cell.sensing.name().replace('+', "-"),
                cell.estimator.to_string(),
            ))
            .or_default()
            .push((cell, records));
    }
    for ((sensing, estimator), members) in &groups {
        for (stem, label, pick) in RMSE_QUANTITIES {
            let lines: Vec<Line> = members
                .iter()
                .map(|(cell, records)| {
                    let (t, v) = rmse_over_time(records, &pick);
                    Line {
                        name: cell.motion.to_string(),
                        points: t.into_iter().zip(v).collect(),
                        dashed: false,
                    }
                })
                .filter(|l| !l.points.is_empty())
                .collect();
            if lines.is_empty() {
                continue;
            }
            let path = dir.join(format!("rmse-{stem}-{sensing}-{estimator}.svg"));
            line_plot(
                &path,
                &format!("{label}, {sensing}, {estimator}"),
                label,
                &lines,
            )?;
            written.push(path);
        }
        for block in NeesBlock::ALL {
            let path = dir.join(format!(
                "anees-{}-{sensing}-{estimator}.svg",
                block.name().replace('_', "-")
            ));
            if anees_plot(&path, block, &format!("{sensing}, {estimator}"), members)? {
                written.push(path);
            }
        }
    }
    for (cell, records) in &cells {
        let stem = format!(
            "{}-{}-{}",
            cell.motion,
            cell.sensing.name().replace('+', "-"),
            cell.estimator
        );
        let axes: Vec<Line> = ["x", "y", "z"]
            .iter()
            .enumerate()
            .map(|(k, axis)| {
                let (t, v) = rmse_over_time(records, &|s: &Series| {
                    s.calib_translation.iter().map(|p| p[k]).collect()
                });
                Line {
                    name: format!("p_CI {axis}"),
                    points: t.into_iter().zip(v).collect(),
                    dashed: false,
                }
            })
            .filter(|l| !l.points.is_empty())
            .collect();
        if !axes.is_empty() {
            let path = dir.join(format!("translation-axes-{stem}.svg"));
            line_plot(
                &path,
                &format!("extrinsic translation RMSE per axis, {}", cell_name(cell)),
                "RMSE (m)",
                &axes,
            )?;
            written.push(path);
        }
        if let Some(Ok(first)) = records.first().map(|r| r.outcome.as_ref()) {
            let s = &first.series;
            let mut lines = Vec::new();
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                let err: Vec<(f64, f64)> =
                    s.t.iter()
                        .zip(&s.calib_translation)
                        .map(|(t, p)| (*t, p[k]))
                        .collect();
                let bound: Vec<(f64, f64)> =
                    s.t.iter()
                        .zip(&s.sigma_translation)
                        .map(|(t, p)| (*t, 3.0 * p[k]))
                        .collect();
                lines.push(Line {
                    name: format!("error {axis}"),
                    points: err,
                    dashed: false,
                });
                lines.push(Line {
                    name: format!("3 sigma {axis}"),
                    points: bound.clone(),
                    dashed: true,
                });
                lines.push(Line {
                    name: format!("-3 sigma {axis}"),
                    points: bound.iter().map(|(t, b)| (*t, -b)).collect(),
                    dashed: true,
                });
            }
            let path = dir.join(format!("bounds-translation-{stem}.svg"));
            line_plot(
                &path,
                &format!(
                    "p_CI error and 3-sigma bounds, seed {}, {}",
                    first_seed(records),
                    cell_name(cell)
                ),
                "m",
                &lines,
            )?;
            written.push(path);
            let td: Vec<(f64, f64)> =
                s.t.iter()
                    .zip(&s.time_offset)
                    .map(|(t, e)| (*t, *e))
                    .collect();
            let b: Vec<(f64, f64)> =
                s.t.iter()
                    .zip(&s.sigma_time_offset)
                    .map(|(t, e)| (*t, 3.0 * e))
                    .collect();
            let lines = vec![
                Line {
                    name: "t_d error".into(),
                    points: td,
                    dashed: false,
                },
                Line {
                    name: "3 sigma".into(),
                    points: b.clone(),
                    dashed: true,
                },
                Line {
                    name: "-3 sigma".into(),
                    points: b.iter().map(|(t, v)| (*t, -v)).collect(),
                    dashed: true,
                },
            ];
            let path = dir.join(format!("bounds-time-offset-{stem}.svg"));
            line_plot(
                &path,
                &format!(
                    "t_d error and 3-sigma bounds, seed {}, {}",
                    first_seed(records),
                    cell_name(cell)
                ),
                "s",
                &lines,
            )?;
            written.push(path);
        }
    }
    Ok(written)
}

/// `log10` of the ANEES of `block` over time, one line per motion of `members`, with the 95% band
/// of the first motion's number of runs (dashed; [`crate::consistency`]). The log scale keeps a
/// consistent estimator's band and a diverged block's NEES in one plot. `false` when no member
/// reports the block.
fn anees_plot(
    path: &Path,
    block: NeesBlock,
    what: &str,
    members: &[(&Cell, &Vec<&JobResult>)],
) -> Result<bool, String> {
    let mut lines = Vec::new();
    let mut runs = None;
    for (cell, records) in members {
        let series = anees_over_time(records, block);
        if series.t.is_empty() {
            continue;
        }
        runs.get_or_insert(series.runs);
        lines.push(Line {
            name: cell.motion.to_string(),
            points: series
                .t
                .iter()
                .zip(&series.anees)
                .map(|(t, a)| (*t, a.log10()))
                .collect(),
            dashed: false,
        });
    }
    let Some(runs) = runs else {
        return Ok(false);
    };
    let (lo, hi) = anees_band(block.dof(), runs);
    let span: Vec<f64> = lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.0))
        .collect();
    let (t0, t1) = span
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
    for (name, v) in [("95% band", hi), ("95% band low", lo)] {
        lines.push(Line {
            name: format!("{name}, {runs} runs"),
            points: vec![(t0, v.log10()), (t1, v.log10())],
            dashed: true,
        });
    }
    let label = format!("log10 ANEES, {} ({} dof)", block.name(), block.dof());
    line_plot(path, &format!("{label}, {what}"), &label, &lines)?;
    Ok(true)
}

fn first_seed(records: &[&JobResult]) -> u64 {
    records.first().map_or(0, |r| r.job.seed)
}
