//! `fleet batch SCENARIO --seeds N [--set KEY=V1,V2,…]… [--jobs J] --out DIR [--keep-logs]`: a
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
//! Exit status: 0 when every run completed (passed or failed its criteria: failing is an
//! outcome, reported in the files); 1 when a run could not complete (a process died, no log);
//! 2 bad input; 128 + signal when interrupted (the files hold the runs done so far).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};
use plant::Scenario;
use recorder::report::{Report, VehicleRole};

use crate::cmd::{ExitWith, InputError};
use crate::overrides::{self, Setting, Spec, shell_quote};
use crate::{launch, signals};

/// Arguments of `fleet batch`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A scenario file or a bundled scenario's name.
    pub scenario: String,
    /// Runs per combination: seeds `--first-seed` … `--first-seed` + N − 1 (the scenario's own
    /// seed is replaced).
    #[arg(long)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// A dotted TOML key and the values to try, e.g. `control.gains.k_c=[2,2],[3,3]`,
    /// `fading.0.sigma=0.05,0.1`, `duration_s=20`; repeat for a cartesian product.
    #[arg(long = "set", value_name = "KEY=V1,V2,…")]
    pub set: Vec<String>,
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
}

/// One run of the campaign, fully resolved.
struct Job {
    combo: usize,
    /// The combination's `--set` values, one per key.
    settings: Vec<Setting>,
    seed: u64,
    scenario: Scenario,
    log: PathBuf,
    command: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    Pass,
    Fail,
    Error,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "fail",
            Status::Error => "error",
        }
    }
}

/// A value of a CSV cell; only numbers are aggregated.
#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Num(f64),
    Text(String),
}

impl Cell {
    fn text(&self) -> String {
        match self {
            Cell::Num(x) => format!("{x}"),
            Cell::Text(s) => s.clone(),
        }
    }
}

struct Row {
    status: Status,
    reasons: Vec<String>,
    /// Drawn values, then the report's numbers, in a fixed order per shape of run.
    cells: Vec<(String, Cell)>,
    casualties: Vec<String>,
}

/// Every combination of the specs' values, the first key varying slowest.
fn product(specs: &[Spec]) -> Vec<Vec<Setting>> {
    let mut out: Vec<Vec<Setting>> = vec![Vec::new()];
    for spec in specs {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                spec.values.iter().map(move |v| {
                    let mut p = prefix.clone();
                    p.push(v.clone());
                    p
                })
            })
            .collect();
    }
    out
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
    let specs = overrides::parse_specs(&a.set).map_err(InputError)?;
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
    let mut jobs = Vec::new();
    let mut warnings: Vec<String> = Vec::new();
    for (ci, combo) in combos.iter().enumerate() {
        for seed in a.first_seed..=last_seed {
            let o = launch::Overrides {
                seed: Some(seed),
                set: combo.clone(),
                ..Default::default()
            };
            let (scenario, w) = launch::load(&a.scenario, &o)?;
            for w in w {
                if !warnings.contains(&w) {
                    warnings.push(w);
                }
            }
            let name = if combos.len() > 1 {
                format!("p{ci}-seed{seed}.mcap")
            } else {
                format!("seed{seed}.mcap")
            };
            let log = logs.join(name);
            let mut cmd = vec![
                "fleet".to_string(),
                "run".into(),
                a.scenario.clone(),
                "--seed".into(),
                seed.to_string(),
            ];
            for s in combo {
                cmd.push("--set".into());
                cmd.push(s.arg());
            }
            cmd.push("--out".into());
            cmd.push(log.to_string_lossy().to_string());
            let command = cmd.iter().map(|c| shell_quote(c)).collect::<Vec<_>>();
            jobs.push(Job {
                combo: ci,
                settings: combo.clone(),
                seed,
                scenario,
                log,
                command: command.join(" "),
            });
        }
    }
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
            let keep = a.keep_logs;
            scope.spawn(move || {
                loop {
                    if signals::received().is_some() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { return };
                    if let Some(row) = run_one(job, keep)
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

/// Run one job to its row; `None` when a signal interrupted it (it is no result).
fn run_one(job: &Job, keep_logs: bool) -> Option<Row> {
    let opts = launch::LaunchOptions {
        realtime: false,
        keep_run_dir: false,
        quiet: true,
    };
    let drawn = drawn_cells(&job.scenario);
    let error = |why: String| Row {
        status: Status::Error,
        reasons: vec![why],
        cells: drawn.clone(),
        casualties: Vec::new(),
    };
    let start = Instant::now();
    let finished = match launch::launch(&job.scenario, &job.log, &opts) {
        Ok(f) => f,
        Err(e) => return Some(error(format!("{e:#}"))),
    };
    if finished.signal.is_some() {
        return None;
    }
    if let Some(why) = &finished.failure {
        return Some(error(format!("run failed: {why}")));
    }
    let wall = start.elapsed().as_secs_f64();
    let report = match recorder::report::report(&job.log) {
        Ok(r) => r,
        Err(e) => return Some(error(format!("report: {e}"))),
    };
    if !keep_logs {
        let _ = std::fs::remove_file(&job.log);
    }
    let reasons = recorder::report::check(&report, &job.scenario.expect);
    let mut cells = drawn;
    cells.extend(report_cells(&report));
    cells.push(("wall_s".into(), Cell::Num(wall)));
    Some(Row {
        status: if reasons.is_empty() {
            Status::Pass
        } else {
            Status::Fail
        },
        reasons,
        cells,
        casualties: finished.casualties,
    })
}

/// What the `[[draws]]` resolved to: `draw<i>_vehicle`, `draw<i>_channel`, `draw<i>_start_s`,
/// `draw<i>_signal_<field>`, read from the first fault each draw sets.
fn drawn_cells(s: &Scenario) -> Vec<(String, Cell)> {
    let mut out = Vec::new();
    for (i, d) in s.draws.iter().enumerate() {
        let Some(f) = d.faults.first().and_then(|&k| s.faults.get(k)) else {
            continue;
        };
        if d.vehicle.is_some() {
            out.push((
                format!("draw{i}_vehicle"),
                Cell::Text(f.vehicle.to_string()),
            ));
        }
        if d.channel.is_some() {
            out.push((
                format!("draw{i}_channel"),
                Cell::Text(f.channel.name().into()),
            ));
        }
        if d.start_s.is_some() {
            out.push((format!("draw{i}_start_s"), Cell::Num(f.start_s)));
        }
        for ((name, r), (_, x)) in d.signal.fields().into_iter().zip(f.signal.terms()) {
            if r.is_some() {
                out.push((format!("draw{i}_signal_{name}"), Cell::Num(x)));
            }
        }
    }
    out
}

fn num(out: &mut Vec<(String, Cell)>, key: String, x: Option<f64>) {
    if let Some(x) = x.filter(|x| x.is_finite()) {
        out.push((key, Cell::Num(x)));
    } else {
        // The column exists in every row of this shape; an empty cell says "no value".
        out.push((key, Cell::Text(String::new())));
    }
}

/// The report, flattened: headline numbers first, then per vehicle, then per fault.
fn report_cells(r: &Report) -> Vec<(String, Cell)> {
    let mut out = Vec::new();
    let in_formation: Vec<_> = r
        .vehicles
        .iter()
        .filter(|v| v.role == VehicleRole::Follower && !v.excluded)
        .collect();
    let worst = |f: fn(&recorder::report::VehicleReport) -> Option<f64>| {
        in_formation.iter().filter_map(|v| f(v)).reduce(f64::max)
    };
    num(
        &mut out,
        "worst_rms_error_m".into(),
        worst(|v| v.rms_error_m),
    );
    num(
        &mut out,
        "worst_final_error_m".into(),
        worst(|v| v.final_error_m),
    );
    num(&mut out, "min_separation_m".into(), r.min_separation_m);
    let exclusions = r.vehicles.iter().filter(|v| v.excluded).count();
    out.push(("exclusions".into(), Cell::Num(exclusions as f64)));
    let delays = r
        .faults
        .iter()
        .filter_map(|f| f.detected_at_s.map(|t| t - f.onset_s))
        .reduce(f64::max);
    num(&mut out, "max_detection_delay_s".into(), delays);
    out.push((
        "dropped_messages".into(),
        Cell::Num(r.dropped_messages as f64),
    ));
    out.push(("ticks".into(), Cell::Num(r.ticks as f64)));
    for v in &r.vehicles {
        let p = format!("v{}_", v.id);
        num(&mut out, format!("{p}rms_error_m"), v.rms_error_m);
        num(&mut out, format!("{p}max_error_m"), v.max_error_m);
        num(&mut out, format!("{p}final_error_m"), v.final_error_m);
        out.push((
            format!("{p}excluded"),
            Cell::Num(f64::from(u8::from(v.excluded))),
        ));
        num(&mut out, format!("{p}excluded_at_s"), v.excluded_at_s);
    }
    for (k, f) in r.faults.iter().enumerate() {
        let p = format!("fault{k}_");
        out.push((format!("{p}vehicle"), Cell::Text(f.vehicle.clone())));
        out.push((format!("{p}channel"), Cell::Text(f.channel.clone())));
        out.push((format!("{p}kind"), Cell::Text(f.kind.clone())));
        num(&mut out, format!("{p}onset_s"), Some(f.onset_s));
        num(&mut out, format!("{p}detected_at_s"), f.detected_at_s);
        num(
            &mut out,
            format!("{p}detection_delay_s"),
            f.detected_at_s.map(|t| t - f.onset_s),
        );
        num(&mut out, format!("{p}recovered_at_s"), f.recovered_at_s);
        num(&mut out, format!("{p}peak_error_m"), f.peak_error_m);
    }
    out
}

/// One CSV field, RFC 4180: quoted when it holds a comma, a quote, a line break or edge
/// spaces, with quotes doubled.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv_line(fields: &[String]) -> String {
    let mut line = fields
        .iter()
        .map(|f| csv_field(f))
        .collect::<Vec<_>>()
        .join(",");
    line.push('\n');
    line
}

/// Write `text` to `path` through a temporary file, so a reader never sees half a file.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// The union of the rows' cell keys, in first-seen order (rows in job order).
fn columns<'a>(rows: impl Iterator<Item = &'a Row>) -> Vec<String> {
    let mut cols: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.cells {
            if !cols.contains(k) {
                cols.push(k.clone());
            }
        }
    }
    cols
}

fn write_summary(path: &Path, specs: &[Spec], jobs: &[Job], rows: &[Option<Row>]) -> Result<()> {
    let cols = columns(rows.iter().flatten());
    let mut header = vec!["seed".to_string()];
    header.extend(specs.iter().map(|s| s.key.clone()));
    header.extend(["status".into(), "reason".into()]);
    header.extend(cols.iter().cloned());
    header.extend(["casualties".into(), "command".into()]);
    let mut text = csv_line(&header);
    for (job, row) in jobs.iter().zip(rows) {
        let Some(row) = row else { continue };
        let mut f = vec![job.seed.to_string()];
        f.extend(job.settings.iter().map(|s| s.text.clone()));
        f.push(row.status.name().into());
        f.push(row.reasons.join("; "));
        let cells: BTreeMap<&str, &Cell> = row.cells.iter().map(|(k, c)| (k.as_str(), c)).collect();
        f.extend(
            cols.iter()
                .map(|c| cells.get(c.as_str()).map(|c| c.text()).unwrap_or_default()),
        );
        f.push(row.casualties.join("; "));
        f.push(job.command.clone());
        text.push_str(&csv_line(&f));
    }
    write_atomic(path, &text)
}

/// Per combination: counts, success rate, failed criteria, mean and p95 of every number.
struct Aggregate {
    settings: Vec<Setting>,
    runs: usize,
    pass: usize,
    fail: usize,
    error: usize,
    /// criterion → runs that failed it.
    failed: BTreeMap<String, usize>,
    /// metric → (n, mean, p95), in column order.
    metrics: Vec<(String, usize, f64, f64)>,
}

/// p95 by the nearest-rank method: the smallest value at or above 95 % of the sorted values.
fn p95(sorted: &[f64]) -> f64 {
    let rank = ((0.95 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn aggregate(combos: &[Vec<Setting>], jobs: &[Job], rows: &[Option<Row>]) -> Vec<Aggregate> {
    let cols = columns(rows.iter().flatten());
    combos
        .iter()
        .enumerate()
        .map(|(ci, settings)| {
            let mine: Vec<&Row> = jobs
                .iter()
                .zip(rows)
                .filter(|(j, _)| j.combo == ci)
                .filter_map(|(_, r)| r.as_ref())
                .collect();
            let count = |s: Status| mine.iter().filter(|r| r.status == s).count();
            let mut failed = BTreeMap::new();
            for r in &mine {
                let mut crit: Vec<String> = r
                    .reasons
                    .iter()
                    .map(|m| {
                        if r.status == Status::Error {
                            "error".to_string()
                        } else {
                            m.split(':').next().unwrap_or(m).to_string()
                        }
                    })
                    .collect();
                crit.dedup();
                for c in crit {
                    *failed.entry(c).or_insert(0) += 1;
                }
            }
            let metrics = cols
                .iter()
                .filter_map(|c| {
                    let mut xs: Vec<f64> = mine
                        .iter()
                        .filter_map(|r| r.cells.iter().find(|(k, _)| k == c))
                        .filter_map(|(_, v)| match v {
                            Cell::Num(x) if x.is_finite() => Some(*x),
                            _ => None,
                        })
                        .collect();
                    if xs.is_empty() {
                        return None;
                    }
                    xs.sort_by(f64::total_cmp);
                    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
                    Some((c.clone(), xs.len(), mean, p95(&xs)))
                })
                .collect();
            Aggregate {
                settings: settings.clone(),
                runs: mine.len(),
                pass: count(Status::Pass),
                fail: count(Status::Fail),
                error: count(Status::Error),
                failed,
                metrics,
            }
        })
        .collect()
}

fn rate(a: &Aggregate) -> f64 {
    if a.runs == 0 {
        0.0
    } else {
        a.pass as f64 / a.runs as f64
    }
}

fn write_aggregate(dir: &Path, specs: &[Spec], agg: &[Aggregate]) -> Result<()> {
    let mut metric_cols: Vec<String> = Vec::new();
    for a in agg {
        for (m, ..) in &a.metrics {
            if !metric_cols.contains(m) {
                metric_cols.push(m.clone());
            }
        }
    }
    let mut header: Vec<String> = specs.iter().map(|s| s.key.clone()).collect();
    header.extend(
        [
            "runs",
            "pass",
            "fail",
            "error",
            "success_rate",
            "failed_criteria",
        ]
        .map(String::from),
    );
    for m in &metric_cols {
        header.push(format!("{m}_mean"));
        header.push(format!("{m}_p95"));
    }
    let mut text = csv_line(&header);
    let mut json = Vec::new();
    for a in agg {
        let mut f: Vec<String> = a.settings.iter().map(|s| s.text.clone()).collect();
        f.extend([
            a.runs.to_string(),
            a.pass.to_string(),
            a.fail.to_string(),
            a.error.to_string(),
            format!("{}", rate(a)),
            a.failed
                .iter()
                .map(|(k, n)| format!("{k}={n}"))
                .collect::<Vec<_>>()
                .join("; "),
        ]);
        for m in &metric_cols {
            match a.metrics.iter().find(|(k, ..)| k == m) {
                Some((_, _, mean, p)) => f.extend([format!("{mean}"), format!("{p}")]),
                None => f.extend([String::new(), String::new()]),
            }
        }
        text.push_str(&csv_line(&f));
        let metrics: serde_json::Map<String, serde_json::Value> = a
            .metrics
            .iter()
            .map(|(k, n, mean, p)| {
                (
                    k.clone(),
                    serde_json::json!({ "n": n, "mean": mean, "p95": p }),
                )
            })
            .collect();
        let settings: serde_json::Map<String, serde_json::Value> = a
            .settings
            .iter()
            .map(|s| (s.key.clone(), serde_json::Value::String(s.text.clone())))
            .collect();
        json.push(serde_json::json!({
            "set": settings,
            "runs": a.runs,
            "pass": a.pass,
            "fail": a.fail,
            "error": a.error,
            "success_rate": rate(a),
            "failed_criteria": a.failed,
            "metrics": metrics,
        }));
    }
    write_atomic(&dir.join("aggregate.csv"), &text)?;
    write_atomic(
        &dir.join("aggregate.json"),
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )
}

/// The printed aggregate: one line per combination with the headline numbers.
fn aggregate_table(specs: &[Spec], agg: &[Aggregate]) -> String {
    let mut out = String::new();
    let label = |a: &Aggregate| {
        if a.settings.is_empty() {
            "(as written)".to_string()
        } else {
            a.settings
                .iter()
                .map(Setting::arg)
                .collect::<Vec<_>>()
                .join(" ")
        }
    };
    let w = agg
        .iter()
        .map(|a| label(a).len())
        .max()
        .unwrap_or(0)
        .max(12);
    let _ = writeln!(
        out,
        "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>8}  {:>17}  {:>17}  {:>17}",
        if specs.is_empty() { "scenario" } else { "set" },
        "runs",
        "pass",
        "fail",
        "error",
        "success",
        "worst RMS [mm]",
        "min sep. [m]",
        "detection [s]"
    );
    let _ = writeln!(
        out,
        "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>8}  {:>17}  {:>17}  {:>17}",
        "", "", "", "", "", "", "mean / p95", "mean / p95", "mean / p95"
    );
    for a in agg {
        let m = |key: &str, scale: f64, digits: usize| {
            a.metrics.iter().find(|(k, ..)| k == key).map_or_else(
                || "—".to_string(),
                |(_, _, mean, p)| format!("{:.digits$} / {:.digits$}", mean * scale, p * scale),
            )
        };
        let _ = writeln!(
            out,
            "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>7.1}%  {:>17}  {:>17}  {:>17}",
            label(a),
            a.runs,
            a.pass,
            a.fail,
            a.error,
            100.0 * rate(a),
            m("worst_rms_error_m", 1e3, 2),
            m("min_separation_m", 1.0, 3),
            m("max_detection_delay_s", 1.0, 3)
        );
        if !a.failed.is_empty() {
            let _ = writeln!(
                out,
                "{:<w$}  failed: {}",
                "",
                a.failed
                    .iter()
                    .map(|(k, n)| format!("{k} ×{n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_as_rfc_4180_says() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
        assert_eq!(csv_field(""), "");
    }

    #[test]
    fn p95_is_the_nearest_rank() {
        let xs: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(p95(&xs), 95.0);
        assert_eq!(p95(&[3.0]), 3.0);
        assert_eq!(p95(&[1.0, 2.0]), 2.0);
    }

    #[test]
    fn the_product_varies_the_first_key_slowest() {
        let specs = overrides::parse_specs(&["a=1,2".into(), "b=x,y,z".into()]).unwrap();
        let p = product(&specs);
        assert_eq!(p.len(), 6);
        let texts: Vec<String> = p
            .iter()
            .map(|c| {
                c.iter()
                    .map(|s| s.text.clone())
                    .collect::<Vec<_>>()
                    .join("")
            })
            .collect();
        assert_eq!(texts, ["1x", "1y", "1z", "2x", "2y", "2z"]);
        assert_eq!(product(&[]), vec![Vec::<Setting>::new()]);
    }
}
