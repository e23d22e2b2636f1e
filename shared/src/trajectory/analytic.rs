//! A trajectory in closed form: a position profile and a chain of rotations about fixed axes.

use super::rotation::RotationJet;
use super::signal::{AngleProfile, Signal};
use super::{Kinematics, Trajectory};
use crate::geometry::{Rot3, Vec3};

/// One rotation of the chain: `Exp(axis * angle(t))`, `axis` a unit vector fixed in the frame the
/// rotation acts in (the body frame left by the previous joints).
#[derive(Clone, Debug)]
pub(crate) struct Joint {
    pub axis: Vec3,
    pub angle: AngleProfile,
}

/// `p_GI(t) = position(t)`, `R_GI(t) = R0 Exp(k_1 theta_1(t)) Exp(k_2 theta_2(t)) ...`, every
/// derivative analytic. Built by [`build_motion`](super::build_motion).
///
/// The domain is `[0, duration]`, but every profile is a closed-form function of `t`, so queries
/// outside it are evaluated as they are (an analytic extrapolation), not clamped.
#[derive(Clone, Debug)]
pub struct AnalyticTrajectory {
    position: Signal<Vec3>,
    r0_gi: Rot3,
    joints: Vec<Joint>,
    duration: f64,
}

impl AnalyticTrajectory {
    pub(crate) fn new(
        position: Signal<Vec3>,
        r0_gi: Rot3,
        joints: Vec<Joint>,
        duration: f64,
    ) -> Self {
        Self {
            position,
            r0_gi,
            joints,
            duration,
        }
    }
}

impl Trajectory for AnalyticTrajectory {
    fn kinematics(&self, t: f64) -> Kinematics {
        let p = self.position.eval(t);
        let rot = self
            .joints
            .iter()
            .fold(RotationJet::fixed(self.r0_gi), |jet, joint| {
                jet.then_exp(&joint.axis, joint.angle.eval(t))
            });
        rot.with_position(t, &p)
    }

    fn start(&self) -> f64 {
        0.0
    }

    fn end(&self) -> f64 {
        self.duration
    }
}
