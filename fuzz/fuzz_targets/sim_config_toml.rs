//! The `vicalib simulate --config` file: any text gives Ok or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|text: &str| {
    let _ = vicalib_shared::sim::SimConfig::from_toml_str(text, Path::new("sim.toml"));
});
