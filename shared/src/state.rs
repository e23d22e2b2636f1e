//! The navigation and calibration state, and the exported error-state order of MODEL.md.
//!
//! `x = [x_I | x_calib | t_d | x_f]` with `x_I = [theta, b_g, v_GI, b_a, p_GI]` (15),
//! `x_calib = [theta_c, p_CI]` (6), `t_d` (1) and 3 entries per feature `p_Gf`. Every exported matrix,
//! null vector and report uses these offsets; estimators may order their internals as they like.

use crate::geometry::{Rot3, Vec3};
use serde::{Deserialize, Serialize};

/// Offsets of the error-state blocks (MODEL.md, paper eqs. 1-2).
pub mod index {
    /// IMU orientation error `theta` (`R_IG = Exp(-theta) R_IG_hat`).
    pub const THETA: usize = 0;
    /// Gyroscope bias.
    pub const BG: usize = 3;
    /// Velocity of the IMU in {G}.
    pub const V: usize = 6;
    /// Accelerometer bias.
    pub const BA: usize = 9;
    /// Position of the IMU in {G}.
    pub const P: usize = 12;
    /// Dimension of the IMU block.
    pub const IMU_DIM: usize = 15;
    /// Extrinsic rotation error `theta_c` (`R_CI = Exp(-theta_c) R_CI_hat`).
    pub const THETA_C: usize = 15;
    /// Extrinsic translation `p_CI` (the IMU origin seen in {C}).
    pub const P_CI: usize = 18;
    /// Time offset `t_d = t_C - t_I`.
    pub const TD: usize = 21;
    /// Dimension of IMU, calibration and time offset together; features start here.
    pub const BASE_DIM: usize = 22;
    /// Offset of feature `j` (0-based) in the error state.
    pub const fn feature(j: usize) -> usize {
        BASE_DIM + 3 * j
    }
}

/// One of the three calibration blocks of the error state `[theta_c, p_CI, t_d]`: the unit of
/// every per-block table, flag and event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationBlock {
    /// `R_CI` (error `theta_c`, rad).
    Rotation,
    /// `p_CI` (m).
    Translation,
    /// `t_d` (s).
    TimeOffset,
}

impl CalibrationBlock {
    pub const ALL: [Self; 3] = [Self::Rotation, Self::Translation, Self::TimeOffset];

    /// `rotation`, `translation` or `time_offset` (the names of files and tables).
    pub fn name(self) -> &'static str {
        match self {
            Self::Rotation => "rotation",
            Self::Translation => "translation",
            Self::TimeOffset => "time_offset",
        }
    }

    /// Unit of the reported errors: deg, m, s.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Rotation => "deg",
            Self::Translation => "m",
            Self::TimeOffset => "s",
        }
    }

    /// Position in an `[rotation, translation, time_offset]` triple.
    pub fn position(self) -> usize {
        self as usize
    }

    /// Its entries inside the calibration error state `[theta_c, p_CI, t_d]` (add
    /// [`index::THETA_C`] for the full error state).
    pub fn range(self) -> std::ops::Range<usize> {
        match self {
            Self::Rotation => 0..3,
            Self::Translation => 3..6,
            Self::TimeOffset => 6..7,
        }
    }

    /// Whether an estimator with these settings estimates the block.
    pub fn is_estimated(self, estimated: &crate::estimate::EstimatedBlocks) -> bool {
        match self {
            Self::Rotation => estimated.rotation,
            Self::Translation => estimated.translation,
            Self::TimeOffset => estimated.time_offset,
        }
    }
}

impl std::fmt::Display for CalibrationBlock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The IMU navigation state `x_I` (mean).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuState {
    /// Rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Gyroscope bias (rad/s).
    pub b_g: Vec3,
    /// Velocity of the IMU in {G} (m/s).
    pub v_gi: Vec3,
    /// Accelerometer bias (m/s^2).
    pub b_a: Vec3,
    /// Position of the IMU in {G} (m).
    pub p_gi: Vec3,
}

impl ImuState {
    /// A state at rest at the origin with zero biases and the given orientation.
    pub fn at_rest(r_ig: Rot3, p_gi: Vec3) -> Self {
        Self {
            r_ig,
            b_g: Vec3::zeros(),
            v_gi: Vec3::zeros(),
            b_a: Vec3::zeros(),
            p_gi,
        }
    }

    /// Applies a 15-vector error in the order `[theta, b_g, v, b_a, p]` with the MODEL.md convention.
    pub fn perturbed(&self, dx: &[f64]) -> Self {
        let v = |o: usize| Vec3::new(dx[o], dx[o + 1], dx[o + 2]);
        Self {
            r_ig: crate::geometry::perturb(&self.r_ig, &v(index::THETA)),
            b_g: self.b_g + v(index::BG),
            v_gi: self.v_gi + v(index::V),
            b_a: self.b_a + v(index::BA),
            p_gi: self.p_gi + v(index::P),
        }
    }
}

/// Spatial and temporal calibration of the aiding sensor relative to the IMU.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Rotation from {I} into {C}.
    pub r_ci: Rot3,
    /// The IMU origin expressed in {C} (m).
    pub p_ci: Vec3,
    /// Time offset `t_d = t_C - t_I` (s): a sensor stamp `t` was taken at IMU time `t - t_d`.
    pub t_d: f64,
}

impl Calibration {
    /// Applies a 7-vector error `[theta_c, p_CI, t_d]` with the MODEL.md convention.
    pub fn perturbed(&self, dx: &[f64]) -> Self {
        Self {
            r_ci: crate::geometry::perturb(&self.r_ci, &Vec3::new(dx[0], dx[1], dx[2])),
            p_ci: self.p_ci + Vec3::new(dx[3], dx[4], dx[5]),
            t_d: self.t_d + dx[6],
        }
    }
}
