//! The table layer shared by every CSV file of a dataset: a header line naming the columns, then one
//! record per line, fields separated by a comma, no quoting, no spaces.
//!
//! Writing puts floats in Rust's `Display` form, the shortest decimal that parses back to the same
//! `f64`, so a written value reads back bit-exactly. Reading checks the header and every field, and
//! an error names the file, the 1-based line and the column.

use super::error::{DatasetError, Field};
use super::quaternion::{self, unit_rotation};
use super::time::{ns_to_seconds, seconds_to_ns};
use crate::geometry::{Rot3, Vec3};
use std::fmt::Display;
use std::path::Path;

/// What a time field must be, for error messages.
const EXPECTED_TIME: &str = "a finite time in seconds within ±292 years";

/// The text of a table being written: a header, then one line per record.
pub(super) struct TableWriter<'a> {
    path: &'a Path,
    columns: &'a [&'static str],
    separator: char,
    text: String,
    /// Lines written so far, the header included.
    lines: usize,
}

impl<'a> TableWriter<'a> {
    /// A CSV table: header `columns` joined by commas.
    pub(super) fn csv(path: &'a Path, columns: &'a [&'static str]) -> Self {
        Self::new(path, columns, ',', columns.join(","))
    }

    /// A table whose header line is `header` and whose fields are separated by `separator`.
    pub(super) fn new(
        path: &'a Path,
        columns: &'a [&'static str],
        separator: char,
        header: String,
    ) -> Self {
        Self {
            path,
            columns,
            separator,
            text: header + "\n",
            lines: 1,
        }
    }

    /// The integer nanoseconds of `t` (s), for the record about to be written into column `column`.
    pub(super) fn ns(&self, column: &str, t: f64) -> Result<i64, DatasetError> {
        seconds_to_ns(t).ok_or_else(|| self.invalid(column, EXPECTED_TIME, t))
    }

    /// An error about column `column` of the record about to be written (its line in the file).
    pub(super) fn invalid(
        &self,
        column: &str,
        expected: impl Into<String>,
        found: impl Display,
    ) -> DatasetError {
        DatasetError::invalid(
            self.path,
            self.lines + 1,
            Field::Column(column.to_owned()),
            expected,
            found,
        )
    }

    /// Appends one record, `fields` in column order.
    pub(super) fn record(&mut self, fields: &[&dyn Display]) {
        debug_assert_eq!(fields.len(), self.columns.len(), "one field per column");
        for (i, field) in fields.iter().enumerate() {
            if i > 0 {
                self.text.push(self.separator);
            }
            self.text.push_str(&field.to_string());
        }
        self.text.push('\n');
        self.lines += 1;
    }

    pub(super) fn finish(self) -> String {
        self.text
    }
}

/// The records of CSV `text` (read from `path`), after checking that its first line is exactly the
/// header `columns`. Lines end in `\n` or `\r\n`; every line after the header is a record (an empty
/// line is a record with the wrong number of fields).
pub(super) fn records<'a>(
    path: &'a Path,
    text: &'a str,
    columns: &'a [&'static str],
) -> Result<impl Iterator<Item = Result<Record<'a>, DatasetError>> + 'a, DatasetError> {
    let mut lines = text.lines();
    check_header(path, lines.next().unwrap_or(""), columns)?;
    Ok(lines
        .enumerate()
        .map(move |(i, text)| Record::split(path, i + 2, text, columns)))
}

/// Checks the header line; the error names the first column that differs.
fn check_header(path: &Path, header: &str, columns: &[&'static str]) -> Result<(), DatasetError> {
    let found: Vec<&str> = header.split(',').collect();
    let Some(first_difference) = (0..columns.len().max(found.len()))
        .find(|&i| columns.get(i).copied() != found.get(i).copied())
    else {
        return Ok(());
    };
    let field = match columns.get(first_difference) {
        Some(name) => Field::Column((*name).to_owned()),
        None => Field::ExtraColumn(first_difference + 1),
    };
    Err(DatasetError::invalid(
        path,
        1,
        field,
        format!("the header '{}'", columns.join(",")),
        header,
    ))
}

/// One line of a table, split into its fields (as many as there are columns).
pub(super) struct Record<'a> {
    path: &'a Path,
    line: usize,
    columns: &'a [&'static str],
    fields: Vec<&'a str>,
}

impl<'a> Record<'a> {
    fn split(
        path: &'a Path,
        line: usize,
        text: &'a str,
        columns: &'a [&'static str],
    ) -> Result<Self, DatasetError> {
        let fields: Vec<&str> = text.split(',').collect();
        let n = columns.len();
        let expected = format!("{n} comma-separated fields");
        if fields.len() < n {
            let missing = Field::Column(columns[fields.len()].to_owned());
            return Err(DatasetError::invalid(path, line, missing, expected, text));
        }
        if fields.len() > n {
            return Err(DatasetError::invalid(
                path,
                line,
                Field::ExtraColumn(n + 1),
                expected,
                text,
            ));
        }
        Ok(Self {
            path,
            line,
            columns,
            fields,
        })
    }

    /// An error about column `column` of this line.
    pub(super) fn invalid(
        &self,
        column: usize,
        expected: impl Into<String>,
        found: impl Display,
    ) -> DatasetError {
        let field = Field::Column(self.columns[column].to_owned());
        DatasetError::invalid(self.path, self.line, field, expected, found)
    }

    /// Column `column` as integer nanoseconds.
    pub(super) fn ns(&self, column: usize) -> Result<i64, DatasetError> {
        let text = self.fields[column];
        text.parse()
            .map_err(|_| self.invalid(column, "an integer number of nanoseconds", text))
    }

    /// Column `column` as a feature id.
    pub(super) fn id(&self, column: usize) -> Result<u64, DatasetError> {
        let text = self.fields[column];
        text.parse()
            .map_err(|_| self.invalid(column, "a non-negative integer id", text))
    }

    /// Column `column` as a finite number.
    pub(super) fn real(&self, column: usize) -> Result<f64, DatasetError> {
        let text = self.fields[column];
        match text.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(self.invalid(column, "a finite number", text)),
            Err(_) => Err(self.invalid(column, "a number", text)),
        }
    }

    /// Columns `first..first + 3` as a vector.
    pub(super) fn vec3(&self, first: usize) -> Result<Vec3, DatasetError> {
        Ok(Vec3::new(
            self.real(first)?,
            self.real(first + 1)?,
            self.real(first + 2)?,
        ))
    }

    /// The rotation of the Hamilton quaternion in columns `xyzw` (the column of each component); an
    /// error names the first of them in the file.
    pub(super) fn rotation(&self, xyzw: [usize; 4]) -> Result<Rot3, DatasetError> {
        let q = [
            self.real(xyzw[0])?,
            self.real(xyzw[1])?,
            self.real(xyzw[2])?,
            self.real(xyzw[3])?,
        ];
        unit_rotation(q).map_err(|norm| {
            let first = xyzw.iter().copied().min().unwrap_or(xyzw[0]);
            self.invalid(
                first,
                quaternion::EXPECTED_UNIT,
                quaternion::describe(q, norm),
            )
        })
    }
}

/// A time series table: column 0 holds strictly increasing nanoseconds; `item(t, record)` builds one
/// element from its time in seconds and its record.
pub(super) fn read_time_series<T>(
    path: &Path,
    text: &str,
    columns: &[&'static str],
    mut item: impl FnMut(f64, &Record) -> Result<T, DatasetError>,
) -> Result<Vec<T>, DatasetError> {
    let mut previous = None;
    records(path, text, columns)?
        .map(|record| {
            let record = record?;
            let ns = record.ns(0)?;
            if let Some(previous) = previous.replace(ns).filter(|&p| ns <= p) {
                let expected = format!("a timestamp later than the previous line's {previous}");
                return Err(record.invalid(0, expected, ns));
            }
            item(ns_to_seconds(ns), &record)
        })
        .collect()
}
