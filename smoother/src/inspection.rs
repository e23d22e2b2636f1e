//! What the window's information matrix says: its spectrum, numerical rank, the nullspace seen by
//! each calibration block, and the marginal information of each block.
//!
//! The matrix is the reduced one (features eliminated by the Schur complement, which keeps the
//! nullspace's projection on the remaining states), in the window layout: keyframes in MODEL order
//! `[theta, b_g, v, b_a, p]`, then `[theta_c, p_CI, t_d]`. Its units are mixed (rad, m, s), so it is
//! first scaled, `Hs = D^-1/2 H D^-1/2` with `D` the diagonal of a reference information of full
//! rank: the rank is decided on `Hs`, and a block's nullspace rank does not depend on the (diagonal)
//! scaling. For the measurement information the reference is the same window with its prior
//! ([`inspect_relative_to`]), never the matrix itself: a coordinate the measurements do not see at
//! all has a diagonal of round-off (`p_CI` along the axis of a one-axis rotation: 4e-25 next to
//! 1e5), and scaling it to 1 would make its round-off column look like information.

use crate::linear::symmetric_eigen;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use vicalib_shared::monitor::information::{diagonal_scale, marginal_information};

/// Eigenvalues of the scaled information below this fraction of the largest count as zero (the
/// singular values of the whitened, scaled Jacobian below 1e-5 of the largest). The observability
/// analysis cuts singular values at `RANK_THRESHOLD` = 1e-7 of the largest, i.e. eigenvalues at
/// 1e-14, which on `H` is the eigensolver's round-off (measured up to 8e-15 of the largest), so it
/// cannot be used here. This rule gives the analysis' calibration ranks on every motion and sensing
/// case but `constant-rate-accel` (local), whose two weak directions lie between the two cuts (the
/// test of that motion).
pub const RELATIVE_EIGENVALUE_TOLERANCE: f64 = 1e-10;

/// A null vector's component on a block below this (unit null vectors, scaled coordinates) is zero.
pub const NULL_COMPONENT_TOLERANCE: f64 = 1e-3;

/// The numerical rank of a symmetric positive semi-definite matrix from its eigenvalues.
pub fn numerical_rank(eigenvalues: &[f64]) -> usize {
    let largest = eigenvalues.iter().copied().fold(0.0, f64::max);
    eigenvalues
        .iter()
        .filter(|&&v| v > RELATIVE_EIGENVALUE_TOLERANCE * largest)
        .count()
}

/// Ranks of the nullspace projected on each calibration block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct BlockRanks {
    pub rotation: usize,
    pub translation: usize,
    pub time_offset: usize,
}

/// The information of one calibration block with every other state marginalized (Schur complement
/// onto it): its smallest eigenvalue and that direction, in the block's units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockMarginal {
    /// `rotation`, `translation` or `time_offset`.
    pub block: &'static str,
    pub min_eigenvalue: f64,
    pub direction: Vec<f64>,
    /// Eigenvalues (ascending) of the marginal information relative to the block's own
    /// (`D_b^-1/2 M D_b^-1/2`): 1 where marginalizing the other states loses nothing, 0 along a
    /// direction the other states can fully absorb.
    pub relative_eigenvalues: Vec<f64>,
}

/// The analysis of one information matrix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spectrum {
    pub dimension: usize,
    /// Eigenvalues of the scaled information, ascending.
    pub eigenvalues: Vec<f64>,
    pub rank: usize,
    pub nullity: usize,
    /// Smallest kept eigenvalue over the largest discarded one in magnitude (the square of the
    /// observability analysis' singular-value gap); `None` when one side is empty, infinite (JSON
    /// `null`) when the discarded ones are exactly zero.
    pub gap: Option<f64>,
    pub calibration_null_rank: BlockRanks,
    pub marginal: Vec<BlockMarginal>,
}

/// The window's information with and without the marginalization prior.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HessianReport {
    /// Camera stamp (s) of the newest keyframe: the end of the window.
    pub end_time: f64,
    pub keyframes: usize,
    pub with_prior: Spectrum,
    /// Measurement information only (IMU, features, global poses).
    pub measurements_only: Spectrum,
}

/// The calibration blocks: name, offset inside the calibration, size.
const BLOCKS: [(&str, usize, usize); 3] = [
    ("rotation", 0, 3),
    ("translation", 3, 3),
    ("time_offset", 6, 1),
];

/// Analyses a full-rank `h` (window layout, calibration at `calibration`), scaled by its own
/// diagonal. `None` if the eigensolver fails.
pub fn inspect(h: &DMatrix<f64>, calibration: usize) -> Option<Spectrum> {
    inspect_relative_to(h, h, calibration)
}

/// Analyses `h` scaled by the diagonal of `reference` (same layout, full rank; module docs).
/// `None` if the eigensolver fails.
pub fn inspect_relative_to(
    h: &DMatrix<f64>,
    reference: &DMatrix<f64>,
    calibration: usize,
) -> Option<Spectrum> {
    let (scaled, scale) = scaled_information(h, reference);
    let (values, vectors) = symmetric_eigen(&scaled)?;
    let n = h.nrows();
    let rank = numerical_rank(&values);
    let nullity = n - rank;
    let ranks = calibration_null_ranks(&vectors, calibration, nullity);
    let gap = eigenvalue_gap(&values, nullity);
    let marginal = BLOCKS
        .iter()
        .map(|&(name, offset, size)| {
            block_marginal(h, reference, &scale, calibration + offset, size, name)
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Spectrum {
        dimension: n,
        eigenvalues: values,
        rank,
        nullity,
        gap,
        calibration_null_rank: ranks,
        marginal,
    })
}

/// `lambda_nullity / max |lambda_i|, i < nullity` of ascending `values` ([`Spectrum::gap`]).
fn eigenvalue_gap(values: &[f64], nullity: usize) -> Option<f64> {
    let kept = *values.get(nullity)?;
    let discarded = values[..nullity].iter().map(|v| v.abs()).reduce(f64::max)?;
    Some(kept / discarded)
}

/// `Hs = D^-1/2 H D^-1/2` (symmetrized) with `D` the diagonal of `reference` (a zero diagonal entry
/// is not scaled), and the scale `D^-1/2`.
fn scaled_information(h: &DMatrix<f64>, reference: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let n = h.nrows();
    let scale = diagonal_scale(reference);
    let scaled = DMatrix::from_fn(n, n, |i, j| {
        0.5 * (h[(i, j)] + h[(j, i)]) * scale[i] * scale[j]
    });
    (scaled, scale)
}

/// Ranks of the span of the first `nullity` eigenvectors (columns of `vectors`, eigenvalues
/// ascending) projected on each calibration block: the singular values of the block's rows above
/// [`NULL_COMPONENT_TOLERANCE`].
fn calibration_null_ranks(
    vectors: &DMatrix<f64>,
    calibration: usize,
    nullity: usize,
) -> BlockRanks {
    let block_rank = |offset: usize, size: usize| {
        if nullity == 0 {
            return 0;
        }
        let rows = DMatrix::from_fn(size, nullity, |i, j| vectors[(calibration + offset + i, j)]);
        rows.singular_values()
            .iter()
            .filter(|&&s| s > NULL_COMPONENT_TOLERANCE)
            .count()
    };
    BlockRanks {
        rotation: block_rank(0, 3),
        translation: block_rank(3, 3),
        time_offset: block_rank(6, 1),
    }
}

/// `M = H_bb - H_br H_rr^+ H_rb` for the block at `offset..offset+size` (the shared
/// [`marginal_information`] on `h` scaled by `scale`, pseudo-inverse by the rank rule), in the
/// block's units, with its eigenvalues relative to the block's scale, `D_b^-1/2 M D_b^-1/2`.
fn block_marginal(
    h: &DMatrix<f64>,
    reference: &DMatrix<f64>,
    scale: &DVector<f64>,
    offset: usize,
    size: usize,
    name: &'static str,
) -> Option<BlockMarginal> {
    let m = marginal_information(
        h,
        reference,
        offset..offset + size,
        RELATIVE_EIGENVALUE_TOLERANCE,
    )?;
    let m_scaled = DMatrix::from_fn(size, size, |i, j| {
        m[(i, j)] * scale[offset + i] * scale[offset + j]
    });
    let (relative_eigenvalues, _) = symmetric_eigen(&m_scaled)?;
    let (values, vectors) = symmetric_eigen(&m)?;
    Some(BlockMarginal {
        block: name,
        min_eigenvalue: values[0],
        direction: vectors.column(0).iter().copied().collect(),
        relative_eigenvalues,
    })
}

#[cfg(test)]
mod tests {
    //! The window's calibration nullspace (measurement information only) at the true states of
    //! noise-free simulations, against the paper's Table I (MODEL.md) and the observability
    //! analysis (`vicalib observability`, docs/OBSERVABILITY.md), as measured: random motion
    //! leaves no calibration direction unobservable; pure translation leaves `p_CI`; one-axis
    //! rotation leaves `p_CI` along the axis; circular planar motion (constant `w_I`, `v_I`) leaves
    //! `t_d`, and more of the extrinsics than the table says (see its test). For `static`,
    //! `straight-line`, `constant-rate-accel` and `one-axis-translation-two-axis-rotation` both
    //! sensing cases (local, local + global pose) are checked against the analysis' projected ranks
    //! `R / p / t_d`; they agree except `constant-rate-accel` locally, where the two rank rules part
    //! the same spectrum differently (its test).

    use super::*;
    use crate::initial::initial_state;
    use crate::{Smoother, SmootherConfig};
    use vicalib_shared::dataset::Dataset;
    use vicalib_shared::geometry::{skew, Vec3};
    use vicalib_shared::imu::{interpolate, ImuNoise};
    use vicalib_shared::observability::RANK_THRESHOLD;
    use vicalib_shared::sensors::{inverse_depth_from_global, ImuPose};
    use vicalib_shared::sim::{simulate, SimConfig};
    use vicalib_shared::trajectory::Motion;

    /// Keyframes of the inspected window: 4 s, long enough for the weak directions of the IMU to
    /// separate from the null ones.
    const WINDOW: usize = 40;

    /// Noise-free data whose initial calibration is the truth; the estimator's sigmas nonzero.
    fn noise_free(motion: Motion) -> Dataset {
        sensed(motion, false)
    }

    /// [`noise_free`], with global poses if `global_pose` (sigmas: the simulator's defaults).
    fn sensed(motion: Motion, global_pose: bool) -> Dataset {
        let config = SimConfig {
            motion,
            duration: Some(WINDOW as f64 / 10.0 + 1.0),
            measure_global_pose: global_pose,
            ..SimConfig::default()
        };
        let sigmas = config.global_pose;
        let mut data = simulate(&config.noise_free()).unwrap();
        data.sensor.camera.pixel_sigma = 1.0;
        data.sensor.imu.noise = ImuNoise::default();
        if let Some(g) = data.sensor.global_pose.as_mut() {
            g.sigma_theta = sigmas.sigma_theta;
            g.sigma_p = sigmas.sigma_p;
        }
        data.sensor.calibration_initial.guess = data.sensor.calibration_truth.unwrap();
        data
    }

    /// The first full window of `data` with every state (keyframes, calibration, inverse depths)
    /// set to the truth, its measurement information and its information with the prior.
    fn truth_window(data: &Dataset) -> (Smoother<'_>, DMatrix<f64>, DMatrix<f64>) {
        let config = SmootherConfig {
            window: WINDOW,
            ..SmootherConfig::default()
        };
        let mut smoother = Smoother::new(data, &config).unwrap();
        for frame in &data.frames {
            smoother.add_frame(frame).unwrap();
            if smoother.window_len() == config.window {
                break;
            }
        }
        let window = smoother.window.as_mut().unwrap();
        window.calibration = data.sensor.calibration_truth.unwrap();
        for k in &mut window.keyframes {
            let noise = &data.sensor.imu.noise;
            k.state = initial_state(&data.groundtruth, &data.imu, noise, k.t).unwrap();
        }
        let first = window.keyframes[0].id;
        for f in window.features.values_mut() {
            let anchor = &window.keyframes[(f.anchor - first) as usize];
            let pose = ImuPose {
                r_ig: anchor.state.r_ig,
                p_gi: anchor.state.p_gi,
            };
            let p_gf = data
                .landmarks
                .iter()
                .find(|l| l.id == f.track)
                .unwrap()
                .p_gf;
            f.params = inverse_depth_from_global(&pose, &window.calibration, &p_gf).unwrap();
        }
        let h = smoother.information(false).unwrap().unwrap();
        let reference = smoother.information(true).unwrap().unwrap();
        (smoother, h, reference)
    }

    /// The inspection of the measurement information of the truth window, with global poses if
    /// `global_pose` (without them the gauge, yaw and position, is null).
    fn measured(motion: Motion, global_pose: bool) -> Spectrum {
        let data = sensed(motion, global_pose);
        let (smoother, h, reference) = truth_window(&data);
        let c = smoother.window.as_ref().unwrap().calibration_offset();
        let spectrum = inspect_relative_to(&h, &reference, c).unwrap();
        if !global_pose {
            assert!(spectrum.nullity >= 4, "gauge: nullity {}", spectrum.nullity);
        }
        spectrum
    }

    /// `(R_CI, p_CI, t_d)` null ranks, local and with global pose.
    fn both_cases(motion: Motion) -> [(usize, usize, usize); 2] {
        [false, true].map(|global_pose| {
            let r = measured(motion, global_pose).calibration_null_rank;
            (r.rotation, r.translation, r.time_offset)
        })
    }

    /// `v^T H v / v^T D v` (`D` the diagonal of `reference`) of the body-frame tilt `dtheta` of
    /// every keyframe, absorbed by the biases and undone by the extrinsic rotation: with
    /// `R_GI -> R_GI Exp(dtheta)` the gyro predicts `Exp(-dtheta) w`, the accelerometer
    /// `Exp(-dtheta) a_m`, so `b_g += [dtheta]x w_m`, `b_a += [dtheta]x a_m` keep both readings
    /// (to first order), and `theta_c = -R_CI dtheta` keeps every camera pose. It is null exactly
    /// when `w_m` and `a_m` are constant in {I}.
    fn tilt_quotient(motion: Motion, dtheta: &Vec3) -> f64 {
        let data = noise_free(motion);
        let (smoother, h, reference) = truth_window(&data);
        let window = smoother.window.as_ref().unwrap();
        let mut v = DVector::zeros(h.nrows());
        for (i, k) in window.keyframes.iter().enumerate() {
            let a_m = interpolate(&data.imu, k.t).unwrap().a;
            let o = 15 * i;
            v.fixed_rows_mut::<3>(o).copy_from(dtheta);
            v.fixed_rows_mut::<3>(o + 3)
                .copy_from(&(skew(dtheta) * k.w_m));
            v.fixed_rows_mut::<3>(o + 9)
                .copy_from(&(skew(dtheta) * a_m));
        }
        let c = window.calibration_offset();
        v.fixed_rows_mut::<3>(c)
            .copy_from(&-(window.calibration.r_ci * dtheta));
        let weight: f64 = (0..v.len()).map(|i| v[i] * v[i] * reference[(i, i)]).sum();
        v.dot(&(&h * &v)) / weight
    }

    #[test]
    fn random_motion_observes_the_whole_calibration() {
        assert_eq!(both_cases(Motion::Random), [(0, 0, 0), (0, 0, 0)]);
    }

    #[test]
    fn pure_translation_leaves_the_whole_translation() {
        assert_eq!(both_cases(Motion::PureTranslation), [(0, 3, 0), (0, 3, 0)]);
    }

    #[test]
    fn one_axis_rotation_leaves_the_translation_along_the_axis() {
        assert_eq!(both_cases(Motion::OneAxisRotation), [(0, 1, 0), (0, 1, 0)]);
    }

    /// Measured: `t_d`, the whole `R_CI` and the whole `p_CI` are in the nullspace. Table I says
    /// `R_CI` is observable; beyond `N_td` (`theta_c` along `w`), the two body-frame tilts
    /// perpendicular to `w` are null here ([`tilt_quotient`]: `w_I` and `a_I` are constant), a
    /// coupling of orientation, biases and `R_CI` the table's analysis does not list (the
    /// observability analysis measures the same 3 / 3 / 1). With global pose the tilts are held:
    /// 1 / 3 / 1, as the analysis.
    #[test]
    fn circular_planar_motion_leaves_the_time_offset_and_more() {
        assert_eq!(both_cases(Motion::CircularPlanar), [(3, 3, 1), (1, 3, 1)]);
    }

    #[test]
    fn a_tilt_is_null_in_circular_planar_motion_only() {
        // The rotation axis is IMU y, so x and z are the tilts.
        for axis in [Vec3::x(), Vec3::z()] {
            let circular = tilt_quotient(Motion::CircularPlanar, &axis);
            let random = tilt_quotient(Motion::Random, &axis);
            assert!(circular < 1e-12, "circular planar: {circular:e}");
            assert!(random > 1e-6, "random: {random:e}");
        }
    }

    /// Without motion no feature has parallax: none passes the depth check
    /// ([`MAX_RELATIVE_DEPTH_SIGMA`](crate::normal_equations::MAX_RELATIVE_DEPTH_SIGMA)), so the
    /// window holds IMU (and global pose) information only and no calibration direction is seen:
    /// the analysis' 3 / 3 / 1 in both cases, here because the camera rows are absent altogether.
    #[test]
    fn static_motion_leaves_the_whole_calibration() {
        let data = noise_free(Motion::Static);
        let (smoother, _, _) = truth_window(&data);
        let window = smoother.window.as_ref().unwrap();
        assert!(!window.features.is_empty());
        assert!(window.features.values().all(|f| !f.active));
        assert_eq!(both_cases(Motion::Static), [(3, 3, 1), (3, 3, 1)]);
    }

    #[test]
    fn straight_line_leaves_the_translation_the_time_offset_and_the_rotation_locally() {
        assert_eq!(both_cases(Motion::StraightLine), [(3, 3, 1), (1, 3, 1)]);
    }

    #[test]
    fn one_axis_translation_with_two_axis_rotation_observes_the_whole_calibration() {
        assert_eq!(
            both_cases(Motion::OneAxisTranslationTwoAxisRotation),
            [(0, 0, 0), (0, 0, 0)]
        );
    }

    /// With global pose, as the analysis: `p_CI` along the axis. Locally the analysis finds
    /// 1 / 3 / 1 (nullity 10, docs/OBSERVABILITY.md) and this rule 3 / 3 / 1 (nullity 12): the
    /// window has exactly the analysis' 10 null directions (round-off: |eigenvalue| at most 8e-15 of
    /// the largest, inside the analysis' rule 1e-14 = 1e-7 squared; over them the ranks are the analysis' 1 / 3 / 1) and two weak ones, at 1.7e-12 and
    /// 3.7e-11 of the largest (singular values 1.3e-6 and 6.1e-6 of the largest), that move the
    /// tilts of `R_CI` (measured for this 4 s window). The rule here counts eigenvalues below 1e-10
    /// (singular values below 1e-5) as zero and the analysis singular values below 1e-7, so both see
    /// the same spectrum and part it differently: a weak direction, not a model difference.
    #[test]
    fn constant_rate_accel_has_the_analysis_nullspace_and_two_weak_tilts() {
        assert_eq!(both_cases(Motion::ConstantRateAccel)[1], (0, 1, 0));
        let data = noise_free(Motion::ConstantRateAccel);
        let (smoother, h, reference) = truth_window(&data);
        let c = smoother.window.as_ref().unwrap().calibration_offset();
        let spectrum = inspect_relative_to(&h, &reference, c).unwrap();
        let r = spectrum.calibration_null_rank;
        assert_eq!(
            (spectrum.nullity, r.rotation, r.translation, r.time_offset),
            (12, 3, 3, 1)
        );

        let (scaled, _) = scaled_information(&h, &reference);
        let (values, vectors) = symmetric_eigen(&scaled).unwrap();
        let largest = values[values.len() - 1];
        let analysis_rule = RANK_THRESHOLD.powi(2) * largest;
        let exact = values.iter().filter(|&&v| v <= analysis_rule).count();
        assert_eq!(exact, 10);
        assert!(values[..10].iter().all(|v| v.abs() < analysis_rule));
        for weak in &values[10..12] {
            let relative = weak / largest;
            assert!((1e-13..1e-10).contains(&relative), "{relative:e}");
        }
        let r = calibration_null_ranks(&vectors, c, exact);
        assert_eq!((r.rotation, r.translation, r.time_offset), (1, 3, 1));
    }

    #[test]
    fn rank_rule_counts_eigenvalues_above_the_relative_tolerance() {
        assert_eq!(numerical_rank(&[1e-14, 1e-3, 1.0]), 2);
        assert_eq!(numerical_rank(&[0.0, 0.0]), 0);
    }
}
