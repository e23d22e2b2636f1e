//! `imu.csv`: `timestamp_ns,w_x,w_y,w_z,a_x,a_y,a_z` (EuRoC imu0 order; rad/s and m/s^2 in {I}).

use super::csv::{read_time_series, TableWriter};
use super::error::{DatasetError, Field};
use crate::imu::ImuSample;
use std::path::Path;

const COLUMNS: [&str; 7] = ["timestamp_ns", "w_x", "w_y", "w_z", "a_x", "a_y", "a_z"];

/// The text of `imu.csv` (to be written at `path`).
pub(super) fn format(path: &Path, samples: &[ImuSample]) -> Result<String, DatasetError> {
    let mut table = TableWriter::csv(path, &COLUMNS);
    for s in samples {
        let ns = table.ns(COLUMNS[0], s.t)?;
        table.record(&[&ns, &s.w.x, &s.w.y, &s.w.z, &s.a.x, &s.a.y, &s.a.z]);
    }
    Ok(table.finish())
}

/// The samples of `imu.csv` text read from `path`; timestamps must strictly increase, and there must
/// be two samples at least (one propagation step), else the error points at the line after the last.
pub(super) fn parse(path: &Path, text: &str) -> Result<Vec<ImuSample>, DatasetError> {
    let samples = read_time_series(path, text, &COLUMNS, |t, record| {
        Ok(ImuSample {
            t,
            w: record.vec3(1)?,
            a: record.vec3(4)?,
        })
    })?;
    if samples.len() < 2 {
        return Err(DatasetError::invalid(
            path,
            samples.len() + 2,
            Field::Column(COLUMNS[0].to_owned()),
            "at least two IMU samples",
            "the end of the file",
        ));
    }
    Ok(samples)
}
