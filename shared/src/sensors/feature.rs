//! The time-shifted feature measurement (MODEL.md "Aiding measurement", paper eqs. 8-12).
//!
//! A measurement stamped `t` by the sensor was taken at IMU time `t - t_d`. With the IMU pose at that
//! time, the feature `p_Gf` is, in the sensor frame {C},
//!
//! ```text
//!     p_Cf = R_CI R_IG(t - t_d) (p_Gf - p_GI(t - t_d)) + p_CI
//! ```
//!
//! and the measurement is `z = h(p_Cf)` ([`observe`]). With `d = p_Gf - p_GI` and `p_If = R_IG d`
//! (the feature seen from the IMU), MODEL.md's Jacobian table reads
//!
//! | w.r.t. | `d p_Cf / d .` |
//! |---|---|
//! | `theta` | `R_CI [p_If]x` |
//! | `p_GI` | `-R_CI R_IG` |
//! | `theta_c` | `[R_CI p_If]x` |
//! | `p_CI` | `I3` |
//! | `t_d` | `R_CI ([w_I]x p_If + R_IG v_GI)` |
//! | `p_Gf` | `R_CI R_IG` |
//!
//! The `t_d` column is the direct route: moving `t_d` moves the IMU time, along `d/dt R_IG =
//! -[w_I]x R_IG` and `d/dt p_GI = v_GI`. An estimator that clones the pose at `t - t_d_hat` gets the same
//! column through the clone ([`FeatureJacobians::t_d_via_clone`]).

use crate::geometry::{skew, Mat3, Rot3, Vec3};
use crate::sensors::camera::PinholeRadtan;
use crate::sensors::observation::{observe, predict, MeasurementKind, Observation};
use crate::state::{Calibration, ImuState};
use crate::trajectory::Kinematics;

/// The IMU state at the IMU time `stamp - t_d` of a measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseAtMeasurement {
    /// Rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Position of the IMU in {G}.
    pub p_gi: Vec3,
    /// Velocity of the IMU in {G}.
    pub v_gi: Vec3,
    /// Bias-corrected angular rate `w_I = w_m - b_g` in {I}.
    pub w_i: Vec3,
}

impl PoseAtMeasurement {
    /// The pose of a trajectory's kinematics (true angular rate).
    pub fn from_kinematics(k: &Kinematics) -> Self {
        Self {
            r_ig: k.r_ig,
            p_gi: k.p_gi,
            v_gi: k.v_gi,
            w_i: k.w_i,
        }
    }

    /// The pose of an estimated IMU state, with the gyro reading `w_m` at that time: `w_I = w_m - b_g`.
    pub fn from_imu_state(state: &ImuState, w_m: &Vec3) -> Self {
        Self {
            r_ig: state.r_ig,
            p_gi: state.p_gi,
            v_gi: state.v_gi,
            w_i: w_m - state.b_g,
        }
    }
}

/// Jacobians of one quantity (`p_Cf`, or a measurement of up to 3 rows, zero-padded) with respect to
/// the error-state blocks of MODEL.md that it depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureJacobians {
    /// IMU orientation error `theta` at the measurement's IMU time.
    pub theta: Mat3,
    /// IMU position `p_GI` at the measurement's IMU time.
    pub p_gi: Mat3,
    /// Extrinsic rotation error `theta_c`.
    pub theta_c: Mat3,
    /// Extrinsic translation `p_CI`.
    pub p_ci: Mat3,
    /// Time offset `t_d`, direct route (the pose moves along the trajectory).
    pub t_d: Vec3,
    /// Feature position `p_Gf`.
    pub p_gf: Mat3,
}

impl FeatureJacobians {
    /// The `t_d` column through a pose clone at `stamp - t_d_hat`: a shift `dt_d` moves the clone by
    /// `dtheta = -w_I dt_d`, `dp_GI = -v_GI dt_d`, so the column is `theta (-w_I) + p_gi (-v_GI)`.
    /// Equals [`Self::t_d`] (MODEL.md: both routes give the same number).
    pub fn t_d_via_clone(&self, pose: &PoseAtMeasurement) -> Vec3 {
        -(self.theta * pose.w_i + self.p_gi * pose.v_gi)
    }

    /// The chain rule `h * J` for every block, `h` the Jacobian of a function of this quantity.
    pub(crate) fn premultiplied(&self, h: &Mat3) -> Self {
        Self {
            theta: h * self.theta,
            p_gi: h * self.p_gi,
            theta_c: h * self.theta_c,
            p_ci: h * self.p_ci,
            t_d: h * self.t_d,
            p_gf: h * self.p_gf,
        }
    }
}

/// A feature in the sensor frame and its Jacobians (the module's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorPoint {
    /// `p_Cf = R_CI R_IG (p_Gf - p_GI) + p_CI`.
    pub p_cf: Vec3,
    pub jacobians: FeatureJacobians,
}

/// The feature `p_gf` in the sensor frame, seen from the IMU pose at the measurement's IMU time, and
/// the Jacobians of `p_Cf` (the module's table). `calibration.t_d` is not read: it only chose `pose`.
pub fn feature_in_sensor(
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    p_gf: &Vec3,
) -> SensorPoint {
    let r_ci = calibration.r_ci.matrix();
    let r_cg = r_ci * pose.r_ig.matrix();
    let (p_if, rotated, p_cf) = in_sensor_frame(pose, calibration, p_gf);
    SensorPoint {
        p_cf,
        jacobians: FeatureJacobians {
            theta: r_ci * skew(&p_if),
            p_gi: -r_cg,
            theta_c: skew(&rotated),
            p_ci: Mat3::identity(),
            t_d: r_ci * (pose.w_i.cross(&p_if) + pose.r_ig * pose.v_gi),
            p_gf: r_cg,
        },
    }
}

/// `p_If = R_IG (p_Gf - p_GI)`, `R_CI p_If` and `p_Cf = R_CI p_If + p_CI`: the one formula behind
/// [`feature_in_sensor`] (which builds the Jacobians from the first two) and [`feature_prediction`].
fn in_sensor_frame(
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    p_gf: &Vec3,
) -> (Vec3, Vec3, Vec3) {
    let p_if = pose.r_ig * (p_gf - pose.p_gi);
    let rotated = calibration.r_ci.matrix() * p_if;
    (p_if, rotated, rotated + calibration.p_ci)
}

/// A predicted feature measurement with the Jacobians of `z` (`H_proj * J` for each block).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureMeasurement {
    /// Predicted `z` in the row order of [`MeasurementKind::stack`], and `H_proj = dz / dp_Cf`.
    pub observation: Observation,
    /// `dz / d block`; rows from `observation.dim()` on are zero.
    pub jacobians: FeatureJacobians,
}

/// Predicts the measurement of `p_gf` taken at the IMU pose `pose`, with its Jacobians.
/// `None` when [`observe`] rejects the point (behind the camera, or at the sensor).
pub fn feature_measurement(
    kind: MeasurementKind,
    camera: &PinholeRadtan,
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    p_gf: &Vec3,
) -> Option<FeatureMeasurement> {
    let point = feature_in_sensor(pose, calibration, p_gf);
    let observation = observe(kind, camera, &point.p_cf)?;
    Some(FeatureMeasurement {
        observation,
        jacobians: point.jacobians.premultiplied(&observation.jacobian),
    })
}

/// The `z` of [`feature_measurement`] without Jacobians (the same arithmetic, for a cost-only
/// evaluation such as a trial step's). `None` when [`predict`] rejects the point.
pub fn feature_prediction(
    kind: MeasurementKind,
    camera: &PinholeRadtan,
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    p_gf: &Vec3,
) -> Option<Vec3> {
    let (_, _, p_cf) = in_sensor_frame(pose, calibration, p_gf);
    predict(kind, camera, &p_cf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::perturb;
    use crate::sensors::test_support::{
        central_difference, config, euroc_cam0, place_feature, relative_error, scene, trajectory,
        Scene,
    };
    use proptest::prelude::*;
    use proptest::test_runner::TestCaseError;

    const KINDS: [MeasurementKind; 3] = [
        MeasurementKind::Bearing,
        MeasurementKind::Range,
        MeasurementKind::RangeBearing,
    ];

    /// Compares every block but `t_d` of `analytic` with central differences of `f(pose, calibration,
    /// p_gf)`, perturbing with the MODEL.md conventions.
    fn check_spatial_blocks(
        scene: &Scene,
        analytic: &FeatureJacobians,
        f: impl Fn(&PoseAtMeasurement, &Calibration, &Vec3) -> Vec3,
    ) -> Result<(), TestCaseError> {
        let Scene {
            pose,
            calibration,
            p_gf,
        } = *scene;
        let with_calibration = |dx: [f64; 7]| f(&pose, &calibration.perturbed(&dx), &p_gf);
        let blocks = [
            (
                "theta",
                central_difference(|d: &Vec3| {
                    f(
                        &PoseAtMeasurement {
                            r_ig: perturb(&pose.r_ig, d),
                            ..pose
                        },
                        &calibration,
                        &p_gf,
                    )
                }),
                analytic.theta,
            ),
            (
                "p_gi",
                central_difference(|d: &Vec3| {
                    f(
                        &PoseAtMeasurement {
                            p_gi: pose.p_gi + d,
                            ..pose
                        },
                        &calibration,
                        &p_gf,
                    )
                }),
                analytic.p_gi,
            ),
            (
                "theta_c",
                central_difference(|d: &Vec3| {
                    with_calibration([d.x, d.y, d.z, 0.0, 0.0, 0.0, 0.0])
                }),
                analytic.theta_c,
            ),
            (
                "p_ci",
                central_difference(|d: &Vec3| {
                    with_calibration([0.0, 0.0, 0.0, d.x, d.y, d.z, 0.0])
                }),
                analytic.p_ci,
            ),
            (
                "p_gf",
                central_difference(|d: &Vec3| f(&pose, &calibration, &(p_gf + d))),
                analytic.p_gf,
            ),
        ];
        for (name, numeric, analytic) in blocks {
            let error = relative_error(&numeric, &analytic);
            prop_assert!(
                error < 1e-6,
                "{name}: relative error {error:e}\n{numeric}{analytic}"
            );
        }
        Ok(())
    }

    /// The clone route of the `t_d` column equals the direct one to 1e-12, relative to the size of
    /// the clone route's two terms (the column itself may be near zero by cancellation).
    fn check_routes_agree(
        j: &FeatureJacobians,
        pose: &PoseAtMeasurement,
    ) -> Result<(), TestCaseError> {
        let scale = (j.theta * pose.w_i).norm() + (j.p_gi * pose.v_gi).norm();
        let error = (j.t_d_via_clone(pose) - j.t_d).norm();
        prop_assert!(
            error <= 1e-12 * scale,
            "routes differ by {error:e} (scale {scale:e})"
        );
        Ok(())
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn sensor_point_blocks_match_central_differences(scene in scene()) {
            let analytic = feature_in_sensor(&scene.pose, &scene.calibration, &scene.p_gf).jacobians;
            check_spatial_blocks(&scene, &analytic, |pose, calibration, p_gf| {
                feature_in_sensor(pose, calibration, p_gf).p_cf
            })?;
        }

        #[test]
        fn measurement_blocks_match_central_differences(scene in scene()) {
            let camera = euroc_cam0();
            for kind in KINDS {
                let predict = |pose: &PoseAtMeasurement, calibration: &Calibration, p_gf: &Vec3| {
                    feature_measurement(kind, &camera, pose, calibration, p_gf).unwrap()
                };
                let analytic = predict(&scene.pose, &scene.calibration, &scene.p_gf).jacobians;
                check_spatial_blocks(&scene, &analytic, |pose, calibration, p_gf| {
                    predict(pose, calibration, p_gf).observation.z
                })?;
            }
        }

        /// The full model: the pose is the trajectory's at IMU time `stamp - t_d`.
        #[test]
        fn time_offset_column_matches_the_trajectory_and_the_clone_route(
            trajectory in trajectory(),
            scene in scene(),
            stamp in 0.0..5.0f64,
        ) {
            let camera = euroc_cam0();
            let calibration = scene.calibration;
            let p_cf = feature_in_sensor(&scene.pose, &calibration, &scene.p_gf).p_cf;
            let pose = trajectory.pose(stamp - calibration.t_d);
            let p_gf = place_feature(&pose.r_ig, &pose.p_gi, &calibration, &p_cf);
            let shifted = |dt_d: f64| {
                let shifted = calibration.perturbed(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dt_d]);
                (trajectory.pose(stamp - shifted.t_d), shifted)
            };

            let direct = feature_in_sensor(&pose, &calibration, &p_gf).jacobians;
            let numeric = central_difference(|d: &nalgebra::Vector1<f64>| {
                let (pose, calibration) = shifted(d.x);
                feature_in_sensor(&pose, &calibration, &p_gf).p_cf
            });
            let error = relative_error(&numeric, &direct.t_d);
            prop_assert!(error < 1e-6, "p_Cf: relative error {error:e}");
            check_routes_agree(&direct, &pose)?;

            for kind in KINDS {
                let measured = feature_measurement(kind, &camera, &pose, &calibration, &p_gf).unwrap();
                let numeric = central_difference(|d: &nalgebra::Vector1<f64>| {
                    let (pose, calibration) = shifted(d.x);
                    feature_measurement(kind, &camera, &pose, &calibration, &p_gf).unwrap().observation.z
                });
                let direct = measured.jacobians.t_d;
                let error = relative_error(&numeric, &direct);
                prop_assert!(error < 1e-6, "{kind:?}: relative error {error:e}");
                check_routes_agree(&measured.jacobians, &pose)?;
            }
        }

        #[test]
        fn analytic_test_trajectory_obeys_the_kinematics(trajectory in trajectory(), t in 0.0..5.0f64) {
            // d/dt R_IG = -[w]x R_IG and d/dt p_GI = v_GI, checked by central differences.
            let h = 1e-6;
            let (before, now, after) = (trajectory.pose(t - h), trajectory.pose(t), trajectory.pose(t + h));
            let rate = (after.r_ig.matrix() - before.r_ig.matrix()) / (2.0 * h);
            let expected = -skew(&now.w_i) * now.r_ig.matrix();
            prop_assert!((rate - expected).norm() < 1e-6 * expected.norm().max(1e-3));
            let velocity = (after.p_gi - before.p_gi) / (2.0 * h);
            prop_assert!((velocity - now.v_gi).norm() < 1e-6 * now.v_gi.norm().max(1.0));
        }
    }

    #[test]
    fn measurement_is_the_observation_of_the_sensor_point() {
        let camera = euroc_cam0();
        let pose = PoseAtMeasurement {
            r_ig: crate::geometry::exp_so3(&Vec3::new(0.1, -0.2, 0.3)),
            p_gi: Vec3::new(1.0, 2.0, 0.5),
            v_gi: Vec3::new(0.5, 0.0, -0.1),
            w_i: Vec3::new(0.0, 0.2, 0.1),
        };
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::new(0.01, 0.02, 0.02),
            t_d: 0.04,
        };
        let p_gf = place_feature(
            &pose.r_ig,
            &pose.p_gi,
            &calibration,
            &Vec3::new(0.5, -0.3, 4.0),
        );
        let point = feature_in_sensor(&pose, &calibration, &p_gf);
        assert!((point.p_cf - Vec3::new(0.5, -0.3, 4.0)).norm() < 1e-12);
        let measured = feature_measurement(
            MeasurementKind::Bearing,
            &camera,
            &pose,
            &calibration,
            &p_gf,
        )
        .unwrap();
        assert_eq!(
            measured.observation,
            observe(MeasurementKind::Bearing, &camera, &point.p_cf).unwrap()
        );
        let behind = place_feature(
            &pose.r_ig,
            &pose.p_gi,
            &calibration,
            &Vec3::new(0.5, -0.3, -4.0),
        );
        assert!(feature_measurement(
            MeasurementKind::Bearing,
            &camera,
            &pose,
            &calibration,
            &behind
        )
        .is_none());
    }

    #[test]
    fn imu_state_pose_uses_the_bias_corrected_rate() {
        let mut state = ImuState::at_rest(Rot3::identity(), Vec3::new(1.0, 2.0, 3.0));
        state.b_g = Vec3::new(0.01, -0.02, 0.03);
        state.v_gi = Vec3::new(0.4, 0.5, 0.6);
        let pose = PoseAtMeasurement::from_imu_state(&state, &Vec3::new(0.11, 0.18, 0.33));
        assert!((pose.w_i - Vec3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
        assert_eq!((pose.p_gi, pose.v_gi), (state.p_gi, state.v_gi));
    }
}
