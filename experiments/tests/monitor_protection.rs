//! The protection part of the monitor experiment end to end on one seed and a shortened chain
//! (random 4 s, one-axis rotation 4 s): both estimators in the four configurations (off, holding
//! the information flags, holding the motion's directions, and with the rewind), every table row and plot, and the
//! calibration converging during the first segment.

use vicalib_experiments::monitor::MonitorScenario;
use vicalib_experiments::monitor_protection::{run_protection_experiment, PROTECTIONS};
use vicalib_shared::trajectory::{ChainSegment, ChainedTrajectory, Motion};

#[test]
fn a_short_chain_records_the_rotation_segment_for_both_estimators() {
    let mut scenario = MonitorScenario::builtin();
    scenario.chain.segments = [Motion::Random, Motion::OneAxisRotation]
        .map(|motion| ChainSegment {
            motion,
            duration: 4.0,
        })
        .to_vec();
    let chain = ChainedTrajectory::new(&scenario.chain).unwrap();
    let out = tempfile::tempdir().unwrap();
    let md =
        run_protection_experiment(&scenario, std::slice::from_ref(&chain), &[1000], out.path())
            .unwrap();
    for estimator in ["msckf", "smoother"] {
        for protection in PROTECTIONS {
            // One segment, three block cells.
            let row = format!("| {estimator} | {protection} |");
            let line = md.lines().find(|l| l.starts_with(&row)).expect(&md);
            assert!(line.contains("/3 ("), "{line}");
        }
        assert!(out
            .path()
            .join(format!("monitor-protection-{estimator}.svg"))
            .exists());
        // The segment's row and the first segment's convergence: the error falls during it.
        // The held direction (p_CI along the axis) and the observed blocks of the segment.
        for block in ["translation", "rotation", "time offset"] {
            let segment = format!("| {estimator} | one-axis-rotation | {block} |");
            assert!(md.lines().any(|l| l.starts_with(&segment)), "{md}");
        }
        let converged = format!("| {estimator} | 2.779 -> 0.");
        assert!(md.contains(&converged), "{md}");
    }
    let json = std::fs::read_to_string(out.path().join("protection.json")).unwrap();
    assert_eq!(json.matches("\"seed\": 1000").count(), 8);
}
