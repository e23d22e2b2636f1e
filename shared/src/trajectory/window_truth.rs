//! The window-truth label of a [`ChainedTrajectory`]: the most specific primitive of INTERFACE.md
//! that the true motion satisfies over a whole window `(from, to]`, derived from the segments'
//! definitions (their primitives, axes, rates, velocities) and the transitions' blends, never from
//! the trajectory's samples (no threshold is involved).
//!
//! Each part the window overlaps (a segment, or a transition between segments `A` and `B`) is
//! described by what its angular velocity `w_I` and its translation do ([`Descriptor`]):
//!
//! | segment | rotation | translation |
//! |---|---|---|
//! | `random` | 3D (`Full`) | `General` |
//! | `static` | none | constant `v_GI = 0` |
//! | `pure-translation` | none | `General` |
//! | `straight-line` | none | constant `v_GI = speed d` |
//! | `one-axis-rotation` | about `k`, varying rate | `General` |
//! | `circular-planar` | about `k`, constant `w_I = r k` | constant `v_I` |
//! | `constant-rate-accel` | about `k`, constant `w_I = r k` | constant `a_G` |
//! | `one-axis-translation-two-axis-rotation` | in the plane of `k` and `e` (normal `k x e`) | along `d` |
//!
//! The descriptors of a window's parts are joined (the join is also a transition's descriptor,
//! since its `w_I = (1 - s) w_A + s w_B` spans what both span, and is constant only where both
//! are the same constant):
//!
//! - rotation: none with none is none; none with an axis `k` is `k` at a varying rate (the rate
//!   leaves or reaches 0); two axes: parallel (either sign) give that axis, constant only when
//!   both are the same constant `w_I`; not parallel, the plane they span; an axis in a plane
//!   (`k . n = 0`) or two equal planes stay the plane; otherwise, or with a 3D part, 3D;
//! - translation: anything with a `General` part is `General`; two constant velocities: equal
//!   stay constant, parallel (or one zero) are a translation along that line, otherwise
//!   `General`; a constant velocity and a line, or two lines, along one direction stay that line,
//!   otherwise `General`; two equal constant `a_G` stay constant; every other pair (a constant
//!   `v_I`, whose value the definitions do not give, with anything; `a_G` with a velocity or line)
//!   is `Unknown`. A transition's translation is its sides' join when both are constant
//!   velocities (the steer `dv = v_B - v_A` moves `v_GI` along `v_B - v_A`, `a_G` being zero
//!   on both sides), `General` when either side is, and `Unknown` otherwise (the steer's
//!   direction is not given by the definitions).
//!
//! The label of the joined descriptor (first match), with the lattice it encodes (`static` <
//! `straight-line` < `pure-translation`; `circular-planar(k)`, `constant-rate-accel(k)` <
//! `one-axis-rotation(k)`; everything < `random`):
//!
//! | rotation | translation | label |
//! |---|---|---|
//! | 3D | any | `random` |
//! | plane `n` | constant velocity or a line | `one-axis-translation-two-axis-rotation` (axis `n`) |
//! | plane `n` | `Unknown` | ambiguous |
//! | plane `n` | otherwise | `random` |
//! | constant `r k` | constant `v_I`, or constant `v_GI = 0` | `circular-planar` (`k`) |
//! | constant `r k` | constant `a_G` | `constant-rate-accel` (`k`) |
//! | constant `r k` | `General` | `one-axis-rotation` (`k`) |
//! | constant `r k` | otherwise | ambiguous |
//! | about `k`, varying rate | any | `one-axis-rotation` (`k`) |
//! | none | constant `v_GI = 0` | `static` |
//! | none | constant `v_GI` | `straight-line` |
//! | none | `Unknown` | ambiguous |
//! | none | otherwise | `pure-translation` |
//!
//! So a window over the end of a one-axis rotation about `k`, the blend and the start of a circle
//! about `k` is a one-axis rotation about `k`; over two segments rotating about different axes it
//! is not (plane; with a one-axis rotation's 3D translation, `random`); anything with a random part
//! is random; a straight line then a rotation about `k` is a one-axis rotation about `k`. `k` is the
//! segment's axis in {I}, signed as configured (every rotating primitive's rate is positive about
//! it with positive `angular_rate`).

use super::chained::{ChainedTrajectory, PlannedSegment};
use super::motions::{second_axis, Motion};
use crate::geometry::Vec3;

/// Relative tolerance of the exact comparisons (parallel, perpendicular, equal): the parameters are
/// compared as built, so only rounding separates equal values.
const EXACT: f64 = 1e-9;

/// What `w_I` does over a part of the motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rotation {
    /// `w_I = 0`.
    None,
    /// `w_I` parallel to the unit axis `k` (and not always zero); `constant`: `Some(w)` when
    /// `w_I = w` throughout.
    Axis { k: Vec3, constant: Option<Vec3> },
    /// `w_I` in the plane of unit normal `n`, spanning it.
    Plane(Vec3),
    /// `w_I` spans all three dimensions.
    Full,
}

/// What the translation does over a part of the motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Translation {
    /// Constant `v_GI` (zero: at rest).
    Velocity(Vec3),
    /// `v_GI` parallel to the unit direction `d` throughout: translation along one global axis.
    Line(Vec3),
    /// Constant body velocity `v_I`.
    BodyVelocity,
    /// Constant non-zero `a_G`.
    Acceleration(Vec3),
    /// None of the above.
    General,
    /// Not decided by the definitions.
    Unknown,
}

/// The motion of one part of a chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Descriptor {
    pub rotation: Rotation,
    pub translation: Translation,
}

/// The window-truth label.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WindowTruth {
    /// The most specific primitive, with its axis in {I} (rotating classes: the rotation axis;
    /// `one-axis-translation-two-axis-rotation`: the normal of the rotation plane; otherwise `None`).
    Label { motion: Motion, axis: Option<Vec3> },
    /// The definitions do not decide it (module table).
    Ambiguous,
}

fn parallel(a: &Vec3, b: &Vec3) -> bool {
    a.cross(b).norm() <= EXACT * a.norm() * b.norm()
}

fn equal(a: &Vec3, b: &Vec3) -> bool {
    (a - b).norm() <= EXACT * a.norm().max(b.norm()).max(1.0)
}

fn unit(v: [f64; 3]) -> Vec3 {
    Vec3::from(v).normalize()
}

/// The descriptor of one segment (module table).
pub fn describe(segment: &PlannedSegment) -> Descriptor {
    let p = &segment.parameters;
    let k = unit(p.axis);
    let constant = Rotation::Axis {
        k,
        constant: Some(k * p.angular_rate),
    };
    let (rotation, translation) = match segment.motion {
        Motion::Random => (Rotation::Full, Translation::General),
        Motion::Static => (Rotation::None, Translation::Velocity(Vec3::zeros())),
        Motion::PureTranslation => (Rotation::None, Translation::General),
        Motion::StraightLine => (
            Rotation::None,
            Translation::Velocity(unit(p.direction) * p.speed),
        ),
        Motion::OneAxisRotation => (Rotation::Axis { k, constant: None }, Translation::General),
        Motion::CircularPlanar => (constant, Translation::BodyVelocity),
        Motion::ConstantRateAccel => (
            constant,
            Translation::Acceleration(Vec3::from(p.acceleration)),
        ),
        Motion::OneAxisTranslationTwoAxisRotation => (
            Rotation::Plane(k.cross(&second_axis(&k)).normalize()),
            Translation::Line(unit(p.direction)),
        ),
    };
    Descriptor {
        rotation,
        translation,
    }
}

/// The join of two rotations (module doc).
fn join_rotation(a: Rotation, b: Rotation) -> Rotation {
    use Rotation as R;
    match (a, b) {
        (R::Full, _) | (_, R::Full) => R::Full,
        (R::None, R::None) => R::None,
        (R::None, R::Axis { k, .. }) | (R::Axis { k, .. }, R::None) => {
            R::Axis { k, constant: None }
        }
        (R::None, R::Plane(n)) | (R::Plane(n), R::None) => R::Plane(n),
        (
            R::Axis { k, constant: c1 },
            R::Axis {
                k: k2,
                constant: c2,
            },
        ) => {
            if parallel(&k, &k2) {
                let constant = match (c1, c2) {
                    (Some(w1), Some(w2)) if equal(&w1, &w2) => Some(w1),
                    _ => None,
                };
                R::Axis { k, constant }
            } else {
                R::Plane(k.cross(&k2).normalize())
            }
        }
        (R::Axis { k, .. }, R::Plane(n)) | (R::Plane(n), R::Axis { k, .. }) => {
            if k.dot(&n).abs() <= EXACT {
                R::Plane(n)
            } else {
                R::Full
            }
        }
        (R::Plane(n1), R::Plane(n2)) => {
            if parallel(&n1, &n2) {
                R::Plane(n1)
            } else {
                R::Full
            }
        }
    }
}

/// The join of two translations (module doc).
fn join_translation(a: Translation, b: Translation) -> Translation {
    use Translation as T;
    let line_or_general = |d: Vec3, v: Vec3| {
        if parallel(&d, &v) {
            T::Line(d)
        } else {
            T::General
        }
    };
    match (a, b) {
        (T::General, _) | (_, T::General) => T::General,
        (T::Unknown, _) | (_, T::Unknown) => T::Unknown,
        (T::Velocity(v1), T::Velocity(v2)) => {
            if equal(&v1, &v2) {
                T::Velocity(v1)
            } else if parallel(&v1, &v2) {
                let d = if v1.norm() > v2.norm() { v1 } else { v2 };
                T::Line(d.normalize())
            } else {
                T::General
            }
        }
        (T::Velocity(v), T::Line(d)) | (T::Line(d), T::Velocity(v)) => line_or_general(d, v),
        (T::Line(d1), T::Line(d2)) => line_or_general(d1, d2),
        (T::Acceleration(a1), T::Acceleration(a2)) if equal(&a1, &a2) => T::Acceleration(a1),
        _ => T::Unknown,
    }
}

/// The descriptor of the transition from `a` to `b` (module doc).
pub fn blend(a: &Descriptor, b: &Descriptor) -> Descriptor {
    use Translation as T;
    let translation = match (a.translation, b.translation) {
        (T::General, _) | (_, T::General) => T::General,
        (T::Velocity(v1), T::Velocity(v2)) => join_translation(T::Velocity(v1), T::Velocity(v2)),
        _ => T::Unknown,
    };
    Descriptor {
        rotation: join_rotation(a.rotation, b.rotation),
        translation,
    }
}

/// The label of a window made of `parts` (module table); ambiguous without parts.
pub fn label(parts: &[Descriptor]) -> WindowTruth {
    use Rotation as R;
    use Translation as T;
    let Some(first) = parts.first() else {
        return WindowTruth::Ambiguous;
    };
    let (rotation, translation) =
        parts[1..]
            .iter()
            .fold((first.rotation, first.translation), |(r, t), p| {
                (
                    join_rotation(r, p.rotation),
                    join_translation(t, p.translation),
                )
            });
    let at_rest = |v: &Vec3| v.norm() <= EXACT;
    let class = |motion, axis| WindowTruth::Label { motion, axis };
    match (rotation, translation) {
        (R::Full, _) => class(Motion::Random, None),
        (R::Plane(n), T::Velocity(_) | T::Line(_)) => {
            class(Motion::OneAxisTranslationTwoAxisRotation, Some(n))
        }
        (R::Plane(_), T::Unknown) => WindowTruth::Ambiguous,
        (R::Plane(_), _) => class(Motion::Random, None),
        (
            R::Axis {
                k,
                constant: Some(_),
            },
            T::BodyVelocity,
        ) => class(Motion::CircularPlanar, Some(k)),
        (
            R::Axis {
                k,
                constant: Some(_),
            },
            T::Velocity(v),
        ) if at_rest(&v) => class(Motion::CircularPlanar, Some(k)),
        (
            R::Axis {
                k,
                constant: Some(_),
            },
            T::Acceleration(_),
        ) => class(Motion::ConstantRateAccel, Some(k)),
        (
            R::Axis {
                k,
                constant: Some(_),
            },
            T::General,
        ) => class(Motion::OneAxisRotation, Some(k)),
        (
            R::Axis {
                constant: Some(_), ..
            },
            _,
        ) => WindowTruth::Ambiguous,
        (R::Axis { k, constant: None }, _) => class(Motion::OneAxisRotation, Some(k)),
        (R::None, T::Velocity(v)) if at_rest(&v) => class(Motion::Static, None),
        (R::None, T::Velocity(_)) => class(Motion::StraightLine, None),
        (R::None, T::Unknown) => WindowTruth::Ambiguous,
        (R::None, _) => class(Motion::PureTranslation, None),
    }
}

/// The window-truth label of `chain` over `(from, to]`: the parts (segments and transitions) the
/// window overlaps for a positive time, joined; ambiguous when it overlaps none.
pub fn window_truth(chain: &ChainedTrajectory, from: f64, to: f64) -> WindowTruth {
    let plan = chain.plan();
    let times = chain.segments();
    let descriptors: Vec<Descriptor> = plan.iter().map(describe).collect();
    let mut parts = Vec::new();
    for (i, &(_, start, end)) in times.iter().enumerate() {
        if start < to && end > from {
            parts.push(descriptors[i]);
        }
        if let Some(&(_, next, _)) = times.get(i + 1) {
            if end < to && next > from {
                parts.push(blend(&descriptors[i], &descriptors[i + 1]));
            }
        }
    }
    label(&parts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{ChainConfig, ChainSegment, MotionConfig};

    fn segment(motion: Motion, axis: [f64; 3], angular_rate: f64, speed: f64) -> Descriptor {
        describe(&PlannedSegment {
            motion,
            duration: 10.0,
            parameters: MotionConfig {
                axis,
                angular_rate,
                speed,
                ..MotionConfig::default()
            },
            time_origin: 0.0,
        })
    }

    fn of(motion: Motion) -> Descriptor {
        segment(motion, [0.0, 1.0, 0.0], 0.5, 1.0)
    }

    /// `a`, the transition, `b`: the window over a seam.
    fn across(a: Descriptor, b: Descriptor) -> WindowTruth {
        label(&[a, blend(&a, &b), b])
    }

    fn is(motion: Motion, axis: Option<Vec3>) -> WindowTruth {
        WindowTruth::Label { motion, axis }
    }

    const Y: Vec3 = Vec3::new(0.0, 1.0, 0.0);

    #[test]
    fn a_single_segment_is_its_own_primitive() {
        for motion in Motion::ALL {
            let axis = match motion {
                Motion::OneAxisRotation | Motion::CircularPlanar | Motion::ConstantRateAccel => {
                    Some(Y)
                }
                // Plane of k = y and e = y x z = x: normal x x y = z (up to sign).
                Motion::OneAxisTranslationTwoAxisRotation => Some(-Vec3::z()),
                _ => None,
            };
            assert_eq!(label(&[of(motion)]), is(motion, axis), "{motion}");
        }
        assert_eq!(label(&[]), WindowTruth::Ambiguous);
    }

    #[test]
    fn anything_with_a_random_part_is_random() {
        for motion in Motion::ALL {
            let random = is(Motion::Random, None);
            assert_eq!(across(of(Motion::Random), of(motion)), random, "{motion}");
            assert_eq!(across(of(motion), of(Motion::Random)), random, "{motion}");
            // The transition alone with the next segment: its blend still rotates in 3D.
            let (a, b) = (of(Motion::Random), of(motion));
            assert_eq!(label(&[blend(&a, &b), b]), random, "{motion}");
        }
    }

    #[test]
    fn rotations_about_one_axis_join_into_a_one_axis_rotation_about_it() {
        let oar = is(Motion::OneAxisRotation, Some(Y));
        let (circle, cra) = (of(Motion::CircularPlanar), of(Motion::ConstantRateAccel));
        assert_eq!(across(of(Motion::OneAxisRotation), circle), oar);
        assert_eq!(across(circle, of(Motion::OneAxisRotation)), oar);
        // Constant rates about one axis that differ: the rate varies across the blend.
        let faster = segment(Motion::ConstantRateAccel, [0.0, 1.0, 0.0], 0.7, 1.0);
        assert_eq!(across(circle, faster), oar);
        // The same axis with the opposite sign is the same axis.
        let flipped = segment(Motion::OneAxisRotation, [0.0, -1.0, 0.0], 0.5, 1.0);
        assert_eq!(across(circle, flipped), oar);
        // The same constant rate on both sides: constant w_I, but whether v_I or a_G stays
        // constant through the steer is not given by the definitions.
        assert_eq!(across(circle, cra), WindowTruth::Ambiguous);
        assert_eq!(across(circle, circle), WindowTruth::Ambiguous);
    }

    #[test]
    fn no_rotation_then_a_rotation_about_k_is_a_one_axis_rotation_about_k() {
        let x = Vec3::x();
        for still in [
            Motion::StraightLine,
            Motion::Static,
            Motion::PureTranslation,
        ] {
            for rotating in [
                Motion::OneAxisRotation,
                Motion::CircularPlanar,
                Motion::ConstantRateAccel,
            ] {
                let b = segment(rotating, [1.0, 0.0, 0.0], 0.5, 1.0);
                let expected = is(Motion::OneAxisRotation, Some(x));
                assert_eq!(across(of(still), b), expected, "{still} -> {rotating}");
                assert_eq!(across(b, of(still)), expected, "{rotating} -> {still}");
                // Only the blend's end reaches into the window: still rotating about x.
                assert_eq!(label(&[of(still), blend(&of(still), &b)]), expected);
            }
        }
    }

    #[test]
    fn rotations_about_different_axes_are_not_a_one_axis_rotation() {
        let oar = of(Motion::OneAxisRotation);
        let circle_x = segment(Motion::CircularPlanar, [1.0, 0.0, 0.0], 0.5, 1.0);
        // A plane of rotation, the one-axis rotation's 3D translation: random.
        assert_eq!(across(oar, circle_x), is(Motion::Random, None));
        // Two constant-rate segments: the translation through the steer is not given.
        let circle_y = of(Motion::CircularPlanar);
        assert_eq!(across(circle_y, circle_x), WindowTruth::Ambiguous);
        // A rotation axis out of a two-axis rotation's plane: 3D.
        let two_axis = of(Motion::OneAxisTranslationTwoAxisRotation);
        let out_of_plane = segment(Motion::OneAxisRotation, [0.0, 0.0, 1.0], 0.5, 1.0);
        assert_eq!(across(two_axis, out_of_plane), is(Motion::Random, None));
        // In its plane (y), with 3D translation: random; with a still neighbour, the steer's
        // direction decides whether the translation stays on one axis.
        assert_eq!(across(two_axis, oar), is(Motion::Random, None));
        assert_eq!(across(two_axis, of(Motion::Static)), WindowTruth::Ambiguous);
    }

    #[test]
    fn translations_without_rotation_join_by_their_velocities() {
        let line = |speed: f64, direction: [f64; 3]| {
            describe(&PlannedSegment {
                motion: Motion::StraightLine,
                duration: 10.0,
                parameters: MotionConfig {
                    speed,
                    direction,
                    ..MotionConfig::default()
                },
                time_origin: 0.0,
            })
        };
        let still = of(Motion::Static);
        let straight = is(Motion::StraightLine, None);
        let pure = is(Motion::PureTranslation, None);
        assert_eq!(across(still, still), is(Motion::Static, None));
        assert_eq!(
            across(line(1.0, [1.0, 0.0, 0.0]), line(1.0, [2.0, 0.0, 0.0])),
            straight
        );
        // The velocity changes (faster, from rest, or turning): a translation, not constant.
        assert_eq!(
            across(line(1.0, [1.0, 0.0, 0.0]), line(2.0, [1.0, 0.0, 0.0])),
            pure
        );
        assert_eq!(across(still, line(1.0, [1.0, 0.0, 0.0])), pure);
        assert_eq!(
            across(line(1.0, [1.0, 0.0, 0.0]), line(1.0, [0.0, 1.0, 0.0])),
            pure
        );
        assert_eq!(across(of(Motion::PureTranslation), still), pure);
    }

    #[test]
    fn windows_of_the_fixed_chain_get_their_truth() {
        // random [0, 10], OAR(y) [10.5, 20.5], circle(y) [21, 31], straight [31.5, 41.5],
        // CRA(y) [42, 52], random [52.5, 62.5].
        let chain = ChainedTrajectory::new(&ChainConfig::default()).unwrap();
        let oar = is(Motion::OneAxisRotation, Some(Y));
        let cases = [
            (8.0, is(Motion::Random, None)),
            (10.4, is(Motion::Random, None)),
            (10.6, oar),
            (20.0, oar),
            (21.0, is(Motion::CircularPlanar, Some(Y))),
            (30.5, oar),
            (32.0, is(Motion::StraightLine, None)),
            (41.0, oar),
            (42.0, is(Motion::ConstantRateAccel, Some(Y))),
            (52.0, is(Motion::Random, None)),
        ];
        for (from, expected) in cases {
            assert_eq!(
                window_truth(&chain, from, from + 1.5),
                expected,
                "({from}, +1.5]"
            );
        }
        assert_eq!(window_truth(&chain, 70.0, 71.5), WindowTruth::Ambiguous);
    }

    #[test]
    fn windows_over_a_seam_between_different_axes_are_random() {
        let segment = |motion| ChainSegment {
            motion,
            duration: 3.0,
        };
        let config = ChainConfig {
            segments: vec![
                segment(Motion::OneAxisRotation),
                segment(Motion::CircularPlanar),
            ],
            randomize: true,
            ..ChainConfig::default()
        };
        let chain = ChainedTrajectory::for_seed(&config, 5).unwrap();
        let (_, _, end) = chain.segments()[0];
        let k = |i: usize| unit(chain.plan()[i].parameters.axis);
        assert!(k(0).angle(&k(1)) > 0.1, "the seed draws two axes");
        assert_eq!(
            window_truth(&chain, end - 1.0, end + 0.5),
            is(Motion::Random, None)
        );
        assert_eq!(
            window_truth(&chain, end - 1.5, end),
            is(Motion::OneAxisRotation, Some(k(0)))
        );
        let (_, start, _) = chain.segments()[1];
        assert_eq!(
            window_truth(&chain, start, start + 1.5),
            is(Motion::CircularPlanar, Some(k(1)))
        );
    }
}
