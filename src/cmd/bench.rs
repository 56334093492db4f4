//! `fleet bench`: ticks per second of the fleet, three ways, for several team sizes.
//!
//! 1. **iceoryx2**: the real multi-process fleet with the recorder on, as `fleet run` starts it.
//!    The rate is the difference quotient of two runs (D and 2D simulated seconds), so process
//!    start-up, connection and the report do not count; each process's peak resident memory is
//!    given for both runs, which shows it does not grow with the run's length. Beside it, the
//!    plant's own clock of the longer run (`plant::process::Timing`): its mean tick rate, and
//!    the 10th percentile of its 1000-tick windows, i.e. the pace the fleet sustains 90 % of the
//!    time.
//! 2. **in-process**: the same simulation with every law called directly ([`fleet::inprocess`]):
//!    the price of the numerics alone; and the same again writing the log through
//!    `recorder::LogWriter` on one thread, the recorder's own cost per tick.
//! 3. **Unix sockets**: the same lock-step over plain blocking Unix stream sockets — the plant and
//!    the channel in this process, one agent process per vehicle (`fleet bench-agent`), no
//!    recorder — the baseline iceoryx2 has to beat.
//!
//! `--busy N` runs N busy loops beside the multi-process fleet (1.), as two `yes > /dev/null` in
//! the same session would: the fleet on a machine that something else keeps busy.
//!
//! Speed is measured here, never asserted in a test.

use std::io::{BufReader, BufWriter, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result};
use plant::Scenario;
use plant::bus::{AgentOutput, Broadcast, LinkSample, Measured, VehicleId};

use crate::launch;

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
    /// Busy loops to run beside the multi-process fleet (threads of this process that never
    /// pause, like `yes > /dev/null`): the fleet on a machine that something else keeps busy.
    #[arg(long, default_value_t = 0)]
    pub busy: usize,
}

/// Threads that keep CPUs busy while switched on, like `yes > /dev/null`.
///
/// IMPORTANT: started before the first fleet: a thread inherits its creator's scheduler slice,
/// and the launcher asks for a short one (`plant::bus::ask_for_short_slices`), which a busy loop
/// of someone else's would not have.
struct Busy {
    on: std::sync::Arc<std::sync::atomic::AtomicU8>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

const IDLE: u8 = 0;
const SPIN: u8 = 1;
const STOP: u8 = 2;

impl Busy {
    fn start(n: usize) -> Self {
        use std::sync::atomic::{AtomicU8, Ordering};
        let on = std::sync::Arc::new(AtomicU8::new(IDLE));
        let threads = (0..n)
            .map(|_| {
                let on = on.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    loop {
                        match on.load(Ordering::Relaxed) {
                            SPIN => x = std::hint::black_box(x.wrapping_add(1)),
                            IDLE => std::thread::sleep(std::time::Duration::from_millis(1)),
                            _ => return,
                        }
                    }
                })
            })
            .collect();
        Self { on, threads }
    }

    fn set(&self, spin: bool) {
        let v = if spin { SPIN } else { IDLE };
        self.on.store(v, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.on.store(STOP, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// A bench scenario: `n` followers in two columns behind a virtual leader on a straight line,
/// each hearing the leader and its neighbours in the column order (a chain graph), QCar noise.
pub fn scenario(n: usize, duration: f64, record_every: u64) -> Result<Scenario> {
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
    let path = PathBuf::from(format!("bench-{n}.toml"));
    let s = Scenario::parse(&t, &path)?;
    s.validate(&path)?;
    Ok(s)
}

struct Row {
    n: usize,
    links: usize,
    /// The difference quotient; `None` when the longer run took no longer than the shorter
    /// (a machine busy enough to swamp start-up, where the quotient means nothing).
    ipc: Option<f64>,
    /// The long run's plant loop: mean rate and 10th-percentile window rate.
    sustained: Option<(f64, f64)>,
    inproc: f64,
    inproc_log: f64,
    sockets: Option<f64>,
    rss_short: Vec<(String, u64)>,
    rss_long: Vec<(String, u64)>,
}

pub fn execute(a: Args) -> Result<i32> {
    let dir = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut rows = Vec::new();
    let busy = Busy::start(a.busy);
    for &n in &a.followers {
        let short = scenario(n, a.duration, a.record_every)?;
        let long = scenario(n, 2.0 * a.duration, a.record_every)?;
        let opts = launch::LaunchOptions {
            quiet: false,
            ..Default::default()
        };
        busy.set(true);
        let f1 = launch::launch(&short, &dir.join("short.mcap"), &opts)?;
        launch::outcome(&f1)?;
        let f2 = launch::launch(&long, &dir.join("long.mcap"), &opts)?;
        launch::outcome(&f2)?;
        busy.set(false);
        let dt = f2.wall.as_secs_f64() - f1.wall.as_secs_f64();
        let ipc = (dt > 0.0).then(|| (long.ticks() - short.ticks()) as f64 / dt);
        let sustained = f2
            .timing
            .as_ref()
            .and_then(|t| Some((t.rate(), t.window_quantile(0.1)?)));

        let t0 = Instant::now();
        fleet::inprocess::simulate(&short, |_| {})?;
        let inproc = short.ticks() as f64 / t0.elapsed().as_secs_f64();
        let inproc_log = inprocess_with_log(&short, &dir.join("inprocess.mcap"))?;

        let sockets = if a.no_sockets {
            None
        } else {
            Some(sockets(&short, &dir)?)
        };
        let row = Row {
            n,
            links: short.links().len(),
            ipc,
            sustained,
            inproc,
            inproc_log,
            sockets,
            rss_short: f1.peak_rss_kib,
            rss_long: f2.peak_rss_kib,
        };
        eprintln!(
            "{n:>2} followers: iceoryx2 {:>7} ticks/s (plant loop {}), in-process {:>8.0}, sockets {}",
            row.ipc.map_or("—".into(), |x| format!("{x:.0}")),
            row.sustained
                .map_or("—".into(), |(m, p)| format!("mean {m:.0}, p10 {p:.0}")),
            row.inproc,
            row.sockets.map_or("—".into(), |s| format!("{s:.0}"))
        );
        rows.push(row);
    }
    let _ = std::fs::remove_dir_all(&dir);
    print!("{}", table(&rows, &a));
    Ok(0)
}

/// Ticks per second of the in-process simulation writing the same log as the recorder would
/// (every topic, every tick): with the plain in-process rate, the recorder's own cost per tick,
/// measured on one thread without the bus.
fn inprocess_with_log(s: &Scenario, out: &std::path::Path) -> Result<f64> {
    let mut w = recorder::LogWriter::create(out, s, &crate::laws::of(s))?;
    let mut failed = None;
    let t0 = Instant::now();
    fleet::inprocess::simulate(s, |v| {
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
    w.finish(recorder::Losses::default(), recorder::End::Complete)?;
    Ok(s.ticks() as f64 / t0.elapsed().as_secs_f64())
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
    s += "| followers | links | iceoryx2 fleet + recorder [ticks/s] | × real time | plant loop, mean [ticks/s] | plant loop, 10th-percentile 1000-tick window [ticks/s] | in-process [ticks/s] | in-process + log [ticks/s] | log writing [µs/tick] | Unix sockets, no recorder [ticks/s] |\n";
    s += "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        let (mean, p10) = r
            .sustained
            .map_or(("—".to_string(), "—".to_string()), |(m, p)| {
                (format!("{m:.0}"), format!("{p:.0}"))
            });
        let (ipc, real) = r.ipc.map_or(("—".to_string(), "—".to_string()), |x| {
            (format!("{x:.0}"), format!("{:.1}", x / 1000.0))
        });
        s += &format!(
            "| {} | {} | {ipc} | {real} | {mean} | {p10} | {:.0} | {:.0} | {:.1} | {} |\n",
            r.n,
            r.links,
            r.inproc,
            r.inproc_log,
            1e6 * (1.0 / r.inproc_log - 1.0 / r.inproc).max(0.0),
            r.sockets.map_or("—".into(), |x| format!("{x:.0}"))
        );
    }
    s += "\nPeak resident memory per process, KiB (short run → long run):\n\n";
    s += "| followers | plant | channel | recorder | agent L | agent 1 |\n|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        let get =
            |v: &[(String, u64)], name: &str| v.iter().find(|(n, _)| n == name).map_or(0, |x| x.1);
        let cell = |name: &str| format!("{} → {}", get(&r.rss_short, name), get(&r.rss_long, name));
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

// --- The Unix-socket lock-step -------------------------------------------------------------

/// Arguments of the hidden `fleet bench-agent` role.
#[derive(clap::Args, Debug)]
pub struct AgentArgs {
    /// The hub's socket.
    #[arg(long)]
    socket: PathBuf,
    /// The resolved scenario (JSON).
    #[arg(long)]
    scenario: PathBuf,
    /// Vehicle id (0 = leader).
    #[arg(long)]
    vehicle: u32,
}

const END: u64 = u64::MAX;

fn put(w: &mut impl Write, xs: &[f64]) -> std::io::Result<()> {
    for x in xs {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

fn get<const N: usize>(r: &mut impl Read) -> std::io::Result<[f64; N]> {
    let mut b = [0u8; 8];
    let mut out = [0.0; N];
    for x in out.iter_mut() {
        r.read_exact(&mut b)?;
        *x = f64::from_le_bytes(b);
    }
    Ok(out)
}

fn broadcast_to(b: &Broadcast) -> [f64; 15] {
    [
        b.x,
        b.y,
        b.phi,
        b.psi,
        b.v,
        b.w,
        b.vel[0],
        b.vel[1],
        b.acc[0],
        b.acc[1],
        b.health,
        b.fault_estimate[0],
        b.fault_estimate[1],
        b.slot as f64,
        b.team as f64,
    ]
}

fn broadcast_from(x: &[f64]) -> Broadcast {
    Broadcast {
        x: x[0],
        y: x[1],
        phi: x[2],
        psi: x[3],
        v: x[4],
        w: x[5],
        vel: [x[6], x[7]],
        acc: [x[8], x[9]],
        health: x[10],
        fault_estimate: [x[11], x[12]],
        slot: x[13] as i32,
        team: x[14] as u32,
    }
}

/// The agent side: read (tick, measurement, links of tick − 1), step, answer (τ, broadcast).
pub fn agent(a: AgentArgs) -> Result<i32> {
    let s: Scenario = serde_json::from_slice(&std::fs::read(&a.scenario)?)?;
    let mut agent = agents::runtime::Agent::new(&s, a.vehicle)?;
    let stream = UnixStream::connect(&a.socket).context("connecting to the bench hub")?;
    let mut r = BufReader::new(stream.try_clone()?);
    let mut w = BufWriter::new(stream);
    w.write_all(&a.vehicle.to_le_bytes())?;
    w.flush()?;
    let mut links = Vec::new();
    loop {
        let [tick, n_links] = get::<2>(&mut r)?;
        let tick = tick.to_bits();
        if tick == END {
            return Ok(0);
        }
        let m = get::<8>(&mut r)?;
        links.clear();
        for _ in 0..n_links as usize {
            let l = get::<21>(&mut r)?;
            links.push(LinkSample {
                from: l[0] as u32,
                to: l[1] as u32,
                faded: l[2] as u32,
                valid: l[3] as u32,
                delta: l[4],
                delta_mean: l[5],
                sent: Broadcast::default(),
                received: broadcast_from(&l[6..]),
            });
        }
        if tick > 0 {
            agent.hear(tick - 1, &links);
        }
        let meas = Measured {
            vehicle: m[0] as u32,
            motors_on: m[1] as u32,
            x: m[2],
            y: m[3],
            phi: m[4],
            psi: m[5],
            v: m[6],
            w: m[7],
        };
        let (out, _, _) = agent.step(tick, meas);
        put(&mut w, &[out.tau[0], out.tau[1], out.motors_on as f64])?;
        put(&mut w, &broadcast_to(&out.state))?;
        w.flush()?;
    }
}

fn sockets(s: &Scenario, dir: &std::path::Path) -> Result<f64> {
    let sock = dir.join("hub.sock");
    let _ = std::fs::remove_file(&sock);
    let listener = UnixListener::bind(&sock)?;
    let scen = dir.join("scenario.json");
    std::fs::write(&scen, serde_json::to_vec(s)?)?;
    let exe = std::env::current_exe()?;
    let ids = s.vehicle_ids();
    let mut children: Vec<Child> = Vec::new();
    for &id in &ids {
        children.push(
            Command::new(&exe)
                .args(["bench-agent", "--vehicle", &id.to_string()])
                .arg("--socket")
                .arg(&sock)
                .arg("--scenario")
                .arg(&scen)
                .stdin(Stdio::null())
                .spawn()?,
        );
    }
    let mut conns: Vec<Option<(BufReader<UnixStream>, BufWriter<UnixStream>)>> =
        (0..ids.len()).map(|_| None).collect();
    for _ in &ids {
        let (stream, _) = listener.accept()?;
        let mut id = [0u8; 4];
        (&stream).read_exact(&mut id)?;
        let id = u32::from_le_bytes(id) as usize;
        conns[id] = Some((BufReader::new(stream.try_clone()?), BufWriter::new(stream)));
    }
    let mut conns: Vec<_> = conns
        .into_iter()
        .map(|c| c.expect("every agent connected"))
        .collect();
    let mut sim = plant::Sim::new(s);
    let schedule = channel::Schedule::new(s);
    let links = s.links();
    let mut samples: Vec<LinkSample> = Vec::new();
    let mut outputs = vec![AgentOutput::default(); ids.len()];
    let t0 = Instant::now();
    for k in 0..s.ticks() {
        let t = k as f64 * s.timing.control_period_s;
        let meas = sim.measurements();
        for (id, (_, w)) in conns.iter_mut().enumerate() {
            let mine: Vec<&LinkSample> = samples.iter().filter(|l| l.to as usize == id).collect();
            put(w, &[f64::from_bits(k), mine.len() as f64])?;
            let m = meas[id];
            put(
                w,
                &[
                    m.vehicle as f64,
                    m.motors_on as f64,
                    m.x,
                    m.y,
                    m.phi,
                    m.psi,
                    m.v,
                    m.w,
                ],
            )?;
            for l in mine {
                put(
                    w,
                    &[
                        l.from as f64,
                        l.to as f64,
                        l.faded as f64,
                        l.valid as f64,
                        l.delta,
                        l.delta_mean,
                    ],
                )?;
                put(w, &broadcast_to(&l.received))?;
            }
            w.flush()?;
        }
        for (id, (r, _)) in conns.iter_mut().enumerate() {
            let c = get::<3>(r)?;
            let b = get::<15>(r)?;
            outputs[id].tau = [c[0], c[1]];
            outputs[id].motors_on = c[2] as u32;
            outputs[id].state = broadcast_from(&b);
            if sim.simulated(id as VehicleId) {
                sim.set_command(id as VehicleId, outputs[id].tau, outputs[id].motors_on != 0);
            }
        }
        samples.clear();
        samples.extend(links.iter().map(|&(from, to)| {
            channel::fade(
                s.seed,
                &schedule,
                from,
                to,
                k,
                t,
                &outputs[from as usize].state,
            )
        }));
        let _ = sim.truth();
        sim.step();
    }
    let rate = s.ticks() as f64 / t0.elapsed().as_secs_f64();
    for (_, w) in conns.iter_mut() {
        put(w, &[f64::from_bits(END), 0.0])?;
        w.flush()?;
    }
    for mut c in children {
        let _ = c.wait();
    }
    let _ = std::fs::remove_file(&sock);
    Ok(rate)
}
