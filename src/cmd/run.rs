//! `fleet run [SCENARIO]`: run a scenario as real processes, print its report and the log's path.

use std::path::PathBuf;

use crate::{bundled, launch};

/// Arguments of `fleet run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A scenario file or a bundled scenario's name (default: the chapter 3 formation).
    pub scenario: Option<String>,
    /// Where to write the MCAP log (default: runs/<scenario>-seed<seed>.mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the scenario's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Pace the fleet at wall-clock speed.
    #[arg(long)]
    pub realtime: bool,
    /// Run the chapter's nominal law: fault tolerance and fading compensation off.
    #[arg(long)]
    pub baseline: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Keep the run directory (each process's stderr) in the temp dir.
    #[arg(long, hide = true)]
    pub keep_run_dir: bool,
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let name = a
        .scenario
        .clone()
        .unwrap_or_else(|| bundled::DEFAULT.to_string());
    let o = launch::Overrides {
        seed: a.seed,
        duration_s: a.duration,
        baseline: a.baseline,
    };
    let (scenario, warnings) = launch::load(&name, &o)?;
    for w in &warnings {
        eprintln!("fleet: warning: {w}");
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let suffix = if scenario.control.baseline {
            "-baseline"
        } else {
            ""
        };
        PathBuf::from(format!(
            "runs/{}{}-seed{}.mcap",
            scenario.name, suffix, scenario.seed
        ))
    });
    let opts = launch::LaunchOptions {
        realtime: a.realtime,
        keep_run_dir: a.keep_run_dir,
        quiet: false,
    };
    let finished = launch::launch(&scenario, &out, &opts)?;
    launch::outcome(&finished)?;
    for c in &finished.casualties {
        eprintln!("fleet: note: {c}; the log names it on /events");
    }
    let report = recorder::report::report(&out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", recorder::report::table(&report));
        let rate = scenario.ticks() as f64 / finished.wall.as_secs_f64();
        println!(
            "log: {}  ({} ticks in {:.1} s wall, {:.0} ticks/s)",
            out.display(),
            scenario.ticks(),
            finished.wall.as_secs_f64(),
            rate
        );
    }
    Ok(0)
}
