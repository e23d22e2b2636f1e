//! The marginalization prior: a quadratic in the errors of some window states about fixed
//! linearization points.
//!
//! With `delta` the stacked errors `x [-] x_lin` of its blocks (rotation `rotation_error`, the rest
//! differences), the prior's cost is `delta^T g + delta^T H delta / 2`. Each block keeps the
//! linearization point it had when it first entered the prior (first-estimate linearization): later
//! marginalizations fold new information in at the same points, so the prior's Jacobian never moves.
//!
//! The quadratic is kept in the form of a linearized residual, `|r + J delta|^2 / 2`: marginalization
//! hands over a symmetric `H` and `g` whose round-off (and whose information along unobservable
//! directions, which should be zero) can make `H` slightly indefinite, with `g` pulling along a
//! direction of no curvature, and the solver would run off along it. So `H` is cut to its
//! eigenvalues above the eigensolver's round-off, [`kept_eigenvalue`], and `g` projected onto their span
//! (`H = V S V^T`, `J = S^1/2 V^T`, `r = S^-1/2 V^T g`, as VINS-Mono does): the prior's cost is never
//! negative and never unbounded.
//!
//! In the solver's coordinates (a correction `eps` of the current estimate, [`ImuState::perturbed`])
//! `delta = delta_0 + D eps` to first order, `D = diag(Jr^-1(delta_theta), I)` per block (rotation
//! first in both block kinds): from `Exp(-delta) R_lin = Exp(-eps) Exp(-delta_0) R_lin` and
//! `Log(Exp(a) Exp(b)) = b + Jl^-1(b) a`, `Jl^-1(-v) = Jr^-1(v)`. So the prior adds `D^T H D` to the
//! Hessian and `D^T (H delta_0 + g)` to the gradient.

use crate::config::StateSigma;
use crate::linear::symmetric_eigen;
use crate::window::{Window, CALIBRATION_DIM, KEYFRAME_DIM, TD};
use nalgebra::{DMatrix, DVector};
use vicalib_shared::dataset::CalibrationPrior;
use vicalib_shared::geometry::{right_jacobian, right_jacobian_inv, rotation_error, Mat3, Vec3};
use vicalib_shared::state::{index, Calibration, ImuState};

/// A block of the prior and its linearization point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum PriorBlock {
    Keyframe { id: u64, lin: ImuState },
    Calibration { lin: Calibration },
}

impl PriorBlock {
    /// Offset of this block in the window's error state; `None` for a keyframe not in the window.
    pub(crate) fn window_offset(&self, window: &Window) -> Option<usize> {
        match self {
            Self::Keyframe { id, .. } => window.position(*id).map(|i| KEYFRAME_DIM * i),
            Self::Calibration { .. } => Some(window.calibration_offset()),
        }
    }

    /// Dimension of the block's error state.
    fn dim(&self) -> usize {
        match self {
            Self::Keyframe { .. } => KEYFRAME_DIM,
            Self::Calibration { .. } => CALIBRATION_DIM,
        }
    }

    /// `x [-] x_lin` for the current estimate in `window` (rotation first).
    pub(crate) fn difference(&self, window: &Window) -> Option<DVector<f64>> {
        match self {
            Self::Keyframe { id, lin } => {
                let x = &window.keyframes[window.position(*id)?].state;
                let mut d = DVector::zeros(KEYFRAME_DIM);
                let blocks = [
                    (index::THETA, rotation_error(&x.r_ig, &lin.r_ig)),
                    (index::BG, x.b_g - lin.b_g),
                    (index::V, x.v_gi - lin.v_gi),
                    (index::BA, x.b_a - lin.b_a),
                    (index::P, x.p_gi - lin.p_gi),
                ];
                for (o, v) in blocks {
                    d.fixed_rows_mut::<3>(o).copy_from(&v);
                }
                Some(d)
            }
            Self::Calibration { lin } => {
                let c = &window.calibration;
                let mut d = DVector::zeros(CALIBRATION_DIM);
                d.fixed_rows_mut::<3>(0)
                    .copy_from(&rotation_error(&c.r_ci, &lin.r_ci));
                d.fixed_rows_mut::<3>(3).copy_from(&(c.p_ci - lin.p_ci));
                d[6] = c.t_d - lin.t_d;
                Some(d)
            }
        }
    }
}

/// Eigenvalues of the prior's Hessian at or below this are dropped (module docs): the typical
/// round-off of a symmetric eigensolver, `sqrt(n) eps` times the largest eigenvalue (measured: the
/// indefinite round-off eigenvalues of a 157-dimensional prior are -4.6e-10 next to 5.6e7, 1e-17 of
/// it). Anything above is information: a cut at 1e-12 of the largest dropped eigenvalues 1e3 above
/// round-off (weak velocity and gyro bias directions, 1.5e-6..2e-5) with their gradient, and the
/// marginalized window's Gauss-Newton step differed from the whole window's by 7e-3 (relative),
/// against 1e-8 with this cut (`marginalization` tests).
fn kept_eigenvalue(n: usize, largest: f64) -> f64 {
    (n as f64).sqrt() * f64::EPSILON * largest
}

/// The rotation part of a block difference.
fn rotation_of(delta: &DVector<f64>) -> Vec3 {
    Vec3::new(delta[0], delta[1], delta[2])
}

/// `M <- B^T M B` for `B` the identity except the 3x3 block `r` at rows/columns `o..o+3`.
pub(crate) fn congruence_3x3(m: &mut DMatrix<f64>, o: usize, r: &Mat3) {
    let rows = r.transpose() * m.fixed_rows::<3>(o);
    m.fixed_rows_mut::<3>(o).copy_from(&rows);
    let cols = m.fixed_columns::<3>(o) * r;
    m.fixed_columns_mut::<3>(o).copy_from(&cols);
}

/// The information `diag(1 / sigma^2)` of the calibration prior `[theta_c, p_CI, t_d]`.
pub(crate) fn calibration_information(calibration: &CalibrationPrior) -> DVector<f64> {
    let mut information = DVector::zeros(CALIBRATION_DIM);
    information
        .fixed_rows_mut::<3>(0)
        .fill(calibration.sigma_theta.powi(-2));
    information
        .fixed_rows_mut::<3>(3)
        .fill(calibration.sigma_p.powi(-2));
    information[TD] = calibration.sigma_t_d.powi(-2);
    information
}

/// The prior: its blocks (in order), Hessian `h = J^T J`, gradient `g = J^T r` and cost
/// `r^T r / 2` at the linearization points.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Prior {
    pub blocks: Vec<PriorBlock>,
    pub h: DMatrix<f64>,
    pub g: DVector<f64>,
    pub c: f64,
}

/// The prior evaluated at the current estimates.
pub(crate) struct PriorTerms {
    /// Per block: its offset in the window and in the prior.
    pub offsets: Vec<(usize, usize, usize)>,
    pub cost: f64,
    /// Per block: its offset in the prior and the rotation block `Jr^-1(delta_theta)` of `D`
    /// (empty without Jacobians).
    rotations: Vec<(usize, Mat3)>,
    /// `D^T (H delta_0 + g)` in prior order.
    pub gradient: DVector<f64>,
}

impl Prior {
    /// The prior of a run's start: the first keyframe `id` at `state` with 1-sigma `sigma`, the
    /// calibration at its initial guess with its sigmas. `g = 0`: the prior is centred there.
    pub(crate) fn initial(
        id: u64,
        state: &ImuState,
        sigma: &StateSigma,
        calibration: &CalibrationPrior,
    ) -> Self {
        let mut diagonal = DVector::zeros(KEYFRAME_DIM + CALIBRATION_DIM);
        let sigmas = [
            (index::THETA, sigma.theta),
            (index::BG, sigma.b_g),
            (index::V, sigma.v),
            (index::BA, sigma.b_a),
            (index::P, sigma.p),
        ];
        for (o, s) in sigmas {
            diagonal.fixed_rows_mut::<3>(o).fill(1.0 / (s * s));
        }
        diagonal
            .rows_mut(KEYFRAME_DIM, CALIBRATION_DIM)
            .copy_from(&calibration_information(calibration));
        Self {
            blocks: vec![
                PriorBlock::Keyframe { id, lin: *state },
                PriorBlock::Calibration {
                    lin: calibration.guess,
                },
            ],
            h: DMatrix::from_diagonal(&diagonal),
            g: DVector::zeros(KEYFRAME_DIM + CALIBRATION_DIM),
            c: 0.0,
        }
    }

    /// Removes the run's initial calibration prior ([`Prior::initial`]: `calibration`'s guess and
    /// sigmas) from this prior, however many marginalizations it went through.
    ///
    /// That term is `e^T L0 e / 2` with `e = c [-] guess`, `L0 = diag(1 / sigma^2)`, on the
    /// calibration block only. Marginalization eliminates other states by the Schur complement
    /// `H_rr - H_rm H_mm^-1 H_mr`, `b_r - H_rm H_mm^-1 b_m`, in which a term on kept states only is
    /// part of `H_rr` and `b_r` and nothing else: it passes through unchanged. The change of
    /// coordinates around it ([`Prior::evaluate`] then [`Prior::from_quadratic`], `D` then
    /// `E = D^-1`) is exact for the prior's own quadratic, and the eigenvalue cut
    /// ([`residual_form`]) is the identity up to round-off on a positive semi-definite `H`. So the
    /// prior is the one built without the term plus the term written in the prior's coordinates
    /// `delta = c [-] lin`. From `R = Exp(-delta) R_lin` and `Log(Exp(a) Exp(b)) = b + Jl^-1(b) a`,
    /// `Jl^-1(-v) = Jr^-1(v)` (the module's convention),
    ///
    /// ```text
    ///     e = e0 + A delta,   e0 = lin [-] guess,   A = diag(Jr^-1(e0_theta), I_4)
    /// ```
    ///
    /// (exact for the translation and `t_d`, first order for the rotation), which adds
    /// `A^T L0 A` to the calibration block of `h`, `A^T L0 e0` to its `g` and `e0^T L0 e0 / 2` to
    /// the cost: this subtracts the first two. The calibration block keeps the linearization point
    /// it entered with, the guess itself, so `e0 = 0`, `A = I` and the removal is exact. The result
    /// is cut again ([`residual_form`]), so round-off cannot leave it indefinite; that also gives
    /// `c` anew, the cost of the residual form (`g^T H^+ g / 2`, with the term's cost gone).
    pub(crate) fn remove_initial_calibration(&mut self, calibration: &CalibrationPrior) {
        let mut o = 0;
        for block in &self.blocks {
            if let PriorBlock::Calibration { lin } = block {
                let mut e0 = DVector::zeros(CALIBRATION_DIM);
                e0.fixed_rows_mut::<3>(0)
                    .copy_from(&rotation_error(&lin.r_ci, &calibration.guess.r_ci));
                e0.fixed_rows_mut::<3>(3)
                    .copy_from(&(lin.p_ci - calibration.guess.p_ci));
                e0[TD] = lin.t_d - calibration.guess.t_d;
                let mut a = DMatrix::identity(CALIBRATION_DIM, CALIBRATION_DIM);
                a.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&right_jacobian_inv(&rotation_of(&e0)));
                let l0 = DMatrix::from_diagonal(&calibration_information(calibration));
                let mut h = self.h.view_mut((o, o), (CALIBRATION_DIM, CALIBRATION_DIM));
                h -= a.transpose() * &l0 * &a;
                let mut g = self.g.rows_mut(o, CALIBRATION_DIM);
                g -= a.transpose() * l0 * e0;
            }
            o += block.dim();
        }
        (self.h, self.g, self.c) = residual_form(&self.h, &self.g);
    }

    /// Restarts the prior's calibration: the prior becomes its marginal on the other blocks plus an
    /// independent calibration prior of information `diag(information)` centred at `at`, which
    /// becomes the calibration block's linearization point.
    ///
    /// With the prior's quadratic `delta^T g + delta^T H delta / 2` split into the calibration `c`
    /// and the rest `r`, minimizing it over `delta_c` leaves the Schur complement
    /// `H_rr - H_rc H_cc^+ H_cr`, `g_r - H_rc H_cc^+ g_c` (the pseudo-inverse: `H` is positive
    /// semi-definite, so `H_cr` and `g_c` lie in the range of `H_cc` and this is the exact
    /// minimum; for a definite `H` it is the inverse of the covariance marginal on `r`). So the
    /// keyframes keep what the marginalized data said about them, the calibration unknown, and
    /// nothing of what those data said about the calibration remains, in particular no Jacobian
    /// evaluated at a calibration the data since rejected. The calibration's new term
    /// `e^T diag(information) e / 2`, `e = c [-] at`, is `h_cc = diag(information)`, `g_c = 0` about
    /// `lin = at`, with no cross terms. No-op without a calibration block.
    pub(crate) fn restart_calibration(&mut self, at: Calibration, information: &DVector<f64>) {
        let mut o = 0;
        let mut found = None;
        for (k, block) in self.blocks.iter().enumerate() {
            if matches!(block, PriorBlock::Calibration { .. }) {
                found = Some((k, o));
            }
            o += block.dim();
        }
        let Some((k, o)) = found else {
            return;
        };
        let n = self.g.len();
        let calibration = o..o + CALIBRATION_DIM;
        let rest: Vec<usize> = (0..n).filter(|i| !calibration.contains(i)).collect();
        let h_cc = self
            .h
            .view((o, o), (CALIBRATION_DIM, CALIBRATION_DIM))
            .into_owned();
        let h_rc = DMatrix::from_fn(rest.len(), CALIBRATION_DIM, |i, j| self.h[(rest[i], o + j)]);
        let gain = &h_rc * pseudo_inverse(&h_cc);
        let through_h = &gain * h_rc.transpose();
        let through_g = &gain * self.g.rows(o, CALIBRATION_DIM);
        let mut h = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        for (i, &ri) in rest.iter().enumerate() {
            g[ri] = self.g[ri] - through_g[i];
            for (j, &rj) in rest.iter().enumerate() {
                h[(ri, rj)] = self.h[(ri, rj)] - through_h[(i, j)];
            }
        }
        h.view_mut((o, o), (CALIBRATION_DIM, CALIBRATION_DIM))
            .set_diagonal(information);
        self.blocks[k] = PriorBlock::Calibration { lin: at };
        (self.h, self.g, self.c) = residual_form(&h, &g);
    }

    /// The prior's cost at the current estimates, and (with `jacobians`) its Hessian and gradient in
    /// the solver's coordinates. Blocks whose keyframe left the window cannot occur: marginalization
    /// removes them.
    pub(crate) fn evaluate(&self, window: &Window, jacobians: bool) -> PriorTerms {
        let mut delta = DVector::zeros(self.g.len());
        let mut offsets = Vec::with_capacity(self.blocks.len());
        let mut rotations = Vec::with_capacity(self.blocks.len());
        let mut o = 0;
        for block in &self.blocks {
            let d = block
                .difference(window)
                .expect("prior blocks are window states");
            let w = block
                .window_offset(window)
                .expect("prior blocks are window states");
            delta.rows_mut(o, d.len()).copy_from(&d);
            rotations.push((o, right_jacobian_inv(&rotation_of(&d))));
            offsets.push((w, o, d.len()));
            o += d.len();
        }
        let h_delta = &self.h * &delta;
        let cost = self.c + delta.dot(&self.g) + 0.5 * delta.dot(&h_delta);
        let mut gradient = DVector::zeros(0);
        if jacobians {
            gradient = h_delta + &self.g;
            for (o, r) in &rotations {
                let rows = r.transpose() * gradient.fixed_rows::<3>(*o);
                gradient.fixed_rows_mut::<3>(*o).copy_from(&rows);
            }
        } else {
            rotations.clear();
        }
        PriorTerms {
            offsets,
            cost,
            rotations,
            gradient,
        }
    }

    /// Writes `D^T H D` (the rotations of `terms`) into `h` at the blocks' window offsets, without a
    /// copy of `H`: its blocks are added, then [`congruence_3x3`] sweeps the window's rows and
    /// columns of each rotation. So `h` must be zero on the prior's rows and columns (the other
    /// terms are added after this one), which makes the sweep act on `H` alone.
    pub(crate) fn add_hessian_to_zeros(&self, terms: &PriorTerms, h: &mut DMatrix<f64>) {
        for &(wi, pi, di) in &terms.offsets {
            for &(wj, pj, dj) in &terms.offsets {
                let mut target = h.view_mut((wi, wj), (di, dj));
                target += self.h.view((pi, pj), (di, dj));
            }
        }
        for (&(w, ..), (_, r)) in terms.offsets.iter().zip(&terms.rotations) {
            congruence_3x3(h, w, r);
        }
    }

    /// A prior from a quadratic `eps^T g + eps^T H eps / 2` in the solver's coordinates at the current
    /// estimates of `blocks` (whose `lin` fields are the linearization points to keep): with
    /// `eps = E (delta - delta_0)`, `E = D^-1 = diag(Jr(delta_theta), I)`, it is
    /// `H' = E^T H E`, `g' = E^T (g - H E delta_0)` (plus a constant).
    pub(crate) fn from_quadratic(
        blocks: Vec<PriorBlock>,
        window: &Window,
        mut h: DMatrix<f64>,
        g: DVector<f64>,
    ) -> Self {
        let mut e_delta = DVector::zeros(g.len());
        let mut rotations = Vec::with_capacity(blocks.len());
        let mut o = 0;
        for block in &blocks {
            let d = block
                .difference(window)
                .expect("prior blocks are window states");
            let e = right_jacobian(&rotation_of(&d));
            let mut ed = d.clone();
            ed.fixed_rows_mut::<3>(0).copy_from(&(e * rotation_of(&d)));
            e_delta.rows_mut(o, d.len()).copy_from(&ed);
            rotations.push((o, e));
            o += d.len();
        }
        let mut g = g - &h * e_delta;
        for (o, e) in &rotations {
            congruence_3x3(&mut h, *o, e);
            let rows = e.transpose() * g.fixed_rows::<3>(*o);
            g.fixed_rows_mut::<3>(*o).copy_from(&rows);
        }
        let (h, g, c) = residual_form(&h, &g);
        Self { blocks, h, g, c }
    }
}

/// The pseudo-inverse of the symmetric positive semi-definite `h`: its eigenvalues above
/// [`kept_eigenvalue`] inverted, the others (round-off, or directions without information) zero.
fn pseudo_inverse(h: &DMatrix<f64>) -> DMatrix<f64> {
    let n = h.nrows();
    let symmetric = 0.5 * (h + h.transpose());
    let Some((values, vectors)) = symmetric_eigen(&symmetric) else {
        return DMatrix::zeros(n, n);
    };
    let largest = values.iter().copied().fold(0.0, f64::max);
    let inverted = DVector::from_fn(n, |i, _| {
        if values[i] > kept_eigenvalue(n, largest) {
            1.0 / values[i]
        } else {
            0.0
        }
    });
    &vectors * DMatrix::from_diagonal(&inverted) * vectors.transpose()
}

/// The quadratic `g^T d + d^T H d / 2` as `|r + J d|^2 / 2`: `H` cut to its significant eigenvalues,
/// `g` projected onto their span (module docs). Returns `(J^T J, J^T r, r^T r / 2)`.
fn residual_form(h: &DMatrix<f64>, g: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>, f64) {
    let n = h.nrows();
    let symmetric = 0.5 * (h + h.transpose());
    let Some((values, vectors)) = symmetric_eigen(&symmetric) else {
        return (DMatrix::zeros(n, n), DVector::zeros(n), 0.0);
    };
    let largest = values.iter().copied().fold(0.0, f64::max);
    let kept: Vec<usize> = (0..n)
        .filter(|&i| values[i] > kept_eigenvalue(n, largest))
        .collect();
    let v = DMatrix::from_fn(n, kept.len(), |i, k| vectors[(i, kept[k])]);
    let s = DVector::from_fn(kept.len(), |k, _| values[kept[k]]);
    let vg = v.transpose() * g;
    let c = 0.5 * vg.iter().zip(s.iter()).map(|(a, s)| a * a / s).sum::<f64>();
    let h = &v * DMatrix::from_diagonal(&s) * v.transpose();
    (h, &v * vg, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::{exp_so3, Rot3};

    /// The restarted prior against the covariance marginal computed directly: on the keyframes
    /// the inverse of `(H^-1)_rr` with the minimum `(-H^-1 g)_r`, the calibration decoupled with
    /// the restart information centred at the new point (`g_c = 0`).
    #[test]
    fn the_restarted_prior_is_the_marginal_on_the_keyframes_and_a_new_calibration_prior() {
        let n = KEYFRAME_DIM * 2 + CALIBRATION_DIM;
        // The calibration between the two keyframes: the block's position is looked up.
        let o = KEYFRAME_DIM;
        let a = DMatrix::from_fn(n, n, |i, j| (((i * 7 + j * 13) % 17) as f64 - 8.0) * 0.3);
        let h = &a * a.transpose() + DMatrix::identity(n, n);
        let g = DVector::from_fn(n, |i, _| ((i * 5) % 9) as f64 - 4.0);
        let state = ImuState::at_rest(Rot3::identity(), Vec3::zeros());
        let old = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let (h, g, c) = residual_form(&h, &g);
        let mut prior = Prior {
            blocks: vec![
                PriorBlock::Keyframe { id: 0, lin: state },
                PriorBlock::Calibration { lin: old },
                PriorBlock::Keyframe { id: 1, lin: state },
            ],
            h: h.clone(),
            g: g.clone(),
            c,
        };
        let at = Calibration {
            r_ci: exp_so3(&Vec3::new(0.1, -0.2, 0.3)),
            p_ci: Vec3::new(0.1, 0.0, -0.1),
            t_d: 0.03,
        };
        let information = DVector::from_fn(CALIBRATION_DIM, |i, _| 1.0 + i as f64);
        prior.restart_calibration(at, &information);

        let rest: Vec<usize> = (0..n)
            .filter(|i| !(o..o + CALIBRATION_DIM).contains(i))
            .collect();
        let covariance = h.clone().cholesky().unwrap().inverse();
        let marginal = DMatrix::from_fn(rest.len(), rest.len(), |i, j| {
            covariance[(rest[i], rest[j])]
        });
        let expected_h = marginal.clone().cholesky().unwrap().inverse();
        let minimum = -(&covariance * &g);
        let got_h = DMatrix::from_fn(rest.len(), rest.len(), |i, j| prior.h[(rest[i], rest[j])]);
        let got_g = DVector::from_fn(rest.len(), |i, _| prior.g[rest[i]]);
        let got_minimum = -(got_h.clone().cholesky().unwrap().inverse() * got_g);
        let expected_minimum = DVector::from_fn(rest.len(), |i, _| minimum[rest[i]]);
        let e_h = (&got_h - &expected_h).norm() / expected_h.norm();
        let e_min = (&got_minimum - &expected_minimum).norm() / expected_minimum.norm();
        assert!(e_h < 1e-9, "marginal information: relative error {e_h:e}");
        assert!(e_min < 1e-9, "marginal minimum: relative error {e_min:e}");
        // The calibration: decoupled, the restart information, centred at `at`.
        let scale = h.norm();
        for (i, &r) in rest.iter().enumerate() {
            for k in 0..CALIBRATION_DIM {
                assert!(
                    prior.h[(r, o + k)].abs() < 1e-9 * scale,
                    "cross term {i} {k}"
                );
            }
        }
        let block = prior.h.view((o, o), (CALIBRATION_DIM, CALIBRATION_DIM));
        let e_c = (block - DMatrix::from_diagonal(&information)).norm();
        assert!(e_c < 1e-9 * scale, "calibration block: {e_c:e}");
        assert!(prior.g.rows(o, CALIBRATION_DIM).norm() < 1e-9 * g.norm());
        assert_eq!(prior.blocks[1], PriorBlock::Calibration { lin: at });
        // The marginal is not the old keyframe block: the calibration coupling was eliminated.
        let old_h = DMatrix::from_fn(rest.len(), rest.len(), |i, j| h[(rest[i], rest[j])]);
        assert!((&old_h - &expected_h).norm() > 1e-3 * expected_h.norm());
    }
}
