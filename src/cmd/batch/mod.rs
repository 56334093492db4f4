//! `fleet batch [SCENARIO] --seeds N [--set KEY=V1,V2,…]… [--jobs J] --out DIR [--keep-logs]`: a
//! campaign — the scenario over seeds × every combination of the `--set` values, each run a real
//! fleet of processes, judged by the scenario's own `[expect]`, summarised per run and per
//! combination (docs/campaigns.md).
//!
//! Why a campaign and not a loop of `fleet run`s: one run says what one seed did; whether a
//! controller *works* is a success rate, and the failures are the interesting part, so every run
//! leaves a row with its verdict, the criteria it failed, its numbers and the exact `fleet run`
//! command that reproduces it (the runs are deterministic: the same seed and settings give the
//! same log, message for message).
//!
//! Every job is loaded (TOML, `--set`, draws, validation) before the first one starts, so a bad
//! key ends the campaign at once (exit 2) rather than in 100 error rows. Runs go through the
//! same [`launch::launch`] as `fleet run`, each with its own iceoryx2 prefix, `--jobs` of them
//! at once on worker threads; a fleet already uses several processes, so on 2 cores more than
//! one or two jobs only slows each run down. `DIR/summary.csv` is rewritten after every run, so
//! an interrupted campaign keeps the rows it finished.
//!
//! This module parses the arguments and runs the jobs on worker threads; `plan` builds the jobs,
//! `runner` runs one to its row, `summary` writes `summary.csv` and `aggregate` the
//! per-combination files and table.
//!
//! Exit status: 0 when every run completed (passed or failed its criteria: failing is an
//! outcome, reported in the files); 1 when a run could not complete (a process died, no log);
//! 2 bad input; 128 + signal when interrupted (the files hold the runs done so far).

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};

mod aggregate;
mod plan;
mod runner;
mod summary;

use aggregate::{aggregate, aggregate_table, write_aggregate};
use plan::{Job, product};
use runner::{Row, Status, run_one};
use summary::write_summary;

use crate::cmd::scenario_args::ScenarioArgs;
use crate::cmd::{ExitWith, InputError};
use crate::signals;

/// Arguments of `fleet batch`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Runs per combination: seeds `--first-seed` … `--first-seed` + N − 1 (the scenario's own
    /// seed is replaced).
    #[arg(long)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Runs at once. Each run is already N + 4 processes: on 2 cores more than 1–2 only slows
    /// every run down.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// The campaign's directory: summary.csv, aggregate.csv, aggregate.json, logs/.
    #[arg(long)]
    pub out: PathBuf,
    /// Keep every run's MCAP log under DIR/logs (by default a log is deleted once its report is
    /// computed; the logs of runs that could not complete are always kept).
    #[arg(long)]
    pub keep_logs: bool,
    /// Permission bits of the logs, octal (default 600: the owner's alone).
    #[arg(long, value_name = "OCTAL", value_parser = crate::outlog::parse_mode)]
    pub log_mode: Option<u32>,
}

pub fn execute(a: Args) -> Result<i32> {
    if a.seeds == 0 {
        return Err(InputError("--seeds: at least one seed".into()).into());
    }
    if a.jobs == 0 {
        return Err(InputError("--jobs: at least one".into()).into());
    }
    let last_seed = a
        .first_seed
        .checked_add(a.seeds - 1)
        .ok_or_else(|| InputError("--first-seed + --seeds overflows".into()))?;
    let specs = a.scenario.specs()?;
    if let Some(s) = specs.iter().find(|s| s.key == "seed") {
        return Err(InputError(format!(
            "--set {}: the seeds of a campaign are --seeds and --first-seed",
            s.key
        ))
        .into());
    }
    let combos = product(&specs);
    let logs = a.out.join("logs");

    // Everything is loaded before anything runs: a bad key or value is one error, at once.
    let (jobs, warnings) = plan::jobs(a.scenario.name(), a.first_seed..=last_seed, &combos, &logs)?;
    for w in &warnings {
        eprintln!("fleet: warning: {w}");
    }
    let expect = &jobs[0].scenario.expect;
    if !expect.has_criteria() {
        eprintln!(
            "fleet: warning: {} states no [expect] criteria: every run that completes counts as a pass",
            jobs[0].scenario.name
        );
    }
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;

    signals::install();
    let total = jobs.len();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} runs, {msg}, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("0 pass");
    let mut rows: Vec<Option<Row>> = (0..total).map(|_| None).collect();
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Row)>();
    let started = Instant::now();
    let mut write_error: Option<anyhow::Error> = None;
    std::thread::scope(|scope| {
        for _ in 0..a.jobs.min(total) {
            let (tx, jobs, next) = (tx.clone(), &jobs, &next);
            let (keep, mode) = (a.keep_logs, a.log_mode);
            scope.spawn(move || {
                loop {
                    if signals::received().is_some() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { return };
                    if let Some(row) = run_one(job, keep, mode)
                        && tx.send((i, row)).is_err()
                    {
                        return;
                    }
                }
            });
        }
        drop(tx);
        let mut passes = 0;
        for (i, row) in rx {
            passes += (row.status == Status::Pass) as usize;
            rows[i] = Some(row);
            bar.inc(1);
            bar.set_message(format!("{passes} pass"));
            if let Err(e) = write_summary(&a.out.join("summary.csv"), &specs, &jobs, &rows) {
                write_error.get_or_insert(e);
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    write_summary(&a.out.join("summary.csv"), &specs, &jobs, &rows)?;
    let agg = aggregate(&combos, &jobs, &rows);
    write_aggregate(&a.out, &specs, &agg)?;

    let done = rows.iter().filter(|r| r.is_some()).count();
    println!(
        "{}: {} runs ({} combination{} × seeds {}…{}) in {:.0} s, --jobs {}",
        jobs[0].scenario.name,
        done,
        combos.len(),
        if combos.len() == 1 { "" } else { "s" },
        a.first_seed,
        last_seed,
        started.elapsed().as_secs_f64(),
        a.jobs
    );
    print!("{}", aggregate_table(&specs, &agg));
    let failed: Vec<(&Job, &Row)> = jobs
        .iter()
        .zip(&rows)
        .filter_map(|(j, r)| r.as_ref().map(|r| (j, r)))
        .filter(|(_, r)| r.status != Status::Pass)
        .collect();
    if !failed.is_empty() {
        println!("re-run a failed run by hand ({} of them):", failed.len());
        for (j, r) in failed.iter().take(10) {
            println!(
                "  {}  # {}: {}",
                j.command,
                r.status.name(),
                r.reasons.join("; ")
            );
        }
        if failed.len() > 10 {
            println!(
                "  … {} more in summary.csv (column `command`)",
                failed.len() - 10
            );
        }
    }
    println!(
        "files: {}, {}, {}",
        a.out.join("summary.csv").display(),
        a.out.join("aggregate.csv").display(),
        a.out.join("aggregate.json").display()
    );
    if let Some(sig) = signals::received() {
        return Err(ExitWith(
            128 + sig,
            format!(
                "interrupted by signal {sig} after {done} of {total} runs; the files hold those"
            ),
        )
        .into());
    }
    let errors = rows
        .iter()
        .flatten()
        .filter(|r| r.status == Status::Error)
        .count();
    Ok(if errors > 0 {
        crate::cmd::EXIT_FAILED
    } else {
        0
    })
}

#[cfg(test)]
mod tests;
