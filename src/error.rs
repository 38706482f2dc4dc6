//! Typed errors at the boundary of pixtween.
//!
//! Everything a user hands us (request JSON, PNG files, job folders) is
//! validated on the way in and refused with an [`Error`] that names the file,
//! the field and what was expected. The core of the pipeline then assumes
//! valid input. The CLI prints the error and exits non-zero; the daemon writes
//! it to `failed/<id>/error.json` using [`Error::kind`].

use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The category of an error, as written to `error.json` by the daemon.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    BadRequest,
    BadImage,
    TooLarge,
    Internal,
    Cancelled,
}

impl ErrorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::BadRequest => "bad_request",
            ErrorKind::BadImage => "bad_image",
            ErrorKind::TooLarge => "too_large",
            ErrorKind::Internal => "internal",
            ErrorKind::Cancelled => "cancelled",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A request (or job) file is malformed or inconsistent.
    #[error("{}: {}{message}", file.display(), field_prefix(field))]
    Request { file: PathBuf, field: Option<String>, message: String },

    /// An image could not be read, or is not usable as a sprite.
    #[error("{}: {message}", file.display())]
    Image { file: PathBuf, message: String },

    /// An input exceeds one of the limits.
    #[error("{}: {}{message}", file.display(), field_prefix(field))]
    TooLarge { file: PathBuf, field: Option<String>, message: String },

    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },

    /// The work was cancelled by the user.
    #[error("cancelled")]
    Cancelled,

    /// A bug or an unexpected numerical failure inside pixtween.
    #[error("internal error: {0}")]
    Internal(String),
}

fn field_prefix(field: &Option<String>) -> String {
    match field {
        Some(f) => format!("field `{f}`: "),
        None => String::new(),
    }
}

impl Error {
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Request { .. } => ErrorKind::BadRequest,
            Error::Image { .. } => ErrorKind::BadImage,
            Error::TooLarge { .. } => ErrorKind::TooLarge,
            Error::Io { .. } => ErrorKind::BadRequest,
            Error::Cancelled => ErrorKind::Cancelled,
            Error::Internal(_) => ErrorKind::Internal,
        }
    }

    /// The offending field (JSON path such as `keyframes[2].frame`), if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            Error::Request { field, .. } | Error::TooLarge { field, .. } => field.as_deref(),
            _ => None,
        }
    }

    pub fn request(file: &Path, field: impl Into<Option<String>>, message: impl Into<String>) -> Self {
        Error::Request { file: file.to_path_buf(), field: field.into(), message: message.into() }
    }

    pub fn image(file: &Path, message: impl Into<String>) -> Self {
        Error::Image { file: file.to_path_buf(), message: message.into() }
    }

    pub fn too_large(file: &Path, field: impl Into<Option<String>>, message: impl Into<String>) -> Self {
        Error::TooLarge { file: file.to_path_buf(), field: field.into(), message: message.into() }
    }

    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io { path: path.to_path_buf(), source }
    }
}
