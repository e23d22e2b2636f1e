//! A TUM trajectory (`vicalib simulate --trajectory`): Ok or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let _ = vicalib_shared::trajectory::parse_tum(text, "trajectory.txt");
});
