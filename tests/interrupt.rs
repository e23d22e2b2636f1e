//! SIGINT / SIGTERM through the `vicalib` binary: an interrupted command exits 128 + signal, says
//! its outputs are incomplete, leaves every file it wrote valid, and (for `experiment`) a rerun
//! resumes and gives the same tables as a run that was never interrupted.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod support;
use support::{binary, path};

/// Sends `signal` (`INT`, `TERM`) to `child` with kill(1).
fn send(child: &Child, signal: &str) {
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
}

fn json(file: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

/// Waits for `condition`, polling, for at most `limit`.
fn wait_for(limit: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(start.elapsed() < limit, "timed out");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Job records (not temporaries) in `out/jobs`.
fn job_records(out: &Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(out.join("jobs"))
        .map(|entries| {
            entries
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .collect()
        })
        .unwrap_or_default()
}

const SCENARIO: &str = "name = \"tiny\"\nmotions = [\"random\", \"circular-planar\"]\nsensing = [\"local\"]\nestimators = [\"msckf\"]\nruns = 4\nduration = 2.0\n";

fn experiment(scenario: &Path, out: &Path) -> Command {
    let mut command = binary();
    command.args([
        "experiment",
        path(scenario),
        "--threads",
        "1",
        "--out",
        path(out),
    ]);
    command
}

/// The stdout of a command that must have succeeded.
fn finished(output: &Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn an_interrupted_experiment_is_incomplete_and_a_rerun_gives_the_uninterrupted_tables() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("tiny.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let out = dir.path().join("interrupted");
    let child = experiment(&scenario, &out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(Duration::from_secs(30), || !job_records(&out).is_empty());
    send(&child, "INT");
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted: outputs are incomplete"),
        "{stderr}"
    );
    let manifest = json(&out.join("manifest.json"));
    assert_eq!(manifest["complete"], false);
    assert_eq!(manifest["interrupted"], "SIGINT");
    let records = job_records(&out);
    assert!(
        !records.is_empty() && records.len() < 8,
        "{} of 8 jobs",
        records.len()
    );
    for record in &records {
        assert!(json(record)["job"].is_object(), "{}", record.display());
    }
    assert!(!out.join("contrast.csv").exists());

    // The rerun resumes: it runs only the missing jobs, and its tables are those of a clean run.
    let rerun = finished(&experiment(&scenario, &out).output().unwrap());
    let manifest = json(&out.join("manifest.json"));
    assert_eq!(manifest["complete"], true);
    assert!(manifest.get("interrupted").is_none());
    let clean = dir.path().join("clean");
    finished(&experiment(&scenario, &clean).output().unwrap());
    for table in ["contrast.csv", "contrast.md", "contrast.json"] {
        assert_eq!(
            std::fs::read_to_string(out.join(table)).unwrap(),
            std::fs::read_to_string(clean.join(table)).unwrap(),
            "{table}"
        );
    }
    assert_eq!(
        rerun,
        std::fs::read_to_string(clean.join("contrast.md")).unwrap()
    );
}

#[test]
fn a_terminated_run_leaves_only_a_summary_that_says_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let simulate = binary()
        .args(["simulate", "--duration", "12", "--out", path(&data)])
        .output()
        .unwrap();
    assert!(simulate.status.success(), "{simulate:?}");
    let out = dir.path().join("out");
    // A complete earlier run in the same directory: its estimates must not pass for the new run's.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("trajectory_tum.txt"), "# stale\n").unwrap();
    let mut child = binary()
        .args([
            "run",
            "--estimator",
            "smoother",
            "--data",
            path(&data),
            "--out",
            path(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The estimator has started (and the handlers are installed) once `run` says so.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    stderr.read_line(&mut first).unwrap();
    assert!(first.contains("running smoother"), "{first}");
    send(&child, "TERM");
    let status = child.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    assert_eq!(status.code(), Some(143), "{rest}");
    assert!(
        rest.contains("interrupted: outputs are incomplete"),
        "{rest}"
    );
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["complete"], false);
    assert_eq!(summary["interrupted"], "SIGTERM");
    assert_eq!(summary["estimator"], "smoother");
    assert!(!out.join("trajectory_tum.txt").exists());
    assert!(!out.join("calibration.csv").exists());
}
