//! `fleet soak`: run a large fleet for a long time as real processes and show that nothing grows.
//!
//! A fleet that leaks a few bytes a tick, or a shared-memory segment per reconnect, passes every
//! short test and then fails an hour into an experiment. This command runs the bench's fleet
//! (`n` followers in two columns behind a line-driving leader, chain graph, QCar noise — the same
//! builder as `fleet bench`, so the numbers compare) through the ordinary launcher, and every few
//! seconds of wall time samples what the run holds: each process's resident memory
//! (`/proc/PID/status`) and the run's entries in /dev/shm (and iceoryx2's root directory): how
//! many, their apparent size and the bytes actually allocated to them.
//!
//! A process's memory is judged as its *private* resident set, VmRSS − RssShmem: VmRSS also
//! counts every shared-memory page the process has touched, so a queue that fills up once (the
//! recorder falling behind and back-pressure holding samples) raises the VmRSS of every process
//! that maps it by the same amount, though nothing was allocated. Those pages are the run's
//! /dev/shm, judged there: its entries and their apparent size (what a leaked or re-created
//! segment adds) must not grow at all; the allocated pages are shown, bounded by the apparent
//! size.
//!
//! The verdict is taken over the running phase, the samples at which every process of the run
//! is alive (connecting and tearing down move memory legitimately; they are shown, not judged),
//! which must hold at least [`MIN_RUNNING`] samples: each process's private memory at the end
//! (the largest sample of the phase's last quarter) exceeds the largest sample of its second
//! quarter (the first allocations are over by then) by at most the tolerance; the run's shared
//! memory gains no entry and no byte between those quarters; nothing of the run is left in
//! /dev/shm once it has ended; and the run itself succeeded, no process of it dying on the way
//! (the fleet carries on without a dead agent, but the running phase ends there). Any failure:
//! exit status 1.
//!
//! The processes are found as this process's children (the launcher spawns every role itself),
//! the run's iceoryx2 prefix from their command lines, so the launcher needs no hook for this.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::cmd::{EXIT_FAILED, procs};
use crate::launch;

/// Arguments of `fleet soak`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Followers (a virtual leader agent runs beside them).
    #[arg(long, default_value_t = 16)]
    pub followers: usize,
    /// Simulated seconds.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Wall-clock seconds between samples.
    #[arg(long, default_value_t = 2.0)]
    pub sample_every: f64,
    /// Largest growth allowed between the second quarter and the end, per process (VmRSS) and
    /// for the run's shared memory, KiB.
    #[arg(long, default_value_t = 1024)]
    pub tolerance_kib: u64,
    /// Record the per-tick topics every this many ticks (1: every tick, as `fleet run`).
    #[arg(long, default_value_t = 1)]
    pub record_every: u64,
    /// Keep the log here (default: a temporary file, removed after the run).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every sample here as CSV (t, process, VmRSS, RssAnon, RssShmem in KiB; the
    /// run's shared memory as process `/dev/shm`: entries, apparent and allocated KiB).
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// Fewest samples of the running phase a verdict is taken on (two per quarter).
pub const MIN_RUNNING: usize = 8;

/// One process's memory at one sample, KiB.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mem {
    /// VmRSS.
    pub rss: u64,
    /// RssAnon.
    pub anon: u64,
    /// RssShmem: the shared-memory pages this process has touched.
    pub shmem: u64,
}

impl Mem {
    /// What this process holds alone: VmRSS less the shared-memory pages it has touched, which
    /// every process mapping a segment counts again and which belong to the run's /dev/shm.
    pub fn private(&self) -> u64 {
        self.rss.saturating_sub(self.shmem)
    }
}

/// The run's shared memory at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shm {
    /// Entries (files and directories) whose name starts with the run's prefix.
    pub entries: u64,
    /// Their apparent size, bytes.
    pub bytes: u64,
    /// Bytes actually allocated to them (st_blocks × 512).
    pub allocated: u64,
}

/// Everything seen at one instant of the run.
#[derive(Debug, Clone, Default)]
pub struct Sample {
    /// Wall time since the launch, s.
    pub t: f64,
    /// Live (not yet exited) processes of the run by label (`plant`, `agent 3`, …).
    pub procs: BTreeMap<String, Mem>,
    /// The run's shared memory (default until the prefix is known).
    pub shm: Shm,
}

/// The first, last and largest value of a series, and the growth the verdict judges.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Process label, `total`, or a `/dev/shm …` quantity.
    pub name: String,
    /// First sample.
    pub first: u64,
    /// Last sample.
    pub last: u64,
    /// Largest sample.
    pub max: u64,
    /// Largest sample of the running phase's second quarter.
    pub q2: u64,
    /// Largest sample of the running phase's last quarter.
    pub q4: u64,
    /// The growth allowed (None: shown, not judged).
    pub limit: Option<u64>,
    /// A further column: VmRSS first → last for a process.
    pub note: String,
}

impl Row {
    /// Growth from the second quarter to the end (never negative).
    pub fn growth(&self) -> u64 {
        self.q4.saturating_sub(self.q2)
    }
    /// Whether it grew beyond its limit.
    pub fn failed(&self) -> bool {
        self.limit.is_some_and(|l| self.growth() > l)
    }
}

/// The soak's judgement of its samples.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// One row per process (private resident memory, KiB), their sum, then the run's shared
    /// memory (entries, apparent and allocated KiB).
    pub rows: Vec<Row>,
    /// Why it failed; empty: it passed.
    pub failures: Vec<String>,
}

/// The fraction `q` of the way through the running phase `[a, b]`.
fn at(q: f64, (a, b): (f64, f64)) -> f64 {
    a + q * (b - a)
}

/// Summarize a series of (time, value) into a [`Row`]; quarters are those of the running phase
/// `run` (every process alive), so start-up and shutdown, when memory legitimately moves
/// (connecting, tearing down), are shown but not judged.
fn row(name: &str, series: &[(f64, u64)], run: (f64, f64), limit: Option<u64>) -> Option<Row> {
    let (first, last) = (series.first()?.1, series.last()?.1);
    let within = |a: f64, b: f64| {
        series
            .iter()
            .filter(|(t, _)| *t >= at(a, run) && *t <= at(b, run))
            .map(|&(_, v)| v)
            .max()
    };
    Some(Row {
        name: name.into(),
        first,
        last,
        max: series.iter().map(|&(_, v)| v).max()?,
        q2: within(0.25, 0.5)?,
        q4: within(0.75, 1.0)?,
        limit,
        note: String::new(),
    })
}

/// Judge the samples of a run: each process's private resident memory may grow by at most
/// `tolerance_kib` from the running phase's second quarter to its end; the run's shared memory
/// may gain no entry and no byte of apparent size (its allocated pages, bounded by that size,
/// are shown); `leftovers` are the run's entries still present after it ended.
pub fn judge(samples: &[Sample], tolerance_kib: u64, leftovers: &[String]) -> Verdict {
    let mut failures = Vec::new();
    let mut rows = Vec::new();
    let mut names: Vec<&String> = samples.iter().flat_map(|s| s.procs.keys()).collect();
    names.sort_by_key(|n| order(n));
    names.dedup();
    // The running phase: from the first to the last sample at which every process was alive.
    let full: Vec<f64> = samples
        .iter()
        .filter(|s| s.procs.len() == names.len())
        .map(|s| s.t)
        .collect();
    let run = (
        full.first().copied().unwrap_or(0.0),
        full.last().copied().unwrap_or(0.0),
    );
    if full.len() < MIN_RUNNING {
        failures.push(format!(
            "only {} samples with every process alive, fewer than {MIN_RUNNING}: sample more often (--sample-every) or run longer",
            full.len()
        ));
    }
    let series = |f: &dyn Fn(&Sample) -> Option<u64>| -> Vec<(f64, u64)> {
        samples.iter().filter_map(|s| Some((s.t, f(s)?))).collect()
    };
    for name in names {
        let rss = series(&|s| s.procs.get(name).map(|m| m.rss));
        let private = series(&|s| s.procs.get(name).map(Mem::private));
        if let Some(mut r) = row(name, &private, run, Some(tolerance_kib)) {
            r.note = format!("{} → {}", rss[0].1, rss[rss.len() - 1].1);
            rows.push(r);
        }
    }
    let total =
        series(&|s| (!s.procs.is_empty()).then(|| s.procs.values().map(Mem::private).sum()));
    rows.extend(row("total", &total, run, None));
    let shm = |f: fn(&Shm) -> u64| series(&|s| (s.shm.entries > 0).then(|| f(&s.shm)));
    for (name, values, limit) in [
        ("/dev/shm entries", shm(|m| m.entries), Some(0)),
        ("/dev/shm apparent KiB", shm(|m| m.bytes / 1024), Some(0)),
        ("/dev/shm allocated KiB", shm(|m| m.allocated / 1024), None),
    ] {
        rows.extend(row(name, &values, run, limit));
    }
    if !rows.iter().any(|r| r.name.starts_with("/dev/shm")) && !full.is_empty() {
        failures.push("/dev/shm: the run's shared memory was never seen".into());
    }
    for r in rows.iter().filter(|r| r.failed()) {
        failures.push(format!(
            "{}: grew {} (KiB or entries) from the second quarter of the run to its end, more than {}",
            r.name,
            r.growth(),
            r.limit.unwrap_or(0)
        ));
    }
    if !leftovers.is_empty() {
        failures.push(format!(
            "left after the run: {} ({} entries)",
            leftovers.join(", "),
            leftovers.len()
        ));
    }
    Verdict { rows, failures }
}

/// Launch order: plant, channel, recorder, agent L, agents by number.
fn order(name: &str) -> (u32, u64) {
    match name {
        "plant" => (0, 0),
        "channel" => (1, 0),
        "recorder" => (2, 0),
        _ => match name.strip_prefix("agent ") {
            Some("L") => (3, 0),
            Some(n) => (4, n.parse().unwrap_or(u64::MAX)),
            None => (5, 0),
        },
    }
}

/// The markdown table of a verdict.
pub fn table(v: &Verdict) -> String {
    let mut s = String::from(
        "| process: private RSS [KiB] | first | last | max | 2nd-quarter max | last-quarter max | growth | VmRSS first → last |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in &v.rows {
        let flag = if r.failed() { " ✗" } else { "" };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {}{flag} | {} |\n",
            r.name,
            r.first,
            r.last,
            r.max,
            r.q2,
            r.q4,
            r.growth(),
            if r.note.is_empty() { "—" } else { &r.note }
        );
    }
    s
}

/// VmRSS and RssAnon of a live process; None once it has exited (a zombie has no memory).
fn mem(pid: u32) -> Option<Mem> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
    };
    Some(Mem {
        rss: field("VmRSS:")?,
        anon: field("RssAnon:").unwrap_or(0),
        shmem: field("RssShmem:").unwrap_or(0),
    })
}

fn shm(prefix: &str) -> Shm {
    use std::os::unix::fs::MetadataExt;
    let es: Vec<_> = plant::bus::leftovers(prefix)
        .into_iter()
        .filter_map(|p| std::fs::symlink_metadata(&p).ok())
        .collect();
    Shm {
        entries: es.len() as u64,
        bytes: es.iter().map(|m| m.len()).sum(),
        allocated: es.iter().map(|m| m.blocks() * 512).sum(),
    }
}

fn sample(t0: Instant, prefix: &mut Option<String>) -> Sample {
    let mut s = Sample {
        t: t0.elapsed().as_secs_f64(),
        ..Default::default()
    };
    for (pid, args) in procs::children_of(std::process::id()) {
        if prefix.is_none() {
            *prefix = procs::flag(&args, "--prefix").map(str::to_string);
        }
        if let (Some(l), Some(m)) = (procs::label(&args), mem(pid)) {
            s.procs.insert(l, m);
        }
    }
    if let Some(p) = prefix.as_deref() {
        s.shm = shm(p);
    }
    s
}

/// Every sample as CSV, for plotting.
fn csv(samples: &[Sample]) -> String {
    let mut s = String::from("t_s,process,a,b,c\n");
    for smp in samples {
        for (name, m) in &smp.procs {
            s += &format!("{:.3},{name},{},{},{}\n", smp.t, m.rss, m.anon, m.shmem);
        }
        let sh = smp.shm;
        s += &format!(
            "{:.3},/dev/shm,{},{},{}\n",
            smp.t,
            sh.entries,
            sh.bytes / 1024,
            sh.allocated / 1024
        );
    }
    s
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find_map(|l| l.strip_prefix("model name"))
                .map(|m| m.trim_start_matches([' ', '\t', ':']).to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!("{cpu}, {cores} cores, Linux {}", kernel.trim())
}

pub fn execute(a: Args) -> Result<i32> {
    if !(a.sample_every.is_finite() && a.sample_every > 0.0) {
        return Err(super::InputError(format!(
            "--sample-every: must be a positive number of seconds, got {}",
            a.sample_every
        ))
        .into());
    }
    let s = super::bench::scenario(a.followers, a.duration, a.record_every)?;
    let tmp = std::env::temp_dir().join(format!("fleet-soak-{}", std::process::id()));
    let out = match &a.out {
        Some(p) => p.clone(),
        None => {
            std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
            tmp.join("soak.mcap")
        }
    };
    eprintln!(
        "fleet soak: {} followers, {} s simulated ({} ticks), a sample every {} s; {}",
        a.followers,
        a.duration,
        s.ticks(),
        a.sample_every,
        machine()
    );
    let t0 = Instant::now();
    let run = {
        let (s, out) = (s.clone(), out.clone());
        std::thread::spawn(move || launch::launch(&s, &out, &launch::LaunchOptions::default()))
    };
    let mut prefix = None;
    let mut samples = Vec::new();
    let every = Duration::from_secs_f64(a.sample_every);
    let mut next = t0;
    while !run.is_finished() {
        if Instant::now() >= next {
            let smp = sample(t0, &mut prefix);
            if !smp.procs.is_empty() {
                samples.push(smp);
            }
            next += every;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let finished = run
        .join()
        .map_err(|_| anyhow::anyhow!("the launcher thread panicked"))??;
    let wall = t0.elapsed().as_secs_f64();
    let leftovers: Vec<String> = prefix
        .as_deref()
        .map(|p| {
            plant::bus::leftovers(p)
                .iter()
                .map(|path| path.display().to_string())
                .collect()
        })
        .unwrap_or_default();
    if a.out.is_none() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    if let Some(path) = &a.csv {
        std::fs::write(path, csv(&samples))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let mut verdict = judge(&samples, a.tolerance_kib, &leftovers);
    if let Err(e) = launch::outcome(&finished) {
        verdict.failures.insert(0, format!("the run failed: {e}"));
    }
    // The fleet carries on without a dead agent, but the soak's running phase ends with it: what
    // came after was never judged.
    for c in &finished.casualties {
        verdict.failures.push(format!(
            "{c}: the running phase, and so the verdict, ends there"
        ));
    }
    let shm_last = samples
        .iter()
        .rev()
        .find(|s| s.shm.entries > 0)
        .map(|s| s.shm);
    println!(
        "{} followers, {} s simulated in {wall:.1} s wall ({:.0} ticks/s), {} samples every {} s; tolerance {} KiB.\n",
        a.followers,
        a.duration,
        s.ticks() as f64 / wall,
        samples.len(),
        a.sample_every,
        a.tolerance_kib
    );
    print!("{}", table(&verdict));
    if let Some(sh) = shm_last {
        println!(
            "\nThe run's shared memory at its last sample: {} entries, {:.1} MiB apparent, {:.1} MiB allocated; after the run: {} entries.",
            sh.entries,
            sh.bytes as f64 / (1 << 20) as f64,
            sh.allocated as f64 / (1 << 20) as f64,
            leftovers.len()
        );
    }
    if verdict.failures.is_empty() {
        println!("\nsoak: PASS");
        Ok(0)
    } else {
        println!("\nsoak: FAIL");
        for f in &verdict.failures {
            println!("- {f}");
        }
        Ok(EXIT_FAILED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::procs::{flag, label};

    /// A run of `n` samples, one a second, of three processes whose VmRSS is `f(t)`.
    fn run(n: usize, f: impl Fn(f64) -> u64, entries: u64) -> Vec<Sample> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                let procs = ["plant", "agent 1", "agent L"]
                    .iter()
                    .map(|p| {
                        (
                            p.to_string(),
                            Mem {
                                rss: f(t),
                                anon: 1,
                                shmem: 10,
                            },
                        )
                    })
                    .collect();
                Sample {
                    t,
                    procs,
                    shm: Shm {
                        entries,
                        bytes: 1 << 20,
                        allocated: 1 << 20,
                    },
                }
            })
            .collect()
    }

    #[test]
    fn flat_memory_passes_and_rows_come_in_launch_order() {
        // Start-up growth in the first quarter is not judged.
        let v = judge(
            &run(40, |t| if t < 5.0 { 1000 } else { 9000 }, 30),
            1024,
            &[],
        );
        assert!(v.failures.is_empty(), "{:?}", v.failures);
        let names: Vec<&str> = v.rows.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "plant",
                "agent L",
                "agent 1",
                "total",
                "/dev/shm entries",
                "/dev/shm apparent KiB",
                "/dev/shm allocated KiB"
            ]
        );
        assert_eq!((v.rows[0].first, v.rows[0].max), (1000 - 10, 9000 - 10));
        assert_eq!(v.rows[3].last, 3 * (9000 - 10));
        assert_eq!(v.rows[0].note, "1000 → 9000");
    }

    #[test]
    fn private_growth_beyond_the_tolerance_fails_naming_the_process() {
        // 100 KiB per second: 2 000 KiB between the quarters of a 40 s run.
        let v = judge(&run(41, |t| 8000 + 100 * t as u64, 30), 1024, &[]);
        assert_eq!(v.failures.len(), 3, "{:?}", v.failures);
        assert!(
            v.failures[0].starts_with("plant: grew 2000"),
            "{:?}",
            v.failures
        );
        assert!(table(&v).contains("| 2000 ✗ |"), "{}", table(&v));
        let v = judge(&run(41, |t| 8000 + 100 * t as u64, 30), 4096, &[]);
        assert!(v.failures.is_empty(), "{:?}", v.failures);
    }

    #[test]
    fn touched_shared_pages_are_not_a_process_leak() {
        // Every process's VmRSS jumps by 19 MiB of shared pages at once: no private growth.
        let mut samples = run(40, |_| 9000, 30);
        for s in &mut samples[30..] {
            s.procs.values_mut().for_each(|m| {
                m.rss += 19 << 10;
                m.shmem += 19 << 10;
            });
            s.shm.allocated += 19 << 20;
        }
        let v = judge(&samples, 1024, &[]);
        assert!(v.failures.is_empty(), "{:?}", v.failures);
        assert_eq!(v.rows[6].growth(), 19 << 10);
    }

    #[test]
    fn growing_or_leftover_shared_memory_fails() {
        let mut samples = run(40, |_| 5000, 30);
        samples[35].shm.entries = 31;
        let v = judge(&samples, 1024, &[]);
        assert_eq!(v.failures.len(), 1, "{:?}", v.failures);
        assert!(
            v.failures[0].starts_with("/dev/shm entries: grew 1"),
            "{:?}",
            v.failures
        );
        let mut samples = run(40, |_| 5000, 30);
        samples[39].shm.bytes += 4096;
        assert_eq!(judge(&samples, 1024, &[]).failures.len(), 1);
        let v = judge(&run(40, |_| 5000, 30), 1024, &["/dev/shm/fleet1x_a".into()]);
        assert!(
            v.failures[0].contains("/dev/shm/fleet1x_a"),
            "{:?}",
            v.failures
        );
    }

    #[test]
    fn nothing_sampled_is_a_failure_not_a_pass() {
        assert!(!judge(&[], 1024, &[]).failures.is_empty());
        // A process seen only at start-up leaves no running phase to judge.
        let mut samples = run(40, |_| 5000, 30);
        samples[0].procs.insert("recorder".into(), Mem::default());
        let v = judge(&samples, 1024, &[]);
        assert!(
            v.failures[0].starts_with("only 1 samples"),
            "{:?}",
            v.failures
        );
        // Shutdown (after the plant has gone) is shown but not judged.
        let mut samples = run(40, |_| 5000, 30);
        for s in &mut samples[36..] {
            s.procs.remove("plant");
            s.procs.values_mut().for_each(|m| m.rss = 9000);
        }
        let v = judge(&samples, 1024, &[]);
        assert!(v.failures.is_empty(), "{:?}", v.failures);
        assert_eq!(v.rows[1].max, 9000 - 10);
    }

    #[test]
    fn labels_come_from_command_lines() {
        let args = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        assert_eq!(
            label(&args(
                "fleet agent --vehicle 7 --prefix p_ --scenario s.json"
            )),
            Some("agent 7".into())
        );
        assert_eq!(label(&args("fleet plant --realtime")), Some("plant".into()));
        assert_eq!(
            flag(
                &args("fleet recorder --prefix fleet9x_ --out o"),
                "--prefix"
            ),
            Some("fleet9x_")
        );
        assert!(order("agent 10") > order("agent 9"));
    }
}
