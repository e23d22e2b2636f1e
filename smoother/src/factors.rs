//! The smoother's factors, each a thin wrapper of a shared model: whitening, the robust loss and the
//! chain rule onto the window's states. No model is restated here.
//!
//! Residuals are `prediction - measurement` (IMU factor: its own residual), Jacobians are those of
//! the residual with respect to the solver's corrections, costs are `r^T W r / 2` (Huber: see
//! [`robust`]).

use crate::window::{GlobalPoseLink, Keyframe};
use nalgebra::{Matrix3, Matrix3x6, SMatrix, Vector3, Vector6};
use vicalib_shared::dataset::{GlobalPoseConfig, SensorConfig};
use vicalib_shared::imu::{propagate, ImuError, ImuNoise, ImuSample};
use vicalib_shared::sensors::{
    global_pose_residual, inverse_depth_measurement, inverse_depth_prediction, pose_rows, ImuPose,
    MeasurementKind, PinholeRadtan, PoseAtMeasurement,
};
use vicalib_shared::state::Calibration;

/// What the feature factor needs to know of the sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FeatureModel {
    pub kind: MeasurementKind,
    pub camera: PinholeRadtan,
    /// `1 / sigma` per measurement row, zero on the padding rows.
    pub whitening: Vector3<f64>,
    /// Huber threshold on the whitened residual norm.
    pub huber: Option<f64>,
}

impl FeatureModel {
    pub(crate) fn new(sensor: &SensorConfig, huber: Option<f64>) -> Self {
        let camera = &sensor.camera;
        let sigmas = camera.measurement.stack(
            camera.range_sigma,
            &nalgebra::Vector2::repeat(camera.pixel_sigma),
        );
        let whitening = Vector3::from_fn(|i, _| {
            if i < camera.measurement.dim() {
                1.0 / sigmas[i]
            } else {
                0.0
            }
        });
        Self {
            kind: camera.measurement,
            camera: camera.model,
            whitening,
            huber,
        }
    }
}

/// The Huber loss of a whitened residual of squared norm `e2`: the cost `rho / 2` and the weight
/// `sqrt(w)` that scales residual and Jacobian (iteratively reweighted least squares):
/// `rho = e^2`, `w = 1` for `e <= k`; `rho = 2 k e - k^2`, `w = k / e` beyond.
pub(crate) fn robust(e2: f64, huber: Option<f64>) -> (f64, f64) {
    match huber {
        Some(k) if e2 > k * k => {
            let e = e2.sqrt();
            (0.5 * (2.0 * k * e - k * k), (k / e).sqrt())
        }
        _ => (0.5 * e2, 1.0),
    }
}

/// A whitened feature observation: residual and Jacobians on the measuring pose `[theta, p_GI]`,
/// the anchor pose, the extrinsics `[theta_c, p_CI]` and the inverse depth (3 rows, zero-padded).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ObservationLinearization {
    pub residual: Vector3<f64>,
    pub cost: f64,
    pub measuring: Matrix3x6<f64>,
    pub anchor: Matrix3x6<f64>,
    pub extrinsic: Matrix3x6<f64>,
    pub feature: Matrix3<f64>,
}

/// `[a | b]`, 3x6.
fn side_by_side(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3x6<f64> {
    let mut m = Matrix3x6::zeros();
    m.fixed_columns_mut::<3>(0).copy_from(a);
    m.fixed_columns_mut::<3>(3).copy_from(b);
    m
}

/// One sighting of an inverse-depth feature: `params` anchored at `anchor`, seen from `pose` (both
/// at their measurement times) as `z`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Seen<'a> {
    pub calibration: &'a Calibration,
    pub pose: &'a PoseAtMeasurement,
    pub anchor: &'a PoseAtMeasurement,
    pub params: &'a Vector3<f64>,
    pub z: &'a Vector3<f64>,
}

/// A shared inverse-depth model, with Jacobians ([`inverse_depth_measurement`]) or without
/// ([`inverse_depth_prediction`]), for this sensor at the sighting.
fn evaluate<T>(
    shared: impl Fn(
        MeasurementKind,
        &PinholeRadtan,
        &PoseAtMeasurement,
        &Calibration,
        &ImuPose,
        &Vector3<f64>,
    ) -> Option<T>,
    model: &FeatureModel,
    seen: &Seen,
) -> Option<T> {
    let anchor = ImuPose {
        r_ig: seen.anchor.r_ig,
        p_gi: seen.anchor.p_gi,
    };
    shared(
        model.kind,
        &model.camera,
        seen.pose,
        seen.calibration,
        &anchor,
        seen.params,
    )
}

/// The whitening `W` of a prediction, the whitened residual `W (z_hat - z)`, and its robust cost and
/// weight ([`robust`]).
fn whitened(
    model: &FeatureModel,
    predicted: &Vector3<f64>,
    z: &Vector3<f64>,
) -> (Matrix3<f64>, Vector3<f64>, f64, f64) {
    let w = Matrix3::from_diagonal(&model.whitening);
    let r = w * (predicted - z);
    let (cost, scale) = robust(r.norm_squared(), model.huber);
    (w, r, cost, scale)
}

/// The observation of a sighting: the shared [`inverse_depth_measurement`], whitened and
/// robustified. `None` when the model rejects the point (behind a camera, `rho <= 0`).
pub(crate) fn observation(model: &FeatureModel, seen: &Seen) -> Option<ObservationLinearization> {
    let m = evaluate(inverse_depth_measurement, model, seen)?;
    let (w, r, cost, scale) = whitened(model, &m.observation.z, seen.z);
    let w = w * scale;
    let j = &m.jacobians;
    Some(ObservationLinearization {
        residual: r * scale,
        cost,
        measuring: w * side_by_side(&j.theta, &j.p_gi),
        anchor: w * side_by_side(&m.anchor_theta, &m.anchor_p_gi),
        extrinsic: w * side_by_side(&j.theta_c, &j.p_ci),
        feature: w * m.inverse_depth,
    })
}

/// The cost of [`observation`] without its Jacobians (the shared [`inverse_depth_prediction`]):
/// the same number, for a trial step's cost.
pub(crate) fn observation_cost(model: &FeatureModel, seen: &Seen) -> Option<f64> {
    let predicted = evaluate(inverse_depth_prediction, model, seen)?;
    Some(whitened(model, &predicted, seen.z).2)
}

/// A global pose measurement against the keyframe before it, whose state is propagated to the
/// measurement time with the shared IMU propagation: residual `r`, its Jacobian on the keyframe
/// (`-H Phi` on the pose rows), and the information `W`.
pub(crate) struct GlobalPoseLinearization {
    pub residual: Vector6<f64>,
    pub jacobian: SMatrix<f64, 6, 15>,
    pub information: Vector6<f64>,
}

pub(crate) fn global_pose(
    link: &GlobalPoseLink,
    keyframe: &Keyframe,
    imu: &[ImuSample],
    noise: &ImuNoise,
    config: &GlobalPoseConfig,
) -> Result<GlobalPoseLinearization, ImuError> {
    let propagated = propagate(&keyframe.state, imu, keyframe.t, link.t, noise)?;
    let predicted = ImuPose::of(&propagated.state);
    let g = global_pose_residual(&link.measured, &predicted);
    let pose_rows = pose_rows(&propagated.phi);
    let (it, ip) = (
        1.0 / (config.sigma_theta * config.sigma_theta),
        1.0 / (config.sigma_p * config.sigma_p),
    );
    Ok(GlobalPoseLinearization {
        residual: g.residual,
        jacobian: -g.jacobian * pose_rows,
        information: Vector6::new(it, it, it, ip, ip, ip),
    })
}
