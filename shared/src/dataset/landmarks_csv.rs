//! `landmarks.csv`: `feature_id,x,y,z`, the true feature positions in {G} (m), one id per line.

use super::csv::{records, TableWriter};
use super::error::DatasetError;
use super::types::Landmark;
use std::collections::HashSet;
use std::path::Path;

const COLUMNS: [&str; 4] = ["feature_id", "x", "y", "z"];

/// The text of `landmarks.csv` (to be written at `path`).
pub(super) fn format(path: &Path, landmarks: &[Landmark]) -> String {
    let mut table = TableWriter::csv(path, &COLUMNS);
    for l in landmarks {
        table.record(&[&l.id, &l.p_gf.x, &l.p_gf.y, &l.p_gf.z]);
    }
    table.finish()
}

/// The landmarks of `landmarks.csv` text read from `path`, in file order; ids must be distinct.
pub(super) fn parse(path: &Path, text: &str) -> Result<Vec<Landmark>, DatasetError> {
    let mut seen = HashSet::new();
    records(path, text, &COLUMNS)?
        .map(|record| {
            let record = record?;
            let id = record.id(0)?;
            if !seen.insert(id) {
                return Err(record.invalid(0, "a feature id not listed on an earlier line", id));
            }
            Ok(Landmark {
                id,
                p_gf: record.vec3(1)?,
            })
        })
        .collect()
}
