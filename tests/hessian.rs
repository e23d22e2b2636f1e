//! `vicalib hessian` through the binary, on datasets written by `vicalib simulate`: the per-window
//! report (one object or row per window solve) against the default report of the last window, and
//! the error on a missing dataset.

use serde_json::Value;
use std::path::Path;
use std::process::Output;

mod support;
use support::vicalib;

/// Keyframes of the smoother's default window.
const WINDOW: u64 = 11;

fn stdout(output: &Output) -> String {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// A `random` dataset of `duration` seconds (camera at 10 Hz) in `dir`.
fn simulated(dir: &Path, duration: f64) -> String {
    let out = dir.to_str().expect("a UTF-8 path").to_owned();
    let duration = duration.to_string();
    stdout(&vicalib(&[
        "simulate",
        "--duration",
        &duration,
        "--seed",
        "3",
        "--out",
        &out,
    ]));
    out
}

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&stdout(&vicalib(args))).expect("JSON")
}

/// A `random` dataset of `duration` seconds in a temporary directory (kept while the first value
/// lives), its path, and its per-window JSON rows.
fn per_window(duration: f64) -> (tempfile::TempDir, String, Vec<Value>) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let data = simulated(dir.path(), duration);
    let rows = json(&[
        "hessian",
        "--data",
        &data,
        "--per-window",
        "--format",
        "json",
    ]);
    let rows = rows.as_array().expect("an array").clone();
    (dir, data, rows)
}

fn ranks(spectrum: &Value) -> [u64; 3] {
    let r = &spectrum["calibration_null_rank"];
    ["rotation", "translation", "time_offset"].map(|b| r[b].as_u64().expect("a rank"))
}

#[test]
fn per_window_json_has_one_object_per_solve_and_ends_at_the_default_report() {
    // Short enough that the window never fills: the last solve is the default report's window.
    let (_dir, data, rows) = per_window(0.9);
    assert!(rows.len() >= 5, "{} windows", rows.len());
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row["keyframes"].as_u64(), Some(i as u64 + 1), "window {i}");
        let dimension = 15 * (i + 1) + 7;
        for part in ["with_prior", "measurements_only"] {
            let s = &row[part];
            let (rank, nullity) = (s["rank"].as_u64(), s["nullity"].as_u64());
            assert_eq!(
                rank.zip(nullity).map(|(r, n)| r + n),
                Some(dimension as u64),
                "window {i} {part}"
            );
            let marginal = s["marginal"].as_array().expect("marginal blocks");
            let sizes: Vec<usize> = marginal
                .iter()
                .map(|m| m["direction"].as_array().expect("a direction").len())
                .collect();
            assert_eq!(sizes, [3, 3, 1]);
        }
        // The prior (initial state and calibration sigmas) makes the window full rank; the
        // measurements alone leave at least the gauge (yaw, position) null.
        assert_eq!(row["with_prior"]["nullity"].as_u64(), Some(0), "window {i}");
        let local = row["measurements_only"]["nullity"]
            .as_u64()
            .expect("nullity");
        assert!(local >= 4, "window {i}: nullity {local}");
    }
    let times: Vec<f64> = rows
        .iter()
        .map(|r| r["end_time"].as_f64().unwrap())
        .collect();
    assert!(times.windows(2).all(|t| t[1] > t[0]), "{times:?}");

    let last = json(&["hessian", "--data", &data, "--format", "json"]);
    let row = rows.last().expect("a window");
    assert_eq!(row["end_time"], last["end_time"]);
    assert_eq!(row["keyframes"], last["keyframes"]);
    for part in ["with_prior", "measurements_only"] {
        for field in ["rank", "nullity", "gap"] {
            assert_eq!(row[part][field], last[part][field], "{part} {field}");
        }
        assert_eq!(ranks(&row[part]), ranks(&last[part]), "{part}");
        for block in 0..3 {
            let (m, n) = (
                &row[part]["marginal"][block],
                &last[part]["marginal"][block],
            );
            assert_eq!(m["min_eigenvalue"], n["min_eigenvalue"], "{part} {block}");
            assert_eq!(m["direction"], n["direction"], "{part} {block}");
        }
    }
}

#[test]
fn per_window_markdown_has_a_row_per_solve_and_the_window_stays_full() {
    let (_dir, data, rows) = per_window(2.0);
    let keyframes: Vec<u64> = rows
        .iter()
        .map(|r| r["keyframes"].as_u64().unwrap())
        .collect();
    assert_eq!(keyframes.iter().max(), Some(&WINDOW));
    assert!(keyframes.iter().filter(|&&k| k == WINDOW).count() >= 5);
    // After marginalization the prior still makes the window full rank.
    assert!(rows
        .iter()
        .all(|r| r["with_prior"]["nullity"].as_u64() == Some(0)));

    let text = stdout(&vicalib(&["hessian", "--data", &data, "--per-window"]));
    assert!(text.contains("## with the prior") && text.contains("## measurements only"));
    let table_rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| end"))
        .collect();
    assert_eq!(table_rows.len(), 2 * rows.len());
    let first = format!("| {:.3} | 1 |", rows[0]["end_time"].as_f64().unwrap());
    assert!(table_rows[0].starts_with(&first), "{}", table_rows[0]);
}

#[test]
fn a_missing_dataset_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let missing = dir.path().join("nothing-here");
    let missing = missing.to_str().expect("a UTF-8 path");
    let output = vicalib(&["hessian", "--data", missing, "--per-window"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("nothing-here"), "{stderr}");
}
