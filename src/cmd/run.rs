//! `fleet run [SCENARIO]`: run a scenario as real processes, print its report and the log's path.

use std::path::PathBuf;

use crate::cmd::InputError;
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
    /// Change one key of the scenario before it is read: a dotted TOML path and a value,
    /// e.g. `--set control.gains.k_c=[3,3]`, `--set fading.0.sigma=0.1` (docs/campaigns.md).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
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
        set: settings(&a.set)?,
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
    let layout = crate::cmd::layout::path_for(&out);
    crate::cmd::layout::write(&scenario, &crate::laws::of(&scenario), &layout)?;
    let report = recorder::report::report(&out)?;
    let verdict = scenario
        .expect
        .has_criteria()
        .then(|| recorder::report::check(&report, &scenario.expect));
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        // stdout stays the report alone, for scripts; the verdict goes beside it.
        if let Some(v) = &verdict {
            eprint!("{}", verdict_text(v));
        }
    } else {
        print!("{}", recorder::report::table(&report));
        if let Some(v) = &verdict {
            print!("{}", verdict_text(v));
        }
        let rate = scenario.ticks() as f64 / finished.wall.as_secs_f64();
        println!(
            "log: {}  ({} ticks in {:.1} s wall, {:.0} ticks/s)",
            out.display(),
            scenario.ticks(),
            finished.wall.as_secs_f64(),
            rate
        );
        println!(
            "layout: {}  (Foxglove: open the log, then Layouts → Import from file)",
            layout.display()
        );
    }
    Ok(0)
}

/// `--set` arguments of `fleet run` and `fleet check`: one value each (several are `fleet
/// batch`'s).
pub fn settings(args: &[String]) -> anyhow::Result<Vec<crate::overrides::Setting>> {
    let specs = crate::overrides::parse_specs(args).map_err(InputError)?;
    specs
        .into_iter()
        .map(|mut s| {
            if s.values.len() != 1 {
                return Err(InputError(format!(
                    "--set {}: `fleet run` and `fleet check` take one value per key ({} given); `fleet batch` runs several",
                    s.key,
                    s.values.len()
                ))
                .into());
            }
            Ok(s.values.remove(0))
        })
        .collect()
}

/// The scenario's `[expect]` verdict after the table: `expect: pass`, or each failed criterion.
fn verdict_text(fails: &[String]) -> String {
    if fails.is_empty() {
        "expect: pass\n".to_string()
    } else {
        let mut s = format!("expect: FAIL ({} criteria)\n", fails.len());
        for f in fails {
            s.push_str(&format!("  {f}\n"));
        }
        s
    }
}
