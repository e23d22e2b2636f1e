//! Levenberg-Marquardt on the manifold over the window (features eliminated).
//!
//! Each iteration linearizes the window, solves the damped reduced system
//! `(H + lambda diag(H)) dx = -b` (dense Cholesky, [`crate::linear`]), back-substitutes the feature
//! steps, retracts (`ImuState::perturbed`, `Calibration::perturbed`, additive inverse depth) and keeps
//! the step if the cost fell and no observation was lost (a feature pushed behind a camera drops out
//! of the cost, which must not count as progress); otherwise it restores the estimates and damps
//! harder. The damping acts on the reduced system only (the features' blocks are eliminated
//! undamped), the usual choice for a Schur-complement solver. Damping update: Nielsen's
//! `lambda *= max(1/3, 1 - (2 rho - 1)^3)` on success, `x10` on failure. Calibration blocks not
//! estimated are held by removing their rows; bounded entries go through [`crate::bounded`].

use crate::bounded::{bounded_step, within, StepBound};
use crate::config::SmootherConfig;
use crate::imu_gaps::interval_noise;
use crate::linear::Cholesky;
use crate::normal_equations::{cost, linearize, Context, FeatureSet, NormalEquations, Scope};
use crate::protection::HeldBasis;
use crate::window::{Window, TD};
use crate::SmootherError;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use vicalib_shared::imu::{ImuFactor, Preintegrated};

/// Damping beyond which a window counts as converged (no step lowers the cost).
const MAX_DAMPING: f64 = 1e12;
/// Damping never drops below this (Gauss-Newton in all but name).
const MIN_DAMPING: f64 = 1e-12;
/// Floor of the diagonal the damping scales, relative to its largest entry.
const DIAGONAL_FLOOR: f64 = 1e-12;

/// What one window solve did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SolveReport {
    /// Accepted steps.
    pub iterations: usize,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// Whether a tolerance (not the iteration limit) ended the solve.
    pub converged: bool,
    /// Steps that went through the bounded QP.
    pub bounded_steps: usize,
}

/// Window state indices of the calibration entries held fixed.
pub(crate) fn fixed_indices(window: &Window, config: &SmootherConfig) -> Vec<usize> {
    let o = window.calibration_offset();
    let e = &config.estimate;
    [
        (e.rotation, 0..3),
        (e.translation, 3..6),
        (e.time_offset, TD..TD + 1),
    ]
    .into_iter()
    .filter(|(estimated, _)| !estimated)
    .flat_map(|(_, range)| range.map(move |i| o + i))
    .collect()
}

/// Removes the fixed entries from `h` and `b` (identity rows, zero gradient): their step is zero.
pub(crate) fn hold_fixed(h: &mut DMatrix<f64>, b: &mut DVector<f64>, fixed: &[usize]) {
    for &i in fixed {
        h.row_mut(i).fill(0.0);
        h.column_mut(i).fill(0.0);
        h[(i, i)] = 1.0;
        b[i] = 0.0;
    }
}

/// The bounds on the step implied by the calibration bounds at the current estimate.
fn step_bounds(window: &Window, config: &SmootherConfig) -> Vec<StepBound> {
    let o = window.calibration_offset();
    let c = &window.calibration;
    let mut bounds = Vec::new();
    if let (Some(p), true) = (config.bounds.p_ci, config.estimate.translation) {
        for (axis, [lower, upper]) in p.iter().enumerate() {
            bounds.push(StepBound {
                index: o + 3 + axis,
                lower: lower - c.p_ci[axis],
                upper: upper - c.p_ci[axis],
            });
        }
    }
    if let (Some([lower, upper]), true) = (config.bounds.t_d, config.estimate.time_offset) {
        bounds.push(StepBound {
            index: o + TD,
            lower: lower - c.t_d,
            upper: upper - c.t_d,
        });
    }
    bounds
}

/// Re-integrates every IMU factor whose first keyframe's biases moved past the thresholds.
fn refresh_preintegration(
    context: &Context,
    window: &mut Window,
    config: &SmootherConfig,
) -> Result<(), SmootherError> {
    for (i, factor) in window.imu_factors.iter_mut().enumerate() {
        let state = &window.keyframes[i].state;
        let pre = factor.preintegrated();
        if (state.b_g - pre.b_g).norm() > config.rebias_gyro
            || (state.b_a - pre.b_a).norm() > config.rebias_accel
        {
            let span = (pre.t_i, pre.t_j);
            let noise = interval_noise(
                context.imu,
                context.imu_period,
                span,
                &context.noise,
                &config.imu_checks,
            );
            let again = Preintegrated::new(
                context.imu,
                pre.t_i,
                pre.t_j,
                &state.b_g,
                &state.b_a,
                &noise,
            )?;
            *factor = ImuFactor::new(again, &noise)?;
        }
    }
    Ok(())
}

/// A step of the damped system: `None` when the damped matrix is not positive definite. With
/// `held`, the step is orthogonal to the held calibration directions ([`crate::protection`]; the
/// config keeps it from meeting `bounds`).
fn damped_step(
    system: &NormalEquations,
    fixed: &[usize],
    bounds: &[StepBound],
    lambda: f64,
    held: Option<&HeldBasis>,
) -> Result<Option<(DVector<f64>, bool)>, SmootherError> {
    let mut h = system.h.clone();
    let mut b = system.b.clone();
    let floor = DIAGONAL_FLOOR * h.diagonal().max();
    for i in 0..h.nrows() {
        h[(i, i)] += lambda * h[(i, i)].max(floor);
    }
    hold_fixed(&mut h, &mut b, fixed);
    if let Some(held) = held {
        held.rotate(&mut h, &mut b);
        hold_fixed(&mut h, &mut b, &held.held_indices());
    }
    let Some(chol) = Cholesky::in_place(h) else {
        return Ok(None);
    };
    let mut dx = DMatrix::from_column_slice(b.len(), 1, (-b).as_slice());
    chol.solve_in_place(&mut dx);
    let mut dx = dx.column(0).into_owned();
    if let Some(held) = held {
        held.unrotate(&mut dx);
    }
    if within(&dx, bounds) {
        return Ok(Some((dx, false)));
    }
    Ok(Some((bounded_step(&chol, &dx, bounds)?, true)))
}

/// Applies the step `dx` (and the features' back-substituted steps) to the window.
fn retract(
    window: &mut Window,
    system: &NormalEquations,
    dx: &DVector<f64>,
    config: &SmootherConfig,
) {
    let o = window.calibration_offset();
    for (i, k) in window.keyframes.iter_mut().enumerate() {
        k.state = k.state.perturbed(&dx.as_slice()[15 * i..15 * (i + 1)]);
    }
    window.calibration = window.calibration.perturbed(&dx.as_slice()[o..o + 7]);
    // Exact projection onto the box (p_CI and t_d are additive): removes the round-off of the QP.
    if let Some(p) = config.bounds.p_ci {
        for (axis, [lower, upper]) in p.iter().enumerate() {
            window.calibration.p_ci[axis] = window.calibration.p_ci[axis].clamp(*lower, *upper);
        }
    }
    if let Some([lower, upper]) = config.bounds.t_d {
        window.calibration.t_d = window.calibration.t_d.clamp(lower, upper);
    }
    for (key, step) in system.feature_steps(dx, o) {
        if let Some(f) = window.features.get_mut(&key) {
            f.params += step;
        }
    }
}

/// Runs Levenberg-Marquardt on the window, no step along `held`; returns the report and the normal
/// equations at the final estimates (for the covariance).
pub(crate) fn solve(
    context: &Context,
    window: &mut Window,
    config: &SmootherConfig,
    held: Option<&HeldBasis>,
) -> Result<(SolveReport, NormalEquations), SmootherError> {
    let scope = Scope::Window { prior: true };
    refresh_preintegration(context, window, config)?;
    let fixed = fixed_indices(window, config);
    let mut system = linearize(context, window, scope, FeatureSet::Conditioned)?;
    let mut report = SolveReport {
        iterations: 0,
        initial_cost: system.cost,
        final_cost: system.cost,
        converged: false,
        bounded_steps: 0,
    };
    let mut lambda = config.initial_damping;
    while report.iterations < config.max_iterations {
        let keys: Vec<u64> = system.features.iter().map(|f| f.key).collect();
        let bounds = step_bounds(window, config);
        let mut accepted = None;
        while lambda < MAX_DAMPING {
            let Some((dx, bounded)) = damped_step(&system, &fixed, &bounds, lambda, held)? else {
                lambda *= 10.0;
                continue;
            };
            let predicted = -(system.b.dot(&dx) + 0.5 * dx.dot(&(&system.h * &dx)));
            let snapshot = window.snapshot();
            retract(window, &system, &dx, config);
            let (trial, valid) = cost(context, window, scope, FeatureSet::Listed(&keys))?;
            if trial < system.cost && valid >= system.valid {
                let rho = (system.cost - trial) / predicted.max(f64::MIN_POSITIVE);
                lambda =
                    (lambda * (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0)).max(MIN_DAMPING);
                report.bounded_steps += usize::from(bounded);
                accepted = Some(trial);
                break;
            }
            window.restore(&snapshot);
            lambda *= 10.0;
        }
        let Some(trial) = accepted else {
            report.converged = true;
            break;
        };
        report.iterations += 1;
        let decrease = system.cost - trial;
        refresh_preintegration(context, window, config)?;
        system = linearize(context, window, scope, FeatureSet::Conditioned)?;
        if decrease < config.cost_tolerance {
            report.converged = true;
            break;
        }
    }
    report.final_cost = system.cost;
    Ok((report, system))
}
