//! The monitor through the binary: `vicalib run` writes `degeneracy.csv` with both detectors'
//! verdicts and prints its summary; a bad `[monitor]` setting is a one-line error naming the file
//! and the key.

use std::path::Path;

mod support;
use support::{assert_success, path, run_estimator, vicalib};

fn simulate_one_axis_rotation(data: &Path) {
    let sim = vicalib(&[
        "simulate",
        "--motion",
        "one-axis-rotation",
        "--duration",
        "6",
        "--out",
        path(data),
    ]);
    assert_success(&sim);
}

/// The data rows of `degeneracy.csv`, split at commas.
fn degeneracy_rows(out: &Path) -> Vec<Vec<String>> {
    let csv = std::fs::read_to_string(out.join("degeneracy.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("timestamp_ns,block,direction_x,direction_y,direction_z,reason,information,edge")
    );
    lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn run_flags_the_translation_along_the_axis_of_a_one_axis_rotation() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = (dir.path().join("data"), dir.path().join("out"));
    simulate_one_axis_rotation(&data);
    let run = run_estimator("msckf", &data, &out, None);
    assert_success(&run);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("motion monitor") && stdout.contains("one-axis-rotation"),
        "{stdout}"
    );
    let rows = degeneracy_rows(&out);
    assert!(!rows.is_empty());
    for row in &rows {
        assert_eq!(row.len(), 8, "{row:?}");
        assert_eq!(row[1], "translation", "{row:?}");
        assert_eq!(row[5], "motion:one-axis-rotation");
        assert_eq!(row[6], "0");
        // The IMU y axis seen from the camera (the true R_CI is the identity; the estimate is close).
        let y: f64 = row[3].parse().unwrap();
        assert!(y.abs() > 0.99, "{row:?}");
    }
    assert_eq!(rows.first().unwrap()[7], "start");
    assert_eq!(rows.last().unwrap()[7], "end");

    let toml = dir.path().join("run.toml");
    std::fs::write(&toml, "[monitor]\nwindow_s = -1.0\n").unwrap();
    let bad = run_estimator("smoother", &data, &out, Some(&toml));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr.contains("run.toml") && stderr.contains("monitor.window_s"),
        "{stderr}"
    );
}

#[test]
fn run_records_the_information_detector_when_it_is_on() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = (dir.path().join("data"), dir.path().join("out"));
    simulate_one_axis_rotation(&data);
    let toml = dir.path().join("run.toml");
    std::fs::write(&toml, "[msckf.monitor]\ndetect = true\n").unwrap();
    assert_success(&run_estimator("msckf", &data, &out, Some(&toml)));
    let rows = degeneracy_rows(&out);
    let information: Vec<&Vec<String>> = rows.iter().filter(|r| r[5] == "information").collect();
    // Both detectors are recorded.
    assert!(rows.iter().any(|r| r[5] == "motion:one-axis-rotation"));
    // After the warm-up (everything is weak while the first window fills), only p_CI along the
    // rotation axis (IMU y; the true R_CI is the identity) stays below the threshold.
    let late: Vec<&&Vec<String>> = information
        .iter()
        .filter(|r| r[0].parse::<i64>().unwrap() > 2_000_000_000)
        .collect();
    assert!(!late.is_empty(), "{rows:?}");
    for row in late {
        assert_eq!(row[1], "translation", "{row:?}");
        assert!(row[3].parse::<f64>().unwrap().abs() > 0.99, "{row:?}");
        assert!(row[6].parse::<f64>().unwrap() >= 0.0, "{row:?}");
    }
}

/// `experiment monitor --first-seed S` scores seeds `S ..` (the held-out check of
/// docs/MONITOR.md); the option is refused for the other experiments.
#[test]
fn experiment_monitor_starts_at_the_given_seed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let args = [
        "experiment",
        "monitor",
        "--runs",
        "1",
        "--only",
        "detection",
    ];
    let run = vicalib(&[&args[..], &["--first-seed", "2000", "--out", path(&out)]].concat());
    assert_success(&run);
    let json = std::fs::read_to_string(out.join("monitor.json")).unwrap();
    assert!(json.contains("\"seed\": 2000"), "{json}");
    assert!(!json.contains("\"seed\": 1000"), "{json}");
    let other = vicalib(&[
        "experiment",
        "compare",
        "--first-seed",
        "2000",
        "--out",
        path(&out),
    ]);
    assert!(!other.status.success());
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(
        err.contains("--first-seed and --scenario apply to the monitor experiment only"),
        "{err}"
    );
}

/// Writes `scenario` to `dir/name`, runs `experiment monitor --only PART --scenario` on it into
/// `dir/out` and checks that it succeeds; returns the file and the output directory.
fn run_monitor_scenario(
    dir: &Path,
    name: &str,
    scenario: &str,
    part: &str,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let file = dir.join(name);
    std::fs::write(&file, scenario).unwrap();
    let out = dir.join("out");
    let run = vicalib(&[
        "experiment",
        "monitor",
        "--only",
        part,
        "--scenario",
        path(&file),
        "--out",
        path(&out),
    ]);
    assert_success(&run);
    (file, out)
}

/// `--scenario FILE` replaces the built-in monitor scenario (here the fixed chain, short segments);
/// a bad file is refused with its name and line.
#[test]
fn experiment_monitor_reads_a_scenario_file() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = "runs = 1\nfirst_seed = 7\n[chain]\nrandomize = false\nsegments = [\n    \
        { motion = \"random\", duration = 4.0 },\n    \
        { motion = \"one-axis-rotation\", duration = 5.0 },\n]\n";
    let (file, out) = run_monitor_scenario(dir.path(), "fixed.toml", scenario, "detection");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("monitor.json")).unwrap()).unwrap();
    let seeds = json.as_array().unwrap();
    assert_eq!(seeds.len(), 1);
    assert_eq!(seeds[0]["seed"], 7);
    let durations: Vec<f64> = seeds[0]["chain"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["duration"].as_f64().unwrap())
        .collect();
    assert_eq!(durations, [4.0, 5.0]);
    // A TOML error names the file and the line, a bad value the file and the key.
    for (text, expected) in [
        (
            "runs = 1\n[chain]\nrandomise = true\n",
            ["fixed.toml:3", "randomise"],
        ),
        ("runs = 0\nfirst_seed = 1\n", ["fixed.toml", "runs"]),
        (
            "runs = 1\nfirst_seed = 1\n[monitor]\nwindow_s = -1.0\n",
            ["fixed.toml", "monitor.window_s"],
        ),
        (
            "runs = 1\nfirst_seed = 1\n[chain]\nstep_s = 1e-12\n",
            ["fixed.toml", "step_s"],
        ),
    ] {
        std::fs::write(&file, text).unwrap();
        let bad = vicalib(&[
            "experiment",
            "monitor",
            "--scenario",
            path(&file),
            "--out",
            path(&out),
        ]);
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(
            !bad.status.success() && expected.iter().all(|e| err.contains(e)),
            "{text}: {err}"
        );
    }
    // `--runs 0` is refused too.
    let zero = vicalib(&["experiment", "monitor", "--runs", "0", "--out", path(&out)]);
    let err = String::from_utf8_lossy(&zero.stderr);
    assert!(!zero.status.success() && err.contains("--runs"), "{err}");
}

/// `--only protection` writes, next to `protection.json`, the flags each estimator's own detectors
/// raise in the random segments (`protection-random.json`, one record per estimator and
/// configuration), and `protection.md` ends with their table, a row per estimator and
/// configuration.
#[test]
fn experiment_monitor_protection_records_the_flags_in_random_segments() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = "runs = 1\nfirst_seed = 3\n[chain]\nrandomize = false\nsegments = [\n    \
        { motion = \"random\", duration = 3.0 },\n    \
        { motion = \"one-axis-rotation\", duration = 3.0 },\n    \
        { motion = \"random\", duration = 3.0 },\n]\n";
    let (_, out) = run_monitor_scenario(dir.path(), "short.toml", scenario, "protection");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("protection-random.json")).unwrap())
            .unwrap();
    let runs = json.as_array().unwrap();
    let count = |v: &serde_json::Value| v.as_u64().unwrap();
    let mut kinds: Vec<(String, String, u64, u64)> = runs
        .iter()
        .map(|r| {
            assert_eq!(r["seed"], 3);
            assert_eq!(r["unmatched"], 0, "{r}");
            let protection = r["protection"].as_str().unwrap();
            let mut flagged = 0;
            for part in [&r["first"], &r["later"]] {
                // The classifier runs only where it holds.
                let runs_classifier = protection.starts_with("motion");
                assert_eq!(part["motion_held"].is_null(), !runs_classifier, "{r}");
                let n = count(&part["estimates"]);
                let any = count(&part["information_any"]);
                let held = part["motion_held"].as_u64().unwrap_or(0);
                assert!(any <= n && held <= n, "{r}");
                flagged = flagged.max(any).max(held);
            }
            assert!(
                r["flagged"].as_array().unwrap().len() as u64 >= flagged,
                "{r}"
            );
            (
                r["estimator"].as_str().unwrap().to_owned(),
                protection.to_owned(),
                count(&r["first"]["estimates"]),
                count(&r["later"]["estimates"]),
            )
        })
        .collect();
    kinds.sort();
    kinds.dedup();
    assert_eq!(kinds.len(), 8, "{kinds:?}");
    for (estimator, protection, first, later) in &kinds {
        // From 1 s into each random segment to its end (the transitions are outside the
        // segments): 2 s each at the camera's 10 Hz, about 20 estimates, one more or less for a
        // frame at an edge (an estimate's IMU time is its stamp minus the estimated `t_d`).
        assert!(
            (19..=21).contains(first) && (19..=21).contains(later),
            "{estimator} {protection}: {first} {later}"
        );
        // Every configuration of an estimator sees the same estimates.
        let same = kinds.iter().filter(|k| &k.0 == estimator);
        assert!(
            same.clone().all(|k| (k.2, k.3) == (*first, *later)),
            "{kinds:?}"
        );
    }
    let md = std::fs::read_to_string(out.join("protection.md")).unwrap();
    let table = md
        .split("The estimators' own detectors in random segments")
        .nth(1)
        .unwrap_or_else(|| panic!("no table of the random segments: {md}"));
    for (estimator, protection, _, _) in &kinds {
        let row = format!("| {estimator} | {protection} | ");
        assert!(table.contains(&row), "{row}: {table}");
    }
}
