//! `features.csv`: `timestamp_ns,feature_id,u,v`, plus a trailing `range` column when the sensor
//! measures range (`sensor.toml`'s `camera.measurement`).
//!
//! One line per observation, lines grouped by frame, frames in increasing stamp order, stamps on the
//! sensor clock. `u, v` (distorted pixels) are written for every sensor, also a pure range sensor
//! (the estimators use what [`MeasurementKind`] says is measured). The reader rebuilds the frames
//! from the lines, so a frame without observations has no line and is not written at all.

use super::csv::{records, TableWriter};
use super::error::{DatasetError, Field};
use super::time::ns_to_seconds;
use super::types::{FeatureObservation, Frame, MeasurementKind};
use nalgebra::Vector2;
use std::collections::HashSet;
use std::path::Path;

const BEARING_COLUMNS: [&str; 4] = ["timestamp_ns", "feature_id", "u", "v"];
const RANGE_COLUMNS: [&str; 5] = ["timestamp_ns", "feature_id", "u", "v", "range"];
const RANGE: usize = 4;

fn columns(range: bool) -> &'static [&'static str] {
    if range {
        &RANGE_COLUMNS
    } else {
        &BEARING_COLUMNS
    }
}

/// Why the `range` column must be there or not, for error messages.
fn range_rule(range: bool) -> &'static str {
    if range {
        "as sensor.toml's camera.measurement measures range"
    } else {
        "as sensor.toml's camera.measurement does not measure range"
    }
}

/// The text of `features.csv` (to be written at `path`). Frame stamps must strictly increase (in
/// nanoseconds), and every observation must carry a range exactly when `measurement` measures range.
pub(super) fn format(
    path: &Path,
    frames: &[Frame],
    measurement: MeasurementKind,
) -> Result<String, DatasetError> {
    let range = measurement.measures_range();
    let mut table = TableWriter::csv(path, columns(range));
    let mut previous = None;
    for frame in frames {
        let ns = table.ns(RANGE_COLUMNS[0], frame.stamp)?;
        // Frames with equal stamps would be read back as one frame.
        if let Some(previous) = previous.replace(ns).filter(|&p| ns <= p) {
            let expected = format!("a frame stamp later than the previous frame's {previous}");
            return Err(table.invalid(RANGE_COLUMNS[0], expected, ns));
        }
        for o in &frame.observations {
            match (o.range, range) {
                (Some(r), true) => table.record(&[&ns, &o.id, &o.uv.x, &o.uv.y, &r]),
                (None, false) => table.record(&[&ns, &o.id, &o.uv.x, &o.uv.y]),
                (Some(r), false) => {
                    let expected = format!("no range, {}", range_rule(range));
                    return Err(table.invalid(RANGE_COLUMNS[RANGE], expected, r));
                }
                (None, true) => {
                    let expected = format!("a range, {}", range_rule(range));
                    return Err(table.invalid(RANGE_COLUMNS[RANGE], expected, "none"));
                }
            }
        }
    }
    Ok(table.finish())
}

/// The frames of `features.csv` text read from `path`. Timestamps must not decrease; lines with the
/// same timestamp form one frame, in which a feature id appears once; one observation at least; a
/// range above zero.
pub(super) fn parse(
    path: &Path,
    text: &str,
    measurement: MeasurementKind,
) -> Result<Vec<Frame>, DatasetError> {
    let range = measurement.measures_range();
    check_range_column(path, text, range)?;
    let mut frames: Vec<Frame> = Vec::new();
    let mut frame_ns = None;
    let mut ids_in_frame = HashSet::new();
    for record in records(path, text, columns(range))? {
        let record = record?;
        let ns = record.ns(0)?;
        let new_frame = match frame_ns {
            Some(last) if ns < last => {
                let expected = format!(
                    "a timestamp no earlier than the previous line's {last} (frames in time order)"
                );
                return Err(record.invalid(0, expected, ns));
            }
            Some(last) => ns > last,
            None => true,
        };
        if new_frame {
            frame_ns = Some(ns);
            ids_in_frame.clear();
        }
        let id = record.id(1)?;
        if !ids_in_frame.insert(id) {
            let expected = format!("a feature id not yet observed in the frame at {ns} ns");
            return Err(record.invalid(1, expected, id));
        }
        let uv = Vector2::new(record.real(2)?, record.real(3)?);
        let range = if range {
            let r = record.real(RANGE)?;
            if r <= 0.0 {
                return Err(record.invalid(RANGE, "a range above zero (m)", r));
            }
            Some(r)
        } else {
            None
        };
        let observation = FeatureObservation { id, uv, range };
        match frames.last_mut() {
            Some(frame) if !new_frame => frame.observations.push(observation),
            _ => frames.push(Frame {
                stamp: ns_to_seconds(ns),
                observations: vec![observation],
            }),
        }
    }
    if frames.is_empty() {
        let field = Field::Column(RANGE_COLUMNS[0].to_owned());
        let expected = "at least one observation";
        return Err(DatasetError::invalid(
            path,
            2,
            field,
            expected,
            "the end of the file",
        ));
    }
    Ok(frames)
}

/// Rejects a header that would be right for the other kind of sensor, with the reason.
fn check_range_column(path: &Path, text: &str, range: bool) -> Result<(), DatasetError> {
    let header = text.lines().next().unwrap_or("");
    if header != columns(!range).join(",") {
        return Ok(());
    }
    let expected = format!(
        "the header '{}', {}",
        columns(range).join(","),
        range_rule(range)
    );
    let field = Field::Column(RANGE_COLUMNS[RANGE].to_owned());
    Err(DatasetError::invalid(path, 1, field, expected, header))
}
