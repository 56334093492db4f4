//! Starting, supervising and cleaning up a run.
//!
//! The scenario is validated (TOML, ranges, graph, gains) before any process or shared memory
//! exists. Then every role is spawned as its own OS process of this binary with the run's
//! iceoryx2 prefix; the launcher watches them, and whatever happens — a normal end, a dead child,
//! Ctrl-C — it waits for the recorder to finish the log and removes the run's shared memory.
//!
//! A child that dies (a crash, `kill -9`, a scheduled `[[crashes]]` entry) is one of three cases:
//!
//! - *an agent or the channel* while the plant runs: a fault of the fleet, not of the run. The
//!   others learn it through the bus's liveness and carry on; the launcher warns and lists it
//!   among the casualties, and the run ends normally (exit 0).
//! - *the plant or the recorder*: the run cannot go on. The others are told to stop (SIGTERM,
//!   SIGKILL 5 s later). A dead plant's recorder first gets up to 10 s to notice (node list),
//!   write what it holds and name the plant in the log. A dead recorder's file has no summary:
//!   the launcher recovers it ([`crate::outlog`]), keeping every complete chunk, with an
//!   `/events` note naming the recorder. Either way the run fails (exit 1) with a message naming
//!   the dead process.
//! - *the viewer* (`--live`): no part of the run. The launcher says why it failed (its last
//!   `fleet: error:` line), removes what a killed one left on the bus (its full queues would
//!   stall the fleet's blocking sends), and the run goes on; the log is the same.
//!
//! A recorder that ends early by itself (SIGINT or SIGTERM to it alone) finishes what it holds;
//! the run cannot be recorded any further, so the others are stopped and the run fails.
//! Whatever happened, the run succeeds only when the log holds every tick of the run: the
//! ticks the recorder wrote (or the recovery kept) are compared with the run's, and a short log
//! fails the run (exit 1) with the gap named, "the log holds 11132 of 15000 ticks: 3868 missing".
//!
//! Before anything starts, `--out` is checked and the recorder's partial file made beside it
//! ([`crate::outlog`]); the run directory (the resolved scenario, each process's stderr) is made
//! 0700 and the log is 0600 unless [`LaunchOptions::log_mode`] says otherwise.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use plant::Scenario;
use plant::bus::{LEADER, vehicle_name};

use crate::bundled;
use crate::cmd::{ExitWith, InputError};
use crate::outlog::{self, Held};
use crate::signals;
use crate::spawn::{RunFiles, Spawner, describe, private_dir};

/// Changes to a scenario from the command line.
#[derive(Debug, Default, Clone)]
pub struct Overrides {
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--duration`.
    pub duration_s: Option<f64>,
    /// `--baseline`.
    pub baseline: bool,
    /// `--set KEY=VALUE`, applied to the TOML before it is read ([`crate::overrides`]).
    pub set: Vec<crate::overrides::Setting>,
}

/// Load, override and validate a scenario; returns it with the law's warnings.
///
/// Order: `--set` on the TOML text, then `--seed`, `--duration`, `--baseline`, then the
/// `[[draws]]` are resolved for the final seed, then everything is validated.
pub fn load(arg: &str, o: &Overrides) -> Result<(Scenario, Vec<String>)> {
    let src = bundled::resolve(arg)?;
    let mut s = crate::overrides::parse_scenario(&src.text, &src.path, &o.set)?;
    if let Some(seed) = o.seed {
        s.seed = seed;
    }
    if let Some(d) = o.duration_s {
        s.duration_s = d;
    }
    if o.baseline {
        s.control.baseline = true;
    }
    s.resolve_draws(&src.path)?;
    crate::python::resolve_paths(&mut s, &src.path)?;
    s.validate(&src.path)?;
    let warnings = agents::control::validate(&s)
        .map_err(|e| InputError(format!("{}: {e}", src.path.display())))?;
    readable_by_the_roles(&s, &src.path)?;
    crate::python::probe(&s).map_err(|e| InputError(format!("{}: {e:#}", src.path.display())))?;
    Ok((s, warnings))
}

/// The processes read the scenario back from the JSON the launcher writes, where a non-finite
/// number becomes `null` and fails them all with a serde message about `scenario.json`. The
/// checks above refuse every such number by name; should one slip through, it is refused here,
/// before any process starts, naming the key as the JSON has it.
fn readable_by_the_roles(s: &Scenario, path: &Path) -> Result<()> {
    let json = serde_json::to_string_pretty(s)?;
    if let Err(e) = serde_json::from_str::<Scenario>(&json) {
        let line = json.lines().nth(e.line().saturating_sub(1)).unwrap_or("");
        return Err(InputError(format!(
            "{}: `{}`: not a finite number ({e})",
            path.display(),
            line.trim().trim_end_matches(',')
        ))
        .into());
    }
    Ok(())
}

/// A unique iceoryx2 prefix for a run: parallel runs never see each other.
pub fn new_prefix() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!(
        "fleet{}x{:x}x{}_",
        crate::session::front_pid(),
        nanos,
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

pub use plant::bus::run_dir;

/// How a run ended.
#[derive(Debug)]
pub struct Finished {
    /// The MCAP log.
    pub log: PathBuf,
    /// Wall time of the run.
    pub wall: Duration,
    /// Set when the run did not end normally.
    pub failure: Option<String>,
    /// The signal that interrupted it.
    pub signal: Option<i32>,
    /// Each process's peak resident memory, KiB.
    pub peak_rss_kib: Vec<(String, u64)>,
    /// Each process's CPU time, user + system, s (the kernel's utime + stime, as /proc shows
    /// them, from wait4's rusage once it has ended).
    pub cpu_s: Vec<(String, f64)>,
    /// Agents that died during the run (the run went on without them).
    pub casualties: Vec<String>,
    /// The plant's wall-clock pace, when it finished its loop.
    pub timing: Option<plant::process::Timing>,
    /// What the run left at [`Finished::log`].
    pub held: Held,
    /// Ticks the run has.
    pub ticks: u64,
    /// What the live view did, when it ran and ended well.
    pub live: Option<recorder::live::LiveSummary>,
    /// The run's laws, as the recorder stored them in the log.
    pub laws: recorder::laws::Laws,
    /// Vehicles whose law failed during the run (it raised, returned a number that is not
    /// finite or a malformed output, or never returned), each with why; the run went on
    /// without them.
    pub law_failures: Vec<String>,
}

/// Options of a launch.
#[derive(Debug, Clone, Default)]
pub struct LaunchOptions {
    /// Pace at wall-clock speed.
    pub realtime: bool,
    /// Keep the run directory (children's stderr, resolved scenario).
    pub keep_run_dir: bool,
    /// Print children's stderr tails on failure.
    pub quiet: bool,
    /// Permission bits of the log (`--log-mode`); `None`: `recorder::logfile::PRIVATE`, 0600.
    pub log_mode: Option<u32>,
    /// Serve the run live at this address (`--live`): a `fleet viewer` process.
    pub live: Option<std::net::SocketAddr>,
    /// Show a progress bar on the terminal (`crate::progress`).
    pub progress: bool,
}

impl LaunchOptions {
    fn mode(&self) -> u32 {
        self.log_mode.unwrap_or(recorder::logfile::PRIVATE)
    }
}

/// Run a validated scenario as a fleet of processes, writing `out`.
pub fn launch(s: &Scenario, out: &Path, opts: &LaunchOptions) -> Result<Finished> {
    crate::capacity::check(s)?;
    signals::install();
    // Before any child is spawned: they inherit it, the recorder too (`plant::bus::wait`).
    plant::bus::ask_for_short_slices();
    let prefix = new_prefix();
    let part = outlog::prepare(out, &prefix)?;
    let run_dir = run_dir(&prefix);
    if let Err(e) = private_dir(&run_dir) {
        let _ = fs::remove_file(&part);
        return Err(e);
    }
    let scenario_file = run_dir.join("scenario.json");
    let laws_file = run_dir.join("laws.json");
    let python = match crate::python::probe(s) {
        Ok(p) => p,
        Err(e) => {
            let _ = fs::remove_file(&part);
            let _ = fs::remove_dir_all(&run_dir);
            return Err(e);
        }
    };
    let laws = crate::laws::of(s, &python);
    let mut s = s.clone();
    if opts.realtime {
        // At wall-clock pace a controller has ten control periods (at least 10 ms) to answer.
        s.timing.deadline_ms = (10_000.0 * s.timing.control_period_s).max(10.0);
    }
    let s = &s;
    let files = RunFiles {
        scenario: &scenario_file,
        laws: &laws_file,
    };
    let result = fs::write(&scenario_file, serde_json::to_vec_pretty(s)?)
        .context("writing the resolved scenario")
        .and_then(|()| {
            fs::write(&laws_file, serde_json::to_vec_pretty(&laws)?).context("writing the laws")
        })
        .and_then(|()| supervise(s, out, &part, opts, &prefix, &run_dir, &files))
        .map(|mut f| {
            f.laws = laws;
            f
        });
    plant::bus::remove_leftovers(&prefix);
    // Gone already unless the run failed before its recorder could write (a spawn failure).
    let _ = fs::remove_file(&part);
    if !opts.keep_run_dir {
        let _ = fs::remove_dir_all(&run_dir);
    }
    result
}

/// The environment of a run's processes. At wall-clock pace every process blocks at once when
/// it waits: a tick lasts a control period (1 ms), so the tens of microseconds a blocked process
/// takes to wake cost nothing, while spinning would burn a core per five agents for nothing
/// (`plant::bus::spin_budget`). A `FLEET_SPIN_US` set by the user wins.
fn child_env(opts: &LaunchOptions) -> Vec<(&'static str, String)> {
    let mut env = Vec::new();
    if opts.realtime && std::env::var_os(plant::bus::SPIN_ENV).is_none() {
        env.push((plant::bus::SPIN_ENV, "0".to_string()));
    }
    env
}

fn supervise(
    s: &Scenario,
    out: &Path,
    part: &Path,
    opts: &LaunchOptions,
    prefix: &str,
    run_dir: &Path,
    files: &RunFiles,
) -> Result<Finished> {
    let spawner = Spawner {
        exe: std::env::current_exe().context("locating the fleet binary")?,
        prefix,
        scenario_file: files.scenario,
        run_dir,
        env: child_env(opts),
    };
    let laws_arg = [
        "--laws".to_string(),
        files.laws.to_string_lossy().to_string(),
    ];
    let start = Instant::now();
    let mut procs = Vec::new();
    let summary_file = run_dir.join("recorder-summary.json");
    let rec_args = [
        "--out".into(),
        out.to_string_lossy().to_string(),
        "--log-mode".into(),
        format!("{:o}", opts.mode()),
        "--summary".into(),
        summary_file.to_string_lossy().to_string(),
        laws_arg[0].clone(),
        laws_arg[1].clone(),
    ];
    procs.push(spawner.spawn("recorder", &rec_args, "recorder")?);
    let live_file = run_dir.join("viewer-summary.json");
    // The live view is no part of the run: whatever becomes of it, the run goes on.
    let viewer = match opts.live {
        Some(addr) => {
            let args = [
                "--addr".into(),
                addr.to_string(),
                "--summary".into(),
                live_file.to_string_lossy().to_string(),
                laws_arg[0].clone(),
                laws_arg[1].clone(),
            ];
            procs.push(spawner.spawn("viewer", &args, "viewer")?);
            Some(procs.len() - 1)
        }
        None => None,
    };
    procs.push(spawner.spawn("channel", &[], "channel")?);
    for id in s.vehicle_ids() {
        let name = vehicle_name(id);
        let label = if id == LEADER {
            "agent L".to_string()
        } else {
            format!("agent {name}")
        };
        let args = ["--vehicle".to_string(), name];
        let law = agents::catalog::law_of(s, id);
        let p = if agents::control::registry::python_law(&law).is_some() {
            spawner.spawn_python(&crate::python::interpreter().program, &args, &label)?
        } else {
            spawner.spawn("agent", &args, &label)?
        };
        procs.push(p);
    }
    let timing_file = run_dir.join("plant-timing.json");
    let started_file = run_dir.join("plant-started");
    let mut plant_extra = vec![
        "--timing".to_string(),
        timing_file.to_string_lossy().to_string(),
        "--started".to_string(),
        started_file.to_string_lossy().to_string(),
    ];
    if opts.realtime {
        plant_extra.push("--realtime".to_string());
    }
    let mut progress = None;
    if opts.progress {
        let file = run_dir.join("plant-progress");
        fs::write(&file, 0u64.to_le_bytes())?;
        plant_extra.push("--progress".to_string());
        plant_extra.push(file.to_string_lossy().to_string());
        progress = Some(crate::progress::Progress::new(s, file));
    }
    procs.push(spawner.spawn("plant", &plant_extra, "plant")?);

    let mut failure: Option<String> = None;
    let mut signal: Option<i32> = None;
    let mut plant_done: Option<Instant> = None;
    let mut casualties: Vec<String> = Vec::new();
    let mut law_failures: Vec<String> = Vec::new();
    // Agents still running once the plant and the recorder are done: stuck in their law.
    let mut stuck: Vec<usize> = Vec::new();
    // The recorder's death, described: its log is recovered once everything has ended.
    let mut recorder_died: Option<String> = None;
    // When SIGTERM went to every process but the recorder, and to the recorder.
    let mut stop_others: Option<Instant> = None;
    let mut stop_recorder: Option<Instant> = None;
    // After the plant's last tick the others end by themselves (the recorder may still be
    // writing); after SIGTERM every process has this long before it is killed.
    let grace = Duration::from_secs(20);
    let kill_after = Duration::from_secs(5);
    // A plant that died leaves the recorder to notice (node list), write what it holds and name
    // the plant in the log; this long, then it is told to stop like the others.
    let recorder_grace = Duration::from_secs(10);
    let plant = procs.len() - 1;
    let (recorder, channel) = (0, 1);
    loop {
        for (i, p) in procs.iter_mut().enumerate() {
            if !p.poll() {
                continue;
            }
            let st = p.status.expect("just reaped");
            if Some(i) == viewer {
                if !st.success() {
                    remove_dead(prefix, "viewer");
                    let why = last_error(&p.stderr_tail());
                    eprintln!(
                        "fleet: warning: the live view {}{why}; the run goes on without it",
                        describe(st)
                    );
                }
                continue;
            }
            // A car whose law failed drove the rest of the run switched off; its agent ends
            // with the run, saying why. The run went on: a failure of the law, not of the run.
            if p.name.starts_with("agent") && st.code() == Some(agents::process::EXIT_LAW_FAILED) {
                law_failures.push(
                    last_error(&p.stderr_tail())
                        .trim_start_matches(": ")
                        .to_string(),
                );
                continue;
            }
            if stuck.contains(&i) {
                let why = last_error(&p.stderr_tail());
                let vehicle = p.name.replacen("agent", "vehicle", 1);
                law_failures.push(format!(
                    "{vehicle}'s law was stuck in its step when the run ended (its car drove \
                     motors-off meanwhile){why}; its agent was killed"
                ));
                continue;
            }
            // Once the run is ending, processes end as they may.
            if failure.is_some() || signal.is_some() {
                continue;
            }
            if st.success() {
                // The recorder ended by itself: a whole recording, or one cut short (SIGINT or
                // SIGTERM to it alone), after which nothing of the run is recorded any more.
                if i == recorder
                    && let Some(end) = recorder_end(&summary_file)
                    && end != recorder::End::Complete
                {
                    failure = Some(format!(
                        "the recorder ended the log early ({})",
                        match end {
                            recorder::End::Terminated => "SIGINT or SIGTERM reached it",
                            recorder::End::PlantGone => "it found the plant gone",
                            _ => "a bus error",
                        }
                    ));
                }
                continue;
            }
            let running = plant_done.is_none();
            if i == recorder {
                recorder_died = Some(describe(st));
                failure = Some(format!("the recorder {} during the run", describe(st)));
            } else if i == plant {
                // Its own last word says why, when it had one (an error, not a signal).
                let why = last_error(&p.stderr_tail());
                failure = Some(format!(
                    "the plant {}{why} (the recorder ended the log at its last tick)",
                    describe(st)
                ));
            } else if !started_file.exists() {
                // Before tick 0 the plant waits for every process to connect, and one that died
                // before it made its node never will: the run cannot start.
                failure = Some(format!(
                    "{} {} before the run started",
                    p.name,
                    describe(st)
                ));
            } else if running && (i == channel || p.name.starts_with("agent")) {
                // A dead controller or channel is a fault of the fleet, not of the run: the plant
                // switches a dead agent's car off, closes ticks without a dead channel's links,
                // and logs the death; the others carry on.
                let what = if i == channel {
                    "no links from now on; agents track the leader alone"
                } else {
                    "its car's motors are off"
                };
                eprintln!(
                    "fleet: warning: {} {} during the run; {what}",
                    p.name,
                    describe(st)
                );
                casualties.push(format!("{} {}", p.name, describe(st)));
            } else {
                failure = Some(format!("{} {}", p.name, describe(st)));
            }
        }
        if signal.is_none() {
            signal = signals::received();
        }
        if procs.iter().all(|p| p.status.is_some()) {
            break;
        }
        if plant_done.is_none() && procs[plant].status.is_some_and(|s| s.success()) {
            plant_done = Some(Instant::now());
        }
        // The log is finished: an agent still running is stuck in its law (a late car drives
        // motors-off, so the run reached its end without it). Nothing waits for it any more.
        if let Some(t) = plant_done
            && procs[recorder].status.is_some()
            && t.elapsed() > STUCK_AFTER
            && failure.is_none()
            && signal.is_none()
        {
            for (i, p) in procs.iter().enumerate() {
                if p.status.is_none() && p.name.starts_with("agent") && !stuck.contains(&i) {
                    stuck.push(i);
                    p.signal(libc::SIGKILL);
                }
            }
        }
        // The viewer ends with the plant's last tick; one that lingers is told to, no failure.
        if let (Some(v), Some(t)) = (viewer, plant_done) {
            if t.elapsed() > kill_after {
                procs[v].signal(libc::SIGTERM);
            }
            if t.elapsed() > 2 * kill_after {
                procs[v].signal(libc::SIGKILL);
            }
        }
        if failure.is_none()
            && stop_others.is_none()
            && plant_done.is_some_and(|t| t.elapsed() > grace)
        {
            let late: Vec<&str> = procs
                .iter()
                .filter(|p| p.status.is_none())
                .map(|p| p.name.as_str())
                .collect();
            failure = Some(format!(
                "{} did not end within {grace:?} of the plant's last tick",
                late.join(", ")
            ));
            stop_recorder = Some(Instant::now());
        }
        let now = Instant::now();
        if signal.is_some() {
            stop_recorder.get_or_insert(now);
        }
        if stop_others.is_none() && (failure.is_some() || signal.is_some()) {
            stop_others = Some(now);
            if failure.is_some() && signal.is_none() && procs[plant].status.is_some() {
                stop_recorder.get_or_insert(now + recorder_grace);
            } else {
                stop_recorder.get_or_insert(now);
            }
            for (i, p) in procs.iter().enumerate() {
                if i != recorder {
                    p.signal(libc::SIGTERM);
                }
            }
        }
        if let Some(at) = stop_recorder {
            if now >= at {
                procs[recorder].signal(libc::SIGTERM);
            }
            if now >= at + kill_after {
                procs[recorder].signal(libc::SIGKILL);
            }
        }
        if stop_others.is_some_and(|t| t.elapsed() > kill_after) {
            for (i, p) in procs.iter().enumerate() {
                if i != recorder {
                    p.signal(libc::SIGKILL);
                }
            }
        }
        if let Some(p) = &mut progress {
            p.update();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if let Some(p) = progress {
        p.finish();
    }
    if failure.is_some() && signal.is_none() && !opts.quiet {
        for p in &procs {
            let tail = p.stderr_tail();
            if !tail.trim().is_empty() {
                eprintln!(
                    "--- {} ({}) stderr:\n{}",
                    p.name,
                    p.status.map(describe).unwrap_or_default(),
                    tail.trim_end()
                );
            }
        }
    }
    let recorder_ok = procs[recorder].status.is_some_and(|s| s.success());
    if !recorder_ok && recorder_died.is_none() {
        recorder_died = Some(procs[recorder].status.map(describe).unwrap_or_default());
        failure.get_or_insert(format!(
            "the recorder {}",
            recorder_died.as_deref().unwrap_or_default()
        ));
    }
    // A recorder that died left its partial file without summary or footer: keep what reached
    // the disk. Then the one question that decides the run: does the log hold all of it?
    let held = outlog::settle(
        out,
        part,
        &summary_file,
        recorder_died.as_deref(),
        s,
        opts.mode(),
    );
    let note = match &held {
        Held::Finished { ticks, .. } => outlog::gap(*ticks, s.ticks()),
        Held::Recovered(r) => Some(format!(
            "the log was recovered up to the crash: {} messages{}; {}",
            r.messages,
            r.last_log_time
                .map(|ns| format!(" up to t = {:.3} s", ns as f64 * 1e-9))
                .unwrap_or_default(),
            outlog::gap(r.ticks, s.ticks()).unwrap_or_else(|| "it holds every tick".into())
        )),
        Held::None(why) => Some(why.clone()),
    };
    if let Some(note) = note {
        match &mut failure {
            Some(f) => {
                f.push_str("; ");
                f.push_str(&note);
            }
            // IMPORTANT: every process ended well and still the log is short (a recorder that
            // stopped early and ended normally): never a success.
            None if signal.is_none() => failure = Some(note),
            None => {}
        }
    }
    let wall = start.elapsed();
    let peak_rss_kib = procs
        .iter()
        .map(|p| (p.name.clone(), p.max_rss_kib))
        .collect();
    let cpu_s = procs.iter().map(|p| (p.name.clone(), p.cpu_s)).collect();
    let timing = fs::read(&timing_file)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    Ok(Finished {
        log: out.to_path_buf(),
        wall,
        failure,
        signal,
        peak_rss_kib,
        cpu_s,
        casualties,
        timing,
        held,
        ticks: s.ticks(),
        live: fs::read(&live_file)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok()),
        laws: Default::default(),
        law_failures,
    })
}

/// How long after the plant's last tick, the log being finished, an agent may take to end
/// before it is taken as stuck in its law and killed.
const STUCK_AFTER: Duration = Duration::from_secs(3);

/// Remove what the dead process whose node is `name` left on the bus. A killed viewer's queues
/// would otherwise stay subscribed, fill, and stall the fleet's blocking sends for good.
fn remove_dead(prefix: &str, name: &str) {
    if let Ok(config) = plant::bus::Bus::config(prefix) {
        plant::bus::remove_dead_node(&config, name);
    }
}

/// A process's own last word on why it failed (its `fleet: error:` line), as ": why".
fn last_error(stderr: &str) -> String {
    stderr
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("fleet: error: "))
        .map(|w| format!(": {w}"))
        .unwrap_or_default()
}

/// How the recorder says its recording ended, once it has put the log in place.
fn recorder_end(summary: &Path) -> Option<recorder::End> {
    let b = fs::read(summary).ok()?;
    serde_json::from_slice::<recorder::Summary>(&b)
        .ok()
        .map(|s| s.end)
}

/// Turn an interrupted or failed run into the documented error (exit status).
pub fn outcome(f: &Finished) -> Result<()> {
    let log = match &f.held {
        Held::None(_) => "no log".to_string(),
        _ => format!("log: {}", f.log.display()),
    };
    if let Some(sig) = f.signal {
        let code = 128 + sig;
        let holds = match &f.held {
            Held::None(why) => why.clone(),
            held => {
                let n = held.ticks().unwrap_or(0);
                outlog::gap(n, f.ticks).unwrap_or_else(|| format!("the log holds all {n} ticks"))
            }
        };
        return Err(ExitWith(
            code,
            format!("interrupted by signal {sig}; {holds} ({log})"),
        )
        .into());
    }
    if let Some(why) = &f.failure {
        bail!("run failed: {why} ({log})");
    }
    if !f.law_failures.is_empty() {
        return Err(ExitWith(
            crate::cmd::EXIT_LAW,
            format!(
                "{}; the run went on without {} and its log is whole ({log})",
                f.law_failures.join("; "),
                if f.law_failures.len() == 1 {
                    "that car"
                } else {
                    "those cars"
                }
            ),
        )
        .into());
    }
    Ok(())
}
