use std::path::{Path, PathBuf};

/// Why a file could not be loaded. Each variant names the file; `Invalid` and `Unsupported`
/// also name the field and the offending value, so the message reads as one line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said (not a `source`: the message already holds it, once).
        cause: std::io::Error,
    },
    /// A field holds a value that cannot be right.
    #[error("{}: {field} {problem}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field (header key, or a part of the file such as `data`).
        field: String,
        /// What is wrong, with the value.
        problem: String,
    },
    /// A valid file uses something firsthit does not read.
    #[error("{}: unsupported {field} {value}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The field.
        field: String,
        /// Its value.
        value: String,
    },
}

impl Error {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            cause: source,
        }
    }
    pub(crate) fn invalid(
        path: &Path,
        field: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            problem: problem.into(),
        }
    }
    pub(crate) fn unsupported(
        path: &Path,
        field: impl Into<String>,
        value: impl Into<String>,
    ) -> Self {
        Error::Unsupported {
            path: path.to_path_buf(),
            field: field.into(),
            value: value.into(),
        }
    }
}
