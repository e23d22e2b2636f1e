//! A chain of motion segments with smooth transitions, for testing a motion monitor: the true
//! primitive of every instant is known ([`ChainedTrajectory::label`]).
//!
//! Each segment `i` follows the *rates* of its primitive `P_i` (built by [`build_motion`] over its
//! time origin plus the segment's duration; local time `tau`: the time from the segment start plus
//! the time origin, 0 but for drawn `random` segments below): the body angular velocity
//! `w_I = w_I^P(tau)` and the global acceleration `a_G = a_G^P(tau)`, except `circular-planar`,
//! which keeps its body velocity constant whatever it entered with: `a_G = R_GI (w_I x R_IG v_GI)`.
//! Between segments `A` and `B` a transition of `blend_s` seconds mixes the two with the quintic
//! smooth step `s(u) = 10u^3 - 15u^4 + 6u^5`, `u` from 0 to 1 (`s'` and `s''` vanish at both ends):
//!
//! ```text
//!     w_I = (1 - s) w_A + s w_B,     a_G = (1 - s) a_A + s a_B + s'(t) dv
//! ```
//!
//! with `dv` chosen (fixed-point iteration) so that the transition ends at `B`'s own velocity at
//! its time origin, `v_GI^B(0)` but for a drawn `random` segment (at rest before `static`, at its
//! speed before `straight-line`). So `w_I`,
//! `alpha_I`, `a_G`, `v_GI`, `p_GI` and `R_GI` are continuous across every seam.
//!
//! The state is integrated on a grid of `step_s`: `R_{k+1} = R_k Exp(w_k h + alpha_k h^2 / 2)`,
//! `v_{k+1} = v_k + h (a_k + a_{k+1}) / 2` (predictor-corrector for the circle's law). Between nodes
//! `a_G` is linear, `v_GI` and `p_GI` its exact integrals (so position is C2 and consistent with the
//! velocity and acceleration to rounding), `R_GI(t_k + tau) = R_k Exp(w_k tau + alpha_k tau^2 / 2)`,
//! and `w_I`, `alpha_I` are the laws themselves, which the orientation follows to
//! `O((|w||alpha| + |d alpha / dt|) h^2)`.
//!
//! The segments' parameters are either fixed ([`ChainedTrajectory::new`]: every segment the
//! configured duration and `motion_parameters`) or, with `randomize`, drawn per seed
//! ([`ChainedTrajectory::for_seed`], [`ChainConfig::plan`]): per segment, a duration (rounded to a
//! whole number of `step_s`), an angular rate, a speed, a horizontal heading of travel uniform in
//! `[0, 2 pi)` in {G}, a rotation axis `k` uniform on the unit sphere of {I}, and a global
//! acceleration (magnitude from its range, direction uniform on the sphere), the scalars uniform
//! in their [`ChainRanges`] ranges, and, with a non-zero `random_time_origin_s`, the local time at
//! which a `random` segment starts its primitive (else every random segment turns through the
//! same stretch of tumbling, rotated), all from the
//! ChaCha8 stream [`CHAIN_STREAM`] of the seed (so the chain does not change the simulator's
//! noise draws, and the same seed gives the same chain on any thread). The primitives keep their
//! definitions (INTERFACE.md, [`build_motion`]): the rotating ones turn about `k` in {I}; in the
//! chain `k` is vertical in {G} only if the orientation the previous segments left puts it there
//! (neither the fixed nor the randomized chain steers the orientation), which no primitive's
//! definition needs (`circular-planar`: constant `w_I` and `v_I`; `constant-rate-accel`: constant
//! `w_I` and `a_G`).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::fmt;

use super::analytic::AnalyticTrajectory;
use super::motions::{build_motion, Motion, MotionConfig, MotionConfigError};
use super::{Kinematics, Trajectory};
use crate::geometry::{exp_so3, Rot3, Vec3};

/// One segment of the chain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSegment {
    pub motion: Motion,
    /// Length (s), transitions not included.
    pub duration: f64,
}

/// The chain (TOML: `segments = [{ motion = "random", duration = 10.0 }, ...]`, `blend_s`,
/// `step_s`, `randomize`, `[ranges]`, `[motion_parameters]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChainConfig {
    /// The order of the primitives, and (fixed chain) their durations.
    pub segments: Vec<ChainSegment>,
    /// Length of each transition (s).
    pub blend_s: f64,
    /// Integration step (s).
    pub step_s: f64,
    /// Draw each segment's duration and parameters from the seed ([`ChainRanges`]); `false` (the
    /// default): the fixed chain, the same for every seed.
    pub randomize: bool,
    /// The ranges of the randomized chain.
    pub ranges: ChainRanges,
    /// Parameters of every segment's primitive (randomized chain: those not drawn).
    pub motion_parameters: MotionConfig,
}

/// The ranges `[low, high]` the randomized chain draws from, uniformly (TOML `[ranges]`; every
/// field optional). `angular_rate` is the constant rate of `circular-planar` and
/// `constant-rate-accel` and the mean rate of `one-axis-rotation`; its low end above
/// `rotation_amplitude * rotation_frequency` (0.3 rad/s by default) keeps the one-axis rotation's
/// rate positive, so its axis keeps its sign. `speed` is that of `straight-line` and
/// `circular-planar` and the mid-run speed of `constant-rate-accel`; `acceleration` the magnitude
/// of `constant-rate-accel`'s `a_G`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChainRanges {
    /// Segment length (s). Default `[8, 15]`.
    pub duration_s: [f64; 2],
    /// rad/s. Default `[0.4, 0.8]`.
    pub angular_rate: [f64; 2],
    /// m/s. Default `[0.5, 1.5]`.
    pub speed: [f64; 2],
    /// m/s^2. Default `[0.05, 0.2]`.
    pub acceleration: [f64; 2],
    /// s. Where each `random` segment starts its primitive (its [`PlannedSegment::time_origin`]):
    /// `random`'s joint angles are fixed sums of sinusoids (`build_motion`), so with the default
    /// `[0, 0]` every random segment of every seed turns through the same stretch of its rates,
    /// rotated by its drawn axis (which changes no rate magnitude or one-axis statistic); a wide
    /// range such as `[0, 1000]` gives each one its own stretch of the non-repeating tumbling.
    /// `0 <= low <= high`; drawn only when `high > 0`, after the segment's other draws, so the
    /// default chains do not change.
    pub random_time_origin_s: [f64; 2],
}

impl Default for ChainRanges {
    fn default() -> Self {
        Self {
            duration_s: [8.0, 15.0],
            angular_rate: [0.4, 0.8],
            speed: [0.5, 1.5],
            acceleration: [0.05, 0.2],
            random_time_origin_s: [0.0, 0.0],
        }
    }
}

/// The ChaCha8 stream number of the randomized chain's draws (the simulator's sensors use 1-4).
pub const CHAIN_STREAM: u64 = 16;

/// One segment as built: its primitive, length and parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedSegment {
    pub motion: Motion,
    /// Length (s), transitions not included.
    pub duration: f64,
    pub parameters: MotionConfig,
    /// The primitive's local time at the segment's start (s): the segment follows the primitive
    /// over `[time_origin, time_origin + duration]`. 0 except for `random` segments with
    /// [`ChainRanges::random_time_origin_s`] ([`ChainConfig::plan`] gives no other segment one:
    /// a primitive built over a longer span, as `constant-rate-accel`, would change).
    #[serde(default)]
    pub time_origin: f64,
}

/// A point drawn uniformly on the unit sphere: `z` uniform in `[-1, 1]`, azimuth in `[0, 2 pi)`.
fn unit_sphere(rng: &mut ChaCha8Rng) -> [f64; 3] {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let azimuth: f64 = rng.random_range(0.0..TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    [r * azimuth.cos(), r * azimuth.sin(), z]
}

impl ChainConfig {
    /// The segments for `seed`: the fixed chain when `randomize` is off (any seed), else each
    /// segment's duration, axis, rate, speed, heading and acceleration drawn from `seed`, then its
    /// time origin when `random_time_origin_s` is not `[0, 0]` (module doc; the same draws for
    /// every segment whatever its primitive, so segment `i`'s parameters do not depend on the
    /// primitives before it; only a `random` segment keeps its origin).
    pub fn plan(&self, seed: u64) -> Result<Vec<PlannedSegment>, ChainError> {
        if !self.randomize {
            return Ok(self.fixed_plan());
        }
        let r = &self.ranges;
        let ranges = [
            ("ranges.duration_s", r.duration_s),
            ("ranges.angular_rate", r.angular_rate),
            ("ranges.speed", r.speed),
            ("ranges.acceleration", r.acceleration),
        ];
        let origin = r.random_time_origin_s;
        let bounds = ranges.iter().map(|&(field, range)| (field, range, false));
        let bounds = bounds.chain([("ranges.random_time_origin_s", origin, true)]);
        for (field, [lo, hi], zero_allowed) in bounds {
            let low_ok = lo > 0.0 || (zero_allowed && lo == 0.0);
            if !(lo.is_finite() && hi.is_finite() && low_ok && lo <= hi) {
                return Err(ChainError::BadRange {
                    field: field.to_string(),
                    range: [lo, hi],
                    zero_allowed,
                });
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(CHAIN_STREAM);
        let draw = |rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]| rng.random_range(lo..=hi);
        let mut plan = Vec::with_capacity(self.segments.len());
        for segment in &self.segments {
            // On the integration grid, like the fixed chain's lengths: a seam between grid nodes
            // would leave `a_G` of the blend's last cell in the next segment (an `O(a h)` velocity).
            let duration = (draw(&mut rng, r.duration_s) / self.step_s).round() * self.step_s;
            let angular_rate = draw(&mut rng, r.angular_rate);
            let speed = draw(&mut rng, r.speed);
            let heading = rng.random_range(0.0..TAU);
            let magnitude = draw(&mut rng, r.acceleration);
            let axis = unit_sphere(&mut rng);
            let acceleration = unit_sphere(&mut rng).map(|x| x * magnitude);
            let drawn_origin = (origin[1] > 0.0).then(|| draw(&mut rng, origin));
            let time_origin = match segment.motion {
                Motion::Random => drawn_origin.unwrap_or(0.0),
                _ => 0.0,
            };
            plan.push(PlannedSegment {
                motion: segment.motion,
                duration,
                parameters: MotionConfig {
                    axis,
                    direction: [heading.cos(), heading.sin(), 0.0],
                    speed,
                    angular_rate,
                    acceleration,
                    ..self.motion_parameters.clone()
                },
                time_origin,
            });
        }
        Ok(plan)
    }

    /// The fixed chain: the configured durations, `motion_parameters` for every segment.
    fn fixed_plan(&self) -> Vec<PlannedSegment> {
        self.segments
            .iter()
            .map(|s| PlannedSegment {
                motion: s.motion,
                duration: s.duration,
                parameters: self.motion_parameters.clone(),
                time_origin: 0.0,
            })
            .collect()
    }
}

impl Default for ChainConfig {
    /// The issue's chain: random, one-axis rotation, circular planar, straight line, constant rate
    /// with acceleration, random again; 10 s each, 0.5 s transitions, 1 ms steps, fixed.
    fn default() -> Self {
        let segment = |motion| ChainSegment {
            motion,
            duration: 10.0,
        };
        Self {
            segments: [
                Motion::Random,
                Motion::OneAxisRotation,
                Motion::CircularPlanar,
                Motion::StraightLine,
                Motion::ConstantRateAccel,
                Motion::Random,
            ]
            .map(segment)
            .to_vec(),
            blend_s: 0.5,
            step_s: 1e-3,
            randomize: false,
            ranges: ChainRanges::default(),
            motion_parameters: MotionConfig::default(),
        }
    }
}

/// Why a chain cannot be built.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainError {
    /// No segments.
    Empty,
    /// A length that must be a positive finite number is not (`field`: `blend_s`, `step_s`,
    /// `segments[i].duration`).
    NotPositive { field: String, value: f64 },
    /// A range of the randomized chain is not `0 < low <= high` (`0 <= low <= high` for
    /// `random_time_origin_s`), both finite (`field`: `ranges.<name>`).
    BadRange {
        field: String,
        range: [f64; 2],
        zero_allowed: bool,
    },
    /// A segment's primitive cannot be built.
    Motion(MotionConfigError),
    /// The chain would take more than [`MAX_STEPS`] integration steps of `step_s` (a bound on the
    /// memory and time one chain may take).
    TooManySteps { steps: f64, step_s: f64 },
}

/// The most integration steps one chain may take: 1e8 (about 28 hours at the default 1 ms step).
pub const MAX_STEPS: f64 = 1e8;

impl fmt::Display for ChainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "a chained trajectory needs at least one segment"),
            Self::NotPositive { field, value } => {
                write!(
                    f,
                    "chain parameter `{field}` must be a positive finite number, got {value}"
                )
            }
            Self::BadRange {
                field,
                range,
                zero_allowed,
            } => write!(
                f,
                "chain parameter `{field}` must be [low, high] with 0 {} low <= high, got [{}, {}]",
                if *zero_allowed { "<=" } else { "<" },
                range[0],
                range[1]
            ),
            Self::Motion(e) => e.fmt(f),
            Self::TooManySteps { steps, step_s } => write!(
                f,
                "the chain would take {steps:.3e} integration steps of `step_s` = {step_s} s, more than {MAX_STEPS:e}: raise `step_s` or shorten the segments"
            ),
        }
    }
}

impl std::error::Error for ChainError {}

/// A segment's law on the time axis.
struct Piece {
    motion: Motion,
    start: f64,
    end: f64,
    /// The primitive's local time at `start` ([`PlannedSegment::time_origin`]).
    origin: f64,
    primitive: AnalyticTrajectory,
}

impl Piece {
    /// The primitive's kinematics at chain time `t`.
    fn law(&self, t: f64) -> Kinematics {
        self.primitive.kinematics(t - self.start + self.origin)
    }
}

/// The laws of the chain: pieces, with a transition (of velocity change `dv`) after each but the last.
struct Laws {
    pieces: Vec<Piece>,
    dv: Vec<Vec3>,
    blend: f64,
}

/// `s(u)`, `s'(u)`, `s''(u)` of the quintic smooth step, `u` clamped to `[0, 1]`.
fn smooth_step(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let (u2, u3) = (u * u, u * u * u);
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )
}

impl Laws {
    /// `(w_I, alpha_I)` of piece `i` at time `t`, and `a_G` given the state.
    fn piece_rates(&self, i: usize, t: f64) -> (Vec3, Vec3) {
        let k = self.pieces[i].law(t);
        (k.w_i, k.alpha_i)
    }

    fn piece_accel(&self, i: usize, t: f64, r_gi: &Rot3, v: &Vec3) -> Vec3 {
        let piece = &self.pieces[i];
        let k = piece.law(t);
        if piece.motion == Motion::CircularPlanar {
            r_gi * k.w_i.cross(&(r_gi.inverse() * v))
        } else {
            k.a_gi
        }
    }

    /// The piece `t` lies in, or the transition after piece `i`: `Err(i)`.
    fn locate(&self, t: f64) -> Result<usize, usize> {
        for (i, piece) in self.pieces.iter().enumerate() {
            if t <= piece.end || i + 1 == self.pieces.len() {
                return Ok(i);
            }
            if t < self.pieces[i + 1].start {
                return Err(i);
            }
        }
        Ok(0)
    }

    /// The blend of the transition after piece `i` at `t`: `(s, ds/dt, d2s/dt2)`.
    fn blend_at(&self, i: usize, t: f64) -> (f64, f64, f64) {
        let (s, ds, dds) = smooth_step((t - self.pieces[i].end) / self.blend);
        (s, ds / self.blend, dds / (self.blend * self.blend))
    }

    fn rates(&self, t: f64) -> (Vec3, Vec3) {
        match self.locate(t) {
            Ok(i) => self.piece_rates(i, t),
            Err(i) => {
                let ((w_a, al_a), (w_b, al_b)) =
                    (self.piece_rates(i, t), self.piece_rates(i + 1, t));
                let (s, ds, _) = self.blend_at(i, t);
                (
                    w_a * (1.0 - s) + w_b * s,
                    al_a * (1.0 - s) + al_b * s + (w_b - w_a) * ds,
                )
            }
        }
    }

    fn accel(&self, t: f64, r_gi: &Rot3, v: &Vec3) -> Vec3 {
        match self.locate(t) {
            Ok(i) => self.piece_accel(i, t, r_gi, v),
            Err(i) => {
                let (a_a, a_b) = (
                    self.piece_accel(i, t, r_gi, v),
                    self.piece_accel(i + 1, t, r_gi, v),
                );
                let (s, ds, _) = self.blend_at(i, t);
                a_a * (1.0 - s) + a_b * s + self.dv[i] * ds
            }
        }
    }
}

/// One grid node: the state at `t_k = k step`, with the acceleration the integration used there.
#[derive(Clone, Copy, Debug)]
struct Node {
    r_gi: Rot3,
    p: Vec3,
    v: Vec3,
    a: Vec3,
}

/// The chained trajectory on `[0, end()]` (module doc); queries outside are clamped to it.
pub struct ChainedTrajectory {
    plan: Vec<PlannedSegment>,
    laws: Laws,
    nodes: Vec<Node>,
    step: f64,
    end: f64,
}

impl ChainedTrajectory {
    /// Builds and integrates the fixed chain of `config` (its `segments` and `motion_parameters`;
    /// `randomize` is ignored: [`Self::for_seed`] honours it).
    pub fn new(config: &ChainConfig) -> Result<Self, ChainError> {
        Self::from_plan(config, config.fixed_plan())
    }

    /// Builds and integrates the chain of `config` for `seed` ([`ChainConfig::plan`]): the fixed
    /// chain when `randomize` is off.
    pub fn for_seed(config: &ChainConfig, seed: u64) -> Result<Self, ChainError> {
        Self::from_plan(config, config.plan(seed)?)
    }

    /// Builds `plan` with the transitions and step of `config`.
    fn from_plan(config: &ChainConfig, plan: Vec<PlannedSegment>) -> Result<Self, ChainError> {
        let positive = |field: String, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ChainError::NotPositive { field, value })
            }
        };
        if plan.is_empty() {
            return Err(ChainError::Empty);
        }
        positive("blend_s".into(), config.blend_s)?;
        positive("step_s".into(), config.step_s)?;
        let mut pieces = Vec::new();
        let mut start = 0.0;
        for (i, segment) in plan.iter().enumerate() {
            positive(format!("segments[{i}].duration"), segment.duration)?;
            let origin = segment.time_origin;
            let length = origin + segment.duration;
            let primitive = build_motion(segment.motion, &segment.parameters, length)
                .map_err(ChainError::Motion)?;
            let end = start + segment.duration;
            pieces.push(Piece {
                motion: segment.motion,
                start,
                end,
                origin,
                primitive,
            });
            start = end + config.blend_s;
        }
        let end = pieces.last().map_or(0.0, |p| p.end);
        let steps = end / config.step_s;
        if steps > MAX_STEPS {
            return Err(ChainError::TooManySteps {
                steps,
                step_s: config.step_s,
            });
        }
        let first = pieces[0].law(0.0);
        let laws = Laws {
            dv: vec![Vec3::zeros(); pieces.len() - 1],
            pieces,
            blend: config.blend_s,
        };
        let mut chain = Self {
            plan,
            laws,
            nodes: vec![Node {
                r_gi: first.r_ig.inverse(),
                p: first.p_gi,
                v: first.v_gi,
                a: first.a_gi,
            }],
            step: config.step_s,
            end,
        };
        chain.integrate();
        Ok(chain)
    }

    /// The primitive at `t`, `None` inside a transition.
    pub fn label(&self, t: f64) -> Option<Motion> {
        self.laws.locate(t).ok().map(|i| self.laws.pieces[i].motion)
    }

    /// Every segment as built (primitive, length, parameters), in order.
    pub fn plan(&self) -> &[PlannedSegment] {
        &self.plan
    }

    /// Every segment as `(motion, start, end)` (s).
    pub fn segments(&self) -> Vec<(Motion, f64, f64)> {
        self.laws
            .pieces
            .iter()
            .map(|p| (p.motion, p.start, p.end))
            .collect()
    }

    fn time(&self, k: usize) -> f64 {
        k as f64 * self.step
    }

    /// One integration step from `node` at `t`.
    fn advance(&self, node: &Node, t: f64) -> Node {
        let h = self.step;
        let (w, alpha) = self.laws.rates(t);
        let r_gi = node.r_gi * exp_so3(&(w * h + alpha * (0.5 * h * h)));
        let predicted = node.v + node.a * h;
        let a = self.laws.accel(t + h, &r_gi, &predicted);
        Node {
            r_gi,
            p: node.p + node.v * h + (node.a * 2.0 + a) * (h * h / 6.0),
            v: node.v + (node.a + a) * (0.5 * h),
            a,
        }
    }

    /// Integrates the whole grid, fixing each transition's `dv` when the grid reaches it.
    fn integrate(&mut self) {
        let last = (self.end / self.step).ceil() as usize + 1;
        for i in 0..self.laws.dv.len() {
            let seam = self.laws.pieces[i].end;
            let next_start = self.laws.pieces[i + 1].start;
            self.extend_to(((seam / self.step).floor() as usize).min(last));
            let next = &self.laws.pieces[i + 1];
            let target = next.law(next.start).v_gi;
            let k_end = ((next_start / self.step).ceil() as usize).min(last);
            for _ in 0..8 {
                let v_end = self.trial(k_end, next_start);
                self.laws.dv[i] += target - v_end;
            }
        }
        self.extend_to(last);
    }

    fn extend_to(&mut self, k: usize) {
        while self.nodes.len() <= k {
            let n = self.nodes.len() - 1;
            let next = self.advance(&self.nodes[n], self.time(n));
            self.nodes.push(next);
        }
    }

    /// The velocity at time `at` (between nodes `k_end - 1` and `k_end`) if the grid went on from
    /// its last node with the current laws.
    fn trial(&self, k_end: usize, at: f64) -> Vec3 {
        let mut k = self.nodes.len() - 1;
        let mut node = self.nodes[k];
        let mut before = node;
        while k < k_end {
            before = node;
            node = self.advance(&node, self.time(k));
            k += 1;
        }
        let tau = at - self.time(k.saturating_sub(1));
        before.v + before.a * tau + (node.a - before.a) * (tau * tau / (2.0 * self.step))
    }
}

impl Trajectory for ChainedTrajectory {
    fn kinematics(&self, t: f64) -> Kinematics {
        let t = t.clamp(0.0, self.end);
        let k = ((t / self.step).floor() as usize).min(self.nodes.len() - 2);
        let (n0, n1) = (&self.nodes[k], &self.nodes[k + 1]);
        let tau = t - self.time(k);
        let h = self.step;
        let jerk = (n1.a - n0.a) / h;
        let (w_k, alpha_k) = self.laws.rates(self.time(k));
        let (w, alpha) = self.laws.rates(t);
        let r_gi = n0.r_gi * exp_so3(&(w_k * tau + alpha_k * (0.5 * tau * tau)));
        Kinematics {
            t,
            r_ig: r_gi.inverse(),
            p_gi: n0.p + n0.v * tau + n0.a * (0.5 * tau * tau) + jerk * (tau * tau * tau / 6.0),
            v_gi: n0.v + n0.a * tau + jerk * (0.5 * tau * tau),
            a_gi: n0.a + jerk * tau,
            w_i: w,
            alpha_i: alpha,
        }
    }

    fn start(&self) -> f64 {
        0.0
    }

    fn end(&self) -> f64 {
        self.end
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::testing::assert_derivatives;

    /// The issue's order with a static segment inserted, segments shortened to at most 4 s.
    fn config() -> ChainConfig {
        let mut config = ChainConfig::default();
        config.segments.insert(
            3,
            ChainSegment {
                motion: Motion::Static,
                duration: 3.0,
            },
        );
        for s in &mut config.segments {
            s.duration = s.duration.min(4.0);
        }
        config.ranges.duration_s = [3.0, 4.0];
        config
    }

    /// The fixed chain of [`config`], then its randomized chains for three seeds, and one with
    /// drawn time origins of its random segments.
    fn chains() -> Vec<ChainedTrajectory> {
        let fixed = ChainedTrajectory::new(&config()).expect("the chain builds");
        let random = ChainConfig {
            randomize: true,
            ..config()
        };
        let seeded = [1, 2, 3].map(|seed| ChainedTrajectory::for_seed(&random, seed).unwrap());
        let mut drawn = random.clone();
        drawn.ranges.random_time_origin_s = [0.0, 1000.0];
        let origins = ChainedTrajectory::for_seed(&drawn, 4).unwrap();
        std::iter::once(fixed)
            .chain(seeded)
            .chain([origins])
            .collect()
    }

    #[test]
    fn derivatives_and_state_are_continuous_across_every_seam() {
        // The randomized chains' faster rates and larger axis changes: above 1e-4 (1.03e-4 for
        // seed 1), where `w_I` fades out into `static` below the 1e-3 floor of the relative
        // errors (an absolute error of 1e-7 rad/s).
        for (i, chain) in chains().into_iter().enumerate() {
            let tolerance = if i == 0 { 1e-4 } else { 1e-3 };
            let segments = chain.segments();
            for pair in segments.windows(2) {
                let (seam_a, seam_b) = (pair[0].2, pair[1].1);
                for t in [seam_a, 0.5 * (seam_a + seam_b), seam_b] {
                    // Inside grid cells: across a node `a_G` has a kink (linear per cell), which
                    // central differences astride it would see as an error of
                    // `h_fd * jump(jerk) / 4`. The orientation follows `w_I` to second order per
                    // cell: 1e-4 relative.
                    for dt in [-1.37e-3, 0.37e-3, 1.37e-3] {
                        assert_derivatives(&chain, t + dt, 1e-5, tolerance, "chain");
                    }
                    // 2 us apart the state moves by at most its rate (a <= 4 m/s^2, jerk <= 25
                    // m/s^3) times 2 us.
                    let (a, b) = (chain.kinematics(t - 1e-6), chain.kinematics(t + 1e-6));
                    assert!((b.p_gi - a.p_gi).norm() < 1e-5, "p jumps at {t}");
                    assert!((b.v_gi - a.v_gi).norm() < 1e-4, "v jumps at {t}");
                    assert!((b.a_gi - a.a_gi).norm() < 1e-3, "a jumps at {t}");
                    assert!((b.w_i - a.w_i).norm() < 1e-5, "w jumps at {t}");
                    let turn = crate::geometry::log_so3(&(a.r_ig * b.r_ig.inverse())).norm();
                    assert!(turn < 1e-5, "R jumps at {t}: {turn:e}, w {:?}", a.w_i);
                }
            }
        }
    }

    #[test]
    fn labels_and_segments_follow_their_primitives() {
        for chain in chains() {
            let segments = chain.segments();
            for (&(motion, start, end), planned) in segments.iter().zip(chain.plan()) {
                assert_eq!(planned.motion, motion);
                let config = &planned.parameters;
                let axis = Vec3::from(config.axis).normalize();
                let mid = 0.5 * (start + end);
                assert_eq!(chain.label(mid), Some(motion));
                if end < chain.end() {
                    assert_eq!(
                        chain.label(end + 0.25),
                        None,
                        "a transition follows {motion}"
                    );
                }
                let ks: Vec<Kinematics> = (0..=20)
                    .map(|i| chain.kinematics(start + (end - start) * f64::from(i) / 20.0))
                    .collect();
                for k in &ks {
                    let v_i = k.r_ig * k.v_gi;
                    let v_i0 = ks[0].r_ig * ks[0].v_gi;
                    match motion {
                        Motion::Static => assert!(k.v_gi.norm() < 1e-9 && k.w_i.norm() == 0.0),
                        Motion::StraightLine => {
                            assert!((k.v_gi.norm() - config.speed).abs() < 1e-9);
                            assert!((k.v_gi - ks[0].v_gi).norm() < 1e-9 && k.w_i.norm() == 0.0);
                        }
                        Motion::CircularPlanar => {
                            assert!((v_i - v_i0).norm() < 1e-6, "v_I drifts: {v_i:?} {v_i0:?}");
                            assert!((k.w_i - axis * config.angular_rate).norm() < 1e-12);
                        }
                        Motion::ConstantRateAccel => {
                            assert!((k.a_gi - Vec3::from(config.acceleration)).norm() < 1e-9);
                            assert!((k.w_i - axis * config.angular_rate).norm() < 1e-12);
                        }
                        Motion::OneAxisRotation => {
                            assert!(k.w_i.cross(&axis).norm() < 1e-12 && k.w_i.dot(&axis) > 0.0);
                        }
                        _ => {}
                    }
                }
            }
        }
    }

    #[test]
    fn a_seed_gives_one_chain_and_seeds_differ() {
        let random = ChainConfig {
            randomize: true,
            ..config()
        };
        let (a, b) = (
            ChainedTrajectory::for_seed(&random, 7).unwrap(),
            ChainedTrajectory::for_seed(&random, 7).unwrap(),
        );
        assert_eq!(a.plan(), b.plan());
        assert_eq!(a.segments(), b.segments());
        for t in [0.3, 7.7, a.end()] {
            assert_eq!(a.kinematics(t), b.kinematics(t));
        }
        let other = ChainedTrajectory::for_seed(&random, 8).unwrap();
        let ranges = ChainRanges::default();
        for (x, y) in a.plan().iter().zip(other.plan()) {
            let (kx, ky) = (Vec3::from(x.parameters.axis), Vec3::from(y.parameters.axis));
            assert!((kx.norm() - 1.0).abs() < 1e-12, "a unit axis");
            assert!(kx.angle(&ky) > 1e-3, "seeds 7 and 8 draw the same axis");
            assert!((3.0..=4.0).contains(&x.duration));
            let p = &x.parameters;
            assert!(
                p.angular_rate >= ranges.angular_rate[0]
                    && p.angular_rate <= ranges.angular_rate[1]
            );
            assert!(p.speed >= ranges.speed[0] && p.speed <= ranges.speed[1]);
            let a = Vec3::from(p.acceleration).norm();
            assert!(a >= ranges.acceleration[0] && a <= ranges.acceleration[1]);
            assert!(p.direction[2] == 0.0 && (Vec3::from(p.direction).norm() - 1.0).abs() < 1e-12);
        }
        // Without `randomize` every seed gives the fixed chain.
        let fixed = ChainedTrajectory::for_seed(&config(), 7).unwrap();
        assert_eq!(
            fixed.plan(),
            ChainedTrajectory::new(&config()).unwrap().plan()
        );
    }

    #[test]
    fn random_segments_follow_their_primitive_from_the_drawn_time_origin() {
        let drawn = ChainConfig {
            randomize: true,
            ranges: ChainRanges {
                random_time_origin_s: [0.0, 1000.0],
                ..config().ranges
            },
            ..config()
        };
        let plain = ChainConfig {
            randomize: true,
            ..config()
        };
        for seed in [7, 8] {
            let chain = ChainedTrajectory::for_seed(&drawn, seed).unwrap();
            let without = plain.plan(seed).unwrap();
            // The origin is drawn after the segment's other draws: the first segment is the
            // default chain's but for its origin; the later ones shift along the stream.
            let first = &chain.plan()[0];
            assert_eq!(
                (first.motion, first.duration, &first.parameters),
                (
                    without[0].motion,
                    without[0].duration,
                    &without[0].parameters
                )
            );
            assert!(without.iter().all(|s| s.time_origin == 0.0));
            // Without origins the chains are those drawn before the option existed (pinned: a
            // draw taken even for `[0, 0]` would shift every later segment's).
            let pinned = match seed {
                7 => (
                    3.696,
                    [0.6354412754199172, -0.5735746898895315, -0.5169395134934422],
                ),
                _ => (
                    3.106,
                    [-0.6767463503166293, 0.2988276964933098, -0.6728420209392576],
                ),
            };
            assert_eq!((without[3].duration, without[3].parameters.axis), pinned);
            for (planned, &(motion, start, end)) in chain.plan().iter().zip(&chain.segments()) {
                if motion != Motion::Random {
                    assert_eq!(planned.time_origin, 0.0, "{motion}");
                    continue;
                }
                let origin = planned.time_origin;
                assert!(origin > 0.0 && origin <= 1000.0, "{origin}");
                let length = origin + planned.duration;
                let primitive = build_motion(motion, &planned.parameters, length).unwrap();
                for u in [0.0, 0.37, 1.0] {
                    let t = start + u * (end - start);
                    let (got, expected) = (
                        chain.kinematics(t),
                        primitive.kinematics(t - start + origin),
                    );
                    assert_eq!(got.w_i, expected.w_i, "{seed} at {t}");
                    // The chain integrates `a_G` on its 1 ms grid from the velocity the transition
                    // ends at, the primitive's at its origin (measured: a and v within 2.4e-7;
                    // 1.8 m/s off in v when the transition aims at the primitive's `v(0)`).
                    let (da, dv) = (
                        (got.a_gi - expected.a_gi).norm(),
                        (got.v_gi - expected.v_gi).norm(),
                    );
                    assert!(da < 1e-6 && dv < 1e-6, "{seed} at {t}: a {da:e}, v {dv:e}");
                }
            }
        }
    }

    #[test]
    fn bad_chains_are_errors() {
        let empty = ChainConfig {
            segments: vec![],
            ..ChainConfig::default()
        };
        assert_eq!(
            ChainedTrajectory::new(&empty).err(),
            Some(ChainError::Empty)
        );
        let mut config = ChainConfig::default();
        config.segments[2].duration = 0.0;
        let err = ChainedTrajectory::new(&config).err().unwrap();
        assert_eq!(
            err.to_string(),
            "chain parameter `segments[2].duration` must be a positive finite number, got 0"
        );
        let text = "blend_s = 0.25\nsegments = [{ motion = \"static\", duration = 2.0 }]\n";
        let parsed: ChainConfig = toml::from_str(text).unwrap();
        assert_eq!(parsed.segments.len(), 1);
        assert!(!parsed.randomize);
        let range_error = |ranges: &str| {
            let text = format!("randomize = true\n[ranges]\n{ranges}\n");
            let parsed: ChainConfig = toml::from_str(&text).unwrap();
            ChainedTrajectory::for_seed(&parsed, 1)
                .err()
                .unwrap()
                .to_string()
        };
        assert_eq!(
            range_error("speed = [1.0, 0.5]"),
            "chain parameter `ranges.speed` must be [low, high] with 0 < low <= high, got [1, 0.5]"
        );
        assert_eq!(
            range_error("random_time_origin_s = [-1.0, 5.0]"),
            "chain parameter `ranges.random_time_origin_s` must be [low, high] with 0 <= low <= high, got [-1, 5]"
        );
        assert!(toml::from_str::<ChainConfig>("blend = 1.0").is_err());
        // A step so small the chain would not fit in memory: refused before integrating.
        let tiny = ChainConfig {
            step_s: 1e-12,
            ..ChainConfig::default()
        };
        let err = ChainedTrajectory::new(&tiny).err().unwrap();
        assert!(
            matches!(err, ChainError::TooManySteps { .. }) && err.to_string().contains("step_s"),
            "{err}"
        );
    }
}
