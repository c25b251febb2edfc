//! The library's error type.
//!
//! Every failure that comes from what a user gave us (a file, a problem
//! description, a mesh) is an *input* error: the CLI turns it into exit code 2.
//! Everything else (a failing factorisation of a matrix we built, an I/O error
//! while writing) is a *failure*: exit code 1.

use std::path::{Path, PathBuf};

/// Result alias used across the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system refused to read or write a file.
    /// (The OS error is in the message, not chained as a source: `{:#}`
    /// would print it twice.)
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A file could be read but its content is not what its format says.
    #[error("{path}{}: {msg}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        msg: String,
    },
    /// A mesh is unusable for the requested operation (inverted tet, NaN, bad index, open surface...).
    #[error("{context}: {msg}")]
    InvalidMesh { context: String, msg: String },
    /// A problem description, option or argument is inconsistent.
    #[error("{0}")]
    InvalidInput(String),
    /// Numerical failure inside the library (e.g. a matrix that should be SPD is not).
    #[error("{0}")]
    Numerical(String),
}

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            error: source,
        }
    }
    pub fn parse(path: &Path, line: Option<usize>, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.to_path_buf(),
            line,
            msg: msg.into(),
        }
    }
    pub fn mesh(context: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::InvalidMesh {
            context: context.into(),
            msg: msg.into(),
        }
    }
    pub fn input(msg: impl Into<String>) -> Self {
        Error::InvalidInput(msg.into())
    }
    /// Whether this error was caused by what the user supplied (exit code 2).
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Io { error, .. } => matches!(
                error.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidData
                    | std::io::ErrorKind::UnexpectedEof
            ),
            Error::Parse { .. } | Error::InvalidMesh { .. } | Error::InvalidInput(_) => true,
            Error::Numerical(_) => false,
        }
    }
    /// Prefix an input error's message with where it came from (a plan, an
    /// entry of it); other errors pass unchanged.
    pub fn in_context(self, source: &str) -> Self {
        match self {
            Error::InvalidInput(msg) => Error::InvalidInput(format!("{source}: {msg}")),
            other => other,
        }
    }
    /// Prefix the context of a mesh or input error with a file name, so that the user knows which file is wrong.
    pub fn in_file(self, path: &Path) -> Self {
        match self {
            Error::InvalidMesh { context, msg } => Error::InvalidMesh {
                context: format!("{} ({})", path.display(), context),
                msg,
            },
            Error::InvalidInput(msg) => Error::InvalidInput(format!("{}: {msg}", path.display())),
            other => other,
        }
    }
}
