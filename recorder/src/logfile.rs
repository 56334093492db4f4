//! The log as a file: where it is written while the run lasts, how it is put in place, and how
//! any reader opens one.
//!
//! A run's log is written to a hidden *partial* file beside its target ([`partial`]: same
//! directory, so that the final rename never crosses a file system; named with the run's prefix,
//! so that two runs never share one). Only a finished (or recovered) log is renamed onto the
//! target ([`publish`]), so a file already at the target is replaced by this run's log or not at
//! all: a run whose recorder wrote nothing leaves it byte-identical. While it is written the
//! partial file is [`PRIVATE`] (0600); [`publish`] gives it the mode asked for.
//!
//! Every reader of a log ([`read`]) refuses what is not a regular file (a device such as
//! `/dev/full` or `/dev/zero` reads without end, a FIFO blocks) and reads no more than the size
//! the file had when it was opened, so a reader's memory is bounded by the file, whatever it is.

use std::fs::{File, OpenOptions};
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::error::Error;

/// The mode of a log unless the user asks for another (`fleet run --log-mode`): the owner's alone.
/// A log holds the whole scenario and everything the run did.
pub const PRIVATE: u32 = 0o600;

/// The partial file of the log `out` in the run `prefix`: `.<prefix><name>.part` beside it.
pub fn partial(out: &Path, prefix: &str) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "log.mcap".into());
    out.with_file_name(format!(".{prefix}{name}.part"))
}

/// What kind of file `t` is, in words, when it is not a regular file.
fn kind(t: std::fs::FileType) -> Option<&'static str> {
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a directory")
    } else if t.is_char_device() {
        Some("a character device")
    } else if t.is_block_device() {
        Some("a block device")
    } else if t.is_fifo() {
        Some("a FIFO")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        Some("not a regular file")
    }
}

/// Whether `out` may receive a log: absent, or a regular file (which the log will replace).
/// A directory, a device, a FIFO or a socket is refused, naming what it is.
pub fn check_target(out: &Path) -> Result<(), Error> {
    match std::fs::metadata(out) {
        Ok(m) => match kind(m.file_type()) {
            None => Ok(()),
            Some(what) => Err(Error::NotRegular {
                path: out.into(),
                what,
            }),
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(Error::Io {
            path: out.into(),
            source,
        }),
    }
}

/// Create the partial file `path` (it must not exist yet), [`PRIVATE`] whatever the umask.
pub fn create_partial(path: &Path) -> Result<File, Error> {
    let f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(PRIVATE)
        .open(path)
        .map_err(Error::io(path))?;
    f.set_permissions(std::fs::Permissions::from_mode(PRIVATE))
        .map_err(Error::io(path))?;
    Ok(f)
}

/// A file without a name in the directory of `path`, to read and write, gone when closed (or when
/// the process dies): where the log's writer keeps its chunk indexes until the summary. Beside the
/// log, so that it shares the log's file system (and its free space) rather than a `/tmp` that
/// may be memory. `O_TMPFILE` where the file system has it, else a hidden file removed at once.
pub fn scratch_beside(path: &Path) -> Result<File, Error> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let unnamed = OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_TMPFILE)
        .mode(PRIVATE)
        .open(dir);
    match unnamed {
        Ok(f) => Ok(f),
        // Not every file system has O_TMPFILE (EOPNOTSUPP; EISDIR from kernels without it).
        Err(e)
            if matches!(
                e.raw_os_error(),
                Some(libc::EOPNOTSUPP) | Some(libc::EISDIR) | Some(libc::EINVAL)
            ) =>
        {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            let named = dir.join(format!(".{name}.index-{}", std::process::id()));
            let f = OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .mode(PRIVATE)
                .open(&named)
                .map_err(Error::io(&named))?;
            std::fs::remove_file(&named).map_err(Error::io(&named))?;
            Ok(f)
        }
        Err(source) => Err(Error::Io {
            path: dir.into(),
            source,
        }),
    }
}

/// Open `path` to write a log into: the partial file the launcher made, truncated (its mode
/// kept), or a new [`PRIVATE`] one.
pub fn open_for_writing(path: &Path) -> Result<File, Error> {
    OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(PRIVATE)
        .open(path)
        .map_err(Error::io(path))
}

/// Put the finished log `part` in place at `out` with `mode`: permissions, then the rename, then
/// the directory synced, so that after a crash `out` is the old file or the whole new log.
pub fn publish(part: &Path, out: &Path, mode: u32) -> Result<(), Error> {
    std::fs::set_permissions(part, std::fs::Permissions::from_mode(mode))
        .map_err(Error::io(part))?;
    std::fs::rename(part, out).map_err(Error::io(out))?;
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // Best effort: some file systems refuse to sync a directory; the rename is done either way.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Open a log to read it: a regular file, or an error naming what it is. IMPORTANT: opened
/// without blocking, then checked, since opening a FIFO for reading waits for a writer.
pub fn open(path: &Path) -> Result<(File, u64), Error> {
    let f = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(Error::io(path))?;
    let m = f.metadata().map_err(Error::io(path))?;
    if let Some(what) = kind(m.file_type()) {
        return Err(Error::NotRegular {
            path: path.into(),
            what,
        });
    }
    Ok((f, m.len()))
}

/// A whole log in memory: at most the size the file had when it was opened ([`open`]).
pub fn read(path: &Path) -> Result<Vec<u8>, Error> {
    let (f, len) = open(path)?;
    let mut bytes = Vec::with_capacity(len as usize);
    f.take(len)
        .read_to_end(&mut bytes)
        .map_err(Error::io(path))?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_fifos_are_refused_by_name() {
        for (p, what) in [
            ("/dev/full", "a character device"),
            ("/dev/zero", "a character device"),
            ("/", "a directory"),
        ] {
            let e = read(Path::new(p)).unwrap_err().to_string();
            assert!(e.contains(p) && e.contains(what), "{p}: {e}");
            let e = check_target(Path::new(p)).unwrap_err().to_string();
            assert!(e.contains(p) && e.contains(what), "{p}: {e}");
        }
        let dir = std::env::temp_dir().join(format!("fleet-logfile-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("fifo.mcap");
        let c = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
        // SAFETY: mkfifo on a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read(&fifo).unwrap_err().to_string();
        assert!(e.contains("a FIFO"), "{e}");
        assert!(check_target(&dir.join("absent.mcap")).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_partial_file_is_private_and_hidden_beside_its_target() {
        let dir = std::env::temp_dir().join(format!("fleet-partial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("run.mcap");
        let p = partial(&out, "fleet1x2x0_");
        assert_eq!(p, dir.join(".fleet1x2x0_run.mcap.part"));
        create_partial(&p).unwrap();
        assert!(create_partial(&p).is_err(), "never an existing file");
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&p), PRIVATE);
        std::fs::write(&out, b"old").unwrap();
        publish(&p, &out, 0o640).unwrap();
        assert!(!p.exists());
        assert_eq!((mode(&out), std::fs::read(&out).unwrap().len()), (0o640, 0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
