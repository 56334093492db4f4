//! `fleet bench`: ticks per second of the fleet, three ways, for several team sizes.
//!
//! 1. **iceoryx2**: the real multi-process fleet with the recorder on, as `fleet run` starts it.
//!    The rate is the difference quotient of two runs (D and 2D simulated seconds), so process
//!    start-up, connection and the report do not count; each process's peak resident memory is
//!    given for both runs, which shows it does not grow with the run's length. Beside it, the
//!    plant's own clock of the longer run (`plant::process::Timing`): its mean tick rate, and
//!    the 10th percentile of its 1000-tick windows, i.e. the pace the fleet sustains 90 % of the
//!    time.
//! 2. **in-process**: the same simulation with every law called directly ([`crate::inprocess`]):
//!    the price of the numerics alone; and the same again writing the log through
//!    `recorder::LogWriter` on one thread, the recorder's own cost per tick.
//! 3. **Unix sockets**: the same lock-step over plain blocking Unix stream sockets, two ways,
//!    both writing the same log through `recorder::LogWriter`:
//!    - *the fleet's processes* ([`split`]): a plant, a channel process, a recorder process and
//!      one agent process per vehicle, with the fleet's hops — the like-for-like twin, the one
//!      the iceoryx2 fleet is judged against (`iceoryx2 / sockets`);
//!    - *one hub* ([`sockets`]): the plant, the channel and a recorder thread in one process, one
//!      agent process per vehicle — the fewest processes and hops sockets allow, for reference.
//!
//! `--realtime` adds a run per size at wall-clock pace (1 tick per control period, as `fleet run
//! --realtime`): the ticks that fell behind, the deadlines missed, and the CPU the fleet's
//! processes used (the kernel's utime + stime of each, summed, over the run's wall time).
//! `--in-process-only` runs the in-process columns alone: the numerics and the log writer, no
//! fleet, a steady load for timing the recorder's writer from outside.
//!
//! `--busy N` runs N busy loops beside the multi-process fleet (1.), one process in a session of
//! its own, as two `yes > /dev/null` of the user's shell would be beside a fleet in its own
//! session: the fleet on a machine that something else keeps busy.
//!
//! Speed is measured here, never asserted in a test.

mod agent;
mod sockets;
mod split;
mod wire;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use plant::Scenario;

use crate::launch;

pub use agent::{AgentArgs, agent};
pub use split::{ChannelArgs, RecorderArgs, channel, recorder};

/// Arguments of `fleet bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Team sizes (followers; a virtual leader agent runs beside them).
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub followers: Vec<usize>,
    /// Simulated seconds of the shorter multi-process run (the longer is twice as long).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Record the per-tick topics every this many ticks (1: every tick).
    #[arg(long, default_value_t = 1)]
    pub record_every: u64,
    /// Skip the Unix-socket comparison.
    #[arg(long)]
    pub no_sockets: bool,
    /// Also run each size at wall-clock pace for `--duration` simulated seconds: ticks that fell
    /// behind, missed deadlines, the fleet's CPU.
    #[arg(long)]
    pub realtime: bool,
    /// Only the in-process columns (numerics, and numerics + log writing): no fleet is started.
    #[arg(long, conflicts_with_all = ["no_sockets", "realtime", "busy"])]
    pub in_process_only: bool,
    /// Busy loops to run beside the multi-process fleet (one process of N threads that never
    /// pause, in a session of its own, like `yes > /dev/null` in the user's shell): the fleet on
    /// a machine that something else keeps busy.
    #[arg(long, default_value_t = 0)]
    pub busy: usize,
    /// Keep every log the bench writes in DIR/N-followers/ (the fleet's short and long runs, the
    /// in-process run, the two socket twins'), to check that every side did the same work, and
    /// the scenario of the shorter run beside them (bench-N.toml, for `fleet run`).
    #[arg(long, value_name = "DIR")]
    pub logs: Option<PathBuf>,
}

/// Busy loops beside the fleet, like two `yes > /dev/null` in the user's shell: one process
/// (`fleet busy-loops N`, N threads that never pause) in a session of its own, stopped (SIGSTOP)
/// while switched off.
///
/// A process of its own because the fleet runs in a session of its own ([`crate::session`]):
/// threads of the bench would share the fleet's scheduling group, which no busy program of the
/// user's does. Started before the first fleet, so it has the kernel's default scheduler slice
/// and not the short one a launcher asks for (`plant::bus::ask_for_short_slices`), as someone
/// else's busy loop would.
struct Busy {
    child: Option<std::process::Child>,
}

impl Busy {
    fn start(n: usize) -> Result<Self> {
        if n == 0 {
            return Ok(Self { child: None });
        }
        let mut cmd = std::process::Command::new(std::env::current_exe()?);
        cmd.arg("busy-loops")
            .arg(n.to_string())
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null());
        crate::session::dies_with_us(&mut cmd, libc::SIGKILL, true);
        // IMPORTANT: stopped after the spawn, never before its exec: `spawn` waits for the exec.
        let busy = Self {
            child: Some(cmd.spawn().context("starting the busy loops")?),
        };
        busy.set(false);
        Ok(busy)
    }

    fn set(&self, spin: bool) {
        if let Some(c) = &self.child {
            let sig = if spin { libc::SIGCONT } else { libc::SIGSTOP };
            // SAFETY: kill(2) on our own child, reaped only in drop.
            unsafe { libc::kill(c.id() as i32, sig) };
        }
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The hidden role `fleet busy-loops N`: N threads that never pause.
pub fn busy_loops(n: usize) -> Result<i32> {
    let threads: Vec<_> = (0..n)
        .map(|_| {
            std::thread::spawn(|| {
                let mut x = 0u64;
                loop {
                    x = std::hint::black_box(x.wrapping_add(1));
                }
            })
        })
        .collect();
    for t in threads {
        let _ = t.join();
    }
    Ok(0)
}

/// A bench scenario: `n` followers in two columns behind a virtual leader on a straight line,
/// each hearing the leader and its neighbours in the column order (a chain graph), QCar noise.
pub fn scenario(n: usize, duration: f64, record_every: u64) -> Result<Scenario> {
    let path = PathBuf::from(format!("bench-{n}.toml"));
    let s = Scenario::parse(&scenario_toml(n, duration, record_every), &path)?;
    s.validate(&path)?;
    Ok(s)
}

/// The TOML of [`scenario`], which `--logs` keeps beside the logs so that `fleet run` can run it
/// by hand.
pub fn scenario_toml(n: usize, duration: f64, record_every: u64) -> String {
    let mut t = format!(
        "name = \"bench-{n}\"\nduration_s = {duration}\nseed = 1\n\
         [noise]\nposition_m = 0.002\nangle_rad = 0.002\nspeed_mps = 0.005\nsteer_rate_radps = 0.02\n\
         [mismatch]\nmass = 1.1\ninertia = 1.1\n\
         [record]\nevery_ticks = {record_every}\n\
         [leader]\npath = {{ kind = \"line\", start = [-20.0, 0.0], heading = 0.0, speed = 1.0 }}\n"
    );
    for i in 0..n {
        let (row, col) = ((i / 2) as f64, (i % 2) as f64);
        let (lx, ly) = (-0.8 * (row + 1.0), if col == 0.0 { 0.5 } else { -0.5 });
        t += &format!(
            "[[followers]]\nid = {}\noffset = [{lx}, {ly}]\ninitial = {{ x = {}, y = {ly}, v = 1.0 }}\n",
            i + 1,
            -20.0 + lx
        );
    }
    let a: Vec<String> = (0..n)
        .map(|i| {
            let row: Vec<&str> = (0..n)
                .map(|j| if i.abs_diff(j) == 1 { "1" } else { "0" })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    t += &format!(
        "[graph]\na = [{}]\nb = [{}]\n",
        a.join(", "),
        vec!["1"; n].join(", ")
    );
    t
}

struct Row {
    n: usize,
    links: usize,
    fleet: Option<FleetRates>,
    inproc: f64,
    log: LogCost,
    /// The Unix-socket twins: with the fleet's processes ([`split`]), and with one hub
    /// ([`sockets`]).
    sockets: Option<Sockets>,
    realtime: Option<Realtime>,
}

/// Ticks per second of the two Unix-socket twins.
struct Sockets {
    split: f64,
    hub: f64,
}

/// The multi-process fleet's numbers of one size.
struct FleetRates {
    /// The difference quotient; `None` when the longer run took no longer than the shorter
    /// (a machine busy enough to swamp start-up, where the quotient means nothing).
    ipc: Option<f64>,
    /// The long run's plant loop: mean rate and 10th-percentile window rate.
    sustained: Option<(f64, f64)>,
    rss_short: Vec<(String, u64)>,
    rss_long: Vec<(String, u64)>,
}

/// The in-process run writing the log: its rate and how many messages a tick wrote.
struct LogCost {
    rate: f64,
    messages_per_tick: f64,
}

/// A run at wall-clock pace.
struct Realtime {
    ticks: u64,
    /// Ticks that started more than one control period late.
    late_ticks: u64,
    /// Agent commands that missed their deadline.
    missed: u64,
    wall_s: f64,
    /// Σ (utime + stime) of the fleet's processes / wall time: cores in use.
    cores: f64,
    /// The process that used the most CPU, and its cores.
    busiest: (String, f64),
}

impl Realtime {
    /// The numbers of a run of `ticks` ticks that took `wall_s` and whose processes used `cpu_s`
    /// (name, user + system s), with the plant's `timing`.
    fn of(
        ticks: u64,
        wall_s: f64,
        cpu_s: &[(String, f64)],
        timing: Option<&plant::process::Timing>,
    ) -> Self {
        let wall_s = wall_s.max(1e-9);
        let total: f64 = cpu_s.iter().map(|(_, c)| c).sum();
        let busiest = cpu_s
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or((String::new(), 0.0), |(n, c)| (n.clone(), c / wall_s));
        Self {
            ticks,
            late_ticks: timing.map_or(0, |t| t.late_ticks),
            missed: timing.map_or(0, |t| t.missed),
            wall_s,
            cores: total / wall_s,
            busiest,
        }
    }
}

pub fn execute(a: Args) -> Result<i32> {
    // Every size is a valid scenario before any fleet starts: a size this build cannot run is
    // refused at once, not after the smaller sizes have run.
    let sizes: Vec<(usize, Scenario, Scenario)> = a
        .followers
        .iter()
        .map(|&n| {
            let short = scenario(n, a.duration, a.record_every)
                .with_context(|| format!("--followers {n}"))?;
            let long = scenario(n, 2.0 * a.duration, a.record_every)
                .with_context(|| format!("--followers {n}"))?;
            Ok((n, short, long))
        })
        .collect::<Result<_>>()?;
    if sizes.is_empty() {
        bail!("--followers: no team size given");
    }
    let dir = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let rows = measure(&a, &sizes, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    print!("{}", table(&rows?, &a));
    Ok(0)
}

fn measure(a: &Args, sizes: &[(usize, Scenario, Scenario)], dir: &Path) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let busy = Busy::start(a.busy)?;
    let opts = launch::LaunchOptions {
        quiet: false,
        ..Default::default()
    };
    for (n, short, long) in sizes {
        let fleet = if a.in_process_only {
            None
        } else {
            busy.set(true);
            let f1 = launch::launch(short, &dir.join("short.mcap"), &opts)?;
            launch::outcome(&f1)?;
            let f2 = launch::launch(long, &dir.join("long.mcap"), &opts)?;
            launch::outcome(&f2)?;
            busy.set(false);
            let dt = f2.wall.as_secs_f64() - f1.wall.as_secs_f64();
            Some(FleetRates {
                ipc: (dt > 0.0).then(|| (long.ticks() - short.ticks()) as f64 / dt),
                sustained: f2
                    .timing
                    .as_ref()
                    .and_then(|t| Some((t.rate(), t.window_quantile(0.1)?))),
                rss_short: f1.peak_rss_kib,
                rss_long: f2.peak_rss_kib,
            })
        };

        let t0 = Instant::now();
        crate::inprocess::simulate(short, |_| {})?;
        let inproc = short.ticks() as f64 / t0.elapsed().as_secs_f64();
        let log = inprocess_with_log(short, &dir.join("inprocess.mcap"))?;

        let sockets = if a.no_sockets || a.in_process_only {
            None
        } else {
            Some(Sockets {
                split: split::run(short, dir)?,
                hub: sockets::run(short, dir)?,
            })
        };
        let realtime = if a.realtime {
            let rt = launch::LaunchOptions {
                realtime: true,
                ..opts.clone()
            };
            busy.set(true);
            let f = launch::launch(short, &dir.join("realtime.mcap"), &rt)?;
            busy.set(false);
            launch::outcome(&f)?;
            Some(Realtime::of(
                short.ticks(),
                f.wall.as_secs_f64(),
                &f.cpu_s,
                f.timing.as_ref(),
            ))
        } else {
            None
        };
        if let Some(keep) = &a.logs {
            let keep = keep.join(format!("{n}-followers"));
            keep_logs(dir, &keep)?;
            let toml = keep.join(format!("bench-{n}.toml"));
            std::fs::write(&toml, scenario_toml(*n, a.duration, a.record_every))
                .with_context(|| format!("--logs: writing {}", toml.display()))?;
        }
        let row = Row {
            n: *n,
            links: short.links().len(),
            fleet,
            inproc,
            log,
            sockets,
            realtime,
        };
        eprintln!(
            "{n:>2} followers: iceoryx2 {:>7} ticks/s (plant loop {}), in-process {:>8.0}, sockets {}",
            row.fleet
                .as_ref()
                .and_then(|f| f.ipc)
                .map_or("—".into(), |x| format!("{x:.0}")),
            row.fleet
                .as_ref()
                .and_then(|f| f.sustained)
                .map_or("—".into(), |(m, p)| format!("mean {m:.0}, p10 {p:.0}")),
            row.inproc,
            row.sockets.as_ref().map_or("—".into(), |s| format!(
                "{:.0} (fleet's processes), {:.0} (one hub)",
                s.split, s.hub
            ))
        );
        rows.push(row);
    }
    Ok(rows)
}

/// The in-process simulation writing the same log as the recorder would (every topic, every
/// tick): with the plain in-process rate, the recorder's own cost per tick, measured on one
/// thread without the bus.
fn inprocess_with_log(s: &Scenario, out: &Path) -> Result<LogCost> {
    let mut w = recorder::LogWriter::create(out, s, &crate::laws::of(s, &Default::default()))?;
    let mut failed = None;
    let t0 = Instant::now();
    crate::inprocess::simulate(s, |v| {
        if failed.is_some() {
            return;
        }
        let r = w
            .write_tick(&recorder::TickData {
                tick: v.tick,
                t: v.t,
                truth: v.truth,
                agents: v.outputs,
                links: v.links,
            })
            .and_then(|()| v.events.iter().try_for_each(|e| w.write_event(e)))
            .and_then(|()| v.assignments.iter().try_for_each(|a| w.write_assignment(a)));
        failed = r.err();
    })?;
    if let Some(e) = failed {
        return Err(e.into());
    }
    let (summary, _) = w.finish(recorder::Losses::default(), recorder::End::Complete)?;
    let messages: u64 = summary.messages.values().sum();
    Ok(LogCost {
        rate: s.ticks() as f64 / t0.elapsed().as_secs_f64(),
        messages_per_tick: messages as f64 / s.ticks().max(1) as f64,
    })
}

/// Copy every log in `dir` into `keep`.
fn keep_logs(dir: &Path, keep: &Path) -> Result<()> {
    std::fs::create_dir_all(keep)
        .with_context(|| format!("--logs: creating {}", keep.display()))?;
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "mcap") {
            let to = keep.join(p.file_name().expect("a file"));
            std::fs::copy(&p, &to).with_context(|| format!("--logs: writing {}", to.display()))?;
        }
    }
    Ok(())
}

/// A rate or a dash.
fn or_dash(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or_else(|| "—".to_string(), f)
}

fn table(rows: &[Row], a: &Args) -> String {
    let mut s = String::new();
    s += &format!(
        "Simulated {} s and {} s at 1 ms per tick; per-tick topics recorded every {} tick(s).\n",
        a.duration,
        2.0 * a.duration,
        a.record_every
    );
    if a.busy > 0 {
        s += &format!(
            "{} busy loop(s) ran beside the multi-process fleet (not beside the in-process runs).\n",
            a.busy
        );
    }
    s += "\n";
    s += "| followers | links | iceoryx2 fleet + recorder [ticks/s] | × real time | plant loop, mean [ticks/s] | plant loop, 10th-percentile 1000-tick window [ticks/s] | Unix sockets, the fleet's processes [ticks/s] | iceoryx2 / sockets | Unix sockets, one hub [ticks/s] | iceoryx2 / one hub | in-process [ticks/s] | in-process + log [ticks/s] | messages per tick | log writing [µs/tick] | log writing per car [µs/tick] |\n";
    s += "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        let f = r.fleet.as_ref();
        let ipc = f.and_then(|f| f.ipc);
        let sustained = f.and_then(|f| f.sustained);
        let split = r.sockets.as_ref().map(|s| s.split);
        let hub = r.sockets.as_ref().map(|s| s.hub);
        let log_us = 1e6 * (1.0 / r.log.rate - 1.0 / r.inproc).max(0.0);
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.1} | {:.2} |\n",
            r.n,
            r.links,
            or_dash(ipc, |x| format!("{x:.0}")),
            or_dash(ipc, |x| format!("{:.1}", x / 1000.0)),
            or_dash(sustained.map(|x| x.0), |x| format!("{x:.0}")),
            or_dash(sustained.map(|x| x.1), |x| format!("{x:.0}")),
            or_dash(split, |x| format!("{x:.0}")),
            or_dash(ipc.zip(split).map(|(i, s)| i / s), |x| format!("{x:.2}")),
            or_dash(hub, |x| format!("{x:.0}")),
            or_dash(ipc.zip(hub).map(|(i, s)| i / s), |x| format!("{x:.2}")),
            r.inproc,
            r.log.rate,
            r.log.messages_per_tick,
            log_us,
            log_us / r.n as f64,
        );
    }
    s += &growth(rows);
    if rows.iter().any(|r| r.realtime.is_some()) {
        s += &format!(
            "\nAt wall-clock pace (`fleet run --realtime`), {} simulated s:\n\n",
            a.duration
        );
        s += "| followers | ticks | late ticks (> 1 period behind) | missed deadlines | wall [s] | fleet CPU [cores] | busiest process [cores] |\n";
        s += "|---:|---:|---:|---:|---:|---:|---|\n";
        for r in rows {
            if let Some(rt) = &r.realtime {
                s += &format!(
                    "| {} | {} | {} | {} | {:.2} | {:.2} | {} {:.2} |\n",
                    r.n,
                    rt.ticks,
                    rt.late_ticks,
                    rt.missed,
                    rt.wall_s,
                    rt.cores,
                    rt.busiest.0,
                    rt.busiest.1
                );
            }
        }
    }
    if rows.iter().any(|r| r.fleet.is_some()) {
        s += "\nPeak resident memory per process, KiB (short run → long run):\n\n";
        s += "| followers | plant | channel | recorder | agent L | agent 1 |\n|---:|---:|---:|---:|---:|---:|\n";
    }
    for r in rows {
        let Some(f) = &r.fleet else { continue };
        let get =
            |v: &[(String, u64)], name: &str| v.iter().find(|(n, _)| n == name).map_or(0, |x| x.1);
        let cell = |name: &str| format!("{} → {}", get(&f.rss_short, name), get(&f.rss_long, name));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.n,
            cell("plant"),
            cell("channel"),
            cell("recorder"),
            cell("agent L"),
            cell("agent 1")
        );
    }
    s
}

/// How the fleet's per-tick wall time grows with the team: between consecutive sizes, and
/// between sizes four times apart (a recorder whose cost per car is linear keeps 16 → 64 cars at most ×4.5), by the difference
/// quotient and by the plant loop's mean.
fn growth(rows: &[Row]) -> String {
    let mut pairs: Vec<(usize, usize)> = (1..rows.len()).map(|j| (j - 1, j)).collect();
    for i in 0..rows.len() {
        for j in i + 1..rows.len() {
            if rows[j].n == 4 * rows[i].n && !pairs.contains(&(i, j)) {
                pairs.push((i, j));
            }
        }
    }
    let cost = |r: &Row| {
        let f = r.fleet.as_ref()?;
        Some((f.ipc.map(|x| 1.0 / x), f.sustained.map(|(m, _)| 1.0 / m)))
    };
    let mut s = String::new();
    for (i, j) in pairs {
        let (Some((qa, la)), Some((qb, lb))) = (cost(&rows[i]), cost(&rows[j])) else {
            continue;
        };
        if s.is_empty() {
            s += "\nPer-tick wall time of the fleet, growth with the team:\n\n";
            s += "| followers | team × | by the difference quotient | by the plant loop's mean |\n|---|---:|---:|---:|\n";
        }
        let ratio = |a: Option<f64>, b: Option<f64>| {
            or_dash(a.zip(b).map(|(a, b)| b / a), |x| format!("×{x:.2}"))
        };
        s += &format!(
            "| {} → {} | ×{:.2} | {} | {} |\n",
            rows[i].n,
            rows[j].n,
            rows[j].n as f64 / rows[i].n as f64,
            ratio(qa, qb),
            ratio(la, lb)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fleets_cpu_is_every_process_over_the_wall_time() {
        let cpu = [("plant".to_string(), 0.5), ("recorder".to_string(), 1.5)];
        let timing = plant::process::Timing {
            missed: 3,
            late_ticks: 7,
            ..Default::default()
        };
        let r = Realtime::of(2000, 2.0, &cpu, Some(&timing));
        assert!((r.cores - 1.0).abs() < 1e-12);
        assert_eq!(r.busiest.0, "recorder");
        assert!((r.busiest.1 - 0.75).abs() < 1e-12);
        assert_eq!((r.missed, r.late_ticks, r.ticks), (3, 7, 2000));
    }
}
