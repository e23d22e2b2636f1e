//! `imu.csv` through the reader `vicalib run` uses: any bytes give Ok or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|text: &str| {
    let _ = vicalib_shared::dataset::parse_imu(Path::new("imu.csv"), text);
});
