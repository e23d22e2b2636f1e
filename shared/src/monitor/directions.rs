//! The calibration directions a motion class cannot support, with where each statement comes from.
//!
//! Directions are unit vectors in the frame of the block's error (MODEL.md): `theta_c` and `p_CI`
//! in {C} (`R_CI = Exp(-theta_c) R_CI_hat`), so an IMU axis `k` becomes `R_CI k`; `t_d` is `[1, 0, 0]`.
//! "All" of a block is its three coordinate axes of {C}.
//!
//! | class | local measurements | with global pose |
//! |---|---|---|
//! | `static` | `R_CI`, `p_CI`, `t_d` all (Table I, no motion) | the same (measured, OBSERVABILITY.md) |
//! | `pure-translation` | `p_CI` all (Table I, Lemma 1, `N_pt`) | the same (Lemma 5) |
//! | `one-axis-rotation` | `p_CI` along `R_CI k` (Table I, Lemma 2, `N_or`) | the same (Lemma 5) |
//! | `circular-planar` | `t_d`, `p_CI` along `R_CI k` (Table I, Lemma 3, `N_td`, `N_or`); measured: `p_CI` and `R_CI` all (biases absorb them) | `t_d`, `p_CI` along `R_CI k` (Lemma 5), `R_CI` about `R_CI k` (measured: the screw about the circle's axis) |
//! | `constant-rate-accel` | `t_d`, `p_CI` along `R_CI k` (Table I, Lemma 4, `N_td2`); measured: `p_CI` all, `R_CI` about `R_CI k` | `p_CI` along `R_CI k` only: `t_d` is observable with global pose (measured, against Lemma 5) |
//! | `straight-line` | `p_CI` all, `t_d` (Lemmas 1 and 3, `N_pt`, `N_td`); measured: `R_CI` all | `p_CI` all, `t_d` (Lemma 5), `R_CI` about the direction of travel `R_CI d` (measured) |
//! | `one-axis-translation-two-axis-rotation`, `random` | none (Table I, Sec. V-A) | none |
//!
//! "Measured" is the numerical analysis of `vicalib observability` (docs/OBSERVABILITY.md, summary
//! points 1-3): where it finds more unobservable directions than the paper, they are flagged too, so
//! the monitor never calls a direction supported that the analysis shows is not.

use super::motion::Classification;
use crate::geometry::{Rot3, Vec3};
use crate::state::CalibrationBlock;
use crate::trajectory::Motion;

/// One unsupported calibration direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Direction {
    pub block: CalibrationBlock,
    /// Unit vector in the block's frame ({C}; `[1, 0, 0]` for `t_d`).
    pub direction: Vec3,
}

/// The directions `class` cannot support (module table), with `r_ci` the current `R_CI` estimate.
pub fn unsupported_directions(
    class: &Classification,
    global_pose: bool,
    r_ci: &Rot3,
) -> Vec<Direction> {
    use CalibrationBlock::{Rotation as R, TimeOffset as T, Translation as P};
    let all =
        |block| [Vec3::x(), Vec3::y(), Vec3::z()].map(|direction| Direction { block, direction });
    let along = |block, v: Vec3| Direction {
        block,
        direction: (r_ci * v).normalize(),
    };
    let time = Direction {
        block: T,
        direction: Vec3::x(),
    };
    let axis = class.axis.unwrap_or_else(Vec3::z);
    let mut out = Vec::new();
    match (class.motion, global_pose) {
        (Motion::Static, _) => {
            out.extend(all(R));
            out.extend(all(P));
            out.push(time);
        }
        (Motion::PureTranslation, _) => out.extend(all(P)),
        (Motion::OneAxisRotation, _) => out.push(along(P, axis)),
        (Motion::CircularPlanar, false) | (Motion::StraightLine, false) => {
            out.extend(all(R));
            out.extend(all(P));
            out.push(time);
        }
        (Motion::CircularPlanar, true) => {
            out.extend([along(R, axis), along(P, axis), time]);
        }
        (Motion::ConstantRateAccel, false) => {
            out.push(along(R, axis));
            out.extend(all(P));
            out.push(time);
        }
        (Motion::ConstantRateAccel, true) => out.push(along(P, axis)),
        (Motion::StraightLine, true) => {
            out.push(along(R, axis));
            out.extend(all(P));
            out.push(time);
        }
        (Motion::OneAxisTranslationTwoAxisRotation | Motion::Random, _) => {}
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::exp_so3;

    fn class(motion: Motion, axis: Option<Vec3>) -> Classification {
        Classification { motion, axis }
    }

    #[test]
    fn the_axis_is_rotated_into_the_camera_frame() {
        let r_ci = exp_so3(&Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let dirs = unsupported_directions(
            &class(Motion::OneAxisRotation, Some(Vec3::y())),
            false,
            &r_ci,
        );
        assert_eq!(dirs.len(), 1);
        assert_eq!(dirs[0].block, CalibrationBlock::Translation);
        assert!((dirs[0].direction - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn global_pose_makes_the_time_offset_of_constant_acceleration_observable() {
        let c = class(Motion::ConstantRateAccel, Some(Vec3::y()));
        let id = Rot3::identity();
        let blocks = |gp| -> Vec<CalibrationBlock> {
            unsupported_directions(&c, gp, &id)
                .iter()
                .map(|d| d.block)
                .collect()
        };
        assert!(blocks(false).contains(&CalibrationBlock::TimeOffset));
        assert_eq!(blocks(true), vec![CalibrationBlock::Translation]);
        for motion in [Motion::Random, Motion::OneAxisTranslationTwoAxisRotation] {
            assert!(unsupported_directions(&class(motion, None), false, &id).is_empty());
        }
        let counts: Vec<usize> = [
            Motion::Static,
            Motion::PureTranslation,
            Motion::StraightLine,
        ]
        .map(|m| unsupported_directions(&class(m, Some(Vec3::x())), true, &id).len())
        .to_vec();
        assert_eq!(counts, vec![7, 3, 5]);
    }
}
