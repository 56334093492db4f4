//! `fleet recover IN.mcap [--out OUT.mcap]`: make the log of a run whose recorder died readable.
//!
//! A recorder killed mid-run leaves a file without summary or footer, which the official readers
//! refuse. This keeps every complete chunk of it and writes a finished, indexed MCAP with an
//! `/events` note saying it was recovered (`recorder::recover`). `fleet run` does the same by
//! itself when its recorder dies; this is for files from elsewhere, or kept from before.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Arguments of `fleet recover`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The damaged (or any) MCAP log.
    pub log: PathBuf,
    /// Where to write the recovered log (default: IN-recovered.mcap beside it). May be IN itself.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `IN-recovered.mcap` beside `IN`.
fn default_out(input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "log".into());
    input.with_file_name(format!("{stem}-recovered.mcap"))
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    crate::cmd::check_log(&a.log)?;
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.log));
    let r = crate::outlog::recover_log(&a.log, &out, "a crash (fleet recover)", None, None)
        .with_context(|| format!("recovering {}", a.log.display()))?;
    println!(
        "{}: {} messages{} recovered into {}",
        a.log.display(),
        r.messages,
        r.last_log_time
            .map(|ns| format!(" up to t = {:.3} s", ns as f64 * 1e-9))
            .unwrap_or_default(),
        out.display()
    );
    if let Some(why) = &r.stopped {
        println!("  reading stopped at a damaged or missing part: {why}");
    }
    Ok(0)
}
