//! Whole-file input and output: UTF-8 text in, atomic replacement out.

use super::error::DatasetError;
use std::fs;
use std::io::ErrorKind;
use std::path::Path;

/// The UTF-8 text of a required file: an error names a missing file, or the line and byte of the
/// first byte that is not UTF-8 (a binary file).
pub fn read_text(path: &Path) -> Result<String, DatasetError> {
    read_optional_text(path)?.ok_or_else(|| DatasetError::Missing {
        path: path.to_owned(),
    })
}

/// The UTF-8 text of an optional file, `None` when it does not exist.
pub(super) fn read_optional_text(path: &Path) -> Result<Option<String>, DatasetError> {
    let bytes = match fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(DatasetError::io(path, e)),
    };
    String::from_utf8(bytes).map(Some).map_err(|e| {
        let bytes = e.as_bytes();
        let bad = e.utf8_error().valid_up_to();
        let line_start = bytes[..bad]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        let line = 1 + bytes[..bad].iter().filter(|&&b| b == b'\n').count();
        DatasetError::NotUtf8 {
            path: path.to_owned(),
            line,
            byte: bad - line_start + 1,
        }
    })
}

/// Replaces `path` by `text` atomically (see [`crate::atomic::write_atomic`]).
pub(super) fn write_atomic(path: &Path, text: &str) -> Result<(), DatasetError> {
    crate::atomic::write_atomic(path, text.as_bytes()).map_err(|e| DatasetError::io(path, e))
}

/// Removes `path` if it exists (a stale optional file from an earlier dataset in the same directory).
pub(super) fn remove_if_present(path: &Path) -> Result<(), DatasetError> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != ErrorKind::NotFound => Err(DatasetError::io(path, e)),
        _ => Ok(()),
    }
}
