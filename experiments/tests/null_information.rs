//! The information gained along null vectors on real runs: none along the global yaw `N_g` for the
//! FEJ filter and the smoother, much along `p_CI` (`N_pt`, observable on random motion).

use vicalib_experiments::job::Job;
use vicalib_experiments::pipeline::{estimate, simulation_config};
use vicalib_experiments::scenario::{EstimatorKind, Scenario, Sensing};
use vicalib_shared::estimate::null_information::{null_information, TrueMotion};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::observability::PaperVector;
use vicalib_shared::sim::simulate;
use vicalib_shared::trajectory::{build_motion, Motion};

/// Gains along `N_g` and `N_pt` of one short random-motion run.
fn gains(estimator: EstimatorKind) -> (f64, f64) {
    let scenario = Scenario::parse(
        &format!(
            "name = 'null'\nmotions = ['random']\nsensing = ['local']\nestimators = ['{estimator}']\n\
             runs = 1\nduration = 8.0\n"
        ),
        "null.toml",
    )
    .unwrap();
    let job = Job {
        motion: Motion::Random,
        sensing: Sensing::Local,
        estimator,
        seed: 3,
    };
    let config = simulation_config(&scenario, &job).unwrap();
    let data = simulate(&config).unwrap();
    let run = estimate(&scenario, estimator, &data).unwrap();
    let trajectory =
        build_motion(config.motion, &config.motion_parameters, config.duration()).unwrap();
    let truth = TrueMotion {
        trajectory: &trajectory,
        r_ci: data.sensor.calibration_truth.unwrap().r_ci,
        axis: Vec3::from(config.motion_parameters.axis).normalize(),
    };
    let g = null_information(&run, &[PaperVector::Ng, PaperVector::Npt], &truth);
    (g[0].gain.unwrap(), g[1].gain.unwrap())
}

#[test]
fn the_fej_filter_gains_no_yaw_information_and_much_along_the_extrinsic_translation() {
    let (yaw, translation) = gains(EstimatorKind::Msckf);
    assert!(yaw <= 0.05, "N_g gain {yaw}");
    assert!(translation > 10.0, "N_pt gain {translation}");
}

#[test]
fn the_smoother_gains_no_yaw_information_and_much_along_the_extrinsic_translation() {
    let (yaw, translation) = gains(EstimatorKind::Smoother);
    assert!(yaw <= 0.05, "N_g gain {yaw}");
    assert!(translation > 10.0, "N_pt gain {translation}");
}
