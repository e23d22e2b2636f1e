//! Aiding-sensor models: camera, range/bearing, the time-shifted feature measurement, anchored inverse
//! depth, global pose. Each model is one allocation-free function that both estimators call.

pub mod camera;
pub mod feature;
pub mod global_pose;
pub mod inverse_depth;
pub mod observation;
pub mod pose;
pub mod time_shift;

#[cfg(test)]
mod test_support;

pub use camera::{PinholeRadtan, UndistortError};
pub use feature::{
    feature_in_sensor, feature_measurement, feature_prediction, FeatureJacobians,
    FeatureMeasurement, PoseAtMeasurement, SensorPoint,
};
pub use global_pose::{global_pose_residual, GlobalPoseResidual};
pub use inverse_depth::{
    anchor_camera, global_from_inverse_depth, inverse_depth_from_global, inverse_depth_measurement,
    inverse_depth_prediction, AnchoredPoint, InverseDepthMeasurement,
};
pub use observation::{observe, predict, MeasurementKind, Observation};
pub use pose::{pose_rows, ImuPose};
pub use time_shift::{shifted_pose, ShiftedPose};
