//! What the observability analysis predicts for each calibration block of a motion: a block is
//! predicted observable when the numerical nullspace of the observability matrix `M` (bearing
//! measurements, with or without global pose rows) has no component on it
//! (`calibration_null_rank == 0`, INTERFACE.md).

use std::collections::BTreeMap;
use std::sync::{Mutex, OnceLock};
use vicalib_shared::observability::{analyze_motion, AnalysisConfig};
use vicalib_shared::sensors::MeasurementKind;
use vicalib_shared::trajectory::Motion;

type Prediction = [bool; 3];

/// Predictions computed so far (the analysis is deterministic and takes about a second a motion).
fn cache() -> &'static Mutex<BTreeMap<(Motion, bool), Prediction>> {
    static CACHE: OnceLock<Mutex<BTreeMap<(Motion, bool), Prediction>>> = OnceLock::new();
    CACHE.get_or_init(Default::default)
}

/// `[rotation, translation, time_offset]` observable under `motion`, with global pose when
/// `global_pose`. An analysis that fails predicts nothing observable and says why on stderr.
pub fn predicted_observable(motion: Motion, global_pose: bool) -> Prediction {
    if let Some(p) = cache()
        .lock()
        .map(|c| c.get(&(motion, global_pose)).copied())
        .ok()
        .flatten()
    {
        return p;
    }
    let computed =
        match analyze_motion(motion, MeasurementKind::Bearing, &AnalysisConfig::default()) {
            Ok(cases) => cases.map(|c| {
                let r = c.calibration_null_rank;
                (
                    c.global_pose,
                    [r.rotation == 0, r.translation == 0, r.time_offset == 0],
                )
            }),
            Err(e) => {
                eprintln!("observability analysis of {motion} failed: {e}");
                [(false, [false; 3]), (true, [false; 3])]
            }
        };
    if let Ok(mut c) = cache().lock() {
        c.extend(computed.iter().map(|(global, p)| ((motion, *global), *p)));
    }
    computed
        .iter()
        .find(|(global, _)| *global == global_pose)
        .map_or([false; 3], |(_, p)| *p)
}
