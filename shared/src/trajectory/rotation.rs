//! Angular velocity and acceleration of products of exponentials, `R_GI(t) = R0 Exp(a_1 s_1(t)) ...`.
//!
//! Both the motion primitives (joint chains about fixed axes) and the cumulative B-spline on SO(3)
//! (Sommer et al. 2020) are such products, with fixed vectors `a_j` and scalar profiles `s_j`.

use super::signal::Jet;
use super::Kinematics;
use crate::geometry::{exp_so3, Rot3, Vec3};

/// An orientation `R_GI` with its body-frame angular velocity and acceleration, in the convention
/// `d/dt R_GI = R_GI [w_I]x` (so `R_GI(t + h) ~= R_GI(t) Exp(w_I h)`) and `alpha_I = d/dt w_I`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RotationJet {
    pub r_gi: Rot3,
    pub w_i: Vec3,
    pub alpha_i: Vec3,
}

impl RotationJet {
    /// The kinematics at time `t` of this orientation jet and a position jet `p` (in {G}).
    pub fn with_position(&self, t: f64, p: &Jet<Vec3>) -> Kinematics {
        Kinematics {
            t,
            r_ig: self.r_gi.inverse(),
            p_gi: p.value,
            v_gi: p.rate,
            a_gi: p.accel,
            w_i: self.w_i,
            alpha_i: self.alpha_i,
        }
    }

    /// A constant orientation.
    pub fn fixed(r_gi: Rot3) -> Self {
        Self {
            r_gi,
            w_i: Vec3::zeros(),
            alpha_i: Vec3::zeros(),
        }
    }

    /// The jet of `R_GI(t) B(t)` with `B = Exp(axis s(t))`, `axis` a fixed vector.
    ///
    /// `B` has body rate `w_B = axis s'` and acceleration `alpha_B = axis s''`; for a product `A B`,
    /// `w = B^T w_A + w_B` and, since `d/dt B^T = -[w_B]x B^T`,
    /// `alpha = B^T alpha_A - w_B x (B^T w_A) + alpha_B`.
    pub fn then_exp(&self, axis: &Vec3, s: Jet<f64>) -> Self {
        let b = exp_so3(&(axis * s.value));
        let w_b = axis * s.rate;
        let w_a_in_b = b.inverse() * self.w_i;
        Self {
            r_gi: self.r_gi * b,
            w_i: w_a_in_b + w_b,
            alpha_i: b.inverse() * self.alpha_i - w_b.cross(&w_a_in_b) + axis * s.accel,
        }
    }
}
