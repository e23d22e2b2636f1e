//! A scenario file of `vicalib experiment FILE` (overrides included): Ok or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let _ = vicalib_experiments::scenario::Scenario::parse(text, "scenario.toml");
});
