//! The paper's null vectors (MODEL.md; paper eqs. 27, 28, 35, 36, 37) as functions of the
//! trajectory at the window start `t0` (the paper's step 1), in the error state of [`crate::state`].
//!
//! | name | non-zero blocks |
//! |---|---|
//! | `N_g` (global yaw) | `theta: R_IG g`, `v: -[v_GI]x g`, `p: -[p_GI]x g`, each feature `-[p_Gf]x g` |
//! | `N_p` (global position, 3 columns) | `p: I3`, each feature `I3` |
//! | `N_pt` (no rotation, 3 columns) | `p_CI: I3`, each feature `-R_IG^T R_CI^T` |
//! | `N_or` (one-axis rotation about `k`) | `p_CI: R_CI k`, each feature `-R_IG^T k` |
//! | `N_td` (constant `w_I`, `v_I`) | `theta_c: R_CI w_I`, `p_CI: -R_CI v_I`, `t_d: 1` |
//! | `N_td2` (constant `w_I`, `a_G`) | `v: a_G`, `theta_c: R_CI w_I`, `t_d: 1`, each feature `-v_GI` |
//!
//! with `R_IG, p_GI, v_GI, w_I, a_G` at `t0`, `v_I = R_IG v_GI`, `g = g_G`. MODEL.md writes them in the
//! same convention (`R = Exp(-theta) R_hat`, `t_d = t_C - t_I`); the forms were re-derived from the
//! Jacobians of [`crate::sensors::feature`] (e.g. the `t_d` column `R_CI ([w]x p_If + R_IG v_GI)`
//! cancels `theta_c: [R_CI p_If]x R_CI w = -R_CI [w]x p_If` and `p_CI: -R_CI v_I` exactly) and are
//! checked against `M` numerically.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::geometry::{skew, Mat3, Rot3, Vec3};
use crate::imu::GRAVITY;
use crate::state::index;
use crate::trajectory::{Kinematics, Trajectory};

use super::nullspace::Equilibration;
use super::subspace::{column_space, spectral_norm};
use super::{ObservabilityError, Scenario};

/// `||M_s Q|| / sigma_max` with `Q` an orthonormal basis of span(`D^-1 n`): the largest
/// `||M y|| / (sigma_max ||y||)` over the span of the physical vector(s) `n`, in the scaled
/// coordinates of `scaling` (`scaled = M D`, `sigma_max` its largest singular value, or of the whole
/// matrix when `scaled` holds some of its rows).
pub fn normalized_residual(
    scaled: MatRef<'_, f64>,
    scaling: &Equilibration,
    sigma_max: f64,
    n: MatRef<'_, f64>,
) -> Result<f64, ObservabilityError> {
    let y = scaling.to_scaled(n);
    let q = column_space(y.as_ref(), 1e-12 * y.norm_l2())?;
    Ok(spectral_norm((scaled * q.as_ref()).as_ref())? / sigma_max)
}

/// The six null vectors of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum PaperVector {
    #[serde(rename = "N_g")]
    Ng,
    #[serde(rename = "N_p")]
    Np,
    #[serde(rename = "N_pt")]
    Npt,
    #[serde(rename = "N_or")]
    Nor,
    #[serde(rename = "N_td")]
    Ntd,
    #[serde(rename = "N_td2")]
    Ntd2,
}

impl PaperVector {
    pub const ALL: [PaperVector; 6] = [
        PaperVector::Ng,
        PaperVector::Np,
        PaperVector::Npt,
        PaperVector::Nor,
        PaperVector::Ntd,
        PaperVector::Ntd2,
    ];

    /// The name used in reports, e.g. `N_td2`.
    pub fn name(self) -> &'static str {
        match self {
            PaperVector::Ng => "N_g",
            PaperVector::Np => "N_p",
            PaperVector::Npt => "N_pt",
            PaperVector::Nor => "N_or",
            PaperVector::Ntd => "N_td",
            PaperVector::Ntd2 => "N_td2",
        }
    }

    /// Number of columns: 3 for `N_p` and `N_pt`, 1 for the others.
    pub fn columns(self) -> usize {
        match self {
            PaperVector::Np | PaperVector::Npt => 3,
            _ => 1,
        }
    }

    /// The IMU and calibration rows (`BASE_DIM x c`) of the vector at `at` (module table); the
    /// feature rows are left to [`PaperVector::build`].
    pub fn state_rows(self, at: &VectorPoint) -> Mat<f64> {
        let mut n = Mat::<f64>::zeros(index::BASE_DIM, self.columns());
        let r_ci = at.r_ci;
        match self {
            PaperVector::Ng => {
                let g = GRAVITY;
                set(&mut n, index::THETA, &(at.r_ig * g));
                set(&mut n, index::V, &(-skew(&at.v_gi) * g));
                set(&mut n, index::P, &(-skew(&at.p_gi) * g));
            }
            PaperVector::Np => set_block(&mut n, index::P, &Mat3::identity()),
            PaperVector::Npt => set_block(&mut n, index::P_CI, &Mat3::identity()),
            PaperVector::Nor => set(&mut n, index::P_CI, &(r_ci * at.axis)),
            PaperVector::Ntd => {
                set(&mut n, index::THETA_C, &(r_ci * at.w_i));
                set(&mut n, index::P_CI, &(-(r_ci * (at.r_ig * at.v_gi))));
                n[(index::TD, 0)] = 1.0;
            }
            PaperVector::Ntd2 => {
                set(&mut n, index::V, &at.a_g);
                set(&mut n, index::P, &(at.a_g * at.elapsed));
                set(&mut n, index::THETA_C, &(r_ci * at.w_i));
                n[(index::TD, 0)] = 1.0;
            }
        }
        n
    }

    /// The vector (columns) for `scenario`, `state_dim x c`, physical units (module table).
    pub fn build(self, scenario: &Scenario) -> Mat<f64> {
        let at = VectorPoint::at_start(scenario);
        let mut n = Mat::<f64>::zeros(scenario.state_dim(), self.columns());
        n.as_mut()
            .subrows_mut(0, index::BASE_DIM)
            .copy_from(self.state_rows(&at).as_ref());
        let features = 0..scenario.landmarks.len();
        match self {
            PaperVector::Ng => {
                for (j, p_f) in scenario.landmarks.iter().enumerate() {
                    set(&mut n, index::feature(j), &(-skew(p_f) * GRAVITY));
                }
            }
            PaperVector::Np => {
                features.for_each(|j| set_block(&mut n, index::feature(j), &Mat3::identity()));
            }
            PaperVector::Npt => {
                let f = -(at.r_ig.transpose() * at.r_ci.transpose());
                features.for_each(|j| set_block(&mut n, index::feature(j), &f));
            }
            PaperVector::Nor => {
                let f = -(at.r_ig.transpose() * at.axis);
                features.for_each(|j| set(&mut n, index::feature(j), &f));
            }
            PaperVector::Ntd => {}
            PaperVector::Ntd2 => {
                features.for_each(|j| set(&mut n, index::feature(j), &(-at.v_gi)));
            }
        }
        n
    }
}

/// What the IMU and calibration rows of the vectors depend on: the IMU state and kinematics at the
/// time they are evaluated, the extrinsic rotation, the motion's rotation axis, and the time since
/// the window start `t0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VectorPoint {
    pub r_ig: Mat3,
    pub p_gi: Vec3,
    pub v_gi: Vec3,
    /// Angular velocity in {I}.
    pub w_i: Vec3,
    /// Kinematic acceleration in {G}.
    pub a_g: Vec3,
    pub r_ci: Mat3,
    /// Unit rotation axis `k` in {I}.
    pub axis: Vec3,
    /// `t - t0` (s). The vectors at a later time are the ones at `t0` propagated by the error-state
    /// transition `Phi(t, t0)`: `N_g` is the table's form at the state at `t` (the known property of
    /// the yaw direction), the calibration-only vectors are constant, and `N_td2`'s velocity row
    /// `a_G` integrates into the position row `a_G (t - t0)` (`dp(t) = dp0 + dv0 (t - t0)` with
    /// zero rotation and bias rows), which vanishes at `t0` as in the table.
    pub elapsed: f64,
}

impl VectorPoint {
    /// The point of a trajectory's kinematics `k` at `elapsed = k.t - t0`.
    pub fn from_kinematics(k: &Kinematics, r_ci: &Rot3, axis: Vec3, elapsed: f64) -> Self {
        Self {
            r_ig: *k.r_ig.matrix(),
            p_gi: k.p_gi,
            v_gi: k.v_gi,
            w_i: k.w_i,
            a_g: k.a_gi,
            r_ci: *r_ci.matrix(),
            axis,
            elapsed,
        }
    }

    /// The point of the analysis: the true state at the window start `t0` (`scenario.initial` is
    /// the trajectory's state there).
    fn at_start(scenario: &Scenario) -> Self {
        let k0 = scenario.trajectory.kinematics(scenario.t0);
        Self::from_kinematics(&k0, &scenario.calibration.r_ci, scenario.axis, 0.0)
    }
}

/// Writes `v` into column 0 at rows `offset..offset + 3`.
fn set(n: &mut Mat<f64>, offset: usize, v: &Vec3) {
    for i in 0..3 {
        n[(offset + i, 0)] = v[i];
    }
}

/// Writes the 3x3 block `b` at rows `offset..offset + 3`, columns 0..3.
fn set_block(n: &mut Mat<f64>, offset: usize, b: &Mat3) {
    for i in 0..3 {
        for j in 0..3 {
            n[(offset + i, j)] = b[(i, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observability::{observability_matrix, AnalysisConfig, Nullspace};
    use crate::sensors::MeasurementKind;
    use crate::trajectory::Motion;

    /// Residuals of all six vectors (and of `extra`) for `motion` over a short window.
    fn residuals(motion: Motion, extra: &[Mat<f64>]) -> (Vec<f64>, Vec<f64>) {
        let config = AnalysisConfig {
            window: 3.0,
            features: 8,
            ..AnalysisConfig::default()
        };
        let s = Scenario::new(motion, MeasurementKind::Bearing, &config).unwrap();
        let (m, _) = observability_matrix(&s).unwrap();
        let local = m.rows(false);
        let scaling = Equilibration::of(local);
        let scaled = scaling.apply(local);
        let sigma_max = Nullspace::of(scaled.as_ref()).unwrap().sigma_max();
        let r = |n: &Mat<f64>| {
            normalized_residual(scaled.as_ref(), &scaling, sigma_max, n.as_ref()).unwrap()
        };
        let paper = PaperVector::ALL.iter().map(|v| r(&v.build(&s))).collect();
        (paper, extra.iter().map(r).collect())
    }

    #[test]
    fn constant_rate_motions_null_their_time_offset_vectors_in_our_convention() {
        // Order of ALL: N_g, N_p, N_pt, N_or, N_td, N_td2.
        let (circle, _) = residuals(Motion::CircularPlanar, &[]);
        for (i, r) in circle.iter().enumerate() {
            let null = [0, 1, 3, 4].contains(&i);
            assert!(
                if null { *r < 1e-8 } else { *r > 1e-4 },
                "circle {i}: {r:e}"
            );
        }
        let (accel, _) = residuals(Motion::ConstantRateAccel, &[]);
        for (i, r) in accel.iter().enumerate() {
            let null = [0, 1, 3, 5].contains(&i);
            assert!(if null { *r < 1e-8 } else { *r > 1e-4 }, "accel {i}: {r:e}");
        }
    }

    #[test]
    fn the_signs_of_the_time_offset_vectors_matter() {
        // MODEL.md's N_td with the rotation (or translation) part negated is not null: the forms
        // above are the ones of this error convention, not merely of its span.
        let s = Scenario::new(
            Motion::CircularPlanar,
            MeasurementKind::Bearing,
            &AnalysisConfig {
                window: 3.0,
                features: 8,
                ..AnalysisConfig::default()
            },
        )
        .unwrap();
        let flipped = |offset: usize| {
            let mut n = PaperVector::Ntd.build(&s);
            for i in offset..offset + 3 {
                n[(i, 0)] = -n[(i, 0)];
            }
            n
        };
        let (_, wrong) = residuals(
            Motion::CircularPlanar,
            &[flipped(index::THETA_C), flipped(index::P_CI)],
        );
        assert!(wrong.iter().all(|&r| r > 1e-4), "{wrong:?}");
    }

    #[test]
    fn translation_without_rotation_nulls_n_pt_and_n_or_but_no_time_offset_vector() {
        let (r, _) = residuals(Motion::PureTranslation, &[]);
        for (i, r) in r.iter().enumerate() {
            let null = [0, 1, 2, 3].contains(&i);
            assert!(if null { *r < 1e-8 } else { *r > 1e-4 }, "{i}: {r:e}");
        }
    }
}
