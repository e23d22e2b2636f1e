//! IMU measurement model, propagation kernel, error-state transition and preintegration.
//!
//! Measurement model (MODEL.md): `w_m = w_I + b_g + n_g`, `a_m = R_IG (a_G + g_G) + b_a + n_a`.

mod types;

pub use types::{ImuNoise, ImuSample, GRAVITY};
