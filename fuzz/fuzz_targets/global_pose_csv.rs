//! `global_pose.csv` through the reader `vicalib run` uses: any text gives Ok or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|text: &str| {
    let _ = vicalib_shared::dataset::parse_global_poses(Path::new("global_pose.csv"), text);
});
