//! `features.csv` for each measurement kind (the first byte picks it).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use vicalib_shared::dataset::{parse_features, MeasurementKind};

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let kind = match kind % 3 {
        0 => MeasurementKind::Bearing,
        1 => MeasurementKind::Range,
        _ => MeasurementKind::RangeBearing,
    };
    let _ = parse_features(Path::new("features.csv"), text, kind);
});
