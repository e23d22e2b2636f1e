//! The `window` benchmark's window (`K` keyframes, `F` features a frame), solved `N` times from the
//! same state, for an instruction count that does not depend on the machine's load
//! (docs/BENCHMARKS.md):
//!
//!     valgrind --tool=callgrind --toggle-collect='*window_solves::solve_copies*' \
//!         target/release/examples/window_solves K F N
//!
//! counts only the `N` solves (not the simulation or the setup). Prints the first solve's report.

#[path = "../benches/support/mod.rs"]
mod support;

use support::{config, dataset, ready};
use vicalib_smoother::{Smoother, SolveReport};

const USAGE: &str = "usage: window_solves K F N (keyframes, features a frame, solves: integers)";

fn main() -> Result<(), String> {
    let args = std::env::args()
        .skip(1)
        .map(|a| {
            a.parse::<usize>()
                .map_err(|e| format!("{USAGE}; `{a}`: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let [keyframes, features, n] = args[..] else {
        return Err(USAGE.into());
    };
    let data = dataset(features, keyframes);
    let smoother = ready(&data, &config(keyframes));
    let reports = solve_copies(vec![smoother; n]);
    println!("{:?}", reports.first());
    Ok(())
}

/// Solves every copy (the only function callgrind counts).
#[inline(never)]
fn solve_copies(copies: Vec<Smoother>) -> Vec<SolveReport> {
    copies
        .into_iter()
        .map(|mut s| s.solve().expect("solve"))
        .collect()
}
