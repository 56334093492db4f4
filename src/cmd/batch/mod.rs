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
//! per-combination files and table, `figure` the campaign figure (`campaign.png`, `.svg`);
//! `manifest` writes what the directory holds of which
//! campaign. `--shard K/N` runs one part of the campaign (`shard`), into `DIR/shard-K-of-N/`,
//! and `fleet batch merge` puts the parts back together (`merge`).
//!
//! Exit status: 0 when every run completed (passed or failed its criteria: failing is an
//! outcome, reported in the files); 1 when a run could not complete (a process died, no log);
//! 2 bad input; 128 + signal when interrupted (the files hold the runs done so far).

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};

mod aggregate;
mod figure;
mod manifest;
mod merge;
mod plan;
mod runner;
mod shard;
mod summary;

use aggregate::{aggregate, aggregate_table, write_aggregate};
use manifest::{Campaign, Entry, Manifest};
use plan::{Job, product};
use runner::{Row, Status, run_one};
use summary::write_summary;

use crate::overrides::{Setting, Spec};

use crate::cmd::scenario_args::ScenarioArgs;
use crate::cmd::{ExitWith, InputError};
use crate::signals;

/// Arguments of `fleet batch`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub merge: Option<Sub>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Runs per combination: seeds `--first-seed` … `--first-seed` + N − 1 (the scenario's own
    /// seed is replaced).
    #[arg(long, required = true)]
    pub seeds: Option<u64>,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Runs at once. Each run is already N + 4 processes: on 2 cores more than 1–2 only slows
    /// every run down.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// The campaign's directory: summary.csv, aggregate.csv, aggregate.json, campaign.png and
    /// .svg, manifest.json, rows.json, logs/ (with --shard, under DIR/shard-K-of-N/).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Run only the K-th (from 0) of N disjoint parts of the campaign's runs, for a cluster's
    /// job array; `auto` takes K and N from Slurm (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT)
    /// or a Kubernetes Indexed Job (JOB_COMPLETION_INDEX, with N as `auto/N`). Merge the parts
    /// with `fleet batch merge`.
    #[arg(long, value_name = "K/N|auto|auto/N", value_parser = shard::parse)]
    pub shard: Option<shard::ShardArg>,
    /// Load and check everything, print the runs this invocation would make (with --shard:
    /// this shard's) and their `fleet run` commands, and run none of them.
    #[arg(long)]
    pub dry_run: bool,
    /// Keep every run's MCAP log under DIR/logs (by default a log is deleted once its report is
    /// computed; the logs of runs that could not complete are always kept).
    #[arg(long)]
    pub keep_logs: bool,
    /// Permission bits of the logs, octal (default 600: the owner's alone).
    #[arg(long, value_name = "OCTAL", value_parser = crate::outlog::parse_mode)]
    pub log_mode: Option<u32>,
}

/// `fleet batch merge`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Merge the shards of one campaign (`--shard`) into the files the unsharded campaign
    /// would have written; refuses (exit 2) shards that are missing, doubled, incomplete or
    /// of another campaign.
    Merge(merge::Args),
}

/// Write a campaign directory's files: summary.csv, aggregate.csv/json, manifest.json and
/// rows.json, from its entries in campaign order.
fn write_files(
    dir: &std::path::Path,
    specs: &[Spec],
    combos: &[Vec<Setting>],
    manifest: &Manifest,
    entries: &[Entry],
) -> Result<()> {
    let runs: Vec<_> = entries.iter().map(|e| e.run.clone()).collect();
    let rows: Vec<_> = entries.iter().map(|e| Some(e.row.clone())).collect();
    write_summary(&dir.join("summary.csv"), specs, combos, &runs, &rows)?;
    write_aggregate(dir, specs, &aggregate(combos, &runs, &rows))?;
    manifest::write(dir, manifest, entries)
}

pub fn execute(a: Args) -> Result<i32> {
    if let Some(Sub::Merge(m)) = a.merge {
        return merge::execute(m);
    }
    let (Some(seeds), Some(out)) = (a.seeds, a.out.clone()) else {
        return Err(InputError("batch: --seeds and --out are required".into()).into());
    };
    if seeds == 0 {
        return Err(InputError("--seeds: at least one seed".into()).into());
    }
    if a.jobs == 0 {
        return Err(InputError("--jobs: at least one".into()).into());
    }
    let last_seed = a
        .first_seed
        .checked_add(seeds - 1)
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
    let shard = a
        .shard
        .map(|arg| shard::resolve(arg, |v| std::env::var(v).ok()).map_err(InputError))
        .transpose()?;
    let out = match &shard {
        Some((s, from)) => {
            eprintln!("fleet: shard {s} ({from})");
            out.join(s.dir_name())
        }
        None => out,
    };
    let shard = shard.map(|(s, _)| s);
    let logs = out.join("logs");

    // Everything is loaded before anything runs: a bad key or value is one error, at once.
    let (jobs, warnings) = plan::jobs(a.scenario.name(), a.first_seed..=last_seed, &combos, &logs)?;
    let campaign = Campaign::new(
        a.scenario.name(),
        &crate::bundled::resolve(a.scenario.name())?.text,
        &specs,
        a.first_seed,
        seeds,
    );
    let campaign_runs = jobs.len();
    let jobs: Vec<Job> = jobs
        .into_iter()
        .filter(|j| shard.is_none_or(|s| s.holds(j.run.index)))
        .collect();
    if jobs.is_empty() {
        return Err(InputError(format!(
            "--shard {}: the campaign has only {campaign_runs} runs, none of them this shard's",
            shard.map(|s| s.to_string()).unwrap_or_default()
        ))
        .into());
    }
    for w in &warnings {
        eprintln!("fleet: warning: {w}");
    }
    if a.dry_run {
        println!(
            "{}: {} of the campaign's {campaign_runs} runs{}, into {}",
            a.scenario.name(),
            jobs.len(),
            shard.map(|s| format!(" (shard {s})")).unwrap_or_default(),
            out.display()
        );
        for j in &jobs {
            println!("  run {}: {}", j.run.index, j.run.command);
        }
        return Ok(0);
    }
    let expect = &jobs[0].scenario.expect;
    if !expect.has_criteria() {
        eprintln!(
            "fleet: warning: {} states no [expect] criteria: every run that completes counts as a pass",
            jobs[0].scenario.name
        );
    }
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    // Until this run is done, the directory says it holds none of its runs: a re-run shard
    // that is preempted again never leaves an earlier run's rows standing as if complete.
    let mut manifest = Manifest {
        campaign,
        shard,
        campaign_runs,
        runs: jobs.iter().map(|j| j.run.index).collect(),
        done: 0,
    };
    manifest::write(&out, &manifest, &[])?;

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
    let runs: Vec<plan::Run> = jobs.iter().map(|j| j.run.clone()).collect();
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
            if let Err(e) = write_summary(&out.join("summary.csv"), &specs, &combos, &runs, &rows) {
                write_error.get_or_insert(e);
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    let entries: Vec<Entry> = runs
        .iter()
        .zip(&rows)
        .filter_map(|(run, row)| {
            Some(Entry {
                run: run.clone(),
                row: row.clone()?,
            })
        })
        .collect();
    manifest.done = entries.len();
    write_files(&out, &specs, &combos, &manifest, &entries)?;
    let figures = figure::write(&out, &specs, &combos, &runs, &rows)?;
    let agg = aggregate(&combos, &runs, &rows);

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
    if let Some(s) = shard {
        println!(
            "shard {s}: {total} of the campaign's {campaign_runs} runs; merge the shards with \
             `fleet batch merge`"
        );
    }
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
                j.run.command,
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
        "files: {}, {}, {}, {}",
        out.join("summary.csv").display(),
        out.join("aggregate.csv").display(),
        out.join("aggregate.json").display(),
        figures
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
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
