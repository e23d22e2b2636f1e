//! The MSCKF feature update.
//!
//! For each feature whose track is used (ended, or reaching the oldest clone):
//!
//! 1. triangulate it from the current clone estimates ([`triangulate`]);
//! 2. stack, per observation from clone `k`, the whitened residual `r = (z - h(x_hat)) / sigma` and
//!    Jacobian rows of the shared model [`feature_measurement`] on the feature, the extrinsics
//!    `[theta_c, p_CI]` and the clone `[theta, p_GI]` (at the clones' first estimates with FEJ). The
//!    time offset enters through the clones (their covariance carries the `t_d` column), so it has
//!    no column here;
//! 3. project the feature out: Householder reflections `Q^T` with `Q^T H_f = [R_f; 0]`, applied to
//!    `[H_f | H_x | r]`; the rows below the first three are `[0 | H_o | r_o]` with `H_o = A^T H_x`,
//!    `A` the left nullspace of `H_f`;
//! 4. gate: `r_o^T (H_o P H_o^T + I)^-1 r_o` below the chi-squared quantile of `rows - 3` degrees of
//!    freedom at the configured confidence.
//!
//! The accepted rows are stacked on the columns `[theta_c, p_CI, t_d, clones]`; when they outnumber
//! those columns, they are compressed by the QR factorization of `[H | r]` (whitened noise stays
//! `N(0, I)` under an orthogonal transform), and the EKF update follows ([`update`]).
//!
//! Iterated (`iterate`, after a calibration restart: `reinitialization.relinearize_updates`): one
//! Gauss-Newton step of the iterated EKF. From the update's result `x_1` the same features are
//! triangulated again and their rows rebuilt there (`H_1`, `r_1 = z - h(x_1)`, ungated: the gate
//! chose them at `x_0`), and the update is made again from the prior `x_0, P_0` with the residual
//! `r_1 + H_1 (x_1 [-] x_0)`, so that it is linearized at the better estimate. With FEJ the clone
//! columns keep their first-estimate Jacobians in both passes, so what is re-linearized is the
//! feature (re-triangulated), the calibration columns and the residual. A feature that no longer
//! triangulates at `x_1` keeps its rows at `x_0`. After a restart the
//! calibration is far from the optimum at the restart sigmas, and the plain update's linearization
//! error there moved the IMU state (docs/RELIABILITY.md, "Sensor faults").

use crate::chi2::Chi2Table;
use crate::config::TriangulationConfig;
use crate::error::FilterError;
use crate::protection::{update, CalibrationChange};
use crate::state::{FilterState, CLONE_DIM};
use crate::tracks::TrackObservation;
use crate::triangulation::{triangulate, Sensor, View};
use nalgebra::{DMatrix, DMatrixViewMut, DVector};
use vicalib_shared::sensors::feature_measurement;
use vicalib_shared::state::index;

/// Columns of the feature block before the clones: feature (3), `theta_c` (3), `p_CI` (3).
const FEATURE_COLS: usize = 3;
const CALIB_COLS: usize = 6;
/// First error-state column an MSCKF update touches (`theta_c`).
const FIRST_COLUMN: usize = index::THETA_C;

/// What one call of [`MsckfUpdater::update`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UpdateStats {
    /// Features whose rows entered the update.
    pub used: usize,
    /// Features with too few observations in the window.
    pub too_short: usize,
    /// Features rejected by the triangulation.
    pub not_triangulated: usize,
    /// Features rejected by the chi-squared gate.
    pub gated: usize,
    /// Rows of the update after compression.
    pub rows: usize,
}

/// The MSCKF update with its reusable buffers.
#[derive(Clone, Debug)]
pub struct MsckfUpdater {
    chi2: Chi2Table,
    min_track_length: usize,
    triangulation: TriangulationConfig,
    fej: bool,
    views: Vec<View>,
    clone_index: Vec<usize>,
    block: Vec<f64>,
    reflectors: Reflectors,
    gate: InnovationGate,
    /// Accepted rows, row-major, `[H | r]` over the update columns `[theta_c, p_CI, t_d, clones]`.
    stacked: Vec<f64>,
}

impl MsckfUpdater {
    pub fn new(
        confidence: f64,
        window: usize,
        min_track_length: usize,
        triangulation: TriangulationConfig,
        fej: bool,
    ) -> Self {
        Self {
            chi2: Chi2Table::new(confidence, 3 * window),
            min_track_length,
            triangulation,
            fej,
            views: Vec::new(),
            clone_index: Vec::new(),
            block: Vec::new(),
            reflectors: Reflectors::default(),
            gate: InnovationGate::default(),
            stacked: Vec::new(),
        }
    }

    /// Updates `state` with the given tracks (observations of frames that are not clones any more
    /// are ignored), holding the calibration along the columns of `held` ([`crate::protection`]);
    /// with `iterate`, once more linearized at the result (module docs). Returns the calibration
    /// covariance around the update, `None` when no row was used.
    pub fn update<'a>(
        &mut self,
        state: &mut FilterState,
        tracks: impl IntoIterator<Item = &'a [TrackObservation]>,
        sensor: &Sensor,
        held: Option<&DMatrix<f64>>,
        iterate: bool,
    ) -> Result<(UpdateStats, Option<CalibrationChange>), FilterError> {
        let mut stats = UpdateStats::default();
        let width = state.dim() - FIRST_COLUMN;
        self.stacked.clear();
        let mut used = Vec::new();
        for track in tracks {
            match self.feature_rows(state, track, sensor, width, true) {
                Outcome::Used => {
                    stats.used += 1;
                    if iterate {
                        used.push(track);
                    }
                }
                Outcome::TooShort => stats.too_short += 1,
                Outcome::NotTriangulated => stats.not_triangulated += 1,
                Outcome::Gated => stats.gated += 1,
            }
        }
        let Some((h, r)) = self.compressed(width) else {
            return Ok((stats, None));
        };
        stats.rows = h.nrows();
        let prior = iterate.then(|| state.clone());
        let change = update(state, FIRST_COLUMN, &h, &r, "MSCKF update", held)?;
        let Some(prior) = prior else {
            return Ok((stats, Some(change)));
        };
        self.relinearized_rows(&prior, state, &used, sensor, width);
        let Some((h, r)) = self.compressed(width) else {
            return Ok((stats, Some(change)));
        };
        stats.rows = h.nrows();
        *state = prior;
        let change = update(state, FIRST_COLUMN, &h, &r, "MSCKF update", held)?;
        Ok((stats, Some(change)))
    }

    /// The rows of the iterated update (module docs) in `stacked`: each feature's rebuilt at `at`,
    /// its residual corrected by `H_1 (at [-] prior)`; a feature that no longer triangulates there
    /// keeps its rows at `prior` (linearized at `x_0`, they need no correction).
    fn relinearized_rows(
        &mut self,
        prior: &FilterState,
        at: &FilterState,
        used: &[&[TrackObservation]],
        sensor: &Sensor,
        width: usize,
    ) {
        let moved = at.difference(prior);
        let moved = moved.rows(FIRST_COLUMN, width);
        let stride = width + 1;
        self.stacked.clear();
        for track in used {
            let start = self.stacked.len();
            if self.feature_rows(at, track, sensor, width, false) != Outcome::Used {
                self.feature_rows(prior, track, sensor, width, false);
                continue;
            }
            for row in self.stacked[start..].chunks_exact_mut(stride) {
                let correction: f64 = row[..width]
                    .iter()
                    .zip(moved.iter())
                    .map(|(h, d)| h * d)
                    .sum();
                row[width] += correction;
            }
        }
    }

    /// The stacked rows as `(H, r)`, compressed by QR when they outnumber the columns; `None`
    /// without rows.
    fn compressed(&self, width: usize) -> Option<(DMatrix<f64>, DVector<f64>)> {
        let rows = self.stacked.len() / (width + 1);
        if rows == 0 {
            return None;
        }
        let mut hr = DMatrix::from_row_slice(rows, width + 1, &self.stacked);
        if rows > width {
            hr = nalgebra::linalg::QR::new(hr)
                .r()
                .rows(0, width)
                .into_owned();
        }
        let h = hr.columns(0, width).into_owned();
        let r = DVector::from_column_slice(hr.column(width).as_slice());
        Some((h, r))
    }

    /// Builds and projects the rows of one feature and, with `gate`, gates them; appends them to
    /// `stacked`.
    fn feature_rows(
        &mut self,
        state: &FilterState,
        track: &[TrackObservation],
        sensor: &Sensor,
        width: usize,
        gate: bool,
    ) -> Outcome {
        self.views.clear();
        self.clone_index.clear();
        for o in track {
            if let Ok(k) = state.clones.binary_search_by_key(&o.frame, |c| c.frame) {
                self.views.push(View {
                    pose: state.clones[k].pose,
                    z: o.z,
                });
                self.clone_index.push(k);
            }
        }
        let n_obs = self.views.len();
        if n_obs < self.min_track_length {
            return Outcome::TooShort;
        }
        let calibration = &state.calibration;
        let Ok(feature) = triangulate(&self.views, sensor, calibration, &self.triangulation) else {
            return Outcome::NotTriangulated;
        };
        let dim = sensor.kind.dim();
        let rows = dim * n_obs;
        let cols = FEATURE_COLS + CALIB_COLS + CLONE_DIM * n_obs + 1;
        self.block.clear();
        self.block.resize(rows * cols, 0.0);
        let mut block = DMatrixViewMut::from_slice(&mut self.block, rows, cols);
        for (i, (view, &k)) in self.views.iter().zip(&self.clone_index).enumerate() {
            let clone = &state.clones[k];
            let predict = |first_estimate: bool| {
                feature_measurement(
                    sensor.kind,
                    &sensor.camera,
                    &clone.at_measurement(first_estimate),
                    calibration,
                    &feature.p_gf,
                )
            };
            let (Some(current), Some(linearized)) = (predict(false), predict(self.fej)) else {
                return Outcome::NotTriangulated;
            };
            let j = &linearized.jacobians;
            let c0 = FEATURE_COLS + CALIB_COLS + CLONE_DIM * i;
            for row in 0..dim {
                let w = 1.0 / sensor.sigma[row];
                let r = i * dim + row;
                for c in 0..3 {
                    block[(r, c)] = w * j.p_gf[(row, c)];
                    block[(r, 3 + c)] = w * j.theta_c[(row, c)];
                    block[(r, 6 + c)] = w * j.p_ci[(row, c)];
                    block[(r, c0 + c)] = w * j.theta[(row, c)];
                    block[(r, c0 + 3 + c)] = w * j.p_gi[(row, c)];
                }
                block[(r, cols - 1)] = w * (view.z[row] - current.observation.z[row]);
            }
        }
        // The innovation covariance before the projection, from the sparse H_x, then the projection.
        let innovation = &mut self.gate;
        if gate {
            innovation.unprojected(state, &block, &self.clone_index, dim);
        }
        householder_on_first_columns(&mut block, FEATURE_COLS, &mut self.reflectors);
        let projected = block.view(
            (FEATURE_COLS, FEATURE_COLS),
            (rows - FEATURE_COLS, cols - FEATURE_COLS),
        );
        let residual = projected.column(projected.ncols() - 1);
        if gate && !innovation.passes(&self.reflectors, &residual, &self.chi2) {
            return Outcome::Gated;
        }
        // Scatter into the update columns: extrinsics, t_d (no column), then each observing clone.
        let stride = width + 1;
        for r in 0..projected.nrows() {
            let start = self.stacked.len();
            self.stacked.resize(start + stride, 0.0);
            let out = &mut self.stacked[start..];
            for c in 0..CALIB_COLS {
                out[c] = projected[(r, c)];
            }
            for (i, &k) in self.clone_index.iter().enumerate() {
                let dst = FilterState::clone_offset(k) - FIRST_COLUMN;
                for c in 0..CLONE_DIM {
                    out[dst + c] = projected[(r, CALIB_COLS + CLONE_DIM * i + c)];
                }
            }
            out[width] = projected[(r, projected.ncols() - 1)];
        }
        Outcome::Used
    }
}

/// The chi-squared gate of one feature, with its reusable buffers.
///
/// `S = H_o P H_o^T + I` with `H_o = A^T H_x` is formed as `A^T (H_x P H_x^T) A + I`: each row of `H_x`
/// has only 12 non-zeros (extrinsics and one clone), so `H_x P H_x^T` costs a fraction of a dense
/// product, and `A^T . A` is the feature's three Householder reflections applied on both sides.
#[derive(Clone, Debug, Default)]
struct InnovationGate {
    /// Error-state column of each column of `H_x`.
    columns: Vec<usize>,
    /// The covariance of those columns, column-major `k x k`.
    covariance: Vec<f64>,
    /// `H_x P`, row-major `rows x k`.
    hp: Vec<f64>,
    /// `H_x P H_x^T` (`rows x rows`), projected in place.
    s: DMatrix<f64>,
}

impl InnovationGate {
    /// `H_x P H_x^T` of the raw feature block `[H_f | H_x | r]` (observation `i` in rows
    /// `dim i ..`, its clone in columns `6 + 6 i ..` of `H_x`).
    fn unprojected(
        &mut self,
        state: &FilterState,
        block: &DMatrixViewMut<f64>,
        clones: &[usize],
        dim: usize,
    ) {
        self.columns.clear();
        self.columns.extend(FIRST_COLUMN..FIRST_COLUMN + CALIB_COLS);
        for &clone in clones {
            let o = FilterState::clone_offset(clone);
            self.columns.extend(o..o + CLONE_DIM);
        }
        let k = self.columns.len();
        self.covariance.clear();
        for &gc in &self.columns {
            let column = state.covariance.column(gc);
            self.covariance
                .extend(self.columns.iter().map(|&gr| column[gr]));
        }
        let rows = block.nrows();
        // Columns of H_x holding row r's non-zeros: the extrinsics and the row's clone.
        let clone_of = |r: usize| CALIB_COLS + CLONE_DIM * (r / dim);
        self.hp.clear();
        self.hp.resize(rows * k, 0.0);
        for r in 0..rows {
            let out = &mut self.hp[r * k..(r + 1) * k];
            let clone = clone_of(r);
            for c in (0..CALIB_COLS).chain(clone..clone + CLONE_DIM) {
                let h = block[(r, FEATURE_COLS + c)];
                for (o, p) in out.iter_mut().zip(&self.covariance[c * k..(c + 1) * k]) {
                    *o += h * p;
                }
            }
        }
        self.s.resize_mut(rows, rows, 0.0);
        for r2 in 0..rows {
            let clone = clone_of(r2);
            let mut h = [0.0; CALIB_COLS + CLONE_DIM];
            for (i, c) in (0..CALIB_COLS).chain(clone..clone + CLONE_DIM).enumerate() {
                h[i] = block[(r2, FEATURE_COLS + c)];
            }
            for r1 in 0..rows {
                let hp = &self.hp[r1 * k..(r1 + 1) * k];
                let calib: f64 = (0..CALIB_COLS).map(|c| hp[c] * h[c]).sum();
                let own: f64 = (0..CLONE_DIM)
                    .map(|c| hp[clone + c] * h[CALIB_COLS + c])
                    .sum();
                self.s[(r1, r2)] = calib + own;
            }
        }
    }

    /// Projects `S` with the reflections and tests `r_o^T (S_o + I)^-1 r_o` against the quantile.
    fn passes(
        &mut self,
        reflectors: &Reflectors,
        residual: &nalgebra::DVectorView<f64>,
        chi2: &Chi2Table,
    ) -> bool {
        reflectors.apply_on_both_sides(&mut self.s);
        let count = reflectors.count;
        let m = self.s.nrows() - count;
        let mut s_o = self.s.view((count, count), (m, m)).into_owned();
        for i in 0..m {
            s_o[(i, i)] += 1.0;
        }
        let Some(chol) = nalgebra::Cholesky::new(s_o) else {
            return false;
        };
        let r = residual.into_owned();
        r.dot(&chol.solve(&r)) <= chi2.get(m)
    }
}

/// Householder reflections `I - 2 v v^T / (v^T v)`, the `j`-th acting on rows `j..`.
#[derive(Clone, Debug, Default)]
struct Reflectors {
    count: usize,
    rows: usize,
    /// `v_j` in `vectors[j * rows + j..(j + 1) * rows]`.
    vectors: Vec<f64>,
    /// `2 / (v_j^T v_j)`, zero for an identity reflection.
    scale: Vec<f64>,
}

impl Reflectors {
    /// `S <- H_last ... H_0 S H_0 ... H_last` (each `H_j` symmetric).
    fn apply_on_both_sides(&self, s: &mut DMatrix<f64>) {
        for j in 0..self.count {
            let v = &self.vectors[j * self.rows + j..(j + 1) * self.rows];
            let f = self.scale[j];
            if f == 0.0 {
                continue;
            }
            for c in 0..self.rows {
                let col = &mut s.column_mut(c);
                let tail = &mut col.as_mut_slice()[j..];
                let d: f64 = f * v.iter().zip(tail.iter()).map(|(a, b)| a * b).sum::<f64>();
                tail.iter_mut().zip(v).for_each(|(t, x)| *t -= d * x);
            }
            for r in 0..self.rows {
                let d: f64 = f * v
                    .iter()
                    .enumerate()
                    .map(|(i, x)| x * s[(r, j + i)])
                    .sum::<f64>();
                for (i, x) in v.iter().enumerate() {
                    s[(r, j + i)] -= d * x;
                }
            }
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    Used,
    TooShort,
    NotTriangulated,
    Gated,
}

/// Householder QR of the first `count` columns of `m`, applied to all its columns in place: after
/// it, `m[.., ..count]` is upper triangular and the rows from `count` on hold the projection of the
/// other columns onto the left nullspace of the original first columns. The reflections are kept in
/// `reflectors`.
fn householder_on_first_columns(
    m: &mut DMatrixViewMut<f64>,
    count: usize,
    reflectors: &mut Reflectors,
) {
    let (rows, cols) = m.shape();
    let count = count.min(rows);
    reflectors.count = count;
    reflectors.rows = rows;
    reflectors.vectors.clear();
    reflectors.vectors.resize(count * rows, 0.0);
    reflectors.scale.clear();
    reflectors.scale.resize(count, 0.0);
    for j in 0..count {
        let v = &mut reflectors.vectors[j * rows + j..(j + 1) * rows];
        for (i, x) in v.iter_mut().enumerate() {
            *x = m[(j + i, j)];
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        v[0] -= if v[0] > 0.0 { -norm } else { norm };
        let scale = 2.0 / v.iter().map(|x| x * x).sum::<f64>();
        reflectors.scale[j] = scale;
        for c in j..cols {
            let dot: f64 = v.iter().enumerate().map(|(i, x)| x * m[(j + i, c)]).sum();
            for (i, x) in v.iter().enumerate() {
                m[(j + i, c)] -= scale * dot * x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::PoseClone;
    use vicalib_shared::geometry::{Rot3, Vec3};
    use vicalib_shared::sensors::ImuPose;
    use vicalib_shared::state::{Calibration, ImuState};

    /// A state with `clones` clones and a dense random SPD covariance.
    fn state_with(clones: usize) -> FilterState {
        let pose = ImuPose {
            r_ig: Rot3::identity(),
            p_gi: Vec3::zeros(),
        };
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let imu = ImuState::at_rest(Rot3::identity(), Vec3::zeros());
        let mut s = FilterState::new(0.0, imu, calibration, DMatrix::identity(22, 22));
        for frame in 0..clones as u64 {
            s.clones.push_back(PoseClone::at_rest(frame, pose));
        }
        let n = s.dim();
        let a = DMatrix::from_fn(n, n, |i, j| {
            (((i * 131 + j * 71) % 97) as f64 / 48.5 - 1.0) * 0.3
        });
        s.covariance = &a * a.transpose() + DMatrix::identity(n, n) * 0.05;
        s
    }

    /// One update of a calibration 0.1 rad and 0.2 m off (sigmas 0.3 rad, 1 m) from noise-free
    /// pixels of 40 features seen by 6 well-known clones: the plain update is linearized that far
    /// off, the iterated one again at its result, so it lands nearer the truth.
    #[test]
    fn an_iterated_update_from_a_far_calibration_lands_nearer_the_truth() {
        use crate::config::TriangulationConfig;
        use crate::triangulation::Sensor;
        use vicalib_shared::geometry::{exp_so3, rotation_error};
        use vicalib_shared::sensors::{MeasurementKind, PinholeRadtan};
        let truth = Calibration {
            r_ci: exp_so3(&Vec3::new(0.02, -0.01, 0.03)),
            p_ci: Vec3::new(0.05, 0.02, -0.03),
            t_d: 0.0,
        };
        let guess = Calibration {
            r_ci: exp_so3(&Vec3::new(0.06, -0.05, 0.07)) * truth.r_ci,
            p_ci: truth.p_ci + Vec3::new(0.12, -0.1, 0.12),
            t_d: 0.0,
        };
        // Clones looking along +x of {G} (camera z), spread along y and z.
        let r_gi = Rot3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        let poses: Vec<ImuPose> = (0..6)
            .map(|k| ImuPose {
                r_ig: (r_gi * exp_so3(&Vec3::new(0.0, 0.02 * k as f64, -0.01 * k as f64)))
                    .inverse(),
                p_gi: Vec3::new(0.05 * k as f64, 0.3 * k as f64, 0.1 * (k % 3) as f64),
            })
            .collect();
        let sensor = Sensor {
            kind: MeasurementKind::Bearing,
            camera: PinholeRadtan::default(),
            sigma: nalgebra::Vector3::new(1.0, 1.0, 1.0),
        };
        let imu = ImuState::at_rest(Rot3::identity(), Vec3::zeros());
        let mut state = FilterState::new(0.0, imu, guess, DMatrix::identity(22, 22));
        for (k, pose) in poses.iter().enumerate() {
            state.clones.push_back(PoseClone::at_rest(k as u64, *pose));
        }
        let tracks: Vec<Vec<TrackObservation>> = (0..40)
            .map(|j| {
                let p_gf = Vec3::new(
                    6.0 + (j % 5) as f64,
                    -2.0 + 0.5 * (j % 8) as f64,
                    -1.5 + 0.4 * (j / 5) as f64,
                );
                let observe = |clone: &PoseClone| {
                    let at = clone.at_measurement(false);
                    let m = feature_measurement(sensor.kind, &sensor.camera, &at, &truth, &p_gf);
                    TrackObservation {
                        frame: clone.frame,
                        z: m.expect("in front of the camera").observation.z,
                    }
                };
                state.clones.iter().map(observe).collect()
            })
            .collect();
        let n = state.dim();
        state.covariance = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(n, |i, _| match i {
            i if i < 15 => 1e-4,
            15..=17 => 0.09,
            18..=20 => 1.0,
            21 => 0.0025,
            _ => 1e-10,
        }));
        let error = |s: &FilterState| {
            let c = &s.calibration;
            (
                rotation_error(&truth.r_ci, &c.r_ci).norm(),
                (c.p_ci - truth.p_ci).norm(),
            )
        };
        let updated = |iterate: bool| {
            let mut s = state.clone();
            let mut updater = MsckfUpdater::new(0.999, 6, 3, TriangulationConfig::default(), false);
            let tracks = tracks.iter().map(|t| t.as_slice());
            let (stats, change) = updater
                .update(&mut s, tracks, &sensor, None, iterate)
                .unwrap();
            assert!(stats.used == 40 && change.is_some(), "{stats:?}");
            error(&s)
        };
        let (start, plain, iterated) = (error(&state), updated(false), updated(true));
        eprintln!(
            "calibration error (rad, m): start {start:?}, plain {plain:?}, iterated {iterated:?}"
        );
        assert!(
            iterated.0 < plain.0 && iterated.1 < plain.1,
            "{plain:?} {iterated:?}"
        );
    }

    #[test]
    fn sparse_gate_covariance_equals_the_dense_projected_one() {
        let state = state_with(6);
        let clones = [0usize, 2, 3, 5];
        let dim = 2;
        let (rows, cols) = (
            dim * clones.len(),
            FEATURE_COLS + CALIB_COLS + CLONE_DIM * clones.len() + 1,
        );
        let mut data = vec![0.0; rows * cols];
        let mut block = DMatrixViewMut::from_slice(&mut data, rows, cols);
        for r in 0..rows {
            let clone = FEATURE_COLS + CALIB_COLS + CLONE_DIM * (r / dim);
            let nz = (0..FEATURE_COLS + CALIB_COLS)
                .chain(clone..clone + CLONE_DIM)
                .chain(cols - 1..cols);
            for c in nz {
                block[(r, c)] = ((r * 17 + c * 29) % 23) as f64 / 11.5 - 1.0;
            }
        }
        let mut gate = InnovationGate::default();
        gate.unprojected(&state, &block, &clones, dim);
        let mut reflectors = Reflectors::default();
        householder_on_first_columns(&mut block, FEATURE_COLS, &mut reflectors);
        reflectors.apply_on_both_sides(&mut gate.s);
        let m = rows - FEATURE_COLS;
        let sparse = gate
            .s
            .view((FEATURE_COLS, FEATURE_COLS), (m, m))
            .into_owned();
        // Dense: H_o P_sub H_o^T with the gathered covariance.
        let k = cols - FEATURE_COLS - 1;
        let h_o = block
            .view((FEATURE_COLS, FEATURE_COLS), (m, k))
            .into_owned();
        let p = DMatrix::from_column_slice(k, k, &gate.covariance);
        let dense = &h_o * p * h_o.transpose();
        assert!(
            (&sparse - &dense).norm() < 1e-10 * dense.norm(),
            "{sparse}{dense}"
        );
        // The gathered covariance is the state's on the extrinsic and clone columns.
        assert_eq!(
            gate.covariance[k],
            state.covariance[(FIRST_COLUMN, FIRST_COLUMN + 1)]
        );
        let clone5 = FilterState::clone_offset(5);
        assert_eq!(
            gate.covariance[(k - 1) * k + 2],
            state.covariance[(FIRST_COLUMN + 2, clone5 + 5)]
        );
    }

    #[test]
    fn householder_projection_annihilates_the_first_columns_and_keeps_norms() {
        let (rows, cols) = (10, 7);
        let mut data: Vec<f64> = (0..rows * cols)
            .map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3 + (i as f64).sin())
            .collect();
        let original = DMatrix::from_column_slice(rows, cols, &data);
        let mut reflectors = Reflectors::default();
        let mut m = DMatrixViewMut::from_slice(&mut data, rows, cols);
        householder_on_first_columns(&mut m, 3, &mut reflectors);
        let out = m.into_owned();
        // Q^T A = [R; 0] on the first three columns.
        assert!(out.view((3, 0), (rows - 3, 3)).norm() < 1e-12);
        // An orthogonal transform: column norms preserved.
        for c in 0..cols {
            assert!((out.column(c).norm() - original.column(c).norm()).abs() < 1e-12);
        }
        // The projected rows are orthogonal to the span of the first columns: A^T H_f = 0 means
        // A^T H_x = rows below 3, and (H_x^T H_x) = (R part)^T (R part) + projected^T projected.
        let hx = original.columns(3, 4);
        let gram = hx.transpose() * hx;
        let top = out.view((0, 3), (3, 4));
        let bottom = out.view((3, 3), (rows - 3, 4));
        let recon = top.transpose() * top + bottom.transpose() * bottom;
        assert!((gram - recon).norm() < 1e-10);
    }
}
