//! Typed errors at the boundary of pixtween.
//!
//! Everything a user hands us (request JSON, PNG files, job folders) is
//! validated on the way in and refused with an [`Error`] that names the file,
//! the field and what was expected. The core of the pipeline then assumes
//! valid input. The CLI prints the error and exits non-zero; the daemon writes
//! it to `failed/<id>/error.json` using [`Error::kind`] and [`Error::retry`].
//!
//! I/O failures are split by where they happen: reading a file the request
//! names ([`Error::Io`], the request's fault unless the OS says the machine
//! failed: see [`io_is_machine_fault`]) and writing outputs, staging and the
//! daemon's own folders ([`Error::Output`], always the machine's fault).
//! Either is [`ErrorKind::Io`] when the machine is to blame, and
//! [`Error::retry`] tells whether the cause may pass ([`io_is_transient`]:
//! no space, quota, interrupted, would block, timed out).

use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The category of an error, as written to `error.json` by the daemon.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    BadRequest,
    BadImage,
    TooLarge,
    /// The machine failed, not the request: writing outputs, staging, the
    /// daemon's own folders, a disk error. See [`Error::retry`].
    Io,
    Internal,
    Cancelled,
}

impl ErrorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::BadRequest => "bad_request",
            ErrorKind::BadImage => "bad_image",
            ErrorKind::TooLarge => "too_large",
            ErrorKind::Io => "io",
            ErrorKind::Internal => "internal",
            ErrorKind::Cancelled => "cancelled",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A request (or job) file is malformed or inconsistent.
    #[error("{}: {}{message}", file.display(), field_prefix(field))]
    Request {
        file: PathBuf,
        field: Option<String>,
        message: String,
    },

    /// An image could not be read, or is not usable as a sprite.
    #[error("{}: {message}", file.display())]
    Image { file: PathBuf, message: String },

    /// An input exceeds one of the limits.
    #[error("{}: {}{message}", file.display(), field_prefix(field))]
    TooLarge {
        file: PathBuf,
        field: Option<String>,
        message: String,
    },

    /// An input could not be used: reading a file the request names, a job
    /// folder or a request file failed, or an output path the user chose
    /// already exists. Its kind is [`ErrorKind::BadRequest`] unless the OS
    /// error says the machine failed ([`io_is_machine_fault`]).
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    /// Writing failed where pixtween writes: output frames and files,
    /// staging folders, the daemon's own folders (creating, moving,
    /// publishing). Always [`ErrorKind::Io`]: the machine's fault, whatever
    /// the OS error.
    #[error("{}: {source}", path.display())]
    Output {
        path: PathBuf,
        source: std::io::Error,
    },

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
            Error::Io { source, .. } if io_is_machine_fault(source) => ErrorKind::Io,
            Error::Io { .. } => ErrorKind::BadRequest,
            Error::Output { .. } => ErrorKind::Io,
            Error::Cancelled => ErrorKind::Cancelled,
            Error::Internal(_) => ErrorKind::Internal,
        }
    }

    /// True when the same job may well succeed if it is simply submitted
    /// again later: an [`ErrorKind::Io`] error whose cause may pass
    /// ([`io_is_transient`]: no space, quota, interrupted, …). Written to
    /// `error.json` as `retry`.
    pub fn retry(&self) -> bool {
        match self {
            Error::Io { source, .. } | Error::Output { source, .. } => {
                self.kind() == ErrorKind::Io && io_is_transient(source)
            }
            _ => false,
        }
    }

    /// The offending field (JSON path such as `keyframes[2].frame`), if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            Error::Request { field, .. } | Error::TooLarge { field, .. } => field.as_deref(),
            _ => None,
        }
    }

    pub fn request(
        file: &Path,
        field: impl Into<Option<String>>,
        message: impl Into<String>,
    ) -> Self {
        Error::Request {
            file: file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn image(file: &Path, message: impl Into<String>) -> Self {
        Error::Image {
            file: file.to_path_buf(),
            message: message.into(),
        }
    }

    pub fn too_large(
        file: &Path,
        field: impl Into<Option<String>>,
        message: impl Into<String>,
    ) -> Self {
        Error::TooLarge {
            file: file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// An input could not be read (see [`Error::Io`]).
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Writing an output, staging or one of the daemon's own folders
    /// failed (see [`Error::Output`]).
    pub fn output(path: &Path, source: std::io::Error) -> Self {
        Error::Output {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Raw OS error numbers of transient causes, for errors whose
/// [`std::io::ErrorKind`] was lost (Linux numbering).
#[cfg(target_os = "linux")]
const TRANSIENT_ERRNOS: [i32; 5] = [
    28,  // ENOSPC: no space left on device
    122, // EDQUOT: disk quota exceeded
    4,   // EINTR: interrupted system call
    11,  // EAGAIN: resource temporarily unavailable
    110, // ETIMEDOUT: timed out (network file systems)
];
#[cfg(not(target_os = "linux"))]
const TRANSIENT_ERRNOS: [i32; 0] = [];

/// EIO, the same number on Linux, macOS and the BSDs.
#[cfg(unix)]
const EIO: i32 = 5;

/// An I/O error whose cause may pass: no space (`ENOSPC`), quota
/// (`EDQUOT`), interrupted (`EINTR`), would block (`EAGAIN`), timed out.
/// Such a job may succeed when submitted again later.
pub fn io_is_transient(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    matches!(
        e.kind(),
        K::StorageFull | K::QuotaExceeded | K::Interrupted | K::WouldBlock | K::TimedOut
    ) || e
        .raw_os_error()
        .is_some_and(|n| TRANSIENT_ERRNOS.contains(&n))
}

/// An I/O error that is the machine's fault even while reading an input:
/// a transient cause ([`io_is_transient`]), a device error (`EIO`), out of
/// memory. A file that is missing, unreadable for its permissions, or not
/// what it should be stays the request's fault.
pub fn io_is_machine_fault(e: &std::io::Error) -> bool {
    #[cfg(unix)]
    let device = e.raw_os_error() == Some(EIO);
    #[cfg(not(unix))]
    let device = false;
    io_is_transient(e) || device || e.kind() == std::io::ErrorKind::OutOfMemory
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::io;

    fn input(e: io::Error) -> Error {
        Error::io(Path::new("in.png"), e)
    }
    fn output(e: io::Error) -> Error {
        Error::output(Path::new("out/frame_0001.png"), e)
    }

    #[test]
    fn a_missing_or_unreadable_input_is_the_requests_fault() {
        for k in [
            io::ErrorKind::NotFound,
            io::ErrorKind::InvalidData,
            io::ErrorKind::InvalidInput,
            io::ErrorKind::PermissionDenied,
            io::ErrorKind::IsADirectory,
        ] {
            let e = input(io::Error::from(k));
            assert_eq!(
                (e.kind(), e.retry()),
                (ErrorKind::BadRequest, false),
                "{k:?}"
            );
        }
        #[cfg(unix)]
        for errno in [2, 13, 20, 21] {
            let e = input(io::Error::from_raw_os_error(errno));
            assert_eq!(e.kind(), ErrorKind::BadRequest, "errno {errno}");
        }
    }

    #[test]
    fn output_failures_are_the_machines_and_transient_ones_say_retry() {
        let e = output(io::Error::from(io::ErrorKind::PermissionDenied));
        assert_eq!((e.kind(), e.retry()), (ErrorKind::Io, false));
        assert_eq!(e.kind().as_str(), "io");
        for k in [
            io::ErrorKind::StorageFull,
            io::ErrorKind::QuotaExceeded,
            io::ErrorKind::Interrupted,
            io::ErrorKind::WouldBlock,
            io::ErrorKind::TimedOut,
        ] {
            let e = output(io::Error::from(k));
            assert_eq!((e.kind(), e.retry()), (ErrorKind::Io, true), "{k:?}");
        }
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn raw_os_errors_are_classified_and_shown() {
        for (errno, retry) in [
            (28, true),
            (122, true),
            (4, true),
            (11, true),
            (5, false),
            (30, false),
        ] {
            let e = output(io::Error::from_raw_os_error(errno));
            assert_eq!(
                (e.kind(), e.retry()),
                (ErrorKind::Io, retry),
                "errno {errno}"
            );
            assert!(
                e.to_string().contains(&format!("(os error {errno})")),
                "{e}"
            );
        }
        // Reading an input: a full disk or a device error is the machine's.
        let e = input(io::Error::from_raw_os_error(5));
        assert_eq!((e.kind(), e.retry()), (ErrorKind::Io, false));
        let e = input(io::Error::from_raw_os_error(4));
        assert_eq!((e.kind(), e.retry()), (ErrorKind::Io, true));
        let e = output(io::Error::from_raw_os_error(28));
        assert_eq!(
            e.to_string(),
            "out/frame_0001.png: No space left on device (os error 28)"
        );
    }

    #[test]
    fn other_kinds_never_say_retry() {
        assert!(!Error::Internal("x".into()).retry());
        assert!(!Error::Cancelled.retry());
        assert!(!Error::request(Path::new("j.json"), None, "bad").retry());
    }
}
