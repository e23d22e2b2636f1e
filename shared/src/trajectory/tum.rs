//! Reader of TUM trajectory files, and their conversion into a [`SplineTrajectory`].
//!
//! Format: one pose a line, `t x y z qx qy qz qw` separated by whitespace: time (s), position of the
//! IMU in {G} (m), Hamilton quaternion of the IMU-to-global rotation `R_GI`. Lines starting with `#`
//! and blank lines are skipped. Columns after the eighth are allowed and ignored (`udel_gore.txt`
//! carries six covariance columns). Every line is validated: at least eight columns, finite numbers,
//! strictly increasing time, and a quaternion norm within [`QUATERNION_NORM_TOLERANCE`] of one (the
//! quaternion is then normalized).

use std::fmt;
use std::path::Path;

use super::bspline::{SplineError, SplineTrajectory};
use crate::dataset::DatasetError;
use crate::geometry::{rotation_from_hamilton_xyzw, Rot3, Vec3};

/// Largest accepted `| |q| - 1 |`: files print quaternions to 6-9 decimals (norm errors near 1e-6);
/// anything far beyond that is a different quantity or a corrupted line, not round-off.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Columns a pose line must have.
const POSE_COLUMNS: usize = 8;

/// One timed pose of a trajectory file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample {
    /// Time (s), as in the file.
    pub t: f64,
    /// IMU-to-global rotation.
    pub r_gi: Rot3,
    /// Position of the IMU in {G} (m).
    pub p_gi: Vec3,
}

/// What is wrong with a TUM file, at the place a [`TumError`] names.
#[derive(Clone, Debug, PartialEq)]
pub enum TumProblem {
    /// The file cannot be read.
    Io { message: String },
    /// A pose line has fewer than eight columns.
    TooFewColumns { found: usize },
    /// A column is not a number.
    NotANumber { text: String },
    /// A column is `nan` or `inf`.
    NonFinite { text: String },
    /// The time is not after the previous pose's.
    TimeNotIncreasing { previous: f64, time: f64 },
    /// The quaternion (columns 5-8) is not of unit norm.
    NotUnitQuaternion { norm: f64 },
    /// No pose line at all.
    NoPoses,
    /// The file is not UTF-8 text: the first invalid byte is byte `byte` of the line.
    NotUtf8 { byte: usize },
}

impl fmt::Display for TumProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { message } => write!(f, "cannot read the file: {message}"),
            Self::TooFewColumns { found } => {
                write!(
                    f,
                    "expected at least {POSE_COLUMNS} columns `t x y z qx qy qz qw`, found {found}"
                )
            }
            Self::NotANumber { text } => write!(f, "expected a number, found `{text}`"),
            Self::NonFinite { text } => write!(f, "expected a finite number, found `{text}`"),
            Self::TimeNotIncreasing { previous, time } => {
                write!(
                    f,
                    "expected a time later than the previous pose's {previous}, found {time}"
                )
            }
            Self::NotUnitQuaternion { norm } => write!(
                f,
                "expected a unit quaternion `qx qy qz qw` in columns 5-8 (norm within \
                 {QUATERNION_NORM_TOLERANCE} of 1), found norm {norm}"
            ),
            Self::NotUtf8 { byte } => {
                write!(
                    f,
                    "expected UTF-8 text, found an invalid byte at byte {byte}"
                )
            }
            Self::NoPoses => write!(
                f,
                "expected at least one pose line `t x y z qx qy qz qw`, found none"
            ),
        }
    }
}

/// A TUM file that cannot be read, with the place: 1-based `line` (absent only for I/O errors;
/// for [`TumProblem::NoPoses`] the line after the last) and 1-based `column` where one applies.
#[derive(Clone, Debug, PartialEq)]
pub struct TumError {
    pub file: String,
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub problem: TumProblem,
}

impl fmt::Display for TumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(column) = self.column {
            write!(f, ": column {column}")?;
        }
        write!(f, ": {}", self.problem)
    }
}

impl std::error::Error for TumError {}

/// A TUM file that reads but cannot make a spline.
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectoryLoadError {
    Read(TumError),
    Fit { file: String, error: SplineError },
}

impl fmt::Display for TrajectoryLoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(error) => error.fmt(f),
            Self::Fit { file, error } => write!(f, "{file}: {error}"),
        }
    }
}

impl std::error::Error for TrajectoryLoadError {}

/// Reads and validates a TUM file.
pub fn read_tum(path: &Path) -> Result<Vec<PoseSample>, TumError> {
    let file = path.display().to_string();
    match crate::dataset::read_text(path) {
        Ok(text) => parse_tum(&text, &file),
        Err(DatasetError::NotUtf8 { line, byte, .. }) => Err(TumError {
            file,
            line: Some(line),
            column: None,
            problem: TumProblem::NotUtf8 { byte },
        }),
        Err(e) => {
            let message = match e {
                DatasetError::Io { source, .. } => source.to_string(),
                _ => "no such file".to_owned(),
            };
            Err(TumError {
                file,
                line: None,
                column: None,
                problem: TumProblem::Io { message },
            })
        }
    }
}

/// Parses and validates the text of a TUM file; `file` names it in errors.
pub fn parse_tum(text: &str, file: &str) -> Result<Vec<PoseSample>, TumError> {
    let error = |line: usize, column: Option<usize>, problem| TumError {
        file: file.to_string(),
        line: Some(line),
        column,
        problem,
    };
    let mut samples: Vec<PoseSample> = Vec::new();
    let mut lines = 0;
    for (index, raw) in text.lines().enumerate() {
        lines = index + 1;
        let content = raw.trim();
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = content.split_whitespace().take(POSE_COLUMNS).collect();
        if fields.len() < POSE_COLUMNS {
            return Err(error(
                lines,
                None,
                TumProblem::TooFewColumns {
                    found: content.split_whitespace().count(),
                },
            ));
        }
        let mut values = [0.0; POSE_COLUMNS];
        for (column, (value, text)) in values.iter_mut().zip(&fields).enumerate() {
            *value =
                parse_number(text).map_err(|problem| error(lines, Some(column + 1), problem))?;
        }
        let [t, x, y, z, qx, qy, qz, qw] = values;
        if let Some(previous) = samples
            .last()
            .map(|s| s.t)
            .filter(|&previous| t <= previous)
        {
            return Err(error(
                lines,
                Some(1),
                TumProblem::TimeNotIncreasing { previous, time: t },
            ));
        }
        let norm = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
        let r_gi = rotation_from_hamilton_xyzw([qx, qy, qz, qw])
            .filter(|_| (norm - 1.0).abs() <= QUATERNION_NORM_TOLERANCE)
            .ok_or_else(|| error(lines, Some(5), TumProblem::NotUnitQuaternion { norm }))?;
        samples.push(PoseSample {
            t,
            r_gi,
            p_gi: Vec3::new(x, y, z),
        });
    }
    if samples.is_empty() {
        return Err(error(lines + 1, None, TumProblem::NoPoses));
    }
    Ok(samples)
}

fn parse_number(text: &str) -> Result<f64, TumProblem> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(TumProblem::NonFinite {
            text: text.to_string(),
        }),
        Err(_) => Err(TumProblem::NotANumber {
            text: text.to_string(),
        }),
    }
}

/// Reads a TUM file and fits a [`SplineTrajectory`] to it (`knot_spacing` as in [`SplineTrajectory::fit`]).
pub fn load_tum_trajectory(
    path: &Path,
    knot_spacing: Option<f64>,
) -> Result<SplineTrajectory, TrajectoryLoadError> {
    let samples = read_tum(path).map_err(TrajectoryLoadError::Read)?;
    SplineTrajectory::fit(&samples, knot_spacing).map_err(|error| TrajectoryLoadError::Fit {
        file: path.display().to_string(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_error;
    use crate::trajectory::testing::assert_derivatives;
    use crate::trajectory::Trajectory;

    /// The reference trajectories shipped with the project (see its README).
    /// The reference material beside the repository (`../shared/` of the checkout).
    const TRAJECTORY_DIR: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/trajectories"
    );
    const FILES: [&str; 3] = [
        "euroc_V1_01_easy.txt",
        "tum_corridor1_512_16_okvis.txt",
        "udel_gore.txt",
    ];

    fn parse_err(text: &str) -> TumError {
        parse_tum(text, "bad.txt").expect_err("malformed input must be rejected")
    }

    #[test]
    fn parses_comments_blank_lines_and_extra_columns() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let text = format!(
            "# t x y z qx qy qz qw\n\n1.0 1 2 3 0 0 0 1\n  1.5\t4 5 6 0 0 {h} {h} 0.1 0.2 cov\n# end\n"
        );
        let samples = parse_tum(&text, "ok.txt").unwrap();
        assert_eq!(samples.len(), 2);
        assert_eq!(
            (samples[1].t, samples[1].p_gi),
            (1.5, Vec3::new(4.0, 5.0, 6.0))
        );
        // Hamilton IMU-to-global: a quarter turn about z takes the IMU x axis to global y.
        assert!((samples[1].r_gi * Vec3::x() - Vec3::y()).norm() < 1e-12);
        assert_eq!(samples[0].r_gi, Rot3::identity());
    }

    #[test]
    fn every_malformed_line_names_file_line_and_column() {
        let good = "0 0 0 0 0 0 0 1\n";
        let cases: [(String, usize, Option<usize>, TumProblem); 9] = [
            (
                format!("{good}1 0 0 0 0 0 1\n"),
                2,
                None,
                TumProblem::TooFewColumns { found: 7 },
            ),
            (
                format!("{good}1 0 x 0 0 0 0 1\n"),
                2,
                Some(3),
                TumProblem::NotANumber { text: "x".into() },
            ),
            (
                "# c\n1 0 0 nan 0 0 0 1\n".to_string(),
                2,
                Some(4),
                TumProblem::NonFinite { text: "nan".into() },
            ),
            (
                format!("{good}1 inf 0 0 0 0 0 1\n"),
                2,
                Some(2),
                TumProblem::NonFinite { text: "inf".into() },
            ),
            (
                format!("{good}\n0 0 0 0 0 0 0 1\n"),
                3,
                Some(1),
                TumProblem::TimeNotIncreasing {
                    previous: 0.0,
                    time: 0.0,
                },
            ),
            (
                format!("{good}-1 0 0 0 0 0 0 1\n"),
                2,
                Some(1),
                TumProblem::TimeNotIncreasing {
                    previous: 0.0,
                    time: -1.0,
                },
            ),
            (
                format!("{good}1 0 0 0 0 0 0 2\n"),
                2,
                Some(5),
                TumProblem::NotUnitQuaternion { norm: 2.0 },
            ),
            (
                format!("{good}1 0 0 0 0 0 0 0\n"),
                2,
                Some(5),
                TumProblem::NotUnitQuaternion { norm: 0.0 },
            ),
            (
                "# only a comment\n\n".to_string(),
                3,
                None,
                TumProblem::NoPoses,
            ),
        ];
        for (text, line, column, problem) in cases {
            let err = parse_err(&text);
            assert_eq!(
                err,
                TumError {
                    file: "bad.txt".into(),
                    line: Some(line),
                    column,
                    problem
                },
                "{text:?}"
            );
            assert!(
                err.to_string().starts_with(&format!("bad.txt:{line}")),
                "{err}"
            );
            assert!(err.to_string().contains("expected"), "{err}");
        }
        assert_eq!(parse_err("").line, Some(1));
        assert_eq!(
            parse_err("0 0 0 0 0 0 0 1\n1 0 x 0 0 0 0 1").to_string(),
            "bad.txt:2: column 3: expected a number, found `x`"
        );
        // Round-off in the printed quaternion is accepted; the rotation is normalized.
        assert!(parse_tum("0 0 0 0 0 0 0 1.0004", "ok.txt").is_ok());
    }

    #[test]
    fn unreadable_and_too_short_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.txt");
        let err = read_tum(&missing).unwrap_err();
        assert!(matches!(err.problem, TumProblem::Io { .. }) && err.line.is_none());
        assert!(err.to_string().contains("missing.txt"), "{err}");
        let short = dir.path().join("short.txt");
        std::fs::write(&short, "0 0 0 0 0 0 0 1\n0.05 0 0 0 0 0 0 1\n").unwrap();
        let err = load_tum_trajectory(&short, None).unwrap_err();
        assert!(
            matches!(
                &err,
                TrajectoryLoadError::Fit {
                    error: SplineError::TooShort { .. },
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("short.txt"), "{err}");
    }

    /// Every reference file loads, and the spline, which smooths each sample by about `dt^2 / 6`
    /// times the acceleration, passes close to the samples inside its domain. Measured (max / rms):
    /// EuRoC 1.2 / 0.25 mm and 0.22 / 0.04 deg; TUM corridor 6.8 / 1.3 mm and 0.83 / 0.14 deg (its
    /// sharpest turn, 12 m/s^2 and 32 rad/s^2); UDel 2.4 / 1.0 mm and 0.69 / 0.13 deg. Asserted:
    /// max below 1 cm and 1 deg, rms below 2 mm and 0.2 deg.
    #[test]
    fn reference_trajectories_load_and_the_spline_follows_their_samples() {
        for name in FILES {
            let path = Path::new(TRAJECTORY_DIR).join(name);
            let samples = read_tum(&path).unwrap_or_else(|e| panic!("{e}"));
            let spline = load_tum_trajectory(&path, None).unwrap_or_else(|e| panic!("{e}"));
            assert!((spline.time_origin() - samples[0].t - spline.knot_spacing()).abs() < 1e-6);
            let (mut max_p, mut max_r, mut sum_p, mut sum_r, mut n) =
                (0.0f64, 0.0f64, 0.0, 0.0, 0.0);
            for s in &samples {
                let t = s.t - spline.time_origin();
                if !(spline.start()..=spline.end()).contains(&t) {
                    continue;
                }
                let k = spline.kinematics(t);
                let (dp, dr) = (
                    (k.p_gi - s.p_gi).norm(),
                    rotation_error(&s.r_gi.inverse(), &k.r_ig)
                        .norm()
                        .to_degrees(),
                );
                (max_p, max_r, sum_p, sum_r, n) = (
                    max_p.max(dp),
                    max_r.max(dr),
                    sum_p + dp * dp,
                    sum_r + dr * dr,
                    n + 1.0,
                );
            }
            let (rms_p, rms_r) = ((sum_p / n).sqrt(), (sum_r / n).sqrt());
            assert!(
                n > 0.99 * samples.len() as f64,
                "{name}: {n} samples inside the domain"
            );
            assert!(
                max_p < 0.01 && rms_p < 0.002,
                "{name}: position max {max_p} rms {rms_p} m"
            );
            assert!(
                max_r < 1.0 && rms_r < 0.2,
                "{name}: rotation max {max_r} rms {rms_r} deg"
            );
            // Analytic derivatives inside segments all along the file.
            let dt = spline.knot_spacing();
            let segments = (spline.end() / dt).round() as usize;
            for i in (0..segments).step_by(segments / 97) {
                let u = 0.1 + 0.8 * ((i as f64 * 0.618_034) % 1.0);
                assert_derivatives(&spline, (i as f64 + u) * dt, 1e-5, 1e-6, name);
            }
        }
    }
}
