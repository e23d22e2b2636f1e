//! A fixed point: on noise-free data, with every state and the calibration starting at the truth,
//! the smoother must stay at the truth for every motion (any factor with a residual at the truth,
//! or a prior that pulls away from it, would show here as a drift), iterating to convergence.

use vicalib_shared::dataset::Dataset;
use vicalib_shared::geometry::rotation_error;
use vicalib_shared::imu::ImuNoise;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;
use vicalib_smoother::{Smoother, SmootherConfig};

/// Seconds of each motion.
const DURATION: f64 = 20.0;
/// Largest error allowed (rad, m, m/s, s): far above round-off and the IMU kernel's error (14 um
/// over 60 s), far below a drift.
const TOLERANCE: f64 = 1e-6;

fn noise_free(motion: Motion) -> Dataset {
    let config = SimConfig {
        motion,
        duration: Some(DURATION),
        ..SimConfig::default()
    };
    let mut data = simulate(&config.noise_free()).unwrap();
    data.sensor.camera.pixel_sigma = 1.0;
    data.sensor.imu.noise = ImuNoise::default();
    data.sensor.calibration_initial.guess = data.sensor.calibration_truth.unwrap();
    data
}

/// The largest error of the newest keyframe (orientation, position, velocity, biases) and of the
/// calibration over the run.
fn largest_error(motion: Motion) -> f64 {
    let data = noise_free(motion);
    let config = SmootherConfig {
        cost_tolerance: 1e-12,
        ..SmootherConfig::default()
    };
    let truth = data.sensor.calibration_truth.unwrap();
    let mut smoother = Smoother::new(&data, &config).unwrap();
    let mut largest: f64 = 0.0;
    for frame in &data.frames {
        let Some(e) = smoother.step(frame).unwrap() else {
            continue;
        };
        // The IMU is sampled on the keyframes' grid: the ground truth has a sample at e.t.
        let g = data
            .groundtruth
            .iter()
            .min_by(|a, b| (a.t - e.t).abs().total_cmp(&(b.t - e.t).abs()))
            .unwrap();
        assert!((g.t - e.t).abs() < 1e-6, "no ground truth at {}", e.t);
        let (x, s) = (&e.imu, &g.state);
        let c = &e.calibration;
        let errors = [
            rotation_error(&s.r_ig, &x.r_ig).norm(),
            (s.p_gi - x.p_gi).norm(),
            (s.v_gi - x.v_gi).norm(),
            (s.b_g - x.b_g).norm(),
            (s.b_a - x.b_a).norm(),
            rotation_error(&truth.r_ci, &c.r_ci).norm(),
            (truth.p_ci - c.p_ci).norm(),
            (truth.t_d - c.t_d).abs(),
        ];
        largest = errors.iter().copied().fold(largest, f64::max);
    }
    largest
}

/// One test per motion (they run in parallel); the list must cover `Motion::ALL`.
macro_rules! stays_at_the_truth {
    ($($name:ident: $motion:expr,)*) => {
        $(
            #[test]
            fn $name() {
                let e = largest_error($motion);
                assert!(e < TOLERANCE, "largest error {e:e}");
            }
        )*

        #[test]
        fn every_motion_is_tested() {
            let tested = [$($motion),*];
            assert!(Motion::ALL.iter().all(|m| tested.contains(m)));
        }
    };
}

stays_at_the_truth! {
    random: Motion::Random,
    static_: Motion::Static,
    pure_translation: Motion::PureTranslation,
    one_axis_rotation: Motion::OneAxisRotation,
    circular_planar: Motion::CircularPlanar,
    constant_rate_accel: Motion::ConstantRateAccel,
    straight_line: Motion::StraightLine,
    one_axis_translation_two_axis_rotation: Motion::OneAxisTranslationTwoAxisRotation,
}
