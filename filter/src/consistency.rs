//! Consistency of the filter over Monte-Carlo runs: NEES of the IMU orientation and position, and the
//! information the filter holds along the unobservable global-yaw direction `N_g`.
//!
//! Each run starts from the true IMU state perturbed by a draw from the initial covariance (so the
//! initial error is what the filter believes), seeded by the run's seed. For `N` runs, `N` times the
//! average NEES of a 3-dof block is chi-squared with `3N` degrees of freedom if the filter is
//! consistent: the two-sided 95% band of the average is `[chi2(0.025, 3N), chi2(0.975, 3N)] / N`.
//!
//! **Information along `N_g`.** `i = n^T P^-1 n`, with `n` the yaw direction of MODEL.md at the
//! linearization points (`theta: R_IG g`, `v: -[v]x g`, `p: -[p]x g` for the IMU and each clone; zero
//! elsewhere). A filter whose linearized system keeps `N_g` unobservable can only lose information
//! along it (process noise), so `i_final / i_initial <= 1`; a ratio above one is information gained
//! from nowhere, the inconsistency FEJ removes.

use crate::chi2::chi2_quantile;
use crate::config::MsckfConfig;
use crate::error::FilterError;
use crate::feed_dataset;
use crate::msckf::{start_for, Msckf, Start};
use crate::state::{FilterState, CLONES, CLONE_DIM};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::null_information::information_along;
use vicalib_shared::estimate::{evaluate, RunHistory};
use vicalib_shared::imu::GRAVITY;
use vicalib_shared::state::index;

/// The NEES series and yaw information of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConsistency {
    pub seed: u64,
    /// IMU time of each estimate (s).
    pub t: Vec<f64>,
    pub nees_orientation: Vec<f64>,
    pub nees_position: Vec<f64>,
    /// `n^T P^-1 n` along `N_g` at the start.
    pub yaw_information_initial: f64,
    /// `n^T P^-1 n` along `N_g` at the end.
    pub yaw_information_final: f64,
}

/// Averages over the runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsistencyReport {
    pub runs: usize,
    pub fej: bool,
    /// Time average of the run-averaged orientation NEES (3 dof).
    pub anees_orientation: f64,
    /// Time average of the run-averaged position NEES (3 dof).
    pub anees_position: f64,
    /// 95% band of a run-averaged 3-dof NEES for this many runs.
    pub band: (f64, f64),
    /// Fraction of the estimate times at which the run-averaged orientation NEES lies in the band.
    pub orientation_in_band: f64,
    /// The same for the position.
    pub position_in_band: f64,
    /// Mean over the runs of `i_final / i_initial` along `N_g`.
    pub yaw_information_ratio: f64,
}

/// One Monte-Carlo run on `dataset` (which needs ground truth and the true calibration).
pub fn consistency_run(
    dataset: &Dataset,
    config: &MsckfConfig,
    seed: u64,
) -> Result<RunConsistency, FilterError> {
    let Start::Known { t, imu } = start_for(
        crate::InitMode::GroundTruth,
        &dataset.imu,
        &dataset.groundtruth,
    )?
    else {
        return Err(FilterError::Input(
            "consistency runs start from ground truth".into(),
        ));
    };
    let truth = dataset
        .sensor
        .calibration_truth
        .ok_or_else(|| FilterError::Input("consistency runs need the true calibration".into()))?;
    let s = &config.init.sigma;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sigmas = [s.theta, s.b_g, s.v, s.b_a, s.p];
    let dx: Vec<f64> = (0..index::IMU_DIM)
        .map(|i| {
            let z: f64 = StandardNormal.sample(&mut rng);
            z * sigmas[i / 3]
        })
        .collect();
    let start = Start::Known {
        t,
        imu: imu.perturbed(&dx),
    };
    let mut filter = Msckf::new(config, &dataset.sensor, start)?;
    let initial = filter
        .state()
        .map(|s| yaw_information(s, config.fej))
        .unwrap_or(f64::NAN);
    feed_dataset(&mut filter, dataset, |_, _| {})?;
    let last = filter
        .state()
        .map(|s| yaw_information(s, config.fej))
        .unwrap_or(f64::NAN);
    let history = RunHistory {
        estimator: crate::ESTIMATOR.into(),
        settings: serde_json::Value::Null,
        samples: filter.take_estimates(),
        wall_time_s: 0.0,
        initial_covariance: None,
        final_covariance: None,
    };
    let evaluation = evaluate(
        &history,
        &dataset.groundtruth,
        &truth,
        &dataset.sensor.calibration_initial.guess,
    )
    .ok_or_else(|| FilterError::Input("no estimate within the ground truth".into()))?;
    let pick = |f: fn(&vicalib_shared::estimate::SampleError) -> Option<f64>| -> Vec<f64> {
        evaluation
            .samples
            .iter()
            .map(|e| f(e).unwrap_or(f64::NAN))
            .collect()
    };
    Ok(RunConsistency {
        seed,
        t: evaluation.samples.iter().map(|e| e.t).collect(),
        nees_orientation: pick(|e| e.nees.orientation),
        nees_position: pick(|e| e.nees.position),
        yaw_information_initial: initial,
        yaw_information_final: last,
    })
}

/// Averages runs (over the estimate times common to all of them).
pub fn summarize(runs: &[RunConsistency], fej: bool) -> ConsistencyReport {
    let n = runs.len();
    let steps = runs.iter().map(|r| r.t.len()).min().unwrap_or(0);
    let dof = 3 * n.max(1);
    let band = (
        chi2_quantile(0.025, dof) / n.max(1) as f64,
        chi2_quantile(0.975, dof) / n.max(1) as f64,
    );
    let averaged = |f: fn(&RunConsistency) -> &Vec<f64>| -> Vec<f64> {
        (0..steps)
            .map(|k| runs.iter().map(|r| f(r)[k]).sum::<f64>() / n as f64)
            .collect()
    };
    let orientation = averaged(|r| &r.nees_orientation);
    let position = averaged(|r| &r.nees_position);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let in_band = |v: &[f64]| {
        v.iter().filter(|x| (band.0..=band.1).contains(*x)).count() as f64 / v.len().max(1) as f64
    };
    let ratios: Vec<f64> = runs
        .iter()
        .map(|r| r.yaw_information_final / r.yaw_information_initial)
        .collect();
    ConsistencyReport {
        runs: n,
        fej,
        anees_orientation: mean(&orientation),
        anees_position: mean(&position),
        band,
        orientation_in_band: in_band(&orientation),
        position_in_band: in_band(&position),
        yaw_information_ratio: mean(&ratios),
    }
}

/// `n^T P^-1 n` along the global-yaw direction at the linearization points (first estimates with
/// FEJ). Left out (marginalized) are the rows and columns of held-fixed blocks (zero variance) and of
/// clones taken at the current time, which are functions of the IMU state and `t_d` (so `P` is
/// singular with them).
pub fn yaw_information(state: &FilterState, first_estimates: bool) -> f64 {
    let n = yaw_direction(state, first_estimates);
    let duplicate = |i: usize| i >= CLONES && state.clones[(i - CLONES) / CLONE_DIM].t == state.t;
    let n = DMatrix::from_column_slice(n.len(), 1, n.as_slice());
    information_along(&state.covariance, &n, |i| !duplicate(i)).map_or(f64::NAN, |a| a[(0, 0)])
}

/// The yaw direction `N_g` of MODEL.md over the filter's error state.
pub fn yaw_direction(state: &FilterState, first_estimates: bool) -> DVector<f64> {
    let mut n = DVector::zeros(state.dim());
    let imu = if first_estimates {
        state.imu_first_estimate
    } else {
        state.imu
    };
    let mut set = |o: usize, v: vicalib_shared::geometry::Vec3| n.rows_mut(o, 3).copy_from(&v);
    set(index::THETA, imu.r_ig * GRAVITY);
    set(index::V, -imu.v_gi.cross(&GRAVITY));
    set(index::P, -imu.p_gi.cross(&GRAVITY));
    for (k, clone) in state.clones.iter().enumerate() {
        let pose = if first_estimates {
            clone.first_estimate
        } else {
            clone.pose
        };
        let o = FilterState::clone_offset(k);
        set(o, pose.r_ig * GRAVITY);
        set(o + CLONE_DIM / 2, -pose.p_gi.cross(&GRAVITY));
    }
    n
}
