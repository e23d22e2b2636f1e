//! What the binary's integration tests share: running `vicalib` and passing paths to it.
// Each test binary compiles this module and uses a subset of it.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// The `vicalib` binary of this build, as a command to add arguments to.
pub fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vicalib"))
}

/// Runs `vicalib args...` to completion.
pub fn vicalib(args: &[&str]) -> Output {
    binary().args(args).output().expect("the binary runs")
}

/// A path as a command-line argument (the test directories are UTF-8).
pub fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// Runs `vicalib run --estimator E --data DATA --out OUT [--config CONFIG]` to completion.
pub fn run_estimator(estimator: &str, data: &Path, out: &Path, config: Option<&Path>) -> Output {
    let mut args = vec![
        "run",
        "--estimator",
        estimator,
        "--data",
        path(data),
        "--out",
        path(out),
    ];
    if let Some(config) = config {
        args.extend(["--config", path(config)]);
    }
    vicalib(&args)
}

/// Asserts that a command succeeded, showing its stderr if not.
pub fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}
