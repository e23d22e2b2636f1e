//! Continuous-time trajectories of the IMU: the eight motion primitives of INTERFACE.md and TUM files
//! made continuous by a cumulative cubic B-spline. Every quantity is analytic in time (no finite
//! differences inside), with `R_GI(t + h) ~= R_GI(t) Exp(w_I h)`.
//!
//! - [`build_motion`] (`motions.rs`): [`Motion`] and [`MotionConfig`] to an [`AnalyticTrajectory`],
//!   a position profile (`signal.rs`) and a chain of rotations about fixed axes (`analytic.rs`).
//! - [`read_tum`] / [`load_tum_trajectory`] (`tum.rs`): validated TUM files, fitted by a
//!   [`SplineTrajectory`] (`bspline.rs`).
//! - [`ChainedTrajectory`] (`chained.rs`): primitives chained with smooth transitions, labelled.
//! - [`window_truth`]: the most specific primitive the chain's true motion satisfies over a window.
//! - `rotation.rs`: the rates of products of exponentials, shared by both.

mod analytic;
mod bspline;
mod chained;
mod motions;
mod rotation;
mod signal;
#[cfg(test)]
mod testing;
mod tum;
pub mod window_truth;

pub use analytic::AnalyticTrajectory;
pub use bspline::{SplineError, SplineTrajectory};
pub use chained::{
    ChainConfig, ChainError, ChainRanges, ChainSegment, ChainedTrajectory, PlannedSegment,
    CHAIN_STREAM,
};
pub use motions::{build_motion, Motion, MotionConfig, MotionConfigError, UnknownMotion};
pub use tum::{
    load_tum_trajectory, parse_tum, read_tum, PoseSample, TrajectoryLoadError, TumError,
    TumProblem, QUATERNION_NORM_TOLERANCE,
};

use crate::geometry::{Rot3, Vec3};

/// The full kinematic state of the IMU at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Time (s, IMU clock).
    pub t: f64,
    /// Rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Position of the IMU in {G}.
    pub p_gi: Vec3,
    /// Velocity in {G}.
    pub v_gi: Vec3,
    /// Acceleration in {G} (kinematic, gravity not included).
    pub a_gi: Vec3,
    /// Angular velocity of {I} relative to {G}, expressed in {I}: `d/dt R_IG = -[w_I]x R_IG`.
    pub w_i: Vec3,
    /// Angular acceleration `d/dt w_I`, expressed in {I}.
    pub alpha_i: Vec3,
}

/// A trajectory defined on `[start(), end()]`.
pub trait Trajectory: Send + Sync {
    /// Kinematics at time `t` (clamped queries outside the domain are the implementor's choice, documented).
    fn kinematics(&self, t: f64) -> Kinematics;
    /// First valid time (s).
    fn start(&self) -> f64;
    /// Last valid time (s).
    fn end(&self) -> f64;
}
