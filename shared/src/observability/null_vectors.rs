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

use crate::geometry::{skew, Mat3, Vec3};
use crate::imu::GRAVITY;
use crate::state::index;
use crate::trajectory::Trajectory;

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

    /// The vector (columns) for `scenario`, `state_dim x c`, physical units (module table).
    pub fn build(self, scenario: &Scenario) -> Mat<f64> {
        let x = &scenario.initial;
        let r_ci = *scenario.calibration.r_ci.matrix();
        let r_ig = *x.r_ig.matrix();
        let k0 = scenario.trajectory.kinematics(scenario.t0);
        let (w, a_g) = (k0.w_i, k0.a_gi);
        let columns = match self {
            PaperVector::Np | PaperVector::Npt => 3,
            _ => 1,
        };
        let mut n = Mat::<f64>::zeros(scenario.state_dim(), columns);
        let features = 0..scenario.landmarks.len();
        match self {
            PaperVector::Ng => {
                let g = GRAVITY;
                set(&mut n, index::THETA, &(r_ig * g));
                set(&mut n, index::V, &(-skew(&x.v_gi) * g));
                set(&mut n, index::P, &(-skew(&x.p_gi) * g));
                for (j, p_f) in scenario.landmarks.iter().enumerate() {
                    set(&mut n, index::feature(j), &(-skew(p_f) * g));
                }
            }
            PaperVector::Np => {
                set_block(&mut n, index::P, &Mat3::identity());
                features.for_each(|j| set_block(&mut n, index::feature(j), &Mat3::identity()));
            }
            PaperVector::Npt => {
                set_block(&mut n, index::P_CI, &Mat3::identity());
                let f = -(r_ig.transpose() * r_ci.transpose());
                features.for_each(|j| set_block(&mut n, index::feature(j), &f));
            }
            PaperVector::Nor => {
                let k = scenario.axis;
                set(&mut n, index::P_CI, &(r_ci * k));
                let f = -(r_ig.transpose() * k);
                features.for_each(|j| set(&mut n, index::feature(j), &f));
            }
            PaperVector::Ntd => {
                set(&mut n, index::THETA_C, &(r_ci * w));
                set(&mut n, index::P_CI, &(-(r_ci * (r_ig * x.v_gi))));
                n[(index::TD, 0)] = 1.0;
            }
            PaperVector::Ntd2 => {
                set(&mut n, index::V, &a_g);
                set(&mut n, index::THETA_C, &(r_ci * w));
                n[(index::TD, 0)] = 1.0;
                features.for_each(|j| set(&mut n, index::feature(j), &(-x.v_gi)));
            }
        }
        n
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
