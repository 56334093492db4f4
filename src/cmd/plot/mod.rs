//! `fleet plot LOG.mcap [--out DIR]`: a run's figures, as a thesis or a paper shows them, each as
//! PNG and SVG, from the log alone (`recorder::report::Log`, its `scenario` and `laws` metadata).
//!
//! | file | what | from |
//! | --- | --- | --- |
//! | `paths` | the cars' paths in the plane (equal axis scales), their slots, the leader's path, where each fault began and each car was excluded | `/plant/vehicles/<id>/state`, `/agents/<id>/reference`, the report's faults and exclusions |
//! | `error` | position error against time per follower, `settle_s` marked; below, the window [`settle_s`, end] the report's RMS and max cover | [`recorder::report::Log::errors`], as the report computes it |
//! | `error.csv` | the error figure's data, every sample, full precision | the same |
//! | `faults` | each faulted car's fault estimate beside the injected fault, per input | `/agents/<id>/diagnostics` `fault_estimate`; the scenario's faults applied to the commanded τ (as `/plot` does) |
//! | `delta` | δ per faded link, with its mean δ* | `/channel/links/<from>_<to>` |
//! | `inputs` | the commanded inputs τ_N (drive, steering) against the actuator limits ±τ_max | the state's `tau_cmd`, the scenario's `vehicle.tau_max` |
//! | `internals` | the followers' law's internals, one panel per plot its layout shows (DFTFC health and r, FTCC s, AFTCC s and σ, …) | `/agents/<id>/diagnostics`, the log's `laws` metadata |
//!
//! A figure that has nothing to show (`faults` without a fault, `delta` without a faded link,
//! `internals` for a law without internals or a log without `laws` metadata) is skipped, and the
//! command says so. Bad input — no such file, a directory, not an MCAP, not a fleet log, a log
//! without the per-tick topics — is exit status 2.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use recorder::Report;
use recorder::laws::Laws;
use recorder::report::Log;

use crate::cmd::InputError;

mod error;
mod faults;
mod geometry;
mod inputs;
mod internals;
mod links;
pub(crate) mod panel;
mod paths;
pub(crate) mod style;

/// Arguments of `fleet plot`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A fleet MCAP log.
    pub log: PathBuf,
    /// Where to write the figures (default: beside LOG, `NAME-figures/` for `NAME.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `runs/NAME-figures/` for `runs/NAME.mcap`.
pub fn dir_for(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map_or_else(|| "log".into(), |s| s.to_string_lossy().into_owned());
    log.with_file_name(format!("{stem}-figures"))
}

/// What every figure reads: the log, its report, its laws, and the time the run covers.
pub(crate) struct Run {
    pub log: Log,
    pub report: Report,
    pub laws: Option<Laws>,
    /// The first and last state sample, s.
    pub t: std::ops::Range<f64>,
}

impl Run {
    /// The simulated followers with a state topic, by id.
    pub fn followers(&self) -> Vec<String> {
        self.report
            .vehicles
            .iter()
            .filter(|v| v.role == recorder::report::VehicleRole::Follower)
            .map(|v| v.id.clone())
            .filter(|id| self.log.states.contains_key(id))
            .collect()
    }

    /// The simulated cars with a state topic, leader first, then by id.
    pub fn cars(&self) -> Vec<String> {
        self.log
            .cars()
            .into_iter()
            .filter(|c| self.log.states.contains_key(c))
            .collect()
    }

    /// The colour of `vehicle` in every figure: by its place among the run's cars.
    pub fn color(&self, vehicle: &str) -> plotters::style::RGBColor {
        let cars = self.log.cars();
        style::color(cars.iter().position(|c| c == vehicle).unwrap_or(cars.len()))
    }

    /// When `vehicle` was excluded (the report's definition), s.
    pub fn excluded_at(&self, vehicle: &str) -> Option<f64> {
        self.report
            .vehicles
            .iter()
            .find(|v| v.id == vehicle)
            .and_then(|v| v.excluded_at_s)
    }
}

/// Load the log at `path` for plotting; every reason it cannot be is an [`InputError`].
fn load(path: &Path) -> Result<Run> {
    if !path.exists() {
        return Err(InputError(format!("{}: no such file", path.display())).into());
    }
    if path.is_dir() {
        return Err(InputError(format!(
            "{}: a directory, not a log (fleet plot LOG.mcap)",
            path.display()
        ))
        .into());
    }
    let input = |e: recorder::Error| InputError(e.to_string());
    let log = Log::load(path).map_err(input)?;
    let laws = recorder::report::laws_of(path).map_err(input)?;
    let missing: Vec<&str> = [
        ("/plant/vehicles/<id>/state", log.states.is_empty()),
        ("/agents/<id>/reference", log.references.is_empty()),
        ("/agents/<id>/diagnostics", log.diagnostics.is_empty()),
    ]
    .into_iter()
    .filter_map(|(topic, none)| none.then_some(topic))
    .collect();
    if !missing.is_empty() {
        return Err(InputError(format!(
            "{}: no messages on {}: nothing to plot",
            path.display(),
            missing.join(", ")
        ))
        .into());
    }
    let (t0, t1) = log
        .states
        .values()
        .flat_map(|rows| [rows.first(), rows.last()])
        .flatten()
        .map(|r| r.data.t)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    // A whole run's last tick is one period short of its duration: the axes end on the
    // duration, so that its tick is labelled.
    let (d, period) = (log.run.duration_s, log.run.control_period_s);
    let t1 = if t1 < d && t1 >= d - 2.0 * period {
        d
    } else {
        t1
    };
    let t = if t1 > t0 { t0..t1 } else { t0..t0 + 1.0 };
    let report = Report::from_log(&log);
    Ok(Run {
        log,
        report,
        laws,
        t,
    })
}

/// How a figure family writes its files into a directory.
type Writer = fn(&Run, &Path) -> Result<Outcome>;

/// What one figure family wrote, or why it wrote nothing.
pub(crate) enum Outcome {
    Written(Vec<PathBuf>),
    Skipped(String),
}

pub fn execute(a: Args) -> Result<i32> {
    let run = load(&a.log)?;
    let out = a.out.clone().unwrap_or_else(|| dir_for(&a.log));
    if out.exists() && !out.is_dir() {
        return Err(InputError(format!("--out {}: a file, not a directory", out.display())).into());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let families: [(&str, Writer); 6] = [
        ("paths", paths::write),
        ("error", error::write),
        ("faults", faults::write),
        ("delta", links::write),
        ("inputs", inputs::write),
        ("internals", internals::write),
    ];
    println!(
        "{}: figures of {} (seed {}, {:.1} s) in {}",
        a.log.display(),
        run.log.run.scenario,
        run.log.run.seed,
        run.t.end,
        out.display()
    );
    let mut n = 0;
    for (name, write) in families {
        match write(&run, &out).with_context(|| format!("figure `{name}`"))? {
            Outcome::Written(files) => {
                for f in files {
                    println!("  {}", f.display());
                    n += 1;
                }
            }
            Outcome::Skipped(why) => println!("  ({name}: {why}, skipped)"),
        }
    }
    println!("{n} files written");
    Ok(0)
}
