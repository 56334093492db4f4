//! `fleet stress`: the kill campaign. Runs a scenario many times as real fleets, and in each run
//! sends one randomly chosen signal (SIGTERM, SIGINT, SIGKILL, or SIGSTOP for a while then
//! SIGCONT) to one randomly chosen process of the run (the recorder, the plant, the channel, the
//! leader's agent, a follower's agent, or the launcher itself) at a random moment. It judges what
//! a user must be able to rely on whatever happens, not which outcome each case should have:
//!
//! - **no hang**: the launcher ends within `--timeout` of the signal;
//! - **no silent loss**: a run that exits 0 holds every tick of every car, as many state messages
//!   as the undisturbed reference run (run first, with the same scenario and duration);
//! - **no silent failure**: a run that exits non-zero says why (a `fleet: error:` line);
//! - **no wrong log**: a log left at `--out` by a failed run is a finished MCAP the report reads;
//! - **nothing left**: within 5 s of the launcher's end (or death), no process of the run is
//!   alive and nothing of its prefix is left in /dev/shm, iceoryx2's root or the temp dir.
//!
//! The campaign is a pure function of `--seed` (which process, which signal, when, how long), so
//! a violation is reproduced by its run number. Exit status 1 when any run broke a rule.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use rand::RngExt;

use crate::cmd::{EXIT_FAILED, InputError, procs};
use crate::launch;

/// Arguments of `fleet stress`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario (a bundled name or a file).
    #[arg(default_value = "ch3-formation")]
    pub scenario: String,
    /// Disturbed runs (the reference run comes on top).
    #[arg(long, default_value_t = 50)]
    pub runs: usize,
    /// Seed of the campaign: which process, which signal, when and for how long.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulated seconds of each run (long enough that the run is still going at `--delay-max`).
    #[arg(long, default_value_t = 15.0)]
    pub duration: f64,
    /// The processes to pick from.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "recorder,plant,channel,leader,follower,launcher"
    )]
    pub targets: Vec<Target>,
    /// The signals to pick from (`stop`: SIGSTOP, a pause, SIGCONT).
    #[arg(long, value_delimiter = ',', default_value = "term,int,kill,stop")]
    pub signals: Vec<Sig>,
    /// Latest moment of the signal after the run's processes are up, wall s.
    #[arg(long, default_value_t = 0.5)]
    pub delay_max: f64,
    /// Shortest pause of a SIGSTOP, wall s.
    #[arg(long, default_value_t = 0.2)]
    pub pause_min: f64,
    /// Longest pause of a SIGSTOP, wall s (each pause is drawn from [`--pause-min`, this]).
    #[arg(long, default_value_t = 5.0)]
    pub pause_max: f64,
    /// How long a run may take after its signal before it counts as hung, wall s.
    #[arg(long, default_value_t = 60.0)]
    pub timeout: f64,
    /// Keep every run's log and stderr here (default: a temporary directory, removed).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one line per run.
    #[arg(long)]
    pub verbose: bool,
}

/// The campaign's keyed-random domain ([`plant::keyed`]).
const DOMAIN: u64 = u64::from_be_bytes(*b"stress/k");

/// A process of a run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Target {
    Recorder,
    Plant,
    Channel,
    Leader,
    Follower,
    Launcher,
}

/// A signal, or a pause.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Sig {
    Term,
    Int,
    Kill,
    Stop,
}

impl Sig {
    fn number(self) -> i32 {
        match self {
            Sig::Term => libc::SIGTERM,
            Sig::Int => libc::SIGINT,
            Sig::Kill => libc::SIGKILL,
            Sig::Stop => libc::SIGSTOP,
        }
    }
}

/// One disturbed run, as drawn from the campaign's seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The process signalled.
    pub target: Target,
    /// The signal.
    pub sig: Sig,
    /// Wall seconds after the run's processes are up.
    pub delay_s: f64,
    /// Wall seconds between SIGSTOP and SIGCONT (`Sig::Stop` only).
    pub pause_s: f64,
}

/// The plans of a campaign: run `i`'s plan depends only on the seed and `i`.
pub fn plans(a: &Args) -> Vec<Plan> {
    (0..a.runs)
        .map(|i| {
            let mut rng = plant::keyed::stream(a.seed, DOMAIN, &[i as u64]);
            Plan {
                target: a.targets[rng.random_range(0..a.targets.len())],
                sig: a.signals[rng.random_range(0..a.signals.len())],
                delay_s: rng.random_range(0.0..=a.delay_max),
                pause_s: rng.random_range(a.pause_min..=a.pause_max.max(a.pause_min)),
            }
        })
        .collect()
}

/// What one run did.
#[derive(Debug, Default)]
struct Outcome {
    /// The launcher's exit code (None: killed by a signal, or hung).
    code: Option<i32>,
    /// Whether the signal reached its process (the run may have ended before).
    delivered: bool,
    /// The launcher's `fleet: error:` line.
    error: Option<String>,
    /// State messages per car in the log, if a log is there and reads.
    states: Option<BTreeMap<String, u64>>,
    /// Rules broken.
    violations: Vec<String>,
}

/// Start `fleet run` for the campaign's scenario; its stderr goes to `dir/run-i.stderr`.
fn start(a: &Args, dir: &Path, i: usize) -> Result<(std::process::Child, PathBuf, PathBuf)> {
    use std::os::unix::process::CommandExt;
    let log = dir.join(format!("run-{i}.mcap"));
    let err = dir.join(format!("run-{i}.stderr"));
    let child = Command::new(std::env::current_exe().context("locating the fleet binary")?)
        .args(["run", &a.scenario, "--duration", &a.duration.to_string()])
        .arg("--out")
        .arg(&log)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err)?)
        // Its own process group: a signal typed at this terminal does not reach the runs.
        .process_group(0)
        .spawn()
        .context("spawning fleet run")?;
    Ok((child, log, err))
}

/// The car names and their state messages in a log, if it reads.
fn states(log: &Path) -> Option<BTreeMap<String, u64>> {
    let r = recorder::report::report(log).ok()?;
    Some(
        r.vehicles
            .iter()
            .map(|v| {
                let n = r
                    .messages
                    .get(&recorder::topics::state(&v.id))
                    .copied()
                    .unwrap_or(0);
                (v.id.clone(), n)
            })
            .collect(),
    )
}

/// Wait for `child` to end, for at most `limit`; None if it did not.
fn wait_for(child: &mut std::process::Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let t0 = Instant::now();
    loop {
        if let Ok(Some(st)) = child.try_wait() {
            return Some(st);
        }
        if t0.elapsed() > limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Run one campaign entry (`plan` None: the undisturbed reference).
fn one(
    a: &Args,
    dir: &Path,
    i: usize,
    plan: Option<Plan>,
    reference: Option<&BTreeMap<String, u64>>,
) -> Result<Outcome> {
    let (mut child, log, err) = start(a, dir, i)?;
    let launcher = child.id();
    let mut out = Outcome::default();
    // The run's processes: the plant is spawned last, so once it is there all are.
    let t0 = Instant::now();
    let mut kids = Vec::new();
    while t0.elapsed() < Duration::from_secs(30) {
        kids = procs::of_run(launcher);
        if kids
            .iter()
            .any(|(_, args)| args.get(1).is_some_and(|r| r == "plant"))
            || matches!(child.try_wait(), Ok(Some(_)))
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let prefix = kids
        .iter()
        .find_map(|(_, args)| procs::flag(args, "--prefix").map(str::to_string));
    let pids: Vec<u32> = kids.iter().map(|(p, _)| *p).collect();
    if let Some(p) = plan {
        std::thread::sleep(Duration::from_secs_f64(p.delay_s));
        let label = |want: &dyn Fn(&str) -> bool| {
            let mut v: Vec<u32> = kids
                .iter()
                .filter(|(_, args)| procs::label(args).is_some_and(|l| want(&l)))
                .map(|(pid, _)| *pid)
                .collect();
            v.sort();
            // A follower: which one is part of the plan's draw, from its delay.
            let k = (p.delay_s * 1e6) as usize;
            v.get(k % v.len().max(1)).copied()
        };
        let pid = match p.target {
            Target::Launcher => Some(launcher),
            Target::Recorder => label(&|l| l == "recorder"),
            Target::Plant => label(&|l| l == "plant"),
            Target::Channel => label(&|l| l == "channel"),
            Target::Leader => label(&|l| l == "agent L"),
            Target::Follower => label(&|l| l.starts_with("agent ") && l != "agent L"),
        };
        if let Some(pid) = pid.filter(|&pid| procs::alive(pid)) {
            // SAFETY: kill(2) on a process of our own run, seen alive just now.
            out.delivered = unsafe { libc::kill(pid as i32, p.sig.number()) } == 0;
            if p.sig == Sig::Stop && out.delivered {
                std::thread::sleep(Duration::from_secs_f64(p.pause_s));
                // SAFETY: as above.
                unsafe { libc::kill(pid as i32, libc::SIGCONT) };
            }
        }
    }
    let status = wait_for(&mut child, Duration::from_secs_f64(a.timeout));
    if status.is_none() {
        // A hang is the whole verdict: what is left after killing the run is not news.
        out.violations.push(format!(
            "hang: the launcher had not ended {} s after the signal",
            a.timeout
        ));
        let _ = child.kill();
        let _ = child.wait();
        for &pid in &pids {
            if procs::alive(pid) {
                // SAFETY: kill(2) on a process of our own run that outlived its launcher.
                unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            }
        }
        if let Some(p) = &prefix {
            std::thread::sleep(Duration::from_millis(100));
            plant::bus::remove_leftovers(p);
            let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("{p}run")));
        }
        return Ok(out);
    }
    out.code = status.and_then(|s| s.code());
    // Nothing of the run may outlive its launcher by more than 5 s.
    let t_end = Instant::now();
    let left = |prefix: &Option<String>| {
        let alive: Vec<u32> = pids.iter().copied().filter(|&p| procs::alive(p)).collect();
        let files = prefix
            .as_deref()
            .map(|p| {
                let mut f = plant::bus::leftovers(p);
                let run_dir = std::env::temp_dir().join(format!("{p}run"));
                if run_dir.exists() {
                    f.push(run_dir);
                }
                f
            })
            .unwrap_or_default();
        (alive, files)
    };
    let (mut alive, mut files) = left(&prefix);
    while (!alive.is_empty() || !files.is_empty()) && t_end.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
        (alive, files) = left(&prefix);
    }
    if !alive.is_empty() {
        out.violations.push(format!(
            "processes {alive:?} still alive 5 s after the launcher ended"
        ));
        for pid in alive {
            // SAFETY: a process of our own run, still alive (see above).
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
    }
    if !files.is_empty() {
        let shown: Vec<String> = files
            .iter()
            .take(3)
            .map(|f| f.display().to_string())
            .collect();
        out.violations.push(format!(
            "{} entries left behind 5 s after the launcher ended ({}{})",
            files.len(),
            shown.join(", "),
            if files.len() > 3 { ", …" } else { "" }
        ));
        if let Some(p) = &prefix {
            plant::bus::remove_leftovers(p);
            let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("{p}run")));
        }
    }
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    out.error = stderr
        .lines()
        .find_map(|l| l.strip_prefix("fleet: error: "))
        .map(str::to_string);
    let exists = log.exists();
    out.states = exists.then(|| states(&log)).flatten();
    match (out.code, plan.map(|p| p.target)) {
        (Some(0), _) => match (&out.states, reference) {
            (None, _) => out
                .violations
                .push("exit 0, but no log the report reads".to_string()),
            (Some(got), Some(want)) if got != want => {
                let missing: u64 = want
                    .iter()
                    .map(|(car, n)| n.saturating_sub(got.get(car).copied().unwrap_or(0)))
                    .sum();
                out.violations.push(format!(
                    "exit 0, but the log misses {missing} state messages of the reference's {}",
                    want.values().sum::<u64>()
                ));
            }
            _ => {}
        },
        // The launcher killed: nobody is left to say anything; the rules above still hold.
        (_, Some(Target::Launcher)) if out.delivered => {
            if exists && out.states.is_none() {
                out.violations
                    .push("the children left a log the report cannot read".to_string());
            }
        }
        (code, _) => {
            if out.error.is_none() && status.is_some() {
                out.violations.push(format!(
                    "exit {code:?} without a `fleet: error:` line saying why"
                ));
            }
            if exists && out.states.is_none() {
                out.violations
                    .push("a failed run left a log the report cannot read".to_string());
            }
        }
    }
    Ok(out)
}

pub fn execute(a: Args) -> Result<i32> {
    for (name, v) in [
        ("--duration", a.duration),
        ("--delay-max", a.delay_max),
        ("--pause-min", a.pause_min),
        ("--pause-max", a.pause_max),
        ("--timeout", a.timeout),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(InputError(format!("{name}: must be a finite number ≥ 0, got {v}")).into());
        }
    }
    if a.targets.is_empty() || a.signals.is_empty() {
        return Err(
            InputError("--targets and --signals must each name one at least".into()).into(),
        );
    }
    // Refuse a bad scenario here, once, not in every run.
    launch::load(
        &a.scenario,
        &launch::Overrides {
            duration_s: Some(a.duration),
            ..Default::default()
        },
    )?;
    let tmp;
    let dir = match &a.out {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => {
            tmp = std::env::temp_dir().join(format!("fleet-stress-{}", std::process::id()));
            std::fs::create_dir_all(&tmp)?;
            tmp.clone()
        }
    };
    let reference = one(&a, &dir, 0, None, None)?;
    let Some(want) = reference.states.filter(|_| reference.code == Some(0)) else {
        bail!(
            "the undisturbed reference run failed (exit {:?}: {}); see {}",
            reference.code,
            reference.error.unwrap_or_default(),
            dir.join("run-0.stderr").display()
        );
    };
    println!(
        "reference: {} — {} state messages over {} cars",
        a.scenario,
        want.values().sum::<u64>(),
        want.len()
    );
    #[derive(Default)]
    struct Tally {
        runs: usize,
        delivered: usize,
        ok: usize,
        failed: usize,
        killed: usize,
        broken: usize,
    }
    let mut tally: BTreeMap<(Target, Sig), Tally> = BTreeMap::new();
    let mut broken = Vec::new();
    for (i, p) in plans(&a).into_iter().enumerate() {
        let o = one(&a, &dir, i + 1, Some(p), Some(&want))?;
        let t = tally.entry((p.target, p.sig)).or_default();
        t.runs += 1;
        t.delivered += o.delivered as usize;
        match o.code {
            Some(0) => t.ok += 1,
            Some(_) => t.failed += 1,
            None => t.killed += 1,
        }
        let what = format!(
            "run {}: {:?} to the {:?} after {:.2} s{}",
            i + 1,
            p.sig,
            p.target,
            p.delay_s,
            if p.sig == Sig::Stop {
                format!(" for {:.2} s", p.pause_s)
            } else {
                String::new()
            }
        );
        if a.verbose {
            println!(
                "{what}: exit {:?}{}",
                o.code,
                o.error
                    .as_deref()
                    .map(|e| format!(" — {e}"))
                    .unwrap_or_default()
            );
        }
        if !o.violations.is_empty() {
            t.broken += 1;
            broken.push(format!("{what}: {}", o.violations.join("; ")));
        }
    }
    println!(
        "{:<10} {:<5} {:>5} {:>9} {:>6} {:>6} {:>7} {:>7}",
        "process", "sig", "runs", "delivered", "exit 0", "exit≠0", "killed", "broken"
    );
    for ((target, sig), t) in &tally {
        println!(
            "{:<10} {:<5} {:>5} {:>9} {:>6} {:>6} {:>7} {:>7}",
            format!("{target:?}").to_lowercase(),
            format!("{sig:?}").to_lowercase(),
            t.runs,
            t.delivered,
            t.ok,
            t.failed,
            t.killed,
            t.broken
        );
    }
    if a.out.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    if broken.is_empty() {
        println!(
            "stress: every rule held in {} runs (seed {})",
            a.runs, a.seed
        );
        return Ok(0);
    }
    println!("stress: {} of {} runs broke a rule:", broken.len(), a.runs);
    for b in &broken {
        println!("  {b}");
    }
    Ok(EXIT_FAILED)
}
