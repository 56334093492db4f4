//! `fleet layout LOG.mcap [--out F.json]`: a Foxglove layout made for one run.
//!
//! The layout fits the run's team size and law (`recorder::layout` says what it shows); it is
//! built from the scenario and the laws the log holds (its `scenario` and `laws` metadata), so
//! it fits any fleet log. A log written before the recorder stored its laws gets a layout
//! without the law's internals, and a note says so. `fleet run` writes the same file beside
//! every log.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Arguments of `fleet layout`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A fleet MCAP log.
    pub log: PathBuf,
    /// Where to write the layout (default: LOG with `.layout.json` for `.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `runs/NAME-seedN.layout.json` for `runs/NAME-seedN.mcap`: where a log's layout goes.
pub fn path_for(log: &Path) -> PathBuf {
    log.with_extension("layout.json")
}

/// Write the layout of a run of `scenario` whose agents ran `laws` to `out`.
pub fn write(
    scenario: &plant::scenario::Scenario,
    laws: &recorder::laws::Laws,
    out: &Path,
) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(&recorder::layout::layout(scenario, laws))?;
    std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    crate::cmd::check_log(&a.log)?;
    let input = |e: recorder::Error| crate::cmd::InputError(e.to_string());
    let scenario = recorder::report::scenario_of(&a.log).map_err(input)?;
    let laws = recorder::report::laws_of(&a.log).map_err(input)?;
    if laws.is_none() {
        eprintln!(
            "fleet: note: {} holds no `laws` metadata (written before the recorder stored them): the layout has no plots of the law's internals",
            a.log.display()
        );
    }
    let out = a.out.clone().unwrap_or_else(|| path_for(&a.log));
    write(&scenario, &laws.unwrap_or_default(), &out)?;
    println!(
        "{}: layout for {} ({} followers, law {}) written to {}",
        a.log.display(),
        scenario.name,
        scenario.n_followers(),
        scenario.control.law,
        out.display()
    );
    Ok(0)
}
