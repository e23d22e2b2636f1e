//! The window's normal equations `H dx = -b` with the features eliminated, and its cost.
//!
//! **Features by the Schur complement, in pose space.** A feature observation depends on a keyframe
//! only through the pose at the frame's measurement time (the shifted pose of
//! [`Keyframe::at_measurement`]), so each feature is first eliminated in the small space of those
//! poses `[theta, p_GI]` (6 per keyframe) and the extrinsics `[theta_c, p_CI]` (6):
//! `H_P -= H_pf H_ff^-1 H_fp`, `b_P -= H_pf H_ff^-1 b_f` (dense 3x3 per feature, through its
//! Cholesky factor `L`: `K_i = L^-1 H_fi`, `y = L^-1 b_f`). The pose-space system is then mapped
//! onto the states by the shifted poses' Jacobians `G_k = [A_k | c_k]` (keyframe error and `t_d`):
//! `H += G^T H_P G`, `b += G^T b_P`. This costs `(6 m)^2` per feature instead of `(15 m)^2`.
//!
//! IMU factors, global poses and the prior act on the states directly.

use crate::factors::{
    global_pose, observation, observation_cost, FeatureModel, ObservationLinearization, Seen,
};
use crate::prior::PriorTerms;
use crate::window::{Feature, GlobalPoseLink, Window, KEYFRAME_DIM, TD};
use crate::SmootherError;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x6, Matrix6, SMatrix, Vector3, Vector6};
use vicalib_shared::dataset::GlobalPoseConfig;
use vicalib_shared::imu::{ImuNoise, ImuSample};
use vicalib_shared::sensors::ShiftedPose;

/// Pose-space block size.
const POSE: usize = 6;
/// A feature whose inverse depth is known to worse than this fraction (1-sigma from its own
/// observations, poses held) is left out of the solve and of marginalization: with too little
/// parallax its depth is wrong by more than its linearization can absorb, and marginalizing it
/// would put that error into the prior as information.
pub(crate) const MAX_RELATIVE_DEPTH_SIGMA: f64 = 0.1;

/// Whether the feature information `h_ff` (Cholesky factor `l`) pins the inverse depth `rho` to
/// within [`MAX_RELATIVE_DEPTH_SIGMA`]: `(H_ff^-1)_rho,rho = |L^-1 e_3|^2`.
pub(crate) fn depth_is_known(l: &Matrix3<f64>, rho: f64) -> bool {
    l.solve_lower_triangular(&Vector3::z())
        .is_some_and(|x| x.norm_squared() < (MAX_RELATIVE_DEPTH_SIGMA * rho).powi(2))
}

/// What the normal equations are built from: the run's fixed inputs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Context<'a> {
    pub imu: &'a [ImuSample],
    /// The recording's nominal IMU sample period (`imu_gaps.rs`).
    pub imu_period: f64,
    pub noise: ImuNoise,
    pub features: FeatureModel,
    pub global_pose: Option<GlobalPoseConfig>,
}

/// Which factors enter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Scope {
    /// Every factor of the window; the prior optionally.
    Window { prior: bool },
    /// The factors of the oldest keyframe and its features, and the prior: what marginalization folds.
    Oldest,
}

/// Which features enter.
#[derive(Clone, Copy, Debug)]
pub(crate) enum FeatureSet<'k> {
    /// Active features of the scope whose Hessian is well conditioned.
    Conditioned,
    /// Exactly these (cost evaluation of a trial step over the linearized set).
    Listed(&'k [u64]),
}

/// A feature eliminated from the normal equations, kept for the back-substitution
/// `df = -L^-T (y + sum_i K_i dp_i)` with `dp_i` the pose-space step of slot `i`.
#[derive(Clone, Debug)]
pub(crate) struct EliminatedFeature {
    pub key: u64,
    l: Matrix3<f64>,
    blocks: Vec<(usize, Matrix3x6<f64>)>,
    y: Vector3<f64>,
}

/// The shifted pose's Jacobians of keyframe `i`: `[theta', p'] = A dx_i + c dt_d`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PoseSlot {
    a: SMatrix<f64, 6, 15>,
    c: Vector6<f64>,
}

/// The normal equations of the window (features eliminated) and the cost at the linearization point.
#[derive(Clone, Debug)]
pub(crate) struct NormalEquations {
    /// Hessian `J^T W J` (Gauss-Newton), window layout.
    pub h: DMatrix<f64>,
    /// Gradient `J^T W r`.
    pub b: DVector<f64>,
    /// Half the whitened squared residuals plus the prior (whose constant is left out: it can be
    /// negative).
    pub cost: f64,
    /// Observations that could be predicted.
    pub valid: usize,
    pub features: Vec<EliminatedFeature>,
    slots: Vec<PoseSlot>,
}

/// The cost of the scope at the window's current estimates, and the number of observations that
/// could be predicted.
pub(crate) fn cost(
    context: &Context,
    window: &Window,
    scope: Scope,
    features: FeatureSet,
) -> Result<(f64, usize), SmootherError> {
    let mut builder = Builder::new(context, window, false);
    builder.run(scope, features)?;
    Ok((builder.cost, builder.valid))
}

/// The normal equations of the scope at the window's current estimates.
pub(crate) fn linearize(
    context: &Context,
    window: &Window,
    scope: Scope,
    features: FeatureSet,
) -> Result<NormalEquations, SmootherError> {
    let mut builder = Builder::new(context, window, true);
    builder.run(scope, features)?;
    Ok(builder.finish())
}

impl NormalEquations {
    /// The pose-space step of every slot for the state step `dx`.
    fn pose_steps(&self, dx: &DVector<f64>, calibration_offset: usize) -> Vec<Vector6<f64>> {
        let dt_d = dx[calibration_offset + TD];
        let mut steps: Vec<Vector6<f64>> = self
            .slots
            .iter()
            .enumerate()
            .map(|(i, s)| s.a * dx.fixed_rows::<KEYFRAME_DIM>(KEYFRAME_DIM * i) + s.c * dt_d)
            .collect();
        steps.push(dx.fixed_rows::<POSE>(calibration_offset).into_owned());
        steps
    }

    /// The step of each eliminated feature for the state step `dx` (back-substitution).
    pub(crate) fn feature_steps(
        &self,
        dx: &DVector<f64>,
        calibration_offset: usize,
    ) -> Vec<(u64, Vector3<f64>)> {
        let dp = self.pose_steps(dx, calibration_offset);
        self.features
            .iter()
            .map(|f| {
                let mut rhs = f.y;
                for (slot, k) in &f.blocks {
                    rhs += k * dp[*slot];
                }
                let step =
                    f.l.transpose()
                        .solve_upper_triangular(&rhs)
                        .unwrap_or_else(Vector3::zeros);
                (f.key, -step)
            })
            .collect()
    }
}

/// Accumulates costs and (optionally) the normal equations.
struct Builder<'c, 'w> {
    context: &'c Context<'c>,
    window: &'w Window,
    jacobians: bool,
    shifted: Vec<ShiftedPose>,
    cost: f64,
    valid: usize,
    /// Pose-space Hessian (upper block triangle) and gradient; slot `n` is the extrinsics.
    h_pose: DMatrix<f64>,
    b_pose: DVector<f64>,
    h: DMatrix<f64>,
    b: DVector<f64>,
    features: Vec<EliminatedFeature>,
    scratch: Vec<(usize, usize, ObservationLinearization)>,
}

/// `H[i, j] += alpha A^T B` on the upper block triangle (`H[j, i] += alpha B^T A` if `i > j`).
fn add_pose_product(
    h: &mut DMatrix<f64>,
    (i, a): (usize, &Matrix3x6<f64>),
    (j, b): (usize, &Matrix3x6<f64>),
    alpha: f64,
) {
    let ((i, a), (j, b)) = if i <= j {
        ((i, a), (j, b))
    } else {
        ((j, b), (i, a))
    };
    h.fixed_view_mut::<POSE, POSE>(POSE * i, POSE * j)
        .gemm_tr(alpha, a, b, 1.0);
}

impl<'c, 'w> Builder<'c, 'w> {
    fn new(context: &'c Context<'c>, window: &'w Window, jacobians: bool) -> Self {
        let t_d = window.calibration.t_d;
        let n = window.keyframes.len();
        let (pose_dim, dim) = if jacobians {
            (POSE * (n + 1), window.dim())
        } else {
            (0, 0)
        };
        Self {
            context,
            window,
            jacobians,
            shifted: window
                .keyframes
                .iter()
                .map(|k| k.at_measurement(t_d))
                .collect(),
            cost: 0.0,
            valid: 0,
            h_pose: DMatrix::zeros(pose_dim, pose_dim),
            b_pose: DVector::zeros(pose_dim),
            h: DMatrix::zeros(dim, dim),
            b: DVector::zeros(dim),
            features: Vec::new(),
            scratch: Vec::new(),
        }
    }

    fn run(&mut self, scope: Scope, features: FeatureSet) -> Result<(), SmootherError> {
        let window = self.window;
        // The prior's Hessian goes first, into the zeroed matrix ([`Prior::add_hessian_to_zeros`]);
        // its cost and gradient last, in the order of the other terms.
        let prior = (scope != (Scope::Window { prior: false }))
            .then(|| window.prior.evaluate(window, self.jacobians));
        if let (Some(terms), true) = (&prior, self.jacobians) {
            window.prior.add_hessian_to_zeros(terms, &mut self.h);
        }
        let oldest = window.keyframes.first().map(|k| k.id);
        let in_scope = |f: &Feature| match scope {
            Scope::Window { .. } => true,
            Scope::Oldest => Some(f.anchor) == oldest,
        };
        match features {
            FeatureSet::Conditioned => {
                for (key, f) in &window.features {
                    if f.active && in_scope(f) {
                        self.feature(*key, f, true);
                    }
                }
            }
            FeatureSet::Listed(keys) => {
                for key in keys {
                    if let Some(f) = window.features.get(key) {
                        self.feature(*key, f, false);
                    }
                }
            }
        }
        if self.jacobians {
            self.map_pose_space();
        }
        let imu_factors = match scope {
            Scope::Window { .. } => window.imu_factors.len(),
            Scope::Oldest => window.imu_factors.len().min(1),
        };
        for i in 0..imu_factors {
            self.imu_factor(i);
        }
        if let Some(config) = self.context.global_pose {
            for link in &window.global_poses {
                if scope == Scope::Oldest && Some(link.keyframe) != oldest {
                    continue;
                }
                self.global_pose(link, &config)?;
            }
        }
        if let Some(terms) = prior {
            self.prior(&terms);
        }
        Ok(())
    }

    fn finish(self) -> NormalEquations {
        let slots = self
            .shifted
            .iter()
            .map(|s| PoseSlot {
                a: s.state,
                c: s.shift,
            })
            .collect();
        NormalEquations {
            h: self.h,
            b: self.b,
            cost: self.cost,
            valid: self.valid,
            features: self.features,
            slots,
        }
    }

    /// Costs of one feature's observations; with Jacobians, its direct and Schur terms in pose space
    /// (only when `check` finds it well conditioned, or always when not checking).
    fn feature(&mut self, key: u64, feature: &Feature, check: bool) {
        let window = self.window;
        let Some(a) = window.position(feature.anchor) else {
            return;
        };
        if !self.jacobians {
            self.feature_cost(a, feature);
            return;
        }
        let mut lins = std::mem::take(&mut self.scratch);
        lins.clear();
        let mut cost = 0.0;
        for (m, lin) in self.sightings(a, feature, observation) {
            cost += lin.cost;
            lins.push((m, a, lin));
        }
        let mut h_ff = Matrix3::zeros();
        let mut b_f = Vector3::zeros();
        for (_, _, lin) in &lins {
            h_ff += lin.feature.transpose() * lin.feature;
            b_f += lin.feature.transpose() * lin.residual;
        }
        let factor = h_ff.cholesky().map(|c| c.l());
        let conditioned = factor
            .as_ref()
            .is_some_and(|l| depth_is_known(l, feature.params.z));
        if let (Some(l), true) = (factor, conditioned || !check) {
            self.cost += cost;
            self.valid += lins.len();
            self.eliminate(key, l, b_f, &lins);
        }
        self.scratch = lins;
    }

    /// Costs of one feature's observations (anchor slot `a`), by the prediction-only model: the
    /// numbers of [`Self::feature`]'s, without Jacobians.
    fn feature_cost(&mut self, a: usize, feature: &Feature) {
        // Summed per feature first, as in `feature`, for the same round-off.
        let (mut total, mut valid) = (0.0, 0);
        for (_, cost) in self.sightings(a, feature, observation_cost) {
            total += cost;
            valid += 1;
        }
        self.cost += total;
        self.valid += valid;
    }

    /// `factor` ([`observation`] or [`observation_cost`]) of each sighting of `feature` (anchor slot
    /// `a`) in the window that it can predict, with the sighting's slot.
    fn sightings<'s, T: 's>(
        &'s self,
        a: usize,
        feature: &'s Feature,
        factor: impl Fn(&FeatureModel, &Seen) -> Option<T> + 's,
    ) -> impl Iterator<Item = (usize, T)> + 's {
        let window = self.window;
        feature.sightings.iter().filter_map(move |s| {
            let m = window.position(s.keyframe)?;
            let seen = Seen {
                calibration: &window.calibration,
                pose: &self.shifted[m].pose,
                anchor: &self.shifted[a].pose,
                params: &feature.params,
                z: &s.z,
            };
            factor(&self.context.features, &seen).map(|t| (m, t))
        })
    }

    /// Adds the feature's direct pose-space terms and subtracts its Schur complement.
    fn eliminate(
        &mut self,
        key: u64,
        l: Matrix3<f64>,
        b_f: Vector3<f64>,
        lins: &[(usize, usize, ObservationLinearization)],
    ) {
        let extrinsic = self.window.keyframes.len();
        let mut h_fp: Vec<(usize, Matrix3x6<f64>)> = Vec::new();
        let mut add_fp =
            |slot: usize, block: Matrix3x6<f64>| match h_fp.iter_mut().find(|(s, _)| *s == slot) {
                Some((_, b)) => *b += block,
                None => h_fp.push((slot, block)),
            };
        for (m, a, lin) in lins {
            let mut blocks = [
                (*m, lin.measuring),
                (*a, lin.anchor),
                (extrinsic, lin.extrinsic),
            ];
            let count = if m == a {
                blocks[0].1 += lin.anchor;
                blocks[1] = blocks[2];
                2
            } else {
                3
            };
            let blocks = &blocks[..count];
            for (i, (si, ji)) in blocks.iter().enumerate() {
                self.b_pose
                    .fixed_rows_mut::<POSE>(POSE * si)
                    .gemv_tr(1.0, ji, &lin.residual, 1.0);
                for (sj, jj) in &blocks[i..] {
                    add_pose_product(&mut self.h_pose, (*si, ji), (*sj, jj), 1.0);
                }
                add_fp(*si, lin.feature.transpose() * ji);
            }
        }
        let Some(y) = l.solve_lower_triangular(&b_f) else {
            return;
        };
        let blocks: Vec<(usize, Matrix3x6<f64>)> = h_fp
            .into_iter()
            .filter_map(|(s, h)| l.solve_lower_triangular(&h).map(|k| (s, k)))
            .collect();
        for (i, (si, ki)) in blocks.iter().enumerate() {
            self.b_pose
                .fixed_rows_mut::<POSE>(POSE * si)
                .gemv_tr(-1.0, ki, &y, 1.0);
            for (sj, kj) in &blocks[i..] {
                add_pose_product(&mut self.h_pose, (*si, ki), (*sj, kj), -1.0);
            }
        }
        self.features.push(EliminatedFeature { key, l, blocks, y });
    }

    /// `H += G^T H_P G`, `b += G^T b_P` (module docs), block pair by block pair.
    fn map_pose_space(&mut self) {
        let n = self.window.keyframes.len();
        let calibration = self.window.calibration_offset();
        // G_i as a 6x16 matrix and the state index of each of its columns.
        let expanded: Vec<(SMatrix<f64, 6, 16>, Vec<usize>)> = (0..=n)
            .map(|i| {
                let mut g = SMatrix::<f64, 6, 16>::zeros();
                if i < n {
                    g.fixed_columns_mut::<15>(0)
                        .copy_from(&self.shifted[i].state);
                    g.set_column(15, &self.shifted[i].shift);
                    let mut cols: Vec<usize> = (KEYFRAME_DIM * i..KEYFRAME_DIM * (i + 1)).collect();
                    cols.push(calibration + TD);
                    (g, cols)
                } else {
                    g.fixed_columns_mut::<6>(0).fill_with_identity();
                    (g, (calibration..calibration + 6).collect())
                }
            })
            .collect();
        for (i, (gi, ci)) in expanded.iter().enumerate() {
            let bi = gi.transpose() * self.b_pose.fixed_rows::<POSE>(POSE * i);
            for (a, &row) in ci.iter().enumerate() {
                self.b[row] += bi[a];
            }
            for (j, (gj, cj)) in expanded.iter().enumerate().skip(i) {
                let p = self.h_pose.fixed_view::<POSE, POSE>(POSE * i, POSE * j);
                if p.iter().all(|v| *v == 0.0) {
                    continue;
                }
                let x = gi.transpose() * p * gj;
                for (a, &row) in ci.iter().enumerate() {
                    for (c, &col) in cj.iter().enumerate() {
                        self.h[(row, col)] += x[(a, c)];
                        if i != j {
                            self.h[(col, row)] += x[(a, c)];
                        }
                    }
                }
            }
        }
    }

    fn imu_factor(&mut self, i: usize) {
        let factor = &self.window.imu_factors[i];
        let (x_i, x_j) = (
            &self.window.keyframes[i].state,
            &self.window.keyframes[i + 1].state,
        );
        let w = factor.information();
        if !self.jacobians {
            let r = factor.residual(x_i, x_j);
            self.cost += 0.5 * (r.transpose() * w * r)[0];
            return;
        }
        let lin = factor.linearize(x_i, x_j);
        let r = lin.residual;
        self.cost += 0.5 * (r.transpose() * w * r)[0];
        let blocks = [
            (KEYFRAME_DIM * i, lin.jacobian_i),
            (KEYFRAME_DIM * (i + 1), lin.jacobian_j),
        ];
        for (oa, ja) in &blocks {
            let wj = ja.transpose() * w;
            let mut b = self.b.fixed_rows_mut::<KEYFRAME_DIM>(*oa);
            b += wj * r;
            for (ob, jb) in &blocks {
                let mut h = self
                    .h
                    .fixed_view_mut::<KEYFRAME_DIM, KEYFRAME_DIM>(*oa, *ob);
                h += wj * jb;
            }
        }
    }

    fn global_pose(
        &mut self,
        link: &GlobalPoseLink,
        config: &GlobalPoseConfig,
    ) -> Result<(), SmootherError> {
        let Some(k) = self.window.position(link.keyframe) else {
            return Ok(());
        };
        let lin = global_pose(
            link,
            &self.window.keyframes[k],
            self.context.imu,
            &self.context.noise,
            config,
        )?;
        let w = Matrix6::from_diagonal(&lin.information);
        let r = lin.residual;
        self.cost += 0.5 * (r.transpose() * w * r)[0];
        if self.jacobians {
            let o = KEYFRAME_DIM * k;
            let wj = lin.jacobian.transpose() * w;
            let mut b = self.b.fixed_rows_mut::<KEYFRAME_DIM>(o);
            b += wj * r;
            let mut h = self.h.fixed_view_mut::<KEYFRAME_DIM, KEYFRAME_DIM>(o, o);
            h += wj * lin.jacobian;
        }
        Ok(())
    }

    /// The prior's cost and gradient (its Hessian went in first).
    fn prior(&mut self, terms: &PriorTerms) {
        self.cost += terms.cost;
        if !self.jacobians {
            return;
        }
        for &(wi, pi, di) in &terms.offsets {
            let mut b = self.b.rows_mut(wi, di);
            b += terms.gradient.rows(pi, di);
        }
    }
}

#[cfg(test)]
mod tests {
    //! The gradient of the reduced system against central differences of the cost: checks every
    //! Jacobian (IMU factor, features through the pose space and the time shift, prior) at once.

    use super::*;
    use crate::test_data as support;
    use crate::{Smoother, SmootherConfig};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Moves the window to `eps` (solver coordinates, features untouched).
    fn perturbed(window: &Window, eps: &DVector<f64>) -> Window {
        let mut w = window.clone();
        let o = w.calibration_offset();
        for (i, k) in w.keyframes.iter_mut().enumerate() {
            k.state = k.state.perturbed(&eps.as_slice()[15 * i..15 * (i + 1)]);
        }
        w.calibration = w.calibration.perturbed(&eps.as_slice()[o..o + 7]);
        w
    }

    #[test]
    fn gradient_matches_central_differences_of_the_cost() {
        let data = support::simulate(&support::Synthetic {
            duration: 1.6,
            ..support::Synthetic::default()
        });
        let config = SmootherConfig::default();
        let mut smoother = Smoother::new(&data, &config).unwrap();
        for frame in &data.frames {
            smoother.step(frame).unwrap();
        }
        let context = smoother.context();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..4 {
            // A state away from the optimum, t_d away from every keyframe's t_d_lin.
            let mut window = smoother.window.clone().unwrap();
            let n = window.dim();
            let offset = DVector::from_fn(n, |_, _| rng.random_range(-1e-3..1e-3));
            window = perturbed(&window, &offset);
            window.calibration.t_d += 0.005;
            // Features at their optimum for these poses (then the reduced gradient is the full one).
            let scope = Scope::Window { prior: true };
            for _ in 0..20 {
                let system = linearize(&context, &window, scope, FeatureSet::Conditioned).unwrap();
                for (key, step) in
                    system.feature_steps(&DVector::zeros(n), window.calibration_offset())
                {
                    window.features.get_mut(&key).unwrap().params += step;
                }
            }
            let system = linearize(&context, &window, scope, FeatureSet::Conditioned).unwrap();
            let keys: Vec<u64> = system.features.iter().map(|f| f.key).collect();
            assert!(keys.len() > 20, "{} features", keys.len());
            let cost = |eps: &DVector<f64>| {
                cost(
                    &context,
                    &perturbed(&window, eps),
                    scope,
                    FeatureSet::Listed(&keys),
                )
                .unwrap()
                .0
            };
            let h = 1e-6;
            let numeric = DVector::from_fn(n, |i, _| {
                let mut e = DVector::zeros(n);
                e[i] = h;
                (cost(&e) - cost(&-e.clone())) / (2.0 * h)
            });
            let error = (&numeric - &system.b).norm() / system.b.norm();
            assert!(error < 1e-6, "case {case}: relative error {error:e}");
        }
    }
}
