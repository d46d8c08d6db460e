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

/// The longest field or value an error message repeats: a file's line can be megabytes
/// long, and the message should stay one readable line.
const MAX_QUOTED: usize = 200;

/// `text`, cut to [`MAX_QUOTED`] characters (saying how long it was) if longer.
fn shortened(text: String) -> String {
    match text.char_indices().nth(MAX_QUOTED) {
        None => text,
        Some((at, _)) => format!("{}... ({} bytes in all)", &text[..at], text.len()),
    }
}

impl Error {
    /// The error with `hint` added to its problem (an invalid or unsupported file's; an I/O
    /// error as it is).
    pub(crate) fn with_hint(self, hint: &str) -> Error {
        match self {
            Error::Invalid {
                path,
                field,
                problem,
            } => Error::Invalid {
                path,
                field,
                problem: problem + hint,
            },
            Error::Unsupported { path, field, value } => Error::Unsupported {
                path,
                field,
                value: value + hint,
            },
            e => e,
        }
    }
    /// The message without the file's name: what is wrong, for an error about another file
    /// that this one's reading shows.
    pub(crate) fn problem(&self) -> String {
        match self {
            Error::Io { cause, .. } => cause.to_string(),
            Error::Invalid { field, problem, .. } => format!("{field} {problem}"),
            Error::Unsupported { field, value, .. } => format!("unsupported {field} {value}"),
        }
    }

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
            field: shortened(field.into()),
            problem: shortened(problem.into()),
        }
    }
    pub(crate) fn unsupported(
        path: &Path,
        field: impl Into<String>,
        value: impl Into<String>,
    ) -> Self {
        Error::Unsupported {
            path: path.to_path_buf(),
            field: shortened(field.into()),
            value: shortened(value.into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_value_is_cut_in_the_message() {
        let problem = format!("{:?} is not a field", "x".repeat(1 << 20));
        let all = problem.len();
        let msg = Error::invalid(Path::new("a.nrrd"), "header line", problem).to_string();
        assert!(msg.len() < 400, "{} bytes", msg.len());
        assert!(msg.starts_with("a.nrrd: header line \"xxx"), "{msg}");
        assert!(
            msg.ends_with(&format!("x... ({all} bytes in all)")),
            "{msg}"
        );
        // Short ones are left alone, multi-byte characters are not split.
        let e = Error::unsupported(Path::new("b.nii"), "datatype", "é".repeat(300));
        assert!(e.to_string().contains(&"é".repeat(200)));
        assert_eq!(
            Error::invalid(Path::new("c"), "f", "short").to_string(),
            "c: f short"
        );
    }
}
