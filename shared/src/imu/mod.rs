//! IMU measurement model, propagation kernel, error-state transition and preintegration.
//!
//! Measurement model (MODEL.md): `w_m = w_I + b_g + n_g`, `a_m = R_IG (a_G + g_G) + b_a + n_a`.
//!
//! One integration kernel serves both estimators:
//! - [`ImuIncrement`]: the motion over a piece of one sample interval in the body frame at its start,
//!   its bias Jacobians and its error map [`ErrorStep`] (the scheme is documented in `kernel.rs`);
//! - [`propagate`]: the filter's mean, `Phi` and `Q_d` between two times, in {G};
//! - [`Preintegrated`] and [`ImuFactor`]: the smoother's preintegrated measurement and the residual,
//!   covariance and Jacobians linking two states.
//!
//! **Pieces.** Between two times `t_a <= t_b` the samples (sorted, strictly increasing times) are cut
//! into pieces at every sample strictly inside `(t_a, t_b)`; the ends need not be sample times (e.g. a
//! clone at `stamp - t_d`). Within each sample interval the readings are the quadratic through the
//! interval's two samples and the sample before them, which the interval's pieces, the ends and
//! [`interpolate`] all evaluate (third-order integration); across a gap (an interval more than
//! [`GAP_FACTOR`] (1.5) times the one before it, [`is_gap`]) they are the line through its two
//! samples, since the quadratic would magnify the samples' noise there (`samples.rs`). **Keep one sample before the interval
//! holding `t_a` in the slice** (two samples at or before `t_a`): without it the first interval falls
//! back to linear readings, which is less accurate and gives other numbers than a longer slice would.
//! Times outside the samples are errors ([`ImuError`]).

mod error;
mod factor;
mod gap;
mod interpolant;
mod kernel;
mod preintegration;
mod propagation;
mod samples;
mod screen;
#[cfg(test)]
mod test_support;
mod types;

pub use error::ImuError;
pub use factor::{residual, ImuFactor, ImuFactorLinearization, Vector15};
pub use gap::{is_gap, GAP_FACTOR};
pub use kernel::{white_noise_covariance, ErrorStep, ImuIncrement, Matrix6, Matrix9, Matrix9x6};
pub use preintegration::{BiasCorrected, Preintegrated};
pub use propagation::{propagate, Matrix15, Propagation};
pub use samples::interpolate;
pub use screen::{gaps_within, screen_all, ImuChecks, ImuGap, ImuScreen, ScreenReport};
pub use types::{ImuNoise, ImuSample, GRAVITY};
