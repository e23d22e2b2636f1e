//! A chain of motion segments with smooth transitions, for testing a motion monitor: the true
//! primitive of every instant is known ([`ChainedTrajectory::label`]).
//!
//! Each segment `i` follows the *rates* of its primitive `P_i` (built by [`build_motion`] over the
//! segment's duration, local time `tau` from the segment start): the body angular velocity
//! `w_I = w_I^P(tau)` and the global acceleration `a_G = a_G^P(tau)`, except `circular-planar`,
//! which keeps its body velocity constant whatever it entered with: `a_G = R_GI (w_I x R_IG v_GI)`.
//! Between segments `A` and `B` a transition of `blend_s` seconds mixes the two with the quintic
//! smooth step `s(u) = 10u^3 - 15u^4 + 6u^5`, `u` from 0 to 1 (`s'` and `s''` vanish at both ends):
//!
//! ```text
//!     w_I = (1 - s) w_A + s w_B,     a_G = (1 - s) a_A + s a_B + s'(t) dv
//! ```
//!
//! with `dv` chosen (fixed-point iteration) so that the transition ends at `B`'s own initial
//! velocity `v_GI^B(0)` (at rest before `static`, at its speed before `straight-line`). So `w_I`,
//! `alpha_I`, `a_G`, `v_GI`, `p_GI` and `R_GI` are continuous across every seam.
//!
//! The state is integrated on a grid of `step_s`: `R_{k+1} = R_k Exp(w_k h + alpha_k h^2 / 2)`,
//! `v_{k+1} = v_k + h (a_k + a_{k+1}) / 2` (predictor-corrector for the circle's law). Between nodes
//! `a_G` is linear, `v_GI` and `p_GI` its exact integrals (so position is C2 and consistent with the
//! velocity and acceleration to rounding), `R_GI(t_k + tau) = R_k Exp(w_k tau + alpha_k tau^2 / 2)`,
//! and `w_I`, `alpha_I` are the laws themselves, which the orientation follows to `O(|w||alpha| h^2)`.

use serde::{Deserialize, Serialize};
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
/// `step_s`, `[motion_parameters]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChainConfig {
    pub segments: Vec<ChainSegment>,
    /// Length of each transition (s).
    pub blend_s: f64,
    /// Integration step (s).
    pub step_s: f64,
    /// Parameters of every segment's primitive.
    pub motion_parameters: MotionConfig,
}

impl Default for ChainConfig {
    /// The issue's chain: random, one-axis rotation, circular planar, straight line, constant rate
    /// with acceleration, random again; 10 s each, 0.5 s transitions, 1 ms steps.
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
    /// A segment's primitive cannot be built.
    Motion(MotionConfigError),
}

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
            Self::Motion(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ChainError {}

/// A segment's law on the time axis.
struct Piece {
    motion: Motion,
    start: f64,
    end: f64,
    primitive: AnalyticTrajectory,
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
        let k = self.pieces[i]
            .primitive
            .kinematics(t - self.pieces[i].start);
        (k.w_i, k.alpha_i)
    }

    fn piece_accel(&self, i: usize, t: f64, r_gi: &Rot3, v: &Vec3) -> Vec3 {
        let piece = &self.pieces[i];
        let k = piece.primitive.kinematics(t - piece.start);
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
    laws: Laws,
    nodes: Vec<Node>,
    step: f64,
    end: f64,
}

impl ChainedTrajectory {
    /// Builds and integrates the chain of `config`.
    pub fn new(config: &ChainConfig) -> Result<Self, ChainError> {
        let positive = |field: String, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ChainError::NotPositive { field, value })
            }
        };
        if config.segments.is_empty() {
            return Err(ChainError::Empty);
        }
        positive("blend_s".into(), config.blend_s)?;
        positive("step_s".into(), config.step_s)?;
        let mut pieces = Vec::new();
        let mut start = 0.0;
        for (i, segment) in config.segments.iter().enumerate() {
            positive(format!("segments[{i}].duration"), segment.duration)?;
            let primitive =
                build_motion(segment.motion, &config.motion_parameters, segment.duration)
                    .map_err(ChainError::Motion)?;
            let end = start + segment.duration;
            pieces.push(Piece {
                motion: segment.motion,
                start,
                end,
                primitive,
            });
            start = end + config.blend_s;
        }
        let end = pieces.last().map_or(0.0, |p| p.end);
        let first = pieces[0].primitive.kinematics(0.0);
        let laws = Laws {
            dv: vec![Vec3::zeros(); pieces.len() - 1],
            pieces,
            blend: config.blend_s,
        };
        let mut chain = Self {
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
            let target = self.laws.pieces[i + 1].primitive.kinematics(0.0).v_gi;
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

    fn chain() -> ChainedTrajectory {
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
        ChainedTrajectory::new(&config).expect("the chain builds")
    }

    #[test]
    fn derivatives_and_state_are_continuous_across_every_seam() {
        let chain = chain();
        let segments = chain.segments();
        for pair in segments.windows(2) {
            let (seam_a, seam_b) = (pair[0].2, pair[1].1);
            for t in [seam_a, 0.5 * (seam_a + seam_b), seam_b] {
                // Inside grid cells: across a node `a_G` has a kink (linear per cell), which central
                // differences astride it would see as an error of `h_fd * jump(jerk) / 4`.
                // The orientation follows `w_I` to second order per cell: 1e-4 relative.
                for dt in [-1.37e-3, 0.37e-3, 1.37e-3] {
                    assert_derivatives(&chain, t + dt, 1e-5, 1e-4, "chain");
                }
                // 2 us apart the state moves by at most its rate (a <= 4 m/s^2, jerk <= 25 m/s^3) times 2 us.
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

    #[test]
    fn labels_and_segments_follow_their_primitives() {
        let chain = chain();
        let config = MotionConfig::default();
        for (motion, start, end) in chain.segments() {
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
                        assert!((k.w_i - Vec3::y() * config.angular_rate).norm() < 1e-12);
                    }
                    Motion::ConstantRateAccel => {
                        assert!((k.a_gi - Vec3::from(config.acceleration)).norm() < 1e-9);
                    }
                    Motion::OneAxisRotation => assert!(k.w_i.cross(&Vec3::y()).norm() < 1e-12),
                    _ => {}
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
        assert!(toml::from_str::<ChainConfig>("blend = 1.0").is_err());
    }
}
