//! Feature bookkeeping: new sightings, new segments with their first inverse depth, and the
//! structure-only refinement that decides when a feature joins the solve.

use crate::factors::observation;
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
pub(crate) fn activate(context: &Context, window: &mut Window, min_observations: usize) {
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
                    observation(&context.features, &calibration, pose, anchor, params, &s.z)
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
        if seen == f.sightings.len() && params.z > 0.0 && known {
            f.params = params;
            f.active = true;
        }
    }
}
