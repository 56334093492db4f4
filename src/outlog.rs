//! The run's log as the launcher sees it: before the run, `--out` checked and the recorder's
//! partial file made (so that a target that cannot be written fails at once, with its errno,
//! before any process exists); after it, what the run left at `--out` ([`Held`]) and whether
//! that is the whole run ([`gap`]).
//!
//! The recorder writes the hidden partial file beside `--out` and renames it onto `--out` only
//! once the log is finished (`recorder::logfile`); when the recorder died, the launcher recovers
//! the partial file into `--out` the same way, through a file of its own. Nothing else ever
//! writes `--out`, so a file already there is replaced by this run's log or left byte-identical,
//! and the message says which.

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plant::Scenario;
use recorder::error::io_text;
use recorder::logfile;

use crate::cmd::InputError;

/// `--log-mode OCTAL`: the permission bits of the log, e.g. `600` or `0640`.
pub fn parse_mode(s: &str) -> Result<u32, String> {
    let digits = s.strip_prefix("0o").unwrap_or(s);
    match u32::from_str_radix(digits, 8) {
        Ok(m) if m <= 0o777 && !digits.is_empty() => Ok(m),
        _ => Err(format!(
            "{s:?}: an octal mode of at most three digits, such as 600 or 0640"
        )),
    }
}

/// Check `out` and make the recorder's partial file beside it, before anything starts. Every
/// refusal is bad input (exit 2) naming the path and the errno.
pub fn prepare(out: &Path, prefix: &str) -> Result<PathBuf> {
    let bad = |what: String| InputError(format!("--out {}: {what}", out.display()));
    if out.file_name().is_none() {
        return Err(bad("not a file name".into()).into());
    }
    logfile::check_target(out).map_err(|e| bad(without_path(&e.to_string(), out)))?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent)
            .map_err(|e| bad(format!("creating {}: {}", parent.display(), io_text(&e))))?;
    }
    let part = logfile::partial(out, prefix);
    logfile::create_partial(&part).map_err(|e| match e {
        recorder::Error::Io { source, .. } => bad(format!(
            "cannot create the log's file beside it ({}): {}",
            part.display(),
            io_text(&source)
        )),
        e => bad(e.to_string()),
    })?;
    Ok(part)
}

/// `e`'s text without the leading "PATH: " the recorder's errors carry.
fn without_path(text: &str, path: &Path) -> String {
    let p = format!("{}: ", path.display());
    text.strip_prefix(&p).unwrap_or(text).to_string()
}

/// What the run left at `--out`.
#[derive(Debug, Clone)]
pub enum Held {
    /// The recorder finished the log.
    Finished {
        /// Ticks it holds.
        ticks: u64,
        /// Messages of those ticks it lacks (`recorder::Losses::dropped`).
        dropped: u64,
    },
    /// The recorder died; what reached its partial file was recovered.
    Recovered(recorder::recover::Recovered),
    /// No log: why, and what became of `--out` (left as it was, or absent).
    None(String),
}

impl Held {
    /// Ticks the log holds; `None` without a log.
    pub fn ticks(&self) -> Option<u64> {
        match self {
            Self::Finished { ticks, .. } => Some(*ticks),
            Self::Recovered(r) => Some(r.ticks),
            Self::None(_) => None,
        }
    }
}

/// "the log holds 11132 of 15000 ticks: 3868 missing", or `None` when it holds them all.
pub fn gap(held: u64, expected: u64) -> Option<String> {
    (held < expected).then(|| {
        format!(
            "the log holds {held} of {expected} ticks: {} missing",
            expected - held
        )
    })
}

/// "left as it was" or "absent", for a `--out` the run did not write.
fn untouched(out: &Path) -> String {
    if out.exists() {
        format!("{} is left as it was", out.display())
    } else {
        format!("nothing was written at {}", out.display())
    }
}

/// After every process has ended: what is at `out`. `part` is the recorder's partial file,
/// `summary` the file where the recorder wrote its [`recorder::Summary`] once it had put the
/// log in place, `recorder_died` how it died (its log is then recovered, with `why` in a note).
pub fn settle(
    out: &Path,
    part: &Path,
    summary: &Path,
    recorder_died: Option<&str>,
    s: &Scenario,
    mode: u32,
) -> Held {
    let size = fs::metadata(part).map(|m| m.len()).ok();
    let held = match size {
        // Renamed into place: the recorder finished the log.
        None => match fs::read(summary)
            .ok()
            .and_then(|b| serde_json::from_slice::<recorder::Summary>(&b).ok())
        {
            Some(sum) => Held::Finished {
                ticks: sum.ticks_written,
                dropped: sum.dropped,
            },
            // Killed between the rename and the summary: the log says it itself.
            None => match recorder::Digest::load(out) {
                Ok(log) => Held::Finished {
                    ticks: log.ticks_held(),
                    dropped: log.dropped(),
                },
                Err(e) => Held::None(format!("the log at {} cannot be read: {e}", out.display())),
            },
        },
        Some(0) => Held::None(format!(
            "the recorder wrote nothing, so there is no log: {}",
            untouched(out)
        )),
        Some(_) => {
            let why = format!(
                "the recorder {}",
                recorder_died.unwrap_or("ended without finishing the log")
            );
            // A file without a single tick is no log of this run: it would only replace
            // whatever was at `out` with the scenario and a note.
            match recover_if(part, out, &why, Some(s), Some(mode), |r| r.ticks > 0) {
                Ok((r, true)) => Held::Recovered(r),
                Ok((_, false)) => Held::None(format!(
                    "the recorder died before it wrote a tick, so there is no log: {}",
                    untouched(out)
                )),
                Err(e) => Held::None(format!(
                    "recovering the log failed: {e:#}; {}",
                    untouched(out)
                )),
            }
        }
    };
    let _ = fs::remove_file(part);
    held
}

/// Recover the (possibly truncated) log `input` into `output` (`recorder::recover`), which may
/// be `input` itself: written to a hidden file beside `output`, then renamed onto it, so that
/// `output` is the recovered log or what it was. It gets `mode`, else `input`'s mode.
pub fn recover_log(
    input: &Path,
    output: &Path,
    why: &str,
    scenario: Option<&Scenario>,
    mode: Option<u32>,
) -> Result<recorder::recover::Recovered> {
    recover_if(input, output, why, scenario, mode, |_| true).map(|(r, _)| r)
}

/// [`recover_log`], but `output` is replaced only if `accept` takes what was recovered;
/// returns it and whether it was put in place.
fn recover_if(
    input: &Path,
    output: &Path,
    why: &str,
    scenario: Option<&Scenario>,
    mode: Option<u32>,
    accept: impl FnOnce(&recorder::recover::Recovered) -> bool,
) -> Result<(recorder::recover::Recovered, bool)> {
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "log.mcap".into());
    let temp = output.with_file_name(format!(".{name}.{}.recovering", std::process::id()));
    let mode = match mode {
        Some(m) => m,
        None => fs::metadata(input)
            .map(|m| m.permissions().mode() & 0o777)
            .unwrap_or(logfile::PRIVATE),
    };
    let r = recorder::recover::recover(input, &temp, why, scenario).and_then(|r| {
        let take = accept(&r);
        if take {
            logfile::publish(&temp, output, mode)?;
        }
        Ok((r, take))
    });
    // Gone once published; otherwise nothing of it may stay.
    let _ = fs::remove_file(&temp);
    r.with_context(|| format!("recovering {} into {}", input.display(), output.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_are_octal_and_at_most_0777() {
        assert_eq!(parse_mode("600"), Ok(0o600));
        assert_eq!(parse_mode("0640"), Ok(0o640));
        assert_eq!(parse_mode("0o644"), Ok(0o644));
        for bad in ["", "8", "1777", "rw", "-600"] {
            assert!(parse_mode(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_gap_is_named_and_a_whole_log_is_none() {
        assert_eq!(
            gap(11132, 15000).as_deref(),
            Some("the log holds 11132 of 15000 ticks: 3868 missing")
        );
        assert_eq!(gap(15000, 15000), None);
    }
}
