//! IMU measurement model, propagation kernel, error-state transition and preintegration.
//!
//! Measurement model (MODEL.md): `w_m = w_I + b_g + n_g`, `a_m = R_IG (a_G + g_G) + b_a + n_a`.
//!
//! One integration kernel serves both estimators:
//! - [`ImuIncrement`]: the motion between two samples in the body frame at the first, its bias
//!   Jacobians and its error map [`ErrorStep`] (the integration scheme is documented there);
//! - [`propagate`]: the filter's mean, `Phi` and `Q_d` between two times, in {G};
//! - [`Preintegrated`] and [`ImuFactor`]: the smoother's preintegrated measurement and the residual,
//!   covariance and Jacobians linking two states.
//!
//! **Sub-intervals.** Between two times `t_a <= t_b` the samples (sorted, strictly increasing times)
//! are cut at every sample strictly inside `(t_a, t_b)`; the ends use samples [`interpolate`]d
//! linearly at `t_a` and `t_b`, so neither needs to be a sample time (e.g. a clone at
//! `stamp - t_d`). Times outside the samples are errors ([`ImuError`]).

mod error;
mod factor;
mod kernel;
mod preintegration;
mod propagation;
mod samples;
#[cfg(test)]
mod test_support;
mod types;

pub use error::ImuError;
pub use factor::{residual, ImuFactor, ImuFactorLinearization, Vector15};
pub use kernel::{white_noise_covariance, ErrorStep, ImuIncrement, Matrix6, Matrix9, Matrix9x6};
pub use preintegration::{BiasCorrected, Preintegrated};
pub use propagation::{propagate, Matrix15, Propagation};
pub use samples::interpolate;
pub use types::{ImuNoise, ImuSample, GRAVITY};
