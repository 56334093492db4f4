//! The recorder's one error type.

use std::path::PathBuf;

/// Something went wrong while recording or reading a log. Each variant names what it concerns.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The bus refused an operation, or termination was requested before recording began.
    #[error(transparent)]
    Bus(#[from] plant::bus::BusError),
    /// Reading or writing the file failed.
    #[error("{path}: {}", io_text(.source))]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP layer refused to write, or could not read, the file.
    #[error("{path}: mcap: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
    /// The path is a directory, a device, a FIFO or a socket, where a log file was expected.
    #[error("{path}: {what}, not a regular file: a log must be a file")]
    NotRegular {
        /// The path.
        path: PathBuf,
        /// What it is instead ("a character device", "a directory", …).
        what: &'static str,
    },
    /// The live view could not serve at `addr` (the address is taken, not this machine's, …).
    #[error("live view on {addr}: {message}")]
    Live {
        /// The address asked for.
        addr: String,
        /// The WebSocket server's words.
        message: String,
    },
    /// The file is a valid MCAP but not a fleet log (missing metadata, a message that is not
    /// the JSON its topic promises, …).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the topic or metadata record.
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn mcap(path: &std::path::Path) -> impl FnOnce(mcap::McapError) -> Self + '_ {
        move |source| Self::Mcap {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn format(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// An I/O error in words with its errno's name: "Read-only file system (EROFS, os error 30)".
/// The name is what a user searches for and what the manual pages list.
pub fn io_text(e: &std::io::Error) -> String {
    let Some(code) = e.raw_os_error() else {
        return e.to_string();
    };
    let name = match code {
        libc::EPERM => "EPERM",
        libc::ENOENT => "ENOENT",
        libc::EIO => "EIO",
        libc::EACCES => "EACCES",
        libc::EEXIST => "EEXIST",
        libc::EXDEV => "EXDEV",
        libc::ENOTDIR => "ENOTDIR",
        libc::EISDIR => "EISDIR",
        libc::EINVAL => "EINVAL",
        libc::EFBIG => "EFBIG",
        libc::ENOSPC => "ENOSPC",
        libc::EROFS => "EROFS",
        libc::ENAMETOOLONG => "ENAMETOOLONG",
        libc::ELOOP => "ELOOP",
        libc::EDQUOT => "EDQUOT",
        libc::ETXTBSY => "ETXTBSY",
        libc::EBUSY => "EBUSY",
        _ => return e.to_string(),
    };
    let text = e.to_string();
    let words = text
        .strip_suffix(&format!(" (os error {code})"))
        .unwrap_or(&text);
    format!("{words} ({name}, os error {code})")
}
