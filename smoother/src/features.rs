//! Feature bookkeeping: new sightings, new segments with their first inverse depth, and the
//! structure-only refinement that decides when a feature joins the solve.
//!
//! # Chi-squared gate
//!
//! With `feature_gate = Some(z)` a refined feature joins only if its least-squares cost passes a
//! chi-squared test: `sum |r_i|^2` (whitened, no robust loss, poses and calibration held at the
//! estimates) below the chi-squared quantile of `2 n - 3` degrees of freedom (`n` sightings of two
//! rows, three parameters) at the standard normal quantile `z`, by Wilson and Hilferty's
//! approximation (within 1% for 2 or more degrees of freedom):
//!
//! ```text
//!     chi2_k(z) = k (1 - 2 / (9 k) + z sqrt(2 / (9 k)))^3
//! ```
//!
//! A feature that fails stays out and is tested again with its next sighting, so a gross outlier
//! track never joins (its cost grows with every sighting).

use crate::factors::{observation, FeatureModel, Seen};
use crate::normal_equations::{depth_is_known, Context};
use crate::window::{Feature, Sighting, Window};
use nalgebra::{Matrix3, Vector2, Vector3};
use vicalib_shared::dataset::FeatureObservation;

/// Gauss-Newton iterations of the structure-only refinement.
const REFINE_ITERATIONS: usize = 5;

/// The measurement vector of an observation for this sensor; `None` when a measured range is missing.
fn measurement(context: &Context, o: &FeatureObservation) -> Option<Vector3<f64>> {
    let kind = context.features.kind;
    let range = match (kind.measures_range(), o.range) {
        (true, None) => return None,
        (_, r) => r.unwrap_or(0.0),
    };
    Some(kind.stack(range, &o.uv))
}

/// `[alpha, beta, rho]` of a new segment from its first observation: the undistorted bearing (the
/// optical axis for a range-only sensor) at the measured range or at `depth`.
fn first_estimate(context: &Context, o: &FeatureObservation, depth: f64) -> Option<Vector3<f64>> {
    let kind = context.features.kind;
    let m = if kind.measures_bearing() {
        context.features.camera.undistort(&o.uv).ok()?
    } else {
        Vector2::zeros()
    };
    let ray = Vector3::new(m.x, m.y, 1.0);
    let rho = match o.range {
        Some(r) if kind.measures_range() && r > 0.0 => ray.norm() / r,
        _ => 1.0 / depth,
    };
    Some(Vector3::new(m.x, m.y, rho))
}

/// Adds the observations of keyframe `keyframe` (the newest) to their tracks' live segments,
/// starting a segment (anchored at `keyframe`) for a track without one.
pub(crate) fn add_sightings(
    context: &Context,
    window: &mut Window,
    keyframe: u64,
    observations: &[FeatureObservation],
    depth: f64,
) {
    for o in observations {
        let Some(z) = measurement(context, o) else {
            continue;
        };
        let key = match window.tracks.get(&o.id) {
            Some(key) => *key,
            None => {
                let Some(params) = first_estimate(context, o, depth) else {
                    continue;
                };
                let key = window.next_feature;
                window.next_feature += 1;
                window.tracks.insert(o.id, key);
                window.features.insert(
                    key,
                    Feature {
                        track: o.id,
                        anchor: keyframe,
                        params,
                        sightings: Vec::new(),
                        active: false,
                    },
                );
                key
            }
        };
        if let Some(f) = window.features.get_mut(&key) {
            f.sightings.push(Sighting { keyframe, z });
        }
    }
}

/// Refines the inverse depth of every inactive feature with at least `min_observations` sightings,
/// the poses held fixed (Gauss-Newton on the shared measurement model), and activates it once its
/// inverse depth is known well enough ([`depth_is_known`]) and every sighting can be predicted.
/// `(tested, rejected)`: features that reached the gate and those it rejected.
pub(crate) type GateCount = (usize, usize);

/// The Wilson-Hilferty chi-squared quantile, shared with the restart rule.
pub(crate) use vicalib_shared::restart::chi2_quantile;

pub(crate) fn activate(
    context: &Context,
    window: &mut Window,
    min_observations: usize,
    gate: Option<f64>,
) -> GateCount {
    let mut count = (0, 0);
    let plain = FeatureModel {
        huber: None,
        ..context.features
    };
    let t_d = window.calibration.t_d;
    let poses: Vec<_> = window
        .keyframes
        .iter()
        .map(|k| k.at_measurement(t_d).pose)
        .collect();
    let calibration = window.calibration;
    let first = window.keyframes.first().map_or(0, |k| k.id);
    let pose_of = |id: u64| usize::try_from(id - first).ok().and_then(|i| poses.get(i));
    for f in window.features.values_mut() {
        if f.active || f.sightings.len() < min_observations {
            continue;
        }
        let Some(anchor) = pose_of(f.anchor) else {
            continue;
        };
        // Cost, Hessian and gradient of the feature's observations at `params`.
        let normal = |params: &Vector3<f64>| {
            let mut out = (0.0, Matrix3::zeros(), Vector3::zeros(), 0usize);
            for s in &f.sightings {
                let lin = pose_of(s.keyframe).and_then(|pose| {
                    let seen = Seen {
                        calibration: &calibration,
                        pose,
                        anchor,
                        params,
                        z: &s.z,
                    };
                    observation(&context.features, &seen)
                });
                if let Some(lin) = lin {
                    out.0 += lin.cost;
                    out.1 += lin.feature.transpose() * lin.feature;
                    out.2 += lin.feature.transpose() * lin.residual;
                    out.3 += 1;
                }
            }
            out
        };
        let mut params = f.params;
        let (mut cost, mut h, mut b, mut seen) = normal(&params);
        for _ in 0..REFINE_ITERATIONS {
            let Some(step) = h.cholesky().map(|c| -c.solve(&b)) else {
                break;
            };
            let trial = params + step;
            let (c, h2, b2, n) = normal(&trial);
            if n < seen || c >= cost {
                break;
            }
            (params, cost, h, b, seen) = (trial, c, h2, b2, n);
        }
        let known = h
            .cholesky()
            .is_some_and(|c| depth_is_known(&c.l(), params.z));
        if !(seen == f.sightings.len() && params.z > 0.0 && known) {
            continue;
        }
        if let Some(z) = gate {
            let squares: f64 = f
                .sightings
                .iter()
                .filter_map(|s| {
                    let seen = Seen {
                        calibration: &calibration,
                        pose: pose_of(s.keyframe)?,
                        anchor,
                        params: &params,
                        z: &s.z,
                    };
                    observation(&plain, &seen)
                })
                .map(|lin| lin.residual.norm_squared())
                .sum();
            let dof = (2 * f.sightings.len()).saturating_sub(3).max(1);
            count.0 += 1;
            if squares > chi2_quantile(dof, z) {
                count.1 += 1;
                continue;
            }
        }
        f.params = params;
        f.active = true;
    }
    count
}

#[cfg(test)]
mod tests {
    use super::chi2_quantile;

    #[test]
    fn wilson_hilferty_quantiles_match_the_tables_within_a_percent() {
        // chi2 quantiles at 0.99 (z = 2.3263): k = 3, 10, 30 (tables: 11.345, 23.209, 50.892).
        for (k, table) in [(3, 11.345), (10, 23.209), (30, 50.892)] {
            let q = chi2_quantile(k, 2.3263);
            assert!((q / table - 1.0).abs() < 0.01, "k {k}: {q} vs {table}");
        }
    }
}
