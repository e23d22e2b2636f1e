//! The information detector: how much information each calibration block receives from a window
//! of data, per direction, relative to the calibration prior.
//!
//! For a block `b` of the estimator's state, the information it receives with every other state
//! marginalized is the Schur complement of the information matrix `H` onto it,
//!
//! ```text
//!     M_b = H_bb - H_br H_rr^+ H_rb,
//! ```
//!
//! (`+`: pseudo-inverse, [`marginal_information`]). Equivalently, for a Gaussian with covariance
//! `P`, `M_b = (P_bb)^-1`, so an estimator in covariance form gets the information a window brought
//! as `(P_bb(end))^-1 - (P_bb(start))^-1` ([`information_from_covariance`]).
//!
//! A direction `u` (unit eigenvector of the received `M_b`, eigenvalue `lambda`) is *weak* when
//!
//! ```text
//!     lambda < ratio * u^T Lambda_prior u,      Lambda_prior = I / sigma_b^2,
//! ```
//!
//! `sigma_b` the block's 1-sigma in `sensor.toml` ([`CalibrationPrior`]): the window taught the
//! estimator less about `u` than a tenth (`ratio` = [`DEFAULT_RATIO`]) of what it knew before any
//! data. The comparison is in the block's own units, so it does not depend on the units of the other
//! blocks. Each estimator decides what its window is (the filter: the updates of the last
//! `window` seconds; the smoother: its keyframe window's measurements, without the prior).

use super::motion::MotionMonitorConfig;
use crate::dataset::CalibrationPrior;
use crate::trajectory::Motion;
use faer::{MatRef, Side};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// A direction is weak when the window's information along it is below this fraction of the prior
/// information along it. Fixed before any evaluation run: one tenth of the prior is a window that
/// would shrink the prior sigma by less than 5% (`1 / sqrt(1.1)`).
pub const DEFAULT_RATIO: f64 = 0.1;

/// Filter window (s): the information of the updates of the last second.
pub const DEFAULT_WINDOW: f64 = 1.0;

/// Size of the calibration error state `[theta_c, p_CI, t_d]`.
pub const CALIBRATION_DIM: usize = 7;

pub use crate::state::CalibrationBlock;

/// Settings of the information monitor, the same in both estimators (`[monitor]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InformationMonitorConfig {
    /// Measure the information and record the flags. Default off.
    pub detect: bool,
    /// Hold the calibration fixed along the flagged directions while they are flagged (turns the
    /// detection on). Default off.
    pub protect: bool,
    /// Which detector's directions protection holds ([`Hold`]). Default `information`.
    pub hold: Hold,
    /// The estimator's own motion classifier, run when protection holds the motion's directions
    /// (`hold = "motion"` or `"both"`; [`super::online`]). Default: the classifier's defaults.
    pub motion: MotionMonitorConfig,
    /// When the motion's class starts holding directions, first rewind the calibration along them
    /// to its estimate at the class's change point ([`super::rewind`], [`super::edges`]): what the
    /// classifier's latency let the motion do along them is undone. Only with `protect` and
    /// `hold = "motion"` or `"both"`. Default off.
    pub rewind: bool,
    /// Weak below `ratio` times the prior information (module docs). Default [`DEFAULT_RATIO`].
    pub ratio: f64,
    /// The filter's window (s): information received over the updates of this interval (of the
    /// updates so far during the first one, so that the monitor starts with every direction weak).
    /// Default [`DEFAULT_WINDOW`]. The smoother uses its keyframe window.
    pub window: f64,
    /// The 1-sigmas the received information is compared with; default `None`: the calibration
    /// prior of `sensor.toml`. For a run started from a tight prior (a previous calibration) whose
    /// flags should still mean "weak compared with the nominal uncertainty".
    pub reference: Option<ReferenceSigmas>,
}

/// The directions protection holds (`monitor.hold`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hold {
    /// Those the information detector flags (the default, as before `hold` existed).
    #[default]
    Information,
    /// Those the current motion class cannot support ([`super::directions`]), from the
    /// estimator's own states and IMU ([`super::online`]).
    Motion,
    /// The union of both (an orthonormal basis of the span, per block).
    Both,
}

impl Hold {
    /// Whether the information detector's flags are held.
    pub fn information(self) -> bool {
        matches!(self, Self::Information | Self::Both)
    }

    /// Whether the motion classifier's directions are held.
    pub fn motion(self) -> bool {
        matches!(self, Self::Motion | Self::Both)
    }
}

/// Which detector raised a flag.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FlagSource {
    /// The information detector (this module).
    #[default]
    Information,
    /// A direction the motion class cannot support, held by protection ([`super::online`]).
    Motion(Motion),
    /// A rewind along a direction the motion class cannot support ([`super::rewind`]); the flag's
    /// `information` is the correction along the direction (rad, m or s).
    Rewound(Motion),
}

impl FlagSource {
    /// The `reason` of its `degeneracy.csv` rows: `information`, or `motion-held:<class>` (distinct
    /// from the after-the-fact classifier's `motion:<class>`).
    pub fn reason(self) -> String {
        match self {
            Self::Information => "information".to_owned(),
            Self::Motion(motion) => format!("motion-held:{motion}"),
            Self::Rewound(motion) => format!("motion-rewound:{motion}"),
        }
    }
}

/// Per-block 1-sigmas of the reference information `I / sigma^2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSigmas {
    /// `theta_c` (rad).
    pub theta: f64,
    /// `p_CI` (m).
    pub p: f64,
    /// `t_d` (s).
    pub t_d: f64,
}

impl ReferenceSigmas {
    /// The sigmas of a calibration prior.
    pub fn of(prior: &CalibrationPrior) -> Self {
        Self {
            theta: prior.sigma_theta,
            p: prior.sigma_p,
            t_d: prior.sigma_t_d,
        }
    }

    /// The prior information `I / sigma^2` of `block` at these sigmas.
    pub fn information(&self, block: CalibrationBlock) -> DMatrix<f64> {
        let sigma = match block {
            CalibrationBlock::Rotation => self.theta,
            CalibrationBlock::Translation => self.p,
            CalibrationBlock::TimeOffset => self.t_d,
        };
        let n = block.range().len();
        DMatrix::identity(n, n) / (sigma * sigma)
    }
}

impl Default for InformationMonitorConfig {
    fn default() -> Self {
        Self {
            detect: false,
            protect: false,
            hold: Hold::Information,
            motion: MotionMonitorConfig::default(),
            rewind: false,
            ratio: DEFAULT_RATIO,
            window: DEFAULT_WINDOW,
            reference: None,
        }
    }
}

impl InformationMonitorConfig {
    /// Whether the monitor runs at all.
    pub fn is_active(&self) -> bool {
        self.detect || self.protect
    }

    /// The reference sigmas: `reference`, else those of `prior`.
    pub fn reference_sigmas(&self, prior: &CalibrationPrior) -> ReferenceSigmas {
        self.reference.unwrap_or_else(|| ReferenceSigmas::of(prior))
    }

    pub fn validate(&self) -> Result<(), String> {
        if let Some(r) = self.reference {
            if ![r.theta, r.p, r.t_d]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
            {
                return Err(format!("monitor.reference sigmas must be positive: {r:?}"));
            }
        }
        if self.rewind && !(self.protect && self.hold.motion()) {
            return Err(format!(
                "monitor.rewind = true needs monitor.protect = true and monitor.hold = \"motion\" or \"both\" (got protect = {}, hold = {})",
                self.protect,
                format!("{:?}", self.hold).to_lowercase()
            ));
        }
        if !(self.ratio.is_finite() && self.ratio > 0.0) {
            return Err(format!(
                "monitor.ratio must be positive, got {}",
                self.ratio
            ));
        }
        if !(self.window.is_finite() && self.window > 0.0) {
            return Err(format!(
                "monitor.window must be positive (s), got {}",
                self.window
            ));
        }
        self.motion
            .validate()
            .map_err(|e| e.replace("'monitor.", "'monitor.motion."))
    }
}

/// A weak direction of one calibration block at one verdict.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InformationFlag {
    /// IMU time of the verdict (s).
    pub t: f64,
    pub block: CalibrationBlock,
    /// Unit direction in the block's coordinates (`[1, 0, 0]` for `t_d`; sign arbitrary).
    pub direction: [f64; 3],
    /// Information the window gave along `direction` (eigenvalue of the received information).
    pub information: f64,
    /// Prior information along `direction`.
    pub prior_information: f64,
    /// The detector that raised it.
    #[serde(default)]
    pub source: FlagSource,
    /// For a rewind ([`FlagSource::Rewound`]): the time of the estimate it went back to (the
    /// snapshot at or before the class's change point, or the oldest one kept when none is that
    /// old); `None` for every other flag.
    #[serde(default)]
    pub rewound_to: Option<f64>,
}

/// Eigenvalues (ascending) and unit eigenvectors (columns) of the symmetric part of `m` (faer).
/// `None` if the eigensolver fails (non-finite input).
pub fn symmetric_eigen(m: &DMatrix<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let n = m.nrows();
    let symmetric = 0.5 * (m + m.transpose());
    let view = MatRef::from_column_major_slice(symmetric.as_slice(), n, n);
    let evd = view.self_adjoint_eigen(Side::Lower).ok()?;
    let s = evd.S().column_vector();
    let u = evd.U();
    Some((
        DVector::from_fn(n, |i, _| s[i]),
        DMatrix::from_fn(n, n, |i, j| u[(i, j)]),
    ))
}

/// `D^-1/2` of the diagonal `D` of `reference` (1 where an entry is not positive): the scaling that
/// makes an information matrix of mixed units comparable across coordinates.
pub fn diagonal_scale(reference: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_fn(reference.nrows(), |i, _| {
        let d = reference[(i, i)];
        if d > 0.0 {
            1.0 / d.sqrt()
        } else {
            1.0
        }
    })
}

/// The Schur complement `H_bb - H_br H_rr^+ H_rb` of the symmetric information `h` onto the entries
/// `block`, in the units of `h`.
///
/// Information matrices of a window without its prior are singular (the gauge, and the directions a
/// degenerate motion leaves), so `H_rr` is pseudo-inverted, not factored: `h` is first scaled by the
/// diagonal `d` of a full-rank `reference` (`Hs = D^-1/2 H D^-1/2`, `h` itself when it is of full
/// rank; the diagonal of a matrix that does not see a coordinate is round-off, which must not be
/// scaled to 1), then the eigenvalues of `Hs_rr` below `tolerance` times its largest are dropped, and
/// the result is scaled back, `M = D_b^1/2 Ms D_b^1/2`. `None` if the eigensolver fails.
pub fn marginal_information(
    h: &DMatrix<f64>,
    reference: &DMatrix<f64>,
    block: Range<usize>,
    tolerance: f64,
) -> Option<DMatrix<f64>> {
    let n = h.nrows();
    let scale = diagonal_scale(reference);
    let scaled = |i: usize, j: usize| 0.5 * (h[(i, j)] + h[(j, i)]) * scale[i] * scale[j];
    let rest: Vec<usize> = (0..n).filter(|i| !block.contains(i)).collect();
    let size = block.len();
    let h_rr = DMatrix::from_fn(rest.len(), rest.len(), |i, j| scaled(rest[i], rest[j]));
    let h_rb = DMatrix::from_fn(rest.len(), size, |i, j| scaled(rest[i], block.start + j));
    let (values, vectors) = symmetric_eigen(&h_rr)?;
    let largest = values.iter().copied().fold(0.0, f64::max);
    // H_br H_rr^+ H_rb = G^T G with G = diag(1/sqrt(lambda)) V^T H_rb over the kept eigenvalues.
    let mut g = vectors.transpose() * &h_rb;
    for (k, v) in values.iter().enumerate() {
        let kept = *v > tolerance * largest;
        g.row_mut(k)
            .scale_mut(if kept { 1.0 / v.sqrt() } else { 0.0 });
    }
    let m_scaled = DMatrix::from_fn(size, size, |i, j| scaled(block.start + i, block.start + j))
        - g.transpose() * g;
    Some(DMatrix::from_fn(size, size, |i, j| {
        m_scaled[(i, j)] / (scale[block.start + i] * scale[block.start + j])
    }))
}

/// The marginal information `P^-1` of a block from its marginal covariance `p` (Cholesky); `None`
/// when `p` is not positive definite (e.g. a block held fixed, whose covariance is zero).
pub fn information_from_covariance(p: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let symmetric = 0.5 * (p + p.transpose());
    let inverse = symmetric.cholesky()?.inverse();
    inverse.iter().all(|v| v.is_finite()).then_some(inverse)
}

/// The weak directions of `block` (module docs): the eigenpairs of the `received` information
/// whose eigenvalue is below `ratio` times the prior information along them, as flags at time `t`.
/// `None` if the eigensolver fails.
pub fn weak_directions(
    t: f64,
    block: CalibrationBlock,
    received: &DMatrix<f64>,
    prior_information: &DMatrix<f64>,
    ratio: f64,
) -> Option<Vec<InformationFlag>> {
    let (values, vectors) = symmetric_eigen(received)?;
    let flags = values
        .iter()
        .zip(vectors.column_iter())
        .filter_map(|(&information, u)| {
            let prior = u.dot(&(prior_information * u));
            let mut direction = [0.0; 3];
            direction[..u.len()].copy_from_slice(u.as_slice());
            (information < ratio * prior).then_some(InformationFlag {
                t,
                block,
                direction,
                information,
                prior_information: prior,
                source: FlagSource::Information,
                rewound_to: None,
            })
        })
        .collect();
    Some(flags)
}

/// Orthonormal basis `U` (`7 x k`, calibration coordinates) of the flagged directions. Directions
/// of different blocks are orthogonal by construction, those of one block are eigenvectors of one
/// symmetric matrix; the basis is still re-orthonormalized (QR) against round-off, dropping a
/// direction that is (numerically) in the span of the previous ones.
pub fn held_basis(flags: &[InformationFlag]) -> DMatrix<f64> {
    let mut columns: Vec<DVector<f64>> = Vec::new();
    for flag in flags {
        let range = flag.block.range();
        let mut u = DVector::zeros(CALIBRATION_DIM);
        for (k, i) in range.enumerate() {
            u[i] = flag.direction[k];
        }
        for c in &columns {
            let along = c.dot(&u);
            u -= c * along;
        }
        let norm = u.norm();
        if norm > 1e-6 {
            columns.push(u / norm);
        }
    }
    DMatrix::from_fn(CALIBRATION_DIM, columns.len(), |i, j| columns[j][i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::Calibration;

    fn prior() -> CalibrationPrior {
        CalibrationPrior {
            guess: Calibration {
                r_ci: crate::geometry::Rot3::identity(),
                p_ci: crate::geometry::Vec3::zeros(),
                t_d: 0.0,
            },
            sigma_theta: 0.04,
            sigma_p: 0.05,
            sigma_t_d: 0.02,
        }
    }

    /// A 6 x 6 information `H = J^T J` on `[x (3), y (3)]`: rows `10 (x - y)` (which `y` absorbs
    /// once marginalized), a direct row of `y` per axis, and rows `30 a^T x`, `30 b^T x` along the
    /// two directions orthogonal to the weak direction `w`.
    fn coupled_information(w: &DVector<f64>) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(9, 6);
        for i in 0..3 {
            j[(i, i)] = 10.0;
            j[(i, 3 + i)] = -10.0;
            j[(3 + i, 3 + i)] = 1.0;
        }
        // Two rows measuring x orthogonally to w.
        let a = w.cross(&DVector::from_column_slice(&[1.0, 0.0, 0.0]));
        let a = &a / a.norm();
        let b = w.cross(&a);
        for (r, d) in [a, b].iter().enumerate() {
            for i in 0..3 {
                j[(6 + r, i)] = 30.0 * d[i];
            }
        }
        j.transpose() * j
    }

    #[test]
    fn the_schur_complement_finds_the_direction_only_the_other_states_see() {
        let w = DVector::from_column_slice(&[0.0, 0.6, 0.8]);
        let h = coupled_information(&w);
        let m = marginal_information(&h, &h, 0..3, 1e-10).unwrap();
        // With y free, the (x - y) rows tell nothing about x: only the direct rows (900) remain, and
        // the y measurement (1 per axis) leaks through the coupling, 100 * 1 / (100 + 1).
        let leak = 100.0 / 101.0;
        assert!((w.dot(&(&m * &w)) - leak).abs() < 1e-9, "{m}");
        let (values, vectors) = symmetric_eigen(&m).unwrap();
        assert!((values[0] - leak).abs() < 1e-9);
        assert!(vectors.column(0).dot(&w).abs() > 1.0 - 1e-12);
        assert!(values[1] > 900.0);
        // The marginal information is the inverse of the marginal covariance.
        let p = h.clone().try_inverse().unwrap();
        let from_p = information_from_covariance(&p.view((0, 0), (3, 3)).into_owned()).unwrap();
        assert!((&from_p - &m).norm() < 1e-8 * m.norm());
    }

    #[test]
    fn a_singular_rest_is_pseudo_inverted() {
        // y (3) unobserved except through x - y: x's marginal information is zero, not round-off
        // blown up by a Cholesky of a singular H_rr.
        let mut j = DMatrix::zeros(3, 6);
        for i in 0..3 {
            j[(i, i)] = 1.0;
            j[(i, 3 + i)] = -1.0;
        }
        let h = j.transpose() * &j;
        let reference = &h + DMatrix::identity(6, 6);
        let m = marginal_information(&h, &reference, 0..3, 1e-10).unwrap();
        assert!(m.norm() < 1e-12, "{m}");
        assert!(information_from_covariance(&DMatrix::zeros(3, 3)).is_none());
    }

    #[test]
    fn weak_directions_are_those_below_the_ratio_of_the_prior() {
        let prior = prior();
        let block = CalibrationBlock::Translation;
        let lambda_prior = ReferenceSigmas::of(&prior).information(block);
        assert!((lambda_prior[(0, 0)] - 400.0).abs() < 1e-9);
        let w = DVector::from_column_slice(&[0.0, 0.6, 0.8]);
        // 39 < 0.1 * 400 along w, 41 along the others.
        let received = DMatrix::identity(3, 3) * 41.0 - &w * w.transpose() * 2.0;
        let flags = weak_directions(2.0, block, &received, &lambda_prior, DEFAULT_RATIO).unwrap();
        assert_eq!(flags.len(), 1);
        let f = flags[0];
        assert_eq!((f.t, f.block), (2.0, block));
        let d = DVector::from_column_slice(&f.direction);
        assert!(d.dot(&w).abs() > 1.0 - 1e-12);
        assert!((f.information - 39.0).abs() < 1e-9 && (f.prior_information - 400.0).abs() < 1e-9);
        let strong = DMatrix::identity(3, 3) * 41.0;
        assert!(weak_directions(0.0, block, &strong, &lambda_prior, 0.1)
            .unwrap()
            .is_empty());
        // t_d is one-dimensional: its direction is [+-1, 0, 0].
        let td = CalibrationBlock::TimeOffset;
        let td_prior = ReferenceSigmas::of(&prior).information(td);
        let flags = weak_directions(0.0, td, &DMatrix::zeros(1, 1), &td_prior, 0.1).unwrap();
        assert_eq!(flags[0].direction[0].abs(), 1.0);
    }

    #[test]
    fn the_held_basis_embeds_each_block_and_is_orthonormal() {
        let flag = |block, direction| InformationFlag {
            t: 0.0,
            block,
            direction,
            information: 0.0,
            prior_information: 1.0,
            source: FlagSource::Information,
            rewound_to: None,
        };
        let flags = [
            flag(CalibrationBlock::Translation, [0.0, 0.6, 0.8]),
            flag(CalibrationBlock::Translation, [0.0, 0.6, 0.8]),
            flag(CalibrationBlock::TimeOffset, [-1.0, 0.0, 0.0]),
            flag(CalibrationBlock::Rotation, [1.0, 0.0, 0.0]),
        ];
        let u = held_basis(&flags);
        assert_eq!(u.shape(), (7, 3));
        assert!((u.transpose() * &u - DMatrix::identity(3, 3)).norm() < 1e-12);
        assert_eq!(
            (u[(4, 0)], u[(5, 0)], u[(6, 1)], u[(0, 2)]),
            (0.6, 0.8, -1.0, 1.0)
        );
    }

    #[test]
    fn config_defaults_and_validation() {
        let c: InformationMonitorConfig = toml::from_str("protect = true").unwrap();
        assert!(c.is_active() && !c.detect && c.ratio == DEFAULT_RATIO);
        assert!(!InformationMonitorConfig::default().is_active());
        assert!(c.validate().is_ok());
        let bad = InformationMonitorConfig { ratio: 0.0, ..c };
        assert!(bad.validate().is_err());
        let tight = toml::from_str::<InformationMonitorConfig>(
            "[reference]\ntheta = 0.04\np = 0.05\nt_d = 0.0",
        )
        .unwrap();
        assert!(tight.validate().is_err());
        assert_eq!(c.reference_sigmas(&prior()), ReferenceSigmas::of(&prior()));
        assert!(toml::from_str::<InformationMonitorConfig>("rato = 1").is_err());
        assert_eq!(c.hold, Hold::Information);
        assert!(!c.rewind);
        let rewind = |text: &str| {
            toml::from_str::<InformationMonitorConfig>(&format!("rewind = true\n{text}"))
                .unwrap()
                .validate()
        };
        let error = rewind("protect = true").unwrap_err();
        assert!(error.contains("monitor.rewind") && error.contains("hold = information"));
        assert!(rewind("hold = \"motion\"").is_err(), "needs protect");
        assert!(rewind("protect = true\nhold = \"motion\"").is_ok());
        assert!(rewind("protect = true\nhold = \"both\"").is_ok());
        let both: InformationMonitorConfig = toml::from_str("hold = \"both\"").unwrap();
        assert!(both.hold.information() && both.hold.motion());
        let error = toml::from_str::<InformationMonitorConfig>("hold = \"motoin\"")
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("hold") && error.contains("motion"),
            "{error}"
        );
        let short = toml::from_str::<InformationMonitorConfig>("[motion]\nwindow_s = 0.0").unwrap();
        let error = short.validate().unwrap_err();
        assert!(error.contains("'monitor.motion.window_s'"), "{error}");
    }
}
