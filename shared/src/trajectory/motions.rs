//! The eight motion primitives of INTERFACE.md, as closed-form trajectories.
//!
//! Every motion starts at `p_GI(0) = start_position` with the level orientation `R0`, which maps the
//! IMU axis `k` (`axis`, default IMU y) to global z, so `k` is vertical in {G} (IMU z, the camera's
//! optical axis, is then horizontal). The rotating motions turn about `k` first:
//!
//! | motion | `R_GI(t)` | `p_GI(t)` |
//! |---|---|---|
//! | `random` | `R0 Exp(k th1) Exp(e th2) Exp((k x e) th3)`, each `th` two sinusoids | three axes, two sinusoids each |
//! | `static` | `R0` | `p0` |
//! | `pure-translation` | `R0` | as `random` |
//! | `one-axis-rotation` | `R0 Exp(k (r t + A sin(f t)))` | as `random` |
//! | `circular-planar` | `R0 Exp(k r t)` | circle of radius `speed / r` in the horizontal plane |
//! | `constant-rate-accel` | `R0 Exp(k r t)` | `p0 + v0 t + a_G t^2 / 2` |
//! | `straight-line` | `R0` | `p0 + speed * d t` |
//! | `one-axis-translation-two-axis-rotation` | `R0 Exp(k th1) Exp(e th2)`, `th1`, `th2` alternating nods | `p0 + d s(t)`, `s` two sinusoids |
//!
//! with `e` a fixed IMU axis perpendicular to `k`, `d` the unit travel direction in {G}, `r` the
//! angular rate. In `one-axis-translation-two-axis-rotation` the two angles nod out and back in
//! alternating slots of `pi / rotation_frequency` seconds, never together, so `w_I` stays in the plane
//! of `k` and `e` (a true two-axis rotation: with both angles moving at once `w_I` would gain a
//! component along `k x e`).

use std::f64::consts::{FRAC_PI_2, PI, SQRT_2};
use std::fmt;
use std::ops::Mul;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::analytic::{AnalyticTrajectory, Joint};
use super::signal::{AngleProfile, Nods, Signal, Wave};
use crate::geometry::{Rot3, Vec3};

/// A motion primitive; the names are the command line's `--motion` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// General 3D translation and 3-axis rotation with varying rates.
    Random,
    /// No motion.
    Static,
    /// Varying 3D translation, fixed orientation.
    PureTranslation,
    /// Varying rate about one fixed axis `k`, varying 3D translation.
    OneAxisRotation,
    /// Constant body angular velocity and constant body linear velocity: a horizontal circle.
    CircularPlanar,
    /// Constant body angular velocity and constant non-zero global acceleration.
    ConstantRateAccel,
    /// Constant velocity, no rotation.
    StraightLine,
    /// Translation along one global axis, rotation about two axes.
    OneAxisTranslationTwoAxisRotation,
}

impl Motion {
    /// Every motion, in the order of INTERFACE.md.
    pub const ALL: [Motion; 8] = [
        Motion::Random,
        Motion::Static,
        Motion::PureTranslation,
        Motion::OneAxisRotation,
        Motion::CircularPlanar,
        Motion::ConstantRateAccel,
        Motion::StraightLine,
        Motion::OneAxisTranslationTwoAxisRotation,
    ];

    /// The kebab-case name (same as serde's).
    pub fn name(self) -> &'static str {
        match self {
            Motion::Random => "random",
            Motion::Static => "static",
            Motion::PureTranslation => "pure-translation",
            Motion::OneAxisRotation => "one-axis-rotation",
            Motion::CircularPlanar => "circular-planar",
            Motion::ConstantRateAccel => "constant-rate-accel",
            Motion::StraightLine => "straight-line",
            Motion::OneAxisTranslationTwoAxisRotation => "one-axis-translation-two-axis-rotation",
        }
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A motion name that is not one of [`Motion::ALL`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownMotion(pub String);

impl fmt::Display for UnknownMotion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = Motion::ALL.iter().map(|m| m.name()).collect();
        write!(
            f,
            "unknown motion `{}` (expected one of: {})",
            self.0,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownMotion {}

impl FromStr for Motion {
    type Err = UnknownMotion;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Motion::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMotion(s.to_string()))
    }
}

/// Parameters of the motion primitives (TOML table; every field optional, defaults below).
///
/// Defaults give a hand-held-like motion: speeds up to about 1.7 m/s, angular rates up to about
/// 0.9 rad/s, excursions of about a metre around `start_position`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionConfig {
    /// Rotation axis `k` in {I} (normalized on use), held vertical in {G}. Default IMU y `[0, 1, 0]`.
    pub axis: [f64; 3],
    /// `p_GI(0)` (m). Default `[0, 0, 1.5]`.
    pub start_position: [f64; 3],
    /// Travel direction in {G} (normalized on use) of `straight-line`, `constant-rate-accel`,
    /// `one-axis-translation-two-axis-rotation`, and (its horizontal part) the initial heading of
    /// `circular-planar`. Default global x `[1, 0, 0]`.
    pub direction: [f64; 3],
    /// Speed (m/s) of `straight-line` and `circular-planar`; initial speed along `direction` of
    /// `constant-rate-accel`. Default 1.
    pub speed: f64,
    /// Angular rate (rad/s) about `k`: the constant rate of `circular-planar` (radius `speed /
    /// angular_rate`) and `constant-rate-accel`, the mean rate of `one-axis-rotation`. Default 0.5.
    pub angular_rate: f64,
    /// Amplitude (m) of the leading sinusoid of each translated axis (the second has half of it;
    /// vertical: a third of both). Default 0.8.
    pub translation_amplitude: f64,
    /// Base frequency (rad/s) of the translation sinusoids; the others are irrational multiples.
    /// Default 0.8.
    pub translation_frequency: f64,
    /// Amplitude (rad) of the leading sinusoid of each rotation angle (the second has half of it);
    /// the nods of `one-axis-translation-two-axis-rotation` swing through twice this. Default 0.3.
    pub rotation_amplitude: f64,
    /// Base frequency (rad/s) of the rotation sinusoids; the others are irrational multiples.
    /// Default 1.
    pub rotation_frequency: f64,
    /// Constant global acceleration `a_G` (m/s^2) of `constant-rate-accel`, non-zero. The initial
    /// velocity is `speed * direction - a_G * duration / 2`, so the velocity along `a_G` changes sign
    /// at mid-run and the path stays bounded. Default `[0, 0.05, 0]`.
    pub acceleration: [f64; 3],
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            axis: [0.0, 1.0, 0.0],
            start_position: [0.0, 0.0, 1.5],
            direction: [1.0, 0.0, 0.0],
            speed: 1.0,
            angular_rate: 0.5,
            translation_amplitude: 0.8,
            translation_frequency: 0.8,
            rotation_amplitude: 0.3,
            rotation_frequency: 1.0,
            acceleration: [0.0, 0.05, 0.0],
        }
    }
}

/// A [`MotionConfig`] (or duration) that cannot produce the requested motion.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionConfigError {
    /// A parameter is NaN or infinite.
    NonFinite { field: &'static str },
    /// A direction vector is (near) zero.
    ZeroVector { field: &'static str },
    /// A parameter that must be positive is not.
    NotPositive { field: &'static str, value: f64 },
    /// The parameters do not define this motion (e.g. zero rate for a circle).
    Degenerate {
        motion: Motion,
        reason: &'static str,
    },
}

impl fmt::Display for MotionConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { field } => write!(f, "motion parameter `{field}` must be finite"),
            Self::ZeroVector { field } => {
                write!(f, "motion parameter `{field}` must be a non-zero vector")
            }
            Self::NotPositive { field, value } => {
                write!(
                    f,
                    "motion parameter `{field}` must be positive, got {value}"
                )
            }
            Self::Degenerate { motion, reason } => write!(f, "motion `{motion}`: {reason}"),
        }
    }
}

impl std::error::Error for MotionConfigError {}

/// Frequency ratios of the sinusoid pairs, irrational so that no sum of them repeats: per axis of
/// translation (x, y, z in {G}) and per joint of rotation: the golden ratio `phi`, `sqrt 2`,
/// `sqrt 3 - 1`, `sqrt 3`, `sqrt 5`; `sqrt phi`, `1 / phi`, `2 / sqrt 5`, `2 sin 72 deg`.
const TRANSLATION_RATIOS: [[f64; 2]; 3] = [
    [1.0, 1.618_033_988_749_895],
    [SQRT_2, 0.732_050_807_568_877],
    [1.732_050_807_568_877, 2.236_067_977_499_79],
];
const ROTATION_RATIOS: [[f64; 2]; 3] = [
    [1.0, 1.618_033_988_749_895],
    [1.272_019_649_514_069, 0.618_033_988_749_895],
    [0.894_427_190_999_916, 1.902_113_032_590_307],
];
/// Phases (rad) of the sinusoid pairs, so that the motions do not all start at rest.
const PHASES: [[f64; 2]; 3] = [[0.3, 1.1], [2.0, 0.7], [4.1, 2.9]];
/// Relative amplitude of the second sinusoid of each pair.
const SECOND_WAVE: f64 = 0.5;
/// Vertical translation amplitudes are scaled by this, to keep the height near `start_position`.
const VERTICAL_SCALE: f64 = 1.0 / 3.0;
/// Below this norm an `axis` or `direction` is treated as zero.
const MIN_NORM: f64 = 1e-9;

/// Builds `motion` over `[0, duration]` from `config` (see the module table for the formulas).
pub fn build_motion(
    motion: Motion,
    config: &MotionConfig,
    duration: f64,
) -> Result<AnalyticTrajectory, MotionConfigError> {
    let frame = Frame::new(config, duration)?;
    let p0 = Vec3::from(config.start_position);
    let still = Vec3::zeros();
    let (position, joints) = match motion {
        Motion::Static => (Signal::quadratic(p0, still, still), Vec::new()),
        Motion::PureTranslation => (frame.wandering_position(config), Vec::new()),
        Motion::StraightLine => {
            let velocity = frame.direction * config.speed;
            (Signal::quadratic(p0, velocity, still), Vec::new())
        }
        Motion::Random => (frame.wandering_position(config), frame.tumbling(config)),
        Motion::OneAxisRotation => {
            let waves = vec![Wave {
                amplitude: config.rotation_amplitude,
                frequency: config.rotation_frequency,
                phase: 0.0,
            }];
            let angle = Signal {
                waves,
                ..Signal::quadratic(0.0, config.angular_rate, 0.0)
            };
            (
                frame.wandering_position(config),
                vec![smooth_joint(frame.k, angle)],
            )
        }
        Motion::CircularPlanar => (frame.circle(config, p0)?, vec![frame.constant_rate(config)]),
        Motion::ConstantRateAccel => {
            let a = Vec3::from(config.acceleration);
            if a.norm() < MIN_NORM {
                let reason = "`acceleration` must be non-zero";
                return Err(MotionConfigError::Degenerate { motion, reason });
            }
            let v0 = frame.direction * config.speed - a * (0.5 * duration);
            (
                Signal::quadratic(p0, v0, a),
                vec![frame.constant_rate(config)],
            )
        }
        Motion::OneAxisTranslationTwoAxisRotation => {
            let waves = sinusoid_pair(
                frame.direction,
                config.translation_amplitude,
                config.translation_frequency,
                TRANSLATION_RATIOS[0],
                PHASES[0],
            );
            (
                Signal::starting_at(p0, waves),
                frame.alternating_nods(config),
            )
        }
    };
    Ok(AnalyticTrajectory::new(
        position,
        frame.r0_gi,
        joints,
        duration,
    ))
}

/// The validated geometry shared by all motions.
struct Frame {
    /// Unit rotation axis in {I}.
    k: Vec3,
    /// A unit IMU axis perpendicular to `k`: the second axis of the rotating motions.
    e: Vec3,
    /// Unit travel direction in {G}.
    direction: Vec3,
    /// Level orientation: `R0 k = e_z`.
    r0_gi: Rot3,
}

impl Frame {
    fn new(config: &MotionConfig, duration: f64) -> Result<Self, MotionConfigError> {
        check_finite(config, duration)?;
        for (field, value) in [
            ("duration", duration),
            ("translation_frequency", config.translation_frequency),
            ("rotation_frequency", config.rotation_frequency),
        ] {
            if value <= 0.0 {
                return Err(MotionConfigError::NotPositive { field, value });
            }
        }
        let k = unit(config.axis, "axis")?;
        let direction = unit(config.direction, "direction")?;
        // A pi turn about x covers the one case `rotation_between` rejects, k = -e_z.
        let r0_gi = Rot3::rotation_between(&k, &Vec3::z())
            .unwrap_or_else(|| Rot3::from_axis_angle(&Vec3::x_axis(), PI));
        let e = second_axis(&k);
        Ok(Self {
            k,
            e,
            direction,
            r0_gi,
        })
    }

    /// Two sinusoids on each global axis (the vertical one scaled down), starting at `start_position`.
    fn wandering_position(&self, config: &MotionConfig) -> Signal<Vec3> {
        let waves = (0..3)
            .flat_map(|axis| {
                let scale = if axis == 2 { VERTICAL_SCALE } else { 1.0 };
                let amplitude = config.translation_amplitude * scale;
                let frequency = config.translation_frequency;
                sinusoid_pair(
                    Vec3::ith(axis, 1.0),
                    amplitude,
                    frequency,
                    TRANSLATION_RATIOS[axis],
                    PHASES[axis],
                )
            })
            .collect();
        Signal::starting_at(Vec3::from(config.start_position), waves)
    }

    /// Three joints, about `k`, `e` and `k x e`, each angle two sinusoids starting at zero.
    fn tumbling(&self, config: &MotionConfig) -> Vec<Joint> {
        let axes = [self.k, self.e, self.k.cross(&self.e)];
        (0..3)
            .map(|i| {
                let (amplitude, frequency) = (config.rotation_amplitude, config.rotation_frequency);
                let waves = sinusoid_pair(1.0, amplitude, frequency, ROTATION_RATIOS[i], PHASES[i]);
                smooth_joint(axes[i], Signal::starting_at(0.0, waves))
            })
            .collect()
    }

    /// Nods about `k`, then about `e`, in alternating slots of `pi / rotation_frequency`.
    fn alternating_nods(&self, config: &MotionConfig) -> Vec<Joint> {
        let nods = |parity| {
            AngleProfile::Nods(Nods {
                swing: 2.0 * config.rotation_amplitude,
                period: PI / config.rotation_frequency,
                parity,
            })
        };
        vec![
            Joint {
                axis: self.k,
                angle: nods(0),
            },
            Joint {
                axis: self.e,
                angle: nods(1),
            },
        ]
    }

    /// `theta = angular_rate * t` about `k`.
    fn constant_rate(&self, config: &MotionConfig) -> Joint {
        smooth_joint(self.k, Signal::quadratic(0.0, config.angular_rate, 0.0))
    }

    /// The path of constant body velocity `v_I` (perpendicular to `k`) under `R_GI = R0 Exp(k r t)`:
    /// `v_G = R0 (cos(rt) v_I + sin(rt) k x v_I)`, so
    /// `p = p0 + R0 (sin(rt) / r v_I + (1 - cos(rt)) / r k x v_I)`, a circle of radius `|v_I| / r`.
    fn circle(&self, config: &MotionConfig, p0: Vec3) -> Result<Signal<Vec3>, MotionConfigError> {
        let motion = Motion::CircularPlanar;
        let rate = config.angular_rate;
        if rate.abs() < MIN_NORM {
            let reason = "`angular_rate` must be non-zero";
            return Err(MotionConfigError::Degenerate { motion, reason });
        }
        let body_direction = self.r0_gi.inverse() * self.direction;
        let heading = body_direction - self.k * self.k.dot(&body_direction);
        if heading.norm() < MIN_NORM {
            let reason = "`direction` must not be vertical";
            return Err(MotionConfigError::Degenerate { motion, reason });
        }
        let v_i = heading.normalize() * config.speed;
        let along = self.r0_gi * v_i / rate;
        let side = self.r0_gi * self.k.cross(&v_i) / rate;
        let waves = vec![
            Wave {
                amplitude: along,
                frequency: rate,
                phase: 0.0,
            },
            Wave {
                amplitude: -side,
                frequency: rate,
                phase: FRAC_PI_2,
            },
        ];
        Ok(Signal::starting_at(p0, waves))
    }
}

/// The second axis `e` of the rotating motions for the unit axis `k`: `k x z` normalized, or
/// `k x x` when `k` is within 26 deg of `z`.
pub(super) fn second_axis(k: &Vec3) -> Vec3 {
    let helper = if k.z.abs() < 0.9 {
        Vec3::z()
    } else {
        Vec3::x()
    };
    k.cross(&helper).normalize()
}

fn smooth_joint(axis: Vec3, angle: Signal<f64>) -> Joint {
    Joint {
        axis,
        angle: AngleProfile::Smooth(angle),
    }
}

/// `amplitude * (sin(f r0 t + phi0) + SECOND_WAVE sin(f r1 t + phi1))` along `unit`.
fn sinusoid_pair<T: Copy + Mul<f64, Output = T>>(
    unit: T,
    amplitude: f64,
    frequency: f64,
    ratios: [f64; 2],
    phases: [f64; 2],
) -> Vec<Wave<T>> {
    let wave = |scale: f64, i: usize| Wave {
        amplitude: unit * (amplitude * scale),
        frequency: frequency * ratios[i],
        phase: phases[i],
    };
    vec![wave(1.0, 0), wave(SECOND_WAVE, 1)]
}

fn unit(v: [f64; 3], field: &'static str) -> Result<Vec3, MotionConfigError> {
    let v = Vec3::from(v);
    if v.norm() < MIN_NORM {
        return Err(MotionConfigError::ZeroVector { field });
    }
    Ok(v.normalize())
}

fn check_finite(config: &MotionConfig, duration: f64) -> Result<(), MotionConfigError> {
    let vectors = [
        ("axis", config.axis),
        ("start_position", config.start_position),
        ("direction", config.direction),
        ("acceleration", config.acceleration),
    ];
    let scalars = [
        ("duration", duration),
        ("speed", config.speed),
        ("angular_rate", config.angular_rate),
        ("translation_amplitude", config.translation_amplitude),
        ("translation_frequency", config.translation_frequency),
        ("rotation_amplitude", config.rotation_amplitude),
        ("rotation_frequency", config.rotation_frequency),
    ];
    let bad_vector = vectors
        .iter()
        .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
        .map(|(f, _)| *f);
    let bad_scalar = scalars
        .iter()
        .find(|(_, x)| !x.is_finite())
        .map(|(f, _)| *f);
    match bad_vector.or(bad_scalar) {
        Some(field) => Err(MotionConfigError::NonFinite { field }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Mat3;
    use crate::trajectory::testing::{assert_derivatives, proptest_config};
    use crate::trajectory::{Kinematics, Trajectory};
    use proptest::prelude::*;

    const DURATION: f64 = 40.0;

    fn build(motion: Motion, config: &MotionConfig) -> AnalyticTrajectory {
        build_motion(motion, config, DURATION).expect("config builds")
    }

    /// Kinematics on a uniform grid of `[0, DURATION]`.
    fn grid(traj: &AnalyticTrajectory) -> Vec<Kinematics> {
        let n = 400;
        (0..=n)
            .map(|i| traj.kinematics(DURATION * f64::from(i) / f64::from(n)))
            .collect()
    }

    /// Eigenvalues (ascending) of `sum v v^T`: the extent of the vectors along their principal axes.
    fn spread(vectors: impl Iterator<Item = Vec3>) -> [f64; 3] {
        let m = vectors.fold(Mat3::zeros(), |m, v| m + v * v.transpose());
        let mut e: Vec<f64> = m.symmetric_eigen().eigenvalues.iter().copied().collect();
        e.sort_by(f64::total_cmp);
        [e[0], e[1], e[2]]
    }

    fn max_norm(vectors: impl Iterator<Item = Vec3>) -> f64 {
        vectors.map(|v| v.norm()).fold(0.0, f64::max)
    }

    fn unit_vector() -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-1.0..1.0f64)
            .prop_map(Vec3::from)
            .prop_filter("not too short", |v| v.norm() > 0.2)
            .prop_map(|v| v.normalize())
    }

    proptest! {
        #![proptest_config(proptest_config())]

        #[test]
        fn every_motion_matches_central_differences(t in 0.0..DURATION) {
            for motion in Motion::ALL {
                assert_derivatives(&build(motion, &MotionConfig::default()), t, 1e-5, 1e-6, motion.name());
            }
        }

        #[test]
        fn rotating_motions_keep_any_axis_vertical(axis in unit_vector(), t in 0.0..DURATION) {
            let config = MotionConfig { axis: axis.into(), ..MotionConfig::default() };
            for motion in [Motion::OneAxisRotation, Motion::CircularPlanar, Motion::ConstantRateAccel] {
                let traj = build(motion, &config);
                let k = traj.kinematics(t);
                prop_assert!((k.r_ig.inverse() * axis - Vec3::z()).norm() < 1e-12, "{motion}: axis not vertical");
                prop_assert!(k.w_i.cross(&axis).norm() < 1e-12 * k.w_i.norm().max(1.0), "{motion}: w_I off axis");
                assert_derivatives(&traj, t, 1e-5, 1e-6, motion.name());
            }
            let circle = build(Motion::CircularPlanar, &config);
            let (k0, k) = (circle.kinematics(0.0), circle.kinematics(t));
            prop_assert!((k.r_ig * k.v_gi - k0.r_ig * k0.v_gi).norm() < 1e-12);
            prop_assert!((k.w_i - k0.w_i).norm() < 1e-12);
        }
    }

    #[test]
    fn every_motion_starts_level_at_the_start_position() {
        let config = MotionConfig::default();
        for motion in Motion::ALL {
            let k = build(motion, &config).kinematics(0.0);
            assert!(
                (k.p_gi - Vec3::from(config.start_position)).norm() < 1e-12,
                "{motion}"
            );
            assert!(
                (k.r_ig.inverse() * Vec3::y() - Vec3::z()).norm() < 1e-12,
                "{motion}"
            );
        }
    }

    #[test]
    fn static_has_no_motion() {
        for k in grid(&build(Motion::Static, &MotionConfig::default())) {
            assert_eq!(k.p_gi, Vec3::new(0.0, 0.0, 1.5));
            for v in [k.v_gi, k.a_gi, k.w_i, k.alpha_i] {
                assert_eq!(v, Vec3::zeros());
            }
        }
    }

    #[test]
    fn pure_translation_and_straight_line_keep_the_orientation() {
        for motion in [Motion::PureTranslation, Motion::StraightLine] {
            let ks = grid(&build(motion, &MotionConfig::default()));
            for k in &ks {
                assert!(
                    (k.r_ig.matrix() - ks[0].r_ig.matrix()).norm() < 1e-15,
                    "{motion}"
                );
                assert_eq!(
                    (k.w_i, k.alpha_i),
                    (Vec3::zeros(), Vec3::zeros()),
                    "{motion}"
                );
            }
        }
        let ks = grid(&build(Motion::PureTranslation, &MotionConfig::default()));
        let mean = ks.iter().map(|k| k.p_gi).sum::<Vec3>() / ks.len() as f64;
        assert!(
            spread(ks.iter().map(|k| k.p_gi - mean))[0] > 1.0,
            "pure translation is not 3D"
        );
    }

    #[test]
    fn straight_line_has_constant_velocity() {
        let ks = grid(&build(Motion::StraightLine, &MotionConfig::default()));
        for k in &ks {
            assert_eq!(k.v_gi, Vec3::new(1.0, 0.0, 0.0));
            assert_eq!(k.a_gi, Vec3::zeros());
        }
    }

    #[test]
    fn one_axis_rotation_turns_about_its_axis_at_a_varying_rate() {
        let ks = grid(&build(Motion::OneAxisRotation, &MotionConfig::default()));
        let rates: Vec<f64> = ks.iter().map(|k| k.w_i.y).collect();
        for k in &ks {
            assert!(k.w_i.x == 0.0 && k.w_i.z == 0.0, "w_I = {:?}", k.w_i);
        }
        let (lo, hi) = rates
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        assert!(lo > 0.1 && hi - lo > 0.5, "rates {lo}..{hi}");
        let mean = ks.iter().map(|k| k.p_gi).sum::<Vec3>() / ks.len() as f64;
        assert!(
            spread(ks.iter().map(|k| k.p_gi - mean))[0] > 1.0,
            "translation is not 3D"
        );
    }

    #[test]
    fn circular_planar_moves_on_a_horizontal_circle_at_constant_body_rates() {
        let config = MotionConfig::default();
        let ks = grid(&build(Motion::CircularPlanar, &config));
        let radius = config.speed / config.angular_rate;
        let v_i0 = ks[0].r_ig * ks[0].v_gi;
        assert!(v_i0.dot(&Vec3::y()).abs() < 1e-15 && (v_i0.norm() - config.speed).abs() < 1e-12);
        // The centre lies a radius to the side: c = p + R_GI (k x v_I) / rate.
        let center = |k: &Kinematics| {
            k.p_gi + k.r_ig.inverse() * Vec3::y().cross(&v_i0) / config.angular_rate
        };
        let c0 = center(&ks[0]);
        for k in &ks {
            assert!((k.w_i - Vec3::new(0.0, 0.5, 0.0)).norm() < 1e-15);
            assert!((k.r_ig * k.v_gi - v_i0).norm() < 1e-12);
            assert!((k.p_gi.z - 1.5).abs() < 1e-12);
            assert!((center(k) - c0).norm() < 1e-12, "the centre moves");
            assert!(
                ((k.p_gi - c0).norm() - radius).abs() < 1e-12,
                "off the circle"
            );
        }
    }

    #[test]
    fn constant_rate_accel_has_constant_global_acceleration_and_body_rate() {
        let ks = grid(&build(Motion::ConstantRateAccel, &MotionConfig::default()));
        for k in &ks {
            assert_eq!(k.a_gi, Vec3::new(0.0, 0.05, 0.0));
            assert!((k.w_i - Vec3::new(0.0, 0.5, 0.0)).norm() < 1e-15);
        }
        // The velocity along a_G changes sign at mid-run.
        assert!((ks[200].v_gi - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn one_axis_translation_moves_along_one_axis_and_rotates_about_exactly_two() {
        let traj = build(
            Motion::OneAxisTranslationTwoAxisRotation,
            &MotionConfig::default(),
        );
        // The nods hand over every pi seconds: the derivatives hold across the hand-over too.
        for slot in 0..12 {
            assert_derivatives(&traj, PI * f64::from(slot), 1e-5, 1e-6, "nod hand-over");
        }
        let ks = grid(&traj);
        let p0 = ks[0].p_gi;
        for k in &ks {
            assert!((k.p_gi - p0).cross(&Vec3::x()).norm() < 1e-12);
            assert!(
                k.w_i.z.abs() < 1e-15,
                "w_I leaves the plane of k = y and e = x: {:?}",
                k.w_i
            );
        }
        assert!(max_norm(ks.iter().map(|k| k.p_gi - p0)) > 0.5);
        let e = spread(ks.iter().map(|k| k.w_i));
        assert!(e[0] < 1e-20 * e[2] && e[1] > 0.2 * e[2], "w_I spread {e:?}");
    }

    #[test]
    fn random_rotates_about_three_axes_and_accelerates_in_three() {
        let ks = grid(&build(Motion::Random, &MotionConfig::default()));
        let e = spread(ks.iter().map(|k| k.w_i));
        assert!(e[0] > 0.1 * e[2], "w_I spread {e:?}");
        let a = spread(ks.iter().map(|k| k.a_gi));
        assert!(a[0] > 0.05 * a[2], "a_G spread {a:?}");
    }

    #[test]
    fn default_amplitudes_are_hand_held() {
        for motion in [
            Motion::Random,
            Motion::PureTranslation,
            Motion::OneAxisRotation,
        ] {
            let ks = grid(&build(motion, &MotionConfig::default()));
            let speed = max_norm(ks.iter().map(|k| k.v_gi));
            let excursion = max_norm(ks.iter().map(|k| k.p_gi - ks[0].p_gi));
            assert!((1.0..2.0).contains(&speed), "{motion}: peak speed {speed}");
            assert!(excursion < 4.0, "{motion}: excursion {excursion}");
            assert!(ks.iter().all(|k| k.p_gi.z > 0.5), "{motion}: too low");
        }
        for motion in [Motion::Random, Motion::OneAxisTranslationTwoAxisRotation] {
            let rate = max_norm(
                grid(&build(motion, &MotionConfig::default()))
                    .iter()
                    .map(|k| k.w_i),
            );
            assert!((0.5..1.2).contains(&rate), "{motion}: peak rate {rate}");
        }
    }

    #[test]
    fn names_round_trip_through_display_from_str_and_serde() {
        for motion in Motion::ALL {
            assert_eq!(motion.to_string().parse::<Motion>(), Ok(motion));
            assert_eq!(
                serde_json::to_string(&motion).unwrap(),
                format!("\"{motion}\"")
            );
        }
        let names: Vec<String> = Motion::ALL.iter().map(|m| m.to_string()).collect();
        assert_eq!(names[7], "one-axis-translation-two-axis-rotation");
        let err = "circle".parse::<Motion>().unwrap_err().to_string();
        assert!(
            err.contains("`circle`") && err.contains("constant-rate-accel"),
            "{err}"
        );
    }

    #[test]
    fn config_reads_partial_toml_and_rejects_unknown_keys() {
        let default = MotionConfig::default();
        let text = toml::to_string(&default).unwrap();
        assert_eq!(toml::from_str::<MotionConfig>(&text).unwrap(), default);
        let partial: MotionConfig = toml::from_str("axis = [1.0, 0.0, 0.0]\nspeed = 2.0").unwrap();
        assert_eq!(
            partial,
            MotionConfig {
                axis: [1.0, 0.0, 0.0],
                speed: 2.0,
                ..default
            }
        );
        assert!(toml::from_str::<MotionConfig>("radius = 3.0").is_err());
    }

    #[test]
    fn invalid_configs_are_errors() {
        let default = MotionConfig::default();
        let cases = [
            (
                Motion::Static,
                MotionConfig {
                    axis: [0.0; 3],
                    ..default.clone()
                },
                MotionConfigError::ZeroVector { field: "axis" },
            ),
            (
                Motion::Random,
                MotionConfig {
                    speed: f64::NAN,
                    ..default.clone()
                },
                MotionConfigError::NonFinite { field: "speed" },
            ),
            (
                Motion::Random,
                MotionConfig {
                    rotation_frequency: 0.0,
                    ..default.clone()
                },
                MotionConfigError::NotPositive {
                    field: "rotation_frequency",
                    value: 0.0,
                },
            ),
            (
                Motion::CircularPlanar,
                MotionConfig {
                    angular_rate: 0.0,
                    ..default.clone()
                },
                MotionConfigError::Degenerate {
                    motion: Motion::CircularPlanar,
                    reason: "`angular_rate` must be non-zero",
                },
            ),
            (
                Motion::CircularPlanar,
                MotionConfig {
                    direction: [0.0, 0.0, 1.0],
                    ..default.clone()
                },
                MotionConfigError::Degenerate {
                    motion: Motion::CircularPlanar,
                    reason: "`direction` must not be vertical",
                },
            ),
            (
                Motion::ConstantRateAccel,
                MotionConfig {
                    acceleration: [0.0; 3],
                    ..default.clone()
                },
                MotionConfigError::Degenerate {
                    motion: Motion::ConstantRateAccel,
                    reason: "`acceleration` must be non-zero",
                },
            ),
        ];
        for (motion, config, expected) in cases {
            assert_eq!(
                build_motion(motion, &config, DURATION).unwrap_err(),
                expected
            );
        }
        let err = build_motion(Motion::Static, &default, -1.0).unwrap_err();
        assert_eq!(
            err,
            MotionConfigError::NotPositive {
                field: "duration",
                value: -1.0
            }
        );
        assert_eq!(
            err.to_string(),
            "motion parameter `duration` must be positive, got -1"
        );
    }
}
