//! Anchored inverse depth: a feature stored as `(alpha, beta, rho)` in the camera frame {C_A} of an
//! anchor, an IMU pose clone `(R_IG_A, p_GI_A)` seen through the calibration.
//!
//! ```text
//!     p_Af = [alpha, beta, 1] / rho                             (the feature in {C_A})
//!     R_{C_A G} = R_CI R_IG_A,   p_{G C_A} = p_GI_A - R_GI_A R_CI^T p_CI   (the anchor camera pose)
//!     p_Gf = p_{G C_A} + R_{C_A G}^T p_Af = p_GI_A + R_GI_A R_CI^T (p_Af - p_CI)
//! ```
//!
//! `(alpha, beta)` is the normalized image point of the feature in the anchor camera and `rho > 0` its
//! inverse depth, so a distant feature stays well conditioned. The three are held in a `Vec3` in the
//! order `[alpha, beta, rho]` and perturbed additively.

use crate::geometry::{skew, Mat3, Rot3, Vec3};
use crate::sensors::camera::{PinholeRadtan, MIN_DEPTH};
use crate::sensors::feature::{
    feature_measurement, feature_prediction, FeatureJacobians, PoseAtMeasurement,
};
use crate::sensors::observation::{MeasurementKind, Observation};
use crate::sensors::pose::ImuPose;
use crate::state::Calibration;

/// The anchor camera pose `(R_{C_A G}, p_{G C_A})`: rotation from {G} into the anchor camera, and the
/// anchor camera's origin in {G}.
pub fn anchor_camera(anchor: &ImuPose, calibration: &Calibration) -> (Rot3, Vec3) {
    let r_gi = anchor.r_ig.inverse();
    (
        calibration.r_ci * anchor.r_ig,
        anchor.p_gi - r_gi * (calibration.r_ci.inverse() * calibration.p_ci),
    )
}

/// The inverse-depth coordinates `[alpha, beta, rho]` of the global point `p_gf`:
/// `p_Af = R_{C_A G} (p_Gf - p_{G C_A})`, then `[x/z, y/z, 1/z]`.
/// `None` when the point is not in front of the anchor camera (depth at most [`MIN_DEPTH`]).
pub fn inverse_depth_from_global(
    anchor: &ImuPose,
    calibration: &Calibration,
    p_gf: &Vec3,
) -> Option<Vec3> {
    let (r_cg, p_gc) = anchor_camera(anchor, calibration);
    let p_af = r_cg * (p_gf - p_gc);
    (p_af.z > MIN_DEPTH).then(|| Vec3::new(p_af.x / p_af.z, p_af.y / p_af.z, 1.0 / p_af.z))
}

/// A feature in {G} from its inverse depth, and the Jacobians of `p_Gf`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnchoredPoint {
    /// `p_Gf = p_GI_A + R_GI_A R_CI^T (p_Af - p_CI)`.
    pub p_gf: Vec3,
    /// `d p_Gf / d [alpha, beta, rho] = R_GI_A R_CI^T [[1/rho, 0, -alpha/rho^2], [0, 1/rho, -beta/rho^2],
    /// [0, 0, -1/rho^2]]`.
    pub inverse_depth: Mat3,
    /// Anchor orientation error (`R_GI_A = R_GI_A_hat Exp(theta)`): `-R_GI_A [R_CI^T (p_Af - p_CI)]x`.
    pub anchor_theta: Mat3,
    /// Anchor position: `I3`.
    pub anchor_p_gi: Mat3,
    /// Extrinsic rotation error (`R_CI^T = R_CI_hat^T Exp(theta_c)`): `-R_GI_A R_CI^T [p_Af - p_CI]x`.
    pub theta_c: Mat3,
    /// Extrinsic translation: `-R_GI_A R_CI^T`.
    pub p_ci: Mat3,
}

/// The intermediates of `p_Gf = p_GI_A + R_GI_A R_CI^T (p_Af - p_CI)`: the one formula behind
/// [`global_from_inverse_depth`] and [`inverse_depth_prediction`].
struct Anchoring {
    r_gi: Rot3,
    r_ic: Rot3,
    /// `R_GI_A R_CI^T`.
    r_gc: Mat3,
    /// `p_Af - p_CI`.
    from_ci: Vec3,
    p_gf: Vec3,
}

/// [`Anchoring`] of `[alpha, beta, rho]`; `None` unless `rho > 0`.
fn anchoring(anchor: &ImuPose, calibration: &Calibration, feature: &Vec3) -> Option<Anchoring> {
    let (alpha, beta, rho) = (feature.x, feature.y, feature.z);
    if rho.is_nan() || rho <= 0.0 {
        return None;
    }
    let p_af = Vec3::new(alpha, beta, 1.0) / rho;
    let r_gi = anchor.r_ig.inverse();
    let r_ic = calibration.r_ci.inverse();
    let r_gc = r_gi.matrix() * r_ic.matrix();
    let from_ci = p_af - calibration.p_ci;
    Some(Anchoring {
        r_gi,
        r_ic,
        r_gc,
        from_ci,
        p_gf: anchor.p_gi + r_gc * from_ci,
    })
}

/// The global point of the inverse-depth feature `[alpha, beta, rho]` anchored at `anchor`, with the
/// Jacobians of [`AnchoredPoint`]. `None` unless `rho > 0` (the feature must be in front of the anchor).
pub fn global_from_inverse_depth(
    anchor: &ImuPose,
    calibration: &Calibration,
    feature: &Vec3,
) -> Option<AnchoredPoint> {
    let (alpha, beta, rho) = (feature.x, feature.y, feature.z);
    let Anchoring {
        r_gi,
        r_ic,
        r_gc,
        from_ci,
        p_gf,
    } = anchoring(anchor, calibration, feature)?;
    let rho2 = rho * rho;
    #[rustfmt::skip]
    let dp_af = Mat3::new(
        1.0 / rho, 0.0,       -alpha / rho2,
        0.0,       1.0 / rho, -beta / rho2,
        0.0,       0.0,       -1.0 / rho2,
    );
    Some(AnchoredPoint {
        p_gf,
        inverse_depth: r_gc * dp_af,
        anchor_theta: -(r_gi.matrix() * skew(&(r_ic * from_ci))),
        anchor_p_gi: Mat3::identity(),
        theta_c: -(r_gc * skew(&from_ci)),
        p_ci: -r_gc,
    })
}

/// A measurement of an inverse-depth feature from another pose, with the Jacobians of `z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InverseDepthMeasurement {
    /// Predicted `z` and `H_proj = dz / dp_Cf`.
    pub observation: Observation,
    /// As in [`crate::sensors::FeatureMeasurement`] for the measuring pose (`theta`, `p_gi`, direct
    /// `t_d`, and [`FeatureJacobians::t_d_via_clone`]), except that `theta_c` and `p_ci` sum both
    /// routes, direct and through the anchor; `p_gf` is `dz / dp_Gf`, the link of the chain rule.
    pub jacobians: FeatureJacobians,
    /// `dz / d theta_A` of the anchor. When the anchor is the measuring clone itself, add it to
    /// `jacobians.theta` (likewise `anchor_p_gi`).
    pub anchor_theta: Mat3,
    /// `dz / d p_GI_A` of the anchor.
    pub anchor_p_gi: Mat3,
    /// `dz / d [alpha, beta, rho]`.
    pub inverse_depth: Mat3,
}

/// Predicts the measurement of the inverse-depth feature `[alpha, beta, rho]` anchored at `anchor`
/// from the pose `pose`: `z = h(p_Cf(pose, p_Gf(anchor, feature)))`, with the chain rule through `p_Gf`.
/// The anchor is a state of its own (a clone), so `jacobians.t_d` is the route through `pose` only; a
/// model whose anchor pose also sits at its own IMU time `stamp_A - t_d` adds the anchor's clone route
/// `anchor_theta (-w_A) + anchor_p_gi (-v_A)`. `None` when `rho <= 0` or the feature is not observed
/// from `pose`.
pub fn inverse_depth_measurement(
    kind: MeasurementKind,
    camera: &PinholeRadtan,
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    anchor: &ImuPose,
    feature: &Vec3,
) -> Option<InverseDepthMeasurement> {
    let point = global_from_inverse_depth(anchor, calibration, feature)?;
    let measured = feature_measurement(kind, camera, pose, calibration, &point.p_gf)?;
    let dz_dp_gf = measured.jacobians.p_gf;
    Some(InverseDepthMeasurement {
        observation: measured.observation,
        jacobians: FeatureJacobians {
            theta_c: measured.jacobians.theta_c + dz_dp_gf * point.theta_c,
            p_ci: measured.jacobians.p_ci + dz_dp_gf * point.p_ci,
            ..measured.jacobians
        },
        anchor_theta: dz_dp_gf * point.anchor_theta,
        anchor_p_gi: dz_dp_gf * point.anchor_p_gi,
        inverse_depth: dz_dp_gf * point.inverse_depth,
    })
}

/// The `z` of [`inverse_depth_measurement`] without Jacobians (the same arithmetic, for a cost-only
/// evaluation). `None` when `rho <= 0` or the feature is not observed from `pose`.
pub fn inverse_depth_prediction(
    kind: MeasurementKind,
    camera: &PinholeRadtan,
    pose: &PoseAtMeasurement,
    calibration: &Calibration,
    anchor: &ImuPose,
    feature: &Vec3,
) -> Option<Vec3> {
    let p_gf = anchoring(anchor, calibration, feature)?.p_gf;
    feature_prediction(kind, camera, pose, calibration, &p_gf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::perturb;
    use crate::sensors::test_support::{
        central_difference, config, euroc_cam0, relative_error, rotation, scene, Scene,
    };
    use proptest::prelude::*;

    const KINDS: [MeasurementKind; 3] = [
        MeasurementKind::Bearing,
        MeasurementKind::Range,
        MeasurementKind::RangeBearing,
    ];

    /// A measuring scene and an anchor that sees its feature at `[alpha, beta, rho]`.
    #[derive(Clone, Copy, Debug)]
    struct Anchored {
        scene: Scene,
        anchor: ImuPose,
        feature: Vec3,
    }

    fn anchored() -> impl Strategy<Value = Anchored> {
        let feature =
            (-0.6..0.6f64, -0.6..0.6f64, 0.1..1.0f64).prop_map(|(a, b, r)| Vec3::new(a, b, r));
        (scene(), rotation(), feature).prop_map(|(scene, r_ig, feature)| {
            // Solve p_Gf = p_GI_A + R_GI_A R_CI^T (p_Af - p_CI) for the anchor position.
            let p_af = Vec3::new(feature.x, feature.y, 1.0) / feature.z;
            let c = &scene.calibration;
            let p_gi = scene.p_gf - r_ig.inverse() * (c.r_ci.inverse() * (p_af - c.p_ci));
            Anchored {
                scene,
                anchor: ImuPose { r_ig, p_gi },
                feature,
            }
        })
    }

    fn check(name: &str, numeric: Mat3, analytic: Mat3) -> Result<(), TestCaseError> {
        let error = relative_error(&numeric, &analytic);
        prop_assert!(
            error < 1e-6,
            "{name}: relative error {error:e}\n{numeric}{analytic}"
        );
        Ok(())
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn inverse_depth_round_trips_through_the_global_point(a in anchored()) {
            let c = &a.scene.calibration;
            let point = global_from_inverse_depth(&a.anchor, c, &a.feature).unwrap();
            prop_assert!((point.p_gf - a.scene.p_gf).norm() < 1e-9 * a.scene.p_gf.norm().max(1.0));
            let back = inverse_depth_from_global(&a.anchor, c, &point.p_gf).unwrap();
            prop_assert!((back - a.feature).norm() < 1e-9, "{back} vs {}", a.feature);
            // The anchor camera sees the feature at depth 1/rho along [alpha, beta, 1].
            let (r_cg, p_gc) = anchor_camera(&a.anchor, c);
            let p_af = r_cg * (point.p_gf - p_gc);
            prop_assert!((p_af * a.feature.z - Vec3::new(a.feature.x, a.feature.y, 1.0)).norm() < 1e-9);
        }

        /// The cost-only prediction is the Jacobian version's `z`, bit for bit, for every kind; both
        /// reject a non-positive inverse depth and a point behind the measuring camera.
        #[test]
        fn prediction_is_the_measurement_without_jacobians(a in anchored(), flip in any::<bool>()) {
            let camera = euroc_cam0();
            let Anchored { scene: Scene { pose, calibration, .. }, anchor, feature } = a;
            // Turned by pi about the camera's x axis (`R_IG' = R_CI^T Rx(pi) R_CI R_IG`), the camera sees the
            // point at depth `-z + 2 p_CI.z < 0` (`z >= 1`, `|p_CI.z| <= 0.2`).
            let turn = calibration.r_ci.inverse() * Rot3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI) * calibration.r_ci;
            let pose = if flip { PoseAtMeasurement { r_ig: turn * pose.r_ig, ..pose } } else { pose };
            for kind in KINDS {
                for f in [feature, Vec3::new(feature.x, feature.y, -feature.z)] {
                    let full = inverse_depth_measurement(kind, &camera, &pose, &calibration, &anchor, &f);
                    let z = inverse_depth_prediction(kind, &camera, &pose, &calibration, &anchor, &f);
                    prop_assert_eq!(full.map(|m| m.observation.z), z, "{:?}", kind);
                    let behind = flip && kind.measures_bearing();
                    prop_assert_eq!(z.is_none(), f.z < 0.0 || behind, "{:?}", kind);
                }
            }
        }

        #[test]
        fn global_point_blocks_match_central_differences(a in anchored()) {
            let Anchored { scene: Scene { calibration, .. }, anchor, feature } = a;
            let p_gf = |anchor: &ImuPose, calibration: &Calibration, feature: &Vec3| {
                global_from_inverse_depth(anchor, calibration, feature).unwrap().p_gf
            };
            let with_calibration = |dx: [f64; 7]| p_gf(&anchor, &calibration.perturbed(&dx), &feature);
            let analytic = global_from_inverse_depth(&anchor, &calibration, &feature).unwrap();
            check("inverse depth", central_difference(|d: &Vec3| p_gf(&anchor, &calibration, &(feature + d))), analytic.inverse_depth)?;
            check(
                "anchor theta",
                central_difference(|d: &Vec3| p_gf(&ImuPose { r_ig: perturb(&anchor.r_ig, d), ..anchor }, &calibration, &feature)),
                analytic.anchor_theta,
            )?;
            check(
                "anchor p_gi",
                central_difference(|d: &Vec3| p_gf(&ImuPose { p_gi: anchor.p_gi + d, ..anchor }, &calibration, &feature)),
                analytic.anchor_p_gi,
            )?;
            check("theta_c", central_difference(|d: &Vec3| with_calibration([d.x, d.y, d.z, 0.0, 0.0, 0.0, 0.0])), analytic.theta_c)?;
            check("p_ci", central_difference(|d: &Vec3| with_calibration([0.0, 0.0, 0.0, d.x, d.y, d.z, 0.0])), analytic.p_ci)?;
        }

        #[test]
        fn measurement_blocks_match_central_differences(a in anchored()) {
            let camera = euroc_cam0();
            let Anchored { scene: Scene { pose, calibration, p_gf }, anchor, feature } = a;
            for kind in KINDS {
                let z = |pose: &PoseAtMeasurement, calibration: &Calibration, anchor: &ImuPose, feature: &Vec3| {
                    inverse_depth_measurement(kind, &camera, pose, calibration, anchor, feature).unwrap().observation.z
                };
                let with_calibration = |dx: [f64; 7]| z(&pose, &calibration.perturbed(&dx), &anchor, &feature);
                let analytic = inverse_depth_measurement(kind, &camera, &pose, &calibration, &anchor, &feature).unwrap();
                let j = &analytic.jacobians;
                check(
                    "theta",
                    central_difference(|d: &Vec3| z(&PoseAtMeasurement { r_ig: perturb(&pose.r_ig, d), ..pose }, &calibration, &anchor, &feature)),
                    j.theta,
                )?;
                check(
                    "p_gi",
                    central_difference(|d: &Vec3| z(&PoseAtMeasurement { p_gi: pose.p_gi + d, ..pose }, &calibration, &anchor, &feature)),
                    j.p_gi,
                )?;
                check("theta_c", central_difference(|d: &Vec3| with_calibration([d.x, d.y, d.z, 0.0, 0.0, 0.0, 0.0])), j.theta_c)?;
                check("p_ci", central_difference(|d: &Vec3| with_calibration([0.0, 0.0, 0.0, d.x, d.y, d.z, 0.0])), j.p_ci)?;
                check(
                    "anchor theta",
                    central_difference(|d: &Vec3| z(&pose, &calibration, &ImuPose { r_ig: perturb(&anchor.r_ig, d), ..anchor }, &feature)),
                    analytic.anchor_theta,
                )?;
                check(
                    "anchor p_gi",
                    central_difference(|d: &Vec3| z(&pose, &calibration, &ImuPose { p_gi: anchor.p_gi + d, ..anchor }, &feature)),
                    analytic.anchor_p_gi,
                )?;
                check("inverse depth", central_difference(|d: &Vec3| z(&pose, &calibration, &anchor, &(feature + d))), analytic.inverse_depth)?;
                // t_d acts through the measuring pose only, as for a feature at the same p_Gf.
                let direct = feature_measurement(kind, &camera, &pose, &calibration, &p_gf).unwrap();
                prop_assert!((j.t_d - direct.jacobians.t_d).norm() < 1e-9 * direct.jacobians.t_d.norm().max(1.0));
            }
        }

        /// Seen from its own anchor, the feature's measurement depends on `[alpha, beta, rho]` only: the
        /// routes through the measuring pose and through the anchor cancel.
        #[test]
        fn measurement_from_the_anchor_itself_sees_alpha_beta_rho(a in anchored()) {
            let camera = euroc_cam0();
            let Anchored { scene: Scene { pose, calibration, .. }, anchor, feature } = a;
            let at_anchor = PoseAtMeasurement { r_ig: anchor.r_ig, p_gi: anchor.p_gi, ..pose };
            let m = inverse_depth_measurement(MeasurementKind::RangeBearing, &camera, &at_anchor, &calibration, &anchor, &feature).unwrap();
            let p_af = Vec3::new(feature.x, feature.y, 1.0) / feature.z;
            let (pixel, _) = camera.project(&p_af).unwrap();
            prop_assert!((m.observation.z - MeasurementKind::RangeBearing.stack(p_af.norm(), &pixel)).norm() < 1e-8);
            let j = &m.jacobians;
            let scale = m.inverse_depth.norm();
            for (name, total) in [
                ("theta", j.theta + m.anchor_theta),
                ("p_gi", j.p_gi + m.anchor_p_gi),
                ("theta_c", j.theta_c),
                ("p_ci", j.p_ci),
            ] {
                prop_assert!(total.norm() < 1e-9 * scale, "{name}: {total}");
            }
        }
    }

    #[test]
    fn non_positive_inverse_depth_and_points_behind_the_anchor_are_rejected() {
        let anchor = ImuPose {
            r_ig: Rot3::identity(),
            p_gi: Vec3::zeros(),
        };
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        assert!(
            global_from_inverse_depth(&anchor, &calibration, &Vec3::new(0.1, 0.2, 0.0)).is_none()
        );
        assert!(
            global_from_inverse_depth(&anchor, &calibration, &Vec3::new(0.1, 0.2, -0.5)).is_none()
        );
        assert!(
            inverse_depth_from_global(&anchor, &calibration, &Vec3::new(0.1, 0.2, -3.0)).is_none()
        );
        let feature =
            inverse_depth_from_global(&anchor, &calibration, &Vec3::new(1.0, 2.0, 4.0)).unwrap();
        assert!((feature - Vec3::new(0.25, 0.5, 0.25)).norm() < 1e-15);
    }
}
