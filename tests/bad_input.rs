//! Bad input through the `vicalib` binary: one case per input class (wrong column count,
//! non-numeric, non-finite, unknown key, missing key, timestamps out of order or duplicated, empty
//! file, absurd value, non-unit quaternion, not text) and per file it applies to. Each must exit 1
//! with a one-line cause on stderr that names the file and the line (or the key), and leave no output
//! that claims to be complete. The one warning (an IMU gap) must not stop `run`.

use std::path::{Path, PathBuf};
use std::process::Output;

mod support;
use support::{path, run_estimator, vicalib};

/// How a case changes a file: the new bytes from the old text.
type Edit = fn(&str) -> Vec<u8>;

/// Line `n` (1-based) of `text` replaced by `f(line)`; `f` may return several lines or none.
fn with_line(text: &str, n: usize, f: impl Fn(&str) -> String) -> Vec<u8> {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[n - 1] = f(&lines[n - 1]);
    let mut out = lines.join("\n");
    out.push('\n');
    out.into_bytes()
}

/// Field `column` (0-based) of comma-separated line `n` replaced by `value`.
fn with_field(text: &str, n: usize, column: usize, value: &str) -> Vec<u8> {
    with_line(text, n, |line| {
        let mut fields: Vec<&str> = line.split(',').collect();
        fields[column] = value;
        fields.join(",")
    })
}

/// The first line starting with `key` replaced by `replacement` (TOML files).
fn with_key(text: &str, key: &str, replacement: &str) -> Vec<u8> {
    let n = 1 + text
        .lines()
        .position(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no line starts with {key}"));
    with_line(text, n, |_| replacement.to_owned())
}

/// Lines `a` and `b` (1-based) swapped.
fn swapped(text: &str, a: usize, b: usize) -> Vec<u8> {
    let mut lines: Vec<&str> = text.lines().collect();
    lines.swap(a - 1, b - 1);
    (lines.join("\n") + "\n").into_bytes()
}

/// Only the header line.
fn header_only(text: &str) -> Vec<u8> {
    format!("{}\n", text.lines().next().unwrap_or("")).into_bytes()
}

/// A byte that is not UTF-8 on line 3.
fn not_utf8(text: &str) -> Vec<u8> {
    let mut bytes = with_line(text, 3, |l| l.to_owned());
    let start = text.lines().take(2).map(|l| l.len() + 1).sum::<usize>();
    bytes.insert(start + 1, 0xff);
    bytes
}

/// Asserts a rejected command: exit status 1, one stderr line naming every `expected` piece, and no
/// `summary.json` or `manifest.json` under `out` that says `complete: true`.
fn assert_rejected(case: &str, output: &Output, out: &Path, expected: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{case}: {stderr}");
    let line = stderr.trim_end();
    assert!(
        line.starts_with("vicalib: ") && !line.contains('\n'),
        "{case}: not one line: {stderr}"
    );
    for piece in expected {
        assert!(line.contains(piece), "{case}: '{piece}' not in: {line}");
    }
    for name in ["summary.json", "manifest.json"] {
        if let Ok(text) = std::fs::read_to_string(out.join(name)) {
            let json: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
            assert_ne!(json["complete"], true, "{case}: {name} claims completeness");
        }
    }
}

/// A 2 s simulated dataset with global pose (every dataset file present), in `dir/data`.
fn dataset(dir: &Path) -> PathBuf {
    let data = dir.join("data");
    let out = vicalib(&[
        "simulate",
        "--duration",
        "2",
        "--global-pose",
        "--out",
        path(&data),
    ]);
    assert!(out.status.success(), "{out:?}");
    data
}

/// Copies the dataset `from` into `to`, then applies `edit` to `file` (`None`: removes it).
fn edited_copy(from: &Path, to: &Path, file: &str, edit: Option<Edit>) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
    let target = to.join(file);
    match edit {
        Some(edit) => {
            let text = std::fs::read_to_string(&target).unwrap();
            std::fs::write(&target, edit(&text)).unwrap();
        }
        None => std::fs::remove_file(&target).unwrap(),
    }
}

/// Writes each case's text to `dir/name`, runs the command `args(file, out)` and asserts that it is
/// rejected and creates no `out`.
fn assert_cases_rejected<'a>(
    dir: &Path,
    name: &str,
    cases: impl IntoIterator<Item = (&'a str, Vec<u8>, &'a [&'a str])>,
    args: impl Fn(&str, &str) -> Vec<String>,
) {
    let file = dir.join(name);
    let out = dir.join("out");
    for (case, text, expected) in cases {
        std::fs::write(&file, text).unwrap();
        let args = args(path(&file), path(&out));
        let output = vicalib(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_rejected(&format!("{name}: {case}"), &output, &out, expected);
        assert!(!out.exists(), "{name}: {case}: wrote {}", out.display());
    }
}

/// Byte cases as [`assert_cases_rejected`] takes them.
fn owned<'a>(
    cases: &'a [(&'a str, &'a [u8], &'a [&'a str])],
) -> impl Iterator<Item = (&'a str, Vec<u8>, &'a [&'a str])> {
    cases
        .iter()
        .map(|(case, text, expected)| (*case, text.to_vec(), *expected))
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| a.to_string()).collect()
}

/// (case, file, edit, pieces the message must hold). Line numbers: the header is line 1.
const DATASET_CASES: &[(&str, &str, Option<Edit>, &[&str])] = &[
    // imu.csv
    (
        "too few columns",
        "imu.csv",
        Some(|t| with_line(t, 5, |l| l.rsplit_once(',').unwrap().0.to_owned())),
        &["imu.csv:5:", "column 'a_z'", "7 comma-separated fields"],
    ),
    (
        "too many columns",
        "imu.csv",
        Some(|t| with_line(t, 5, |l| format!("{l},1"))),
        &["imu.csv:5:", "column 8"],
    ),
    (
        "blank line",
        "imu.csv",
        Some(|t| with_line(t, 9, |_| String::new())),
        &["imu.csv:9:", "comma-separated fields"],
    ),
    (
        "non-numeric",
        "imu.csv",
        Some(|t| with_field(t, 6, 2, "abc")),
        &["imu.csv:6:", "column 'w_y'", "a number"],
    ),
    (
        "non-finite nan",
        "imu.csv",
        Some(|t| with_field(t, 7, 4, "NaN")),
        &["imu.csv:7:", "column 'a_x'", "finite"],
    ),
    (
        "non-finite inf",
        "imu.csv",
        Some(|t| with_field(t, 7, 6, "inf")),
        &["imu.csv:7:", "column 'a_z'", "finite"],
    ),
    (
        "fractional timestamp",
        "imu.csv",
        Some(|t| with_field(t, 4, 0, "1.5")),
        &["imu.csv:4:", "timestamp_ns", "integer"],
    ),
    (
        "out of order",
        "imu.csv",
        Some(|t| swapped(t, 10, 11)),
        &["imu.csv:11:", "timestamp_ns", "later than"],
    ),
    (
        "duplicated",
        "imu.csv",
        Some(|t| {
            let l = t.lines().nth(9).unwrap().to_owned();
            with_line(t, 11, |_| l.clone())
        }),
        &["imu.csv:11:", "timestamp_ns", "later than"],
    ),
    (
        "empty file",
        "imu.csv",
        Some(|_| Vec::new()),
        &["imu.csv:1:", "header"],
    ),
    (
        "header only",
        "imu.csv",
        Some(header_only),
        &["imu.csv:2:", "at least two IMU samples"],
    ),
    (
        "wrong header",
        "imu.csv",
        Some(|t| with_line(t, 1, |l| l.replace("w_y", "wy"))),
        &["imu.csv:1:", "column 'w_y'", "header"],
    ),
    (
        "not text",
        "imu.csv",
        Some(not_utf8),
        &["imu.csv:3:", "UTF-8"],
    ),
    (
        "missing",
        "imu.csv",
        None,
        &["imu.csv", "required file not found"],
    ),
    // features.csv
    (
        "too few columns",
        "features.csv",
        Some(|t| with_line(t, 4, |l| l.rsplit_once(',').unwrap().0.to_owned())),
        &["features.csv:4:", "column 'v'"],
    ),
    (
        "non-numeric",
        "features.csv",
        Some(|t| with_field(t, 3, 2, "1.5e")),
        &["features.csv:3:", "column 'u'", "a number"],
    ),
    (
        "non-finite",
        "features.csv",
        Some(|t| with_field(t, 3, 3, "-inf")),
        &["features.csv:3:", "column 'v'", "finite"],
    ),
    (
        "negative id",
        "features.csv",
        Some(|t| with_field(t, 3, 1, "-4")),
        &["features.csv:3:", "feature_id", "non-negative integer"],
    ),
    (
        "duplicated id in a frame",
        "features.csv",
        Some(|t| {
            let l = t.lines().nth(1).unwrap().to_owned();
            with_line(t, 3, |_| l.clone())
        }),
        &["features.csv:3:", "feature_id", "not yet observed"],
    ),
    (
        "frames out of order",
        "features.csv",
        Some(|t| {
            let first = t.lines().nth(1).unwrap().to_owned();
            let n = t.lines().count();
            with_line(t, n, |l| format!("{l}\n{first}"))
        }),
        &["features.csv:", "timestamp_ns", "no earlier than"],
    ),
    (
        "header only",
        "features.csv",
        Some(header_only),
        &["features.csv:2:", "at least one observation"],
    ),
    (
        "range column for a bearing sensor",
        "features.csv",
        Some(|t| with_line(t, 1, |l| format!("{l},range"))),
        &["features.csv:1:", "range", "does not measure range"],
    ),
    (
        "not text",
        "features.csv",
        Some(not_utf8),
        &["features.csv:3:", "UTF-8"],
    ),
    // global_pose.csv
    (
        "too many columns",
        "global_pose.csv",
        Some(|t| with_line(t, 3, |l| format!("{l},0"))),
        &["global_pose.csv:3:", "column 9"],
    ),
    (
        "non-unit quaternion",
        "global_pose.csv",
        Some(|t| with_field(t, 3, 7, "2.0")),
        &["global_pose.csv:3:", "column 'q_x'", "unit quaternion"],
    ),
    (
        "out of order",
        "global_pose.csv",
        Some(|t| swapped(t, 4, 5)),
        &["global_pose.csv:5:", "later than"],
    ),
    (
        "non-numeric",
        "global_pose.csv",
        Some(|t| with_field(t, 4, 1, "x")),
        &["global_pose.csv:4:", "column 'p_x'"],
    ),
    // groundtruth.csv
    (
        "non-unit quaternion",
        "groundtruth.csv",
        Some(|t| with_field(t, 6, 4, "0.5")),
        &["groundtruth.csv:6:", "column 'q_w'", "unit quaternion"],
    ),
    (
        "non-finite",
        "groundtruth.csv",
        Some(|t| with_field(t, 6, 9, "nan")),
        &["groundtruth.csv:6:", "column 'v_y'", "finite"],
    ),
    (
        "too few columns",
        "groundtruth.csv",
        Some(|t| with_line(t, 2, |l| l.rsplit_once(',').unwrap().0.to_owned())),
        &["groundtruth.csv:2:", "column 'ba_z'"],
    ),
    (
        "duplicated",
        "groundtruth.csv",
        Some(|t| {
            let l = t.lines().nth(1).unwrap().to_owned();
            with_line(t, 3, |_| l.clone())
        }),
        &["groundtruth.csv:3:", "later than"],
    ),
    // landmarks.csv
    (
        "duplicated id",
        "landmarks.csv",
        Some(|t| {
            let l = t.lines().nth(1).unwrap().to_owned();
            with_line(t, 3, |_| l.clone())
        }),
        &["landmarks.csv:3:", "feature_id", "earlier line"],
    ),
    (
        "non-numeric",
        "landmarks.csv",
        Some(|t| with_field(t, 2, 3, "")),
        &["landmarks.csv:2:", "column 'z'", "a number"],
    ),
    (
        "not text",
        "landmarks.csv",
        Some(not_utf8),
        &["landmarks.csv:3:", "UTF-8"],
    ),
    // sensor.toml
    (
        "unknown key",
        "sensor.toml",
        Some(|t| with_key(t, "[imu]", "[imu]\ngyro_bias = 1.0")),
        &["sensor.toml:13:", "gyro_bias"],
    ),
    (
        "missing key",
        "sensor.toml",
        Some(|t| with_key(t, "gyro_random_walk", "")),
        &["sensor.toml:", "gyro_random_walk"],
    ),
    (
        "negative noise density",
        "sensor.toml",
        Some(|t| with_key(t, "gyro_noise_density", "gyro_noise_density = -0.1")),
        &["sensor.toml:14:", "imu.gyro_noise_density", "above zero"],
    ),
    (
        "negative rate",
        "sensor.toml",
        Some(|t| with_key(t, "rate_hz", "rate_hz = -10.0")),
        &["sensor.toml:7:", "camera.rate_hz", "above zero"],
    ),
    (
        "zero image size",
        "sensor.toml",
        Some(|t| with_key(t, "width", "width = 0")),
        &["sensor.toml:3:", "camera.width", "at least one pixel"],
    ),
    (
        "negative image size",
        "sensor.toml",
        Some(|t| with_key(t, "height", "height = -480")),
        &["sensor.toml:4:", "height"],
    ),
    (
        "non-unit quaternion",
        "sensor.toml",
        Some(|t| with_key(t, "q_CI", "q_CI = [0.0, 0.0, 0.0, 2.0]")),
        &[
            "sensor.toml:25:",
            "calibration.truth.q_CI",
            "unit quaternion",
        ],
    ),
    (
        "non-finite",
        "sensor.toml",
        Some(|t| with_key(t, "t_d", "t_d = nan")),
        &["sensor.toml:27:", "calibration.truth.t_d", "finite"],
    ),
    (
        "wrong type",
        "sensor.toml",
        Some(|t| with_key(t, "pixel_sigma", "pixel_sigma = \"one\"")),
        &["sensor.toml:8:", "pixel_sigma"],
    ),
    (
        "empty file",
        "sensor.toml",
        Some(|_| Vec::new()),
        &["sensor.toml", "camera"],
    ),
    (
        "not text",
        "sensor.toml",
        Some(not_utf8),
        &["sensor.toml:3:", "UTF-8"],
    ),
    (
        "missing",
        "sensor.toml",
        None,
        &["sensor.toml", "required file not found"],
    ),
];

#[test]
fn run_rejects_every_bad_dataset_file_with_its_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    for (i, (case, file, edit, expected)) in DATASET_CASES.iter().enumerate() {
        let bad = dir.path().join(format!("bad{i}"));
        edited_copy(&data, &bad, file, *edit);
        let out = dir.path().join(format!("out{i}"));
        let output = vicalib(&[
            "run",
            "--estimator",
            "msckf",
            "--data",
            path(&bad),
            "--out",
            path(&out),
        ]);
        assert_rejected(&format!("{file}: {case}"), &output, &out, expected);
        assert!(!out.exists(), "{file}: {case}: wrote {}", out.display());
    }
}

#[test]
fn an_imu_gap_is_a_warning_with_its_line_and_the_run_completes() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let imu = data.join("imu.csv");
    let text = std::fs::read_to_string(&imu).unwrap();
    // Samples on lines 101..=103 dropped: the sample now on line 101 follows a 4-period gap.
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, _)| !(100..103).contains(i))
        .map(|(_, l)| l)
        .collect();
    std::fs::write(&imu, kept.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let output = run_estimator("msckf", &data, &out, None);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        stderr.contains("imu.csv:101: warning: a gap of 0.010000 s (4.0 sample periods"),
        "{stderr}"
    );
    assert_eq!(stderr.matches("warning").count(), 1, "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true);
}

/// (case, file text, pieces the message must hold) for the `--config` of `run`, `run.toml`.
const RUN_CONFIG_CASES: &[(&str, &[u8], &[&str])] = &[
    (
        "unknown key",
        b"[msckf]\nfej = true\nwindw = 3\n",
        &["run.toml:3:", "windw"],
    ),
    (
        "unknown table",
        b"[simulation]\nseed = 1\n",
        &["run.toml:1:", "simulation"],
    ),
    (
        "wrong type",
        b"[smoother]\nwindow = \"six\"\n",
        &["run.toml:2:", "window"],
    ),
    ("not TOML", b"[msckf\n", &["run.toml:1:"]),
    (
        "not text",
        b"[msckf]\nfej = \xff\n",
        &["run.toml:2:", "UTF-8"],
    ),
];

#[test]
fn run_rejects_a_bad_config_file_with_its_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let data = path(&data);
    assert_cases_rejected(
        dir.path(),
        "run.toml",
        owned(RUN_CONFIG_CASES),
        |config, out| {
            strings(&[
                "run",
                "--estimator",
                "smoother",
                "--data",
                data,
                "--out",
                out,
                "--config",
                config,
            ])
        },
    );
}

const TUM_CASES: &[(&str, &[u8], &[&str])] = &[
    (
        "too few columns",
        b"# t x y z qx qy qz qw\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n",
        &["traj.txt:3:", "at least 8 columns"],
    ),
    (
        "non-numeric",
        b"0 0 0 0 0 0 0 1\n1 0 zero 0 0 0 0 1\n",
        &["traj.txt:2:", "column 3", "a number"],
    ),
    (
        "non-finite",
        b"0 0 0 0 0 0 0 1\n1 0 0 inf 0 0 0 1\n",
        &["traj.txt:2:", "column 4", "finite"],
    ),
    (
        "out of order",
        b"0 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n",
        &["traj.txt:3:", "column 1", "later than"],
    ),
    (
        "duplicated",
        b"0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n",
        &["traj.txt:3:", "later than"],
    ),
    (
        "non-unit quaternion",
        b"0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1.1\n",
        &["traj.txt:2:", "column 5", "unit quaternion"],
    ),
    ("empty file", b"", &["traj.txt:1:", "at least one pose"]),
    (
        "not text",
        b"0 0 0 0 0 0 0 1\n1 0 0 0 0 \xfe 0 1\n",
        &["traj.txt:2:", "UTF-8"],
    ),
];

#[test]
fn simulate_rejects_a_bad_tum_trajectory_with_its_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    assert_cases_rejected(
        dir.path(),
        "traj.txt",
        owned(TUM_CASES),
        |trajectory, out| strings(&["simulate", "--trajectory", trajectory, "--out", out]),
    );
}

const SIM_CONFIG_CASES: &[(&str, &[u8], &[&str])] = &[
    (
        "unknown key",
        b"seed = 3\nsped = 2\n",
        &["sim.toml:2:", "sped"],
    ),
    (
        "negative noise",
        b"[imu]\naccel_noise_density = -1.0\n",
        &["sim.toml:2:", "imu.accel_noise_density", "above zero"],
    ),
    (
        "non-unit quaternion",
        b"[calibration.truth]\nq_CI = [0.1, 0.0, 0.0, 1.0]\n",
        &["sim.toml:2:", "calibration.truth.q_CI", "unit quaternion"],
    ),
    ("wrong type", b"seed = \"x\"\n", &["sim.toml:1:", "seed"]),
    (
        "not text",
        b"seed = 3\n\xc3\x28\n",
        &["sim.toml:2:", "UTF-8"],
    ),
];

#[test]
fn simulate_rejects_a_bad_config_file_with_its_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    assert_cases_rejected(
        dir.path(),
        "sim.toml",
        owned(SIM_CONFIG_CASES),
        |config, out| strings(&["simulate", "--config", config, "--out", out]),
    );
}

const SCENARIO_BASE: &str =
    "name = \"tiny\"\nmotions = [\"random\"]\nsensing = [\"local\"]\nestimators = [\"msckf\"]\n";

/// (case, scenario text after [`SCENARIO_BASE`], pieces) for `experiment FILE`.
const SCENARIO_CASES: &[(&str, &str, &[&str])] = &[
    (
        "unknown key",
        "runs = 1\nduration = 1.0\nspeed = 2\n",
        &["scen.toml:7:", "speed"],
    ),
    ("missing key", "duration = 1.0\n", &["scen.toml", "runs"]),
    (
        "absurd runs",
        "runs = 0\nduration = 1.0\n",
        &["scen.toml", "'runs'", "at least 1"],
    ),
    (
        "negative duration",
        "runs = 1\nduration = -1.0\n",
        &["scen.toml", "'duration'"],
    ),
    (
        "misspelt override",
        "runs = 1\nduration = 1.0\n[msckf]\nwindw = 3\n",
        &["scen.toml", "[msckf]", "windw"],
    ),
    (
        "bad simulation override",
        "runs = 1\nduration = 1.0\n[simulation.imu]\nrate_hz = -1.0\n",
        &["scen.toml", "imu.rate_hz", "above zero"],
    ),
];

/// A scenario rejected before its first job: `--out` is not even created.
#[test]
fn experiment_rejects_a_bad_scenario_before_its_first_job() {
    let dir = tempfile::tempdir().unwrap();
    let cases = SCENARIO_CASES
        .iter()
        .map(|(case, text, expected)| {
            (
                *case,
                format!("{SCENARIO_BASE}{text}").into_bytes(),
                *expected,
            )
        })
        .chain(owned(&[(
            "not text",
            b"name = \"\xff\"\n",
            &["scen.toml:1:", "UTF-8"],
        )]));
    assert_cases_rejected(dir.path(), "scen.toml", cases, |scenario, out| {
        strings(&["experiment", scenario, "--out", out])
    });
}
