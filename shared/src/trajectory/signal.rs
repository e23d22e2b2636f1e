//! Closed-form time profiles (scalar angles, vector positions) with their first two derivatives.

use std::f64::consts::TAU;
use std::ops::{Add, Mul};

/// A quantity and its first two time derivatives at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Jet<T> {
    pub value: T,
    pub rate: T,
    pub accel: T,
}

/// One sinusoid `amplitude * sin(frequency * t + phase)`; `frequency` in rad/s.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wave<T> {
    pub amplitude: T,
    pub frequency: f64,
    pub phase: f64,
}

/// A quadratic plus sinusoids: `x(t) = x0 + x1 t + x2 t^2 / 2 + sum_k a_k sin(w_k t + phi_k)`.
///
/// `T` is `f64` for angles and `Vec3` for positions; defined (and smooth) for every `t`.
#[derive(Clone, Debug)]
pub(crate) struct Signal<T> {
    pub offset: T,
    pub rate: T,
    pub accel: T,
    pub waves: Vec<Wave<T>>,
}

impl<T: Copy + Default + Add<Output = T> + Mul<f64, Output = T>> Signal<T> {
    /// The polynomial `x0 + x1 t + x2 t^2 / 2`.
    pub fn quadratic(x0: T, x1: T, x2: T) -> Self {
        Self {
            offset: x0,
            rate: x1,
            accel: x2,
            waves: Vec::new(),
        }
    }

    /// Sinusoids about an offset chosen so that `x(0) = start`.
    pub fn starting_at(start: T, waves: Vec<Wave<T>>) -> Self {
        let offset = waves
            .iter()
            .fold(start, |acc, w| acc + w.amplitude * (-w.phase.sin()));
        Self {
            offset,
            rate: T::default(),
            accel: T::default(),
            waves,
        }
    }

    /// `x(t)`, `x'(t) = x1 + x2 t + sum a_k w_k cos(.)`, `x''(t) = x2 - sum a_k w_k^2 sin(.)`.
    pub fn eval(&self, t: f64) -> Jet<T> {
        let mut jet = Jet {
            value: self.offset + self.rate * t + self.accel * (0.5 * t * t),
            rate: self.rate + self.accel * t,
            accel: self.accel,
        };
        for w in &self.waves {
            let (s, c) = (w.frequency * t + w.phase).sin_cos();
            jet.value = jet.value + w.amplitude * s;
            jet.rate = jet.rate + w.amplitude * (w.frequency * c);
            jet.accel = jet.accel + w.amplitude * (-w.frequency * w.frequency * s);
        }
        jet
    }
}

/// Out-and-back swings ("nods") of an angle, in every other time slot of length `period`.
///
/// In an active slot (`floor(t / period)` has the parity `parity`), with `x = 2 pi s / period` and
/// `s` the time into the slot, `theta = swing/2 * ((1 - cos x) - (1 - cos 2x) / 4)`: it rises from 0 to
/// `swing` at mid-slot and returns to 0. Angle, rate, acceleration and jerk all vanish at both slot
/// ends, so the profile (zero in inactive slots) is three times continuously differentiable, and two
/// such profiles of opposite parity are never non-zero together.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Nods {
    pub swing: f64,
    pub period: f64,
    pub parity: u8,
}

impl Nods {
    pub fn eval(&self, t: f64) -> Jet<f64> {
        let slot = (t / self.period).floor();
        if (slot.rem_euclid(2.0) as u8) != self.parity % 2 {
            return Jet {
                value: 0.0,
                rate: 0.0,
                accel: 0.0,
            };
        }
        let omega = TAU / self.period;
        let x = omega * (t - slot * self.period);
        let (s1, c1) = x.sin_cos();
        let (s2, c2) = (2.0 * x).sin_cos();
        let half = 0.5 * self.swing;
        Jet {
            value: half * ((1.0 - c1) - 0.25 * (1.0 - c2)),
            rate: half * omega * (s1 - 0.5 * s2),
            accel: half * omega * omega * (c1 - c2),
        }
    }
}

/// The time profile of one joint angle of a rotation chain.
#[derive(Clone, Debug)]
pub(crate) enum AngleProfile {
    Smooth(Signal<f64>),
    Nods(Nods),
}

impl AngleProfile {
    pub fn eval(&self, t: f64) -> Jet<f64> {
        match self {
            Self::Smooth(signal) => signal.eval(t),
            Self::Nods(nods) => nods.eval(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    fn check_derivatives(f: impl Fn(f64) -> Jet<f64>, t: f64) {
        let h = 1e-5;
        let (m, c, p) = (f(t - h), f(t), f(t + h));
        let rate = (p.value - m.value) / (2.0 * h);
        let accel = (p.rate - m.rate) / (2.0 * h);
        assert!(
            (rate - c.rate).abs() <= 1e-7 * c.rate.abs().max(1.0),
            "rate at {t}"
        );
        assert!(
            (accel - c.accel).abs() <= 1e-7 * c.accel.abs().max(1.0),
            "accel at {t}"
        );
    }

    #[test]
    fn signal_derivatives_match_differences() {
        let signal = Signal {
            offset: Vec3::new(1.0, 2.0, 3.0),
            rate: Vec3::new(0.5, -0.2, 0.0),
            accel: Vec3::new(0.0, 0.1, -0.3),
            waves: vec![Wave {
                amplitude: Vec3::new(0.3, -0.7, 0.2),
                frequency: 1.3,
                phase: 0.4,
            }],
        };
        for &t in &[-2.0, 0.0, 0.7, 5.3] {
            for axis in 0..3 {
                check_derivatives(
                    |s| {
                        let j = signal.eval(s);
                        Jet {
                            value: j.value[axis],
                            rate: j.rate[axis],
                            accel: j.accel[axis],
                        }
                    },
                    t,
                );
            }
        }
    }

    #[test]
    fn nods_are_smooth_peak_at_swing_and_alternate() {
        let a = Nods {
            swing: 0.6,
            period: 2.0,
            parity: 0,
        };
        let b = Nods {
            swing: 0.6,
            period: 2.0,
            parity: 1,
        };
        for i in 0..200 {
            let t = -3.0 + 0.0371 * f64::from(i);
            check_derivatives(|s| a.eval(s), t);
            assert!(
                a.eval(t).value == 0.0 || b.eval(t).value == 0.0,
                "overlap at {t}"
            );
        }
        assert!((a.eval(1.0).value - 0.6).abs() < 1e-15);
        assert!((b.eval(3.0).value - 0.6).abs() < 1e-15);
        // Continuity at a slot boundary, from both sides (the rate is zero there too).
        let eps = 1e-7;
        assert!(a.eval(2.0 - eps).value.abs() < 1e-12 && a.eval(2.0 - eps).rate.abs() < 1e-9);
        assert_eq!(a.eval(2.0 + eps).value, 0.0);
    }
}
