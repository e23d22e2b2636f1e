//! Marginalization of the oldest keyframe into the linear prior.
//!
//! The factors of the oldest keyframe (its IMU factor, its global poses, the prior) and of the
//! features anchored there (every sighting of those segments: they leave with their anchor) are
//! linearized at the current estimates; the features are eliminated as in the solve and the
//! keyframe by the Schur complement `H_rr - H_rm H_mm^-1 H_mr`, `b_r - H_rm H_mm^-1 b_m`. The result
//! becomes the new prior over the blocks it touches, each at its first-estimate linearization point
//! (kept from the old prior, else the current estimate): [`Prior::from_quadratic`].

use crate::linear::Cholesky;
use crate::normal_equations::{linearize, Context, FeatureSet, Scope};
use crate::prior::{Prior, PriorBlock};
use crate::window::{Window, CALIBRATION_DIM, KEYFRAME_DIM};
use crate::SmootherError;
use nalgebra::{DMatrix, DVector};

/// Marginalizes the oldest keyframe of `window` (which must hold at least two).
pub(crate) fn marginalize_oldest(
    context: &Context,
    window: &mut Window,
) -> Result<(), SmootherError> {
    let oldest = window.keyframes[0].id;
    let system = linearize(context, window, Scope::Oldest, FeatureSet::Conditioned)?;
    let (n, m) = (system.h.nrows(), KEYFRAME_DIM);
    let h_mm = system.h.view((0, 0), (m, m)).into_owned();
    let h_rm = system.h.view((m, 0), (n - m, m)).into_owned();
    let chol = Cholesky::regularized(&h_mm).ok_or(SmootherError::Singular)?;
    let mut h_mm_inv_h_mr = h_rm.transpose();
    chol.solve_in_place(&mut h_mm_inv_h_mr);
    let h = system.h.view((m, m), (n - m, n - m)) - &h_rm * &h_mm_inv_h_mr;
    let g = system.b.rows(m, n - m) - h_mm_inv_h_mr.transpose() * system.b.rows(0, m);

    remove_oldest(window, oldest);
    let old = &window.prior;
    let lin_of_keyframe = |id: u64, current| {
        old.blocks
            .iter()
            .find_map(|b| match b {
                PriorBlock::Keyframe { id: k, lin } if *k == id => Some(*lin),
                _ => None,
            })
            .unwrap_or(current)
    };
    let mut blocks = Vec::new();
    let mut indices = Vec::new();
    for (i, k) in window.keyframes.iter().enumerate() {
        let o = KEYFRAME_DIM * i;
        if h.view((o, o), (KEYFRAME_DIM, KEYFRAME_DIM))
            .iter()
            .any(|v| *v != 0.0)
        {
            blocks.push(PriorBlock::Keyframe {
                id: k.id,
                lin: lin_of_keyframe(k.id, k.state),
            });
            indices.extend(o..o + KEYFRAME_DIM);
        }
    }
    let calibration_lin = old
        .blocks
        .iter()
        .find_map(|b| match b {
            PriorBlock::Calibration { lin } => Some(*lin),
            _ => None,
        })
        .unwrap_or(window.calibration);
    blocks.push(PriorBlock::Calibration {
        lin: calibration_lin,
    });
    let o = window.calibration_offset();
    indices.extend(o..o + CALIBRATION_DIM);
    let h = DMatrix::from_fn(indices.len(), indices.len(), |i, j| {
        0.5 * (h[(indices[i], indices[j])] + h[(indices[j], indices[i])])
    });
    let g = DVector::from_fn(indices.len(), |i, _| g[indices[i]]);
    window.prior = Prior::from_quadratic(blocks, window, h, g);
    Ok(())
}

/// Drops keyframe `oldest` and everything tied to it: its IMU factor, global poses and the feature
/// segments anchored there (their tracks start a new segment at the next sighting).
fn remove_oldest(window: &mut Window, oldest: u64) {
    window.keyframes.remove(0);
    if !window.imu_factors.is_empty() {
        window.imu_factors.remove(0);
    }
    window.global_poses.retain(|l| l.keyframe != oldest);
    let leaving: Vec<u64> = window
        .features
        .iter()
        .filter(|(_, f)| f.anchor == oldest)
        .map(|(k, _)| *k)
        .collect();
    for key in leaving {
        if let Some(f) = window.features.remove(&key) {
            if window.tracks.get(&f.track) == Some(&key) {
                window.tracks.remove(&f.track);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! Marginalization against the linear algebra it stands for: at the marginalization point, the
    //! new prior plus the factors that stay must be the Schur complement of the whole window's
    //! linearized system onto the states that stay (Hessian and gradient), so that the
    //! Gauss-Newton step of the marginalized window (the solution of the linear problem) equals the
    //! part of the whole window's step on the states that stay.

    use super::*;
    use crate::normal_equations::NormalEquations;
    use crate::test_data as support;
    use crate::{Smoother, SmootherConfig};

    /// Marginalizations before the checked one: enough for the first estimates of the prior's
    /// blocks to have moved away from the current estimates.
    const MARGINALIZED: usize = 5;

    fn relative_error(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    /// The Gauss-Newton step `-H^-1 b`.
    fn step(system: &NormalEquations) -> DMatrix<f64> {
        let mut dx = DMatrix::from_column_slice(system.b.len(), 1, (-&system.b).as_slice());
        Cholesky::new(&system.h).unwrap().solve_in_place(&mut dx);
        dx
    }

    /// The initial calibration prior removed from a prior that went through `MARGINALIZED`
    /// marginalizations equals the prior marginalized at the same estimates from an initial prior
    /// without it (`Prior::remove_initial_calibration`: the term passes through unchanged).
    #[test]
    fn removing_the_initial_calibration_prior_equals_never_having_had_it() {
        let data = support::simulate(&support::Synthetic {
            duration: 2.5,
            ..support::Synthetic::default()
        });
        let config = SmootherConfig::default();
        let mut smoother = Smoother::new(&data, &config).unwrap();
        let mut without: Option<Prior> = None;
        let mut marginalized = 0;
        for frame in &data.frames {
            if !smoother.add_frame(frame).unwrap() {
                continue;
            }
            let without = without.get_or_insert_with(|| {
                let mut prior = smoother.window.as_ref().unwrap().prior.clone();
                let mut calibration = prior.h.view_mut(
                    (KEYFRAME_DIM, KEYFRAME_DIM),
                    (CALIBRATION_DIM, CALIBRATION_DIM),
                );
                calibration.fill(0.0);
                prior
            });
            smoother.solve().unwrap();
            if smoother.window_len() == config.window {
                let mut other = smoother.window.clone().unwrap();
                other.prior = without.clone();
                marginalize_oldest(&smoother.context(), &mut other).unwrap();
                *without = other.prior;
                smoother.marginalize_if_full().unwrap();
                marginalized += 1;
                if marginalized == MARGINALIZED {
                    break;
                }
            }
        }

        assert_eq!(marginalized, MARGINALIZED);
        let (Some(window), Some(without)) = (&smoother.window, without) else {
            panic!("no window");
        };
        let mut removed = window.prior.clone();
        removed.remove_initial_calibration(&data.sensor.calibration_initial);
        assert_eq!(removed.blocks, without.blocks);
        let e_h = relative_error(&removed.h, &without.h);
        let e_g = (&removed.g - &without.g).norm() / without.g.norm();
        // The term is not negligible: it changes the prior far above the tolerance.
        let change = relative_error(&window.prior.h, &without.h);
        assert!(
            e_h < 1e-9 && change > 1e-6,
            "Hessian: {e_h:e}, the term {change:e}"
        );
        assert!(e_g < 1e-7, "gradient: relative error {e_g:e}");
    }

    #[test]
    fn the_prior_is_the_schur_complement_of_the_window() {
        let data = support::simulate(&support::Synthetic {
            duration: 2.5,
            ..support::Synthetic::default()
        });
        let config = SmootherConfig::default();
        let mut smoother = Smoother::new(&data, &config).unwrap();
        // A solved full window whose prior already holds `MARGINALIZED` keyframes.
        let mut marginalized = 0;
        for frame in &data.frames {
            if !smoother.add_frame(frame).unwrap() {
                continue;
            }
            smoother.solve().unwrap();
            if smoother.window_len() == config.window {
                if marginalized == MARGINALIZED {
                    break;
                }
                smoother.marginalize_if_full().unwrap();
                marginalized += 1;
            }
        }

        assert_eq!(marginalized, MARGINALIZED);
        let context = smoother.context();
        let mut window = smoother.window.clone().unwrap();
        let scope = Scope::Window { prior: true };
        let whole = linearize(&context, &window, scope, FeatureSet::Conditioned).unwrap();
        marginalize_oldest(&context, &mut window).unwrap();
        let after = linearize(&context, &window, scope, FeatureSet::Conditioned).unwrap();

        let (n, m) = (whole.h.nrows(), KEYFRAME_DIM);
        let h_mm = whole.h.view((0, 0), (m, m)).into_owned();
        let h_rm = whole.h.view((m, 0), (n - m, m)).into_owned();
        let h_mm_inv = h_mm.cholesky().unwrap().inverse();
        let schur_h = whole.h.view((m, m), (n - m, n - m)) - &h_rm * &h_mm_inv * h_rm.transpose();
        let schur_b = whole.b.rows(m, n - m) - &h_rm * &h_mm_inv * whole.b.rows(0, m);
        let e_h = relative_error(&after.h, &schur_h);
        let e_b = (&after.b - &schur_b).norm() / schur_b.norm();
        let whole_step = step(&whole).rows(m, n - m).into_owned();
        let e_step = relative_error(&step(&after), &whole_step);
        assert!(e_h < 1e-9, "Hessian: relative error {e_h:e}");
        assert!(e_b < 1e-7, "gradient: relative error {e_b:e}");
        assert!(e_step < 1e-6, "step: relative error {e_step:e}");
    }
}
