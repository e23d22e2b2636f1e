//! The one error type of the dataset readers and writer: it names the file, the 1-based line, the
//! column (or TOML key) and what was expected there.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a line a bad value sits.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Field {
    /// A CSV column, by its header name.
    Column(String),
    /// A CSV field beyond the last header column (1-based position).
    ExtraColumn(usize),
    /// A TOML key, dotted from the root (`camera.rate_hz`, `camera.intrinsics[0]`).
    Key(String),
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Column(name) => write!(f, "column '{name}'"),
            Self::ExtraColumn(position) => write!(f, "column {position} (beyond the header)"),
            Self::Key(key) => write!(f, "key '{key}'"),
        }
    }
}

/// Why a dataset directory could not be read or written.
#[derive(Debug)]
pub enum DatasetError {
    /// The operating system refused to read, create, write, rename or remove a file.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A required file does not exist.
    Missing { path: PathBuf },
    /// The file holds bytes that are not UTF-8; `byte` is the 1-based offset of the first one in `line`.
    NotUtf8 {
        path: PathBuf,
        line: usize,
        byte: usize,
    },
    /// A value (or a header, or a line's shape) is not what the format requires.
    Invalid {
        path: PathBuf,
        line: usize,
        field: Field,
        expected: String,
        found: String,
    },
    /// `sensor.toml` is not TOML of the expected shape (syntax, type, unknown or missing key); the
    /// message from the TOML parser names the key, `source_line` is the offending line's text.
    Toml {
        path: PathBuf,
        line: Option<usize>,
        message: String,
        source_line: String,
    },
}

impl DatasetError {
    /// An [`DatasetError::Invalid`] value at `path:line`.
    pub(super) fn invalid(
        path: &Path,
        line: usize,
        field: Field,
        expected: impl Into<String>,
        found: impl fmt::Display,
    ) -> Self {
        Self::Invalid {
            path: path.to_owned(),
            line,
            field,
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    pub(super) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            source,
        }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. }
            | Self::Missing { path }
            | Self::NotUtf8 { path, .. }
            | Self::Invalid { path, .. }
            | Self::Toml { path, .. } => path,
        }
    }
}

impl fmt::Display for DatasetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Missing { path } => write!(f, "{}: required file not found", path.display()),
            Self::NotUtf8 { path, line, byte } => {
                write!(
                    f,
                    "{}:{line}: expected UTF-8 text, found an invalid byte at byte {byte}",
                    path.display()
                )
            }
            Self::Invalid {
                path,
                line,
                field,
                expected,
                found,
            } => {
                write!(
                    f,
                    "{}:{line}: {field}: expected {expected}, found '{found}'",
                    path.display()
                )
            }
            Self::Toml {
                path,
                line,
                message,
                source_line,
            } => {
                write!(f, "{}", path.display())?;
                if let Some(line) = line {
                    write!(f, ":{line}")?;
                }
                write!(f, ": {message}")?;
                if !source_line.is_empty() {
                    write!(f, " (in '{source_line}')")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for DatasetError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
