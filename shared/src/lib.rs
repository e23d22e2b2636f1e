//! vicalib-shared: the models both estimators use.
//!
//! Conventions (MODEL.md): frames {G} (gravity-aligned, z up), {I} (IMU), {C} (aiding sensor);
//! `R_IG = Exp(-dtheta) R_IG_hat`; time offset `t_d = t_C - t_I`; error-state order in [`state::index`].

pub mod atomic;
pub mod calibration_init;
pub mod dataset;
pub mod estimate;
pub mod geometry;
pub mod imu;
pub mod interrupt;
pub mod monitor;
pub mod observability;
pub mod rejection;
pub mod restart;
pub mod sensors;
pub mod sim;
pub mod state;
pub mod stats;
pub mod trajectory;
