//! What a dataset may hold but a user should hear about: the readers accept it, `vicalib run` prints
//! it to stderr (file and line) and continues.
//!
//! So far one kind: a gap in `imu.csv`, a sample more than `GAP_FACTOR` (1.5) nominal periods
//! (`1 / imu.rate_hz` of `sensor.toml`) after the previous one (`crate::imu::is_gap`, the rule the
//! estimators use too). Real logs drop samples; the
//! estimators propagate across a gap, so it is not an error (how far they can is theirs to decide).

use super::file_names::IMU;
use super::types::Dataset;
use crate::imu::is_gap;
use std::fmt;
use std::path::{Path, PathBuf};

/// One thing worth telling about a dataset, at `path:line`.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetWarning {
    pub path: PathBuf,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for DatasetWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: warning: {}",
            self.path.display(),
            self.line,
            self.message
        )
    }
}

/// The warnings of `dataset`, read from the directory `dir`, in file and line order.
pub fn dataset_warnings(dir: &Path, dataset: &Dataset) -> Vec<DatasetWarning> {
    let period = 1.0 / dataset.sensor.imu.rate_hz;
    let path = dir.join(IMU);
    dataset
        .imu
        .windows(2)
        .enumerate()
        .filter_map(|(k, pair)| {
            let step = pair[1].t - pair[0].t;
            is_gap(step, period).then(|| DatasetWarning {
                path: path.clone(),
                // Sample k + 1 is on line k + 3: the header is line 1, sample 0 line 2.
                line: k + 3,
                message: format!(
                    "a gap of {step:.6} s ({:.1} sample periods of imu.rate_hz) before this sample",
                    step / period
                ),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn a_gap_is_reported_once_with_the_line_of_the_sample_after_it() {
        let config = SimConfig {
            duration: Some(0.5),
            ..SimConfig::default()
        };
        let mut dataset = simulate(&config).unwrap();
        assert!(dataset_warnings(Path::new("d"), &dataset).is_empty());
        let period = 1.0 / dataset.sensor.imu.rate_hz;
        // Jitter of up to 1.5 periods is not a gap; two dropped samples after sample 9 are.
        dataset.imu[5].t += 0.49 * period;
        dataset.imu.drain(10..12);
        let warnings = dataset_warnings(Path::new("d"), &dataset);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert_eq!(warnings[0].line, 12);
        assert_eq!(warnings[0].path, Path::new("d").join("imu.csv"));
        assert!(
            warnings[0].to_string().contains("(3.0 sample periods"),
            "{}",
            warnings[0]
        );
    }
}
