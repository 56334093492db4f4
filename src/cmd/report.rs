//! `fleet report FILE.mcap [--json]`: the run's numbers, from the log alone.

use std::path::PathBuf;

use anyhow::Context;

/// Arguments of `fleet report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MCAP log of a run.
    pub log: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    crate::cmd::check_log(&a.log)?;
    let report =
        recorder::report::report(&a.log).with_context(|| format!("reading {}", a.log.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", recorder::report::table(&report));
    }
    Ok(0)
}
