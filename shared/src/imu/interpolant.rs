//! The kernel's model of the readings between two consecutive samples: polynomials in time.
//!
//! Over the sample interval `[start.t, end.t]` the readings are the polynomial through its nodes: the
//! interval's two samples and, when the slice has one, the sample before them (a quadratic, causal:
//! the filter has that sample), else only the two samples (linear: the first interval of a slice,
//! and a gap, where `samples.rs` leaves the sample before out).
//! Every piece of the interval, and every reading inside it ([`interpolate`](super::interpolate)),
//! evaluates this one polynomial, so cutting an interval anywhere does not change the model.

use super::ImuSample;
use crate::geometry::Vec3;

/// The nodes of one sample interval: 3 (previous, start, end) or 2 (start, end), in time order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Interpolant {
    nodes: [ImuSample; 3],
    count: usize,
}

/// Per node `j`, the Taylor coefficients of the Lagrange basis polynomial `L_j` about a time `t`:
/// `L_j(t + u) = c[j][0] + c[j][1] u + c[j][2] u^2`. A reading's polynomial is `sum_j L_j x_j`.
pub(crate) type Basis = [[f64; 3]; 3];

impl Interpolant {
    /// The polynomial through `previous` (when given), `start` and `end`; times must increase
    /// strictly (the callers check it).
    pub(crate) fn new(previous: Option<&ImuSample>, start: &ImuSample, end: &ImuSample) -> Self {
        match previous {
            Some(previous) => Self {
                nodes: [*previous, *start, *end],
                count: 3,
            },
            None => Self {
                nodes: [*start, *end, *end],
                count: 2,
            },
        }
    }

    /// The nodes in time order; the last two are the interval's start and end.
    pub(crate) fn nodes(&self) -> &[ImuSample] {
        &self.nodes[..self.count]
    }

    /// The sample opening the interval (the origin of its times).
    pub(crate) fn start(&self) -> &ImuSample {
        &self.nodes[self.count - 2]
    }

    /// The Lagrange basis about `t`, from the product form
    /// `L_j(t + u) = prod_{m != j} (u + t - t_m) / (t_j - t_m)` (times relative to the start; dividing
    /// factor by factor keeps `L_j(t_j) = 1` and `L_m(t_j) = 0` exact).
    pub(crate) fn basis(&self, t: f64) -> Basis {
        let origin = self.start().t;
        let offset = |s: &ImuSample| s.t - origin;
        let tau = t - origin;
        let mut basis = [[0.0; 3]; 3];
        for (j, node) in self.nodes().iter().enumerate() {
            let mut c = [1.0, 0.0, 0.0];
            for (_, other) in self.nodes().iter().enumerate().filter(|(m, _)| *m != j) {
                let (d, den) = (tau - offset(other), offset(node) - offset(other));
                c = [
                    (c[0] * d) / den,
                    (c[1] * d + c[0]) / den,
                    (c[2] * d + c[1]) / den,
                ];
            }
            basis[j] = c;
        }
        basis
    }

    /// The readings at `t` (within or, extrapolating, outside the interval).
    pub(crate) fn sample_at(&self, t: f64) -> ImuSample {
        let basis = self.basis(t);
        let (w, a) = self
            .nodes()
            .iter()
            .zip(basis)
            .fold((Vec3::zeros(), Vec3::zeros()), |(w, a), (node, c)| {
                (w + c[0] * node.w, a + c[0] * node.a)
            });
        ImuSample { t, w, a }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Readings that are the quadratic `x(t) = (1, -2, 0.5) + (3, 1, -4) t + (-20, 7, 11) t^2`
    /// (or its linear part).
    fn quadratic(t: f64, with_square: bool) -> ImuSample {
        let square = if with_square { t * t } else { 0.0 };
        let x = Vec3::new(1.0, -2.0, 0.5)
            + Vec3::new(3.0, 1.0, -4.0) * t
            + Vec3::new(-20.0, 7.0, 11.0) * square;
        ImuSample { t, w: x, a: -x }
    }

    #[test]
    fn the_three_node_interpolant_reproduces_quadratics_and_the_two_node_one_lines() {
        let times = [0.10, 0.1031, 0.1052];
        for (previous, with_square) in [(Some(quadratic(times[0], true)), true), (None, false)] {
            let (start, end) = (
                quadratic(times[1], with_square),
                quadratic(times[2], with_square),
            );
            let model = Interpolant::new(previous.as_ref(), &start, &end);
            for t in [0.099, 0.1, 0.102, 0.1049, 0.1052, 0.106] {
                let (got, want) = (model.sample_at(t), quadratic(t, with_square));
                assert!((got.w - want.w).norm() < 1e-13, "{t}: {:?}", got.w - want.w);
                assert!((got.a - want.a).norm() < 1e-13);
            }
            assert_eq!(model.sample_at(start.t), start);
            assert_eq!(model.sample_at(end.t), end);
        }
    }

    #[test]
    fn the_basis_expansion_is_the_taylor_series_of_the_basis_polynomials() {
        let nodes = [0.0, 0.003, 0.0052].map(|t| quadratic(t, true));
        let model = Interpolant::new(Some(&nodes[0]), &nodes[1], &nodes[2]);
        let (t, u) = (0.0041, 7e-4);
        let (about_t, at) = (model.basis(t), model.basis(t + u));
        for j in 0..3 {
            let series = about_t[j][0] + about_t[j][1] * u + about_t[j][2] * u * u;
            assert!((series - at[j][0]).abs() < 1e-14, "node {j}");
        }
        // A partition of unity with derivatives summing to zero.
        let sums = (0..3).map(|k| (0..3).map(|j| about_t[j][k]).sum::<f64>());
        for (k, sum) in sums.enumerate() {
            let expected = if k == 0 { 1.0 } else { 0.0 };
            assert!((sum - expected).abs() < 1e-9, "order {k}: {sum}");
        }
    }
}
