//! The Unix-socket twin with the fleet's own processes: a plant (this process), a channel
//! process (`fleet bench-channel`), a recorder process (`fleet bench-recorder`) and one agent
//! process per vehicle (`fleet bench-agent --channel … --recorder …`), every message over
//! blocking Unix stream sockets. It is the like-for-like comparison for the iceoryx2 fleet: the
//! same processes, the same hops on a tick's critical path (plant → agents → channel → plant),
//! the same recorder a process of its own that every other process sends to. Where the fleet
//! publishes a sample once for several readers, a socket needs a write per reader; each reader is
//! sent only what it uses (the plant the command, the channel the broadcast, the recorder all of
//! it), the cheapest a socket design can do.
//!
//! One tick k, as in the fleet (`plant::bus`):
//! - the plant writes (k, measurement) to every agent;
//! - each agent reads it and, from tick 1 on, its links of tick k − 1 from the channel, steps, and
//!   writes its command to the plant, its broadcast to the channel, its whole output to the
//!   recorder;
//! - the channel reads every broadcast of tick k, fades the links, writes each agent its links,
//!   the whole tick's links to the recorder, and tick k to the plant;
//! - the plant reads every command and the channel's tick k, writes its truth to the recorder,
//!   and integrates.
//!
//! The recorder reads a tick's links, every output and the truth, in the order they are sent,
//! and writes them through `recorder::LogWriter` as the fleet's recorder does. Socket buffers are its
//! back-pressure. Left out, as in the one-hub twin: events and re-assignments.

use std::io::{BufReader, BufWriter, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use plant::Scenario;
use plant::bus::{AgentOutput, LinkSample, VehicleId};

use super::wire::{
    ANSWER, BROADCAST, END, LINK, MEASURED, TRUTH, answer_from, answer_to, broadcast_from,
    broadcast_to, by_receiver, get, link_from, link_to, measured_from, measured_to, put,
    truth_from, truth_to,
};

type Reader = BufReader<UnixStream>;
type Writer = BufWriter<UnixStream>;

/// Who says hello on a connection: an agent (its id), the plant or the channel.
const PLANT: u32 = u32::MAX;
const CHANNEL: u32 = u32::MAX - 1;

/// Arguments of the hidden `fleet bench-channel` role.
#[derive(clap::Args, Debug)]
pub struct ChannelArgs {
    /// The socket the channel listens on (the agents connect to it).
    #[arg(long)]
    socket: PathBuf,
    /// The plant's socket.
    #[arg(long)]
    plant: PathBuf,
    /// The recorder's socket.
    #[arg(long)]
    recorder: PathBuf,
    /// The resolved scenario (JSON).
    #[arg(long)]
    scenario: PathBuf,
}

/// Arguments of the hidden `fleet bench-recorder` role.
#[derive(clap::Args, Debug)]
pub struct RecorderArgs {
    /// The socket the recorder listens on.
    #[arg(long)]
    socket: PathBuf,
    /// The log to write.
    #[arg(long)]
    out: PathBuf,
    /// The resolved scenario (JSON).
    #[arg(long)]
    scenario: PathBuf,
}

fn read_scenario(path: &Path) -> Result<Scenario> {
    Ok(serde_json::from_slice(&std::fs::read(path)?)?)
}

/// Connect to `path` as `who`: a reader and a writer on the one stream.
fn connect(path: &Path, who: u32) -> Result<(Reader, Writer)> {
    let stream = UnixStream::connect(path).with_context(|| format!("connecting to {path:?}"))?;
    let mut w = BufWriter::new(stream.try_clone()?);
    w.write_all(&who.to_le_bytes())?;
    w.flush()?;
    Ok((BufReader::new(stream), w))
}

/// Accept `n` connections on `l`, each saying who it is.
fn accept(l: &UnixListener, n: usize) -> Result<Vec<(u32, Reader, Writer)>> {
    (0..n)
        .map(|_| {
            let (stream, _) = l.accept()?;
            let mut who = [0u8; 4];
            (&stream).read_exact(&mut who)?;
            Ok((
                u32::from_le_bytes(who),
                BufReader::new(stream.try_clone()?),
                BufWriter::new(stream),
            ))
        })
        .collect()
}

/// The agents' connections, indexed by vehicle id, and the one other peer (plant or channel).
#[allow(clippy::type_complexity)]
fn sort_peers(
    peers: Vec<(u32, Reader, Writer)>,
    n_agents: usize,
) -> Result<(Vec<(Reader, Writer)>, Vec<(u32, Reader, Writer)>)> {
    let mut agents: Vec<Option<(Reader, Writer)>> = (0..n_agents).map(|_| None).collect();
    let mut others = Vec::new();
    for (who, r, w) in peers {
        match agents.get_mut(who as usize) {
            Some(slot) => *slot = Some((r, w)),
            None => others.push((who, r, w)),
        }
    }
    let agents = agents
        .into_iter()
        .enumerate()
        .map(|(id, c)| c.with_context(|| format!("agent {id} did not connect")))
        .collect::<Result<_>>()?;
    Ok((agents, others))
}

/// The agent side: (k, measurement) from the plant, links of k − 1 from the channel; its
/// command to the plant, its broadcast to the channel, its whole output to the recorder.
pub fn agent(
    s: &Scenario,
    me: VehicleId,
    plant: &Path,
    channel: &Path,
    recorder: &Path,
) -> Result<i32> {
    let mut agent = agents::runtime::Agent::new(s, me)?;
    let (mut from_plant, mut to_plant) = connect(plant, me)?;
    let (mut from_channel, mut to_channel) = connect(channel, me)?;
    let (_, mut to_recorder) = connect(recorder, me)?;
    let mut links = Vec::new();
    loop {
        let [tick] = get::<1>(&mut from_plant)?;
        let tick = tick.to_bits();
        if tick == END {
            return Ok(0);
        }
        let m = measured_from(&get::<MEASURED>(&mut from_plant)?);
        if tick > 0 {
            let [n] = get::<1>(&mut from_channel)?;
            links.clear();
            for _ in 0..n as usize {
                links.push(link_from(&get::<LINK>(&mut from_channel)?));
            }
            agent.hear(tick - 1, &links);
        }
        let (out, _, _) = agent.step(tick, m);
        let answer = answer_to(&out);
        put(&mut to_plant, &answer[..3])?;
        to_plant.flush()?;
        put(&mut to_channel, &broadcast_to(&out.state))?;
        to_channel.flush()?;
        put(&mut to_recorder, &answer)?;
        to_recorder.flush()?;
    }
}

/// The channel process: every broadcast of a tick in, the faded links out.
pub fn channel(a: ChannelArgs) -> Result<i32> {
    let s = read_scenario(&a.scenario)?;
    let ids = s.vehicle_ids();
    let listener = UnixListener::bind(&a.socket)?;
    let (_, mut to_recorder) = connect(&a.recorder, CHANNEL)?;
    let (mut from_plant, mut to_plant) = connect(&a.plant, CHANNEL)?;
    let (mut agents, _) = sort_peers(accept(&listener, ids.len())?, ids.len())?;
    let schedule = channel::Schedule::new(&s);
    let links = s.links();
    let mut states = vec![plant::bus::Broadcast::default(); ids.len()];
    let mut samples: Vec<LinkSample> = Vec::with_capacity(links.len());
    for k in 0..s.ticks() {
        let t = k as f64 * s.timing.control_period_s;
        for (id, (r, _)) in agents.iter_mut().enumerate() {
            states[id] = broadcast_from(&get::<BROADCAST>(r)?);
        }
        samples.clear();
        samples.extend(links.iter().map(|&(from, to)| {
            channel::fade(s.seed, &schedule, from, to, k, t, &states[from as usize])
        }));
        // The agents need their links only at the next tick, and only if there is one.
        if k + 1 < s.ticks() {
            let mut by_receiver = by_receiver(&samples, agents.len());
            for (id, (_, w)) in agents.iter_mut().enumerate() {
                let mine = std::mem::take(&mut by_receiver[id]);
                put(w, &[mine.len() as f64])?;
                for l in mine {
                    put(w, &link_to(l))?;
                }
                w.flush()?;
            }
        }
        put(&mut to_recorder, &[samples.len() as f64])?;
        for l in &samples {
            put(&mut to_recorder, &link_to(l))?;
        }
        to_recorder.flush()?;
        put(&mut to_plant, &[f64::from_bits(k)])?;
        to_plant.flush()?;
    }
    // The plant's word that the run is over, so that nobody is left reading a closed socket.
    let _ = get::<1>(&mut from_plant);
    Ok(0)
}

/// The recorder process: a tick's links, every output and the truth, written to the log.
pub fn recorder(a: RecorderArgs) -> Result<i32> {
    let s = read_scenario(&a.scenario)?;
    let ids = s.vehicle_ids();
    let listener = UnixListener::bind(&a.socket)?;
    let (mut agents, others) = sort_peers(accept(&listener, ids.len() + 2)?, ids.len())?;
    let mut plant = None;
    let mut channel = None;
    for (who, r, _) in others {
        match who {
            PLANT => plant = Some(r),
            CHANNEL => channel = Some(r),
            _ => bail!("bench recorder: unknown peer {who}"),
        }
    }
    let (mut plant, mut channel) = (
        plant.context("the plant did not connect")?,
        channel.context("the channel did not connect")?,
    );
    let mut w = recorder::LogWriter::create(&a.out, &s, &crate::laws::of(&s, &Default::default()))?;
    let mut truth = Vec::with_capacity(ids.len());
    let mut outputs = vec![AgentOutput::default(); ids.len()];
    let mut links = Vec::new();
    for k in 0..s.ticks() {
        let t = k as f64 * s.timing.control_period_s;
        // IMPORTANT: in the order they are sent. The plant sends the truth of tick k once the
        // channel has sent the tick's links, and at 64 cars one tick of links (190 of them,
        // ~95 kB) is more than a socket holds: a recorder that read the truth first waited for
        // a plant that waited for a channel that waited for the recorder (`fleet bench
        // --followers 64 --duration 10` hung so).
        let [n] = get::<1>(&mut channel)?;
        links.clear();
        for _ in 0..n as usize {
            links.push(link_from(&get::<LINK>(&mut channel)?));
        }
        for (id, (r, _)) in agents.iter_mut().enumerate() {
            outputs[id] = answer_from(&get::<ANSWER>(r)?, k, t, id as VehicleId);
        }
        let [n] = get::<1>(&mut plant)?;
        truth.clear();
        for _ in 0..n as usize {
            truth.push(truth_from(&get::<TRUTH>(&mut plant)?));
        }
        w.write_tick(&recorder::TickData {
            tick: k,
            t,
            truth: &truth,
            agents: &outputs,
            links: &links,
        })?;
    }
    w.finish(recorder::Losses::default(), recorder::End::Complete)?;
    Ok(0)
}

/// Ticks per second of the twin of scenario `s` with the fleet's processes, its log in `dir`;
/// the rate counts until the recorder has finished the log.
pub fn run(s: &Scenario, dir: &Path) -> Result<f64> {
    let (plant_sock, channel_sock, recorder_sock) = (
        dir.join("plant.sock"),
        dir.join("channel.sock"),
        dir.join("recorder.sock"),
    );
    for p in [&plant_sock, &channel_sock, &recorder_sock] {
        let _ = std::fs::remove_file(p);
    }
    let scen = dir.join("scenario.json");
    std::fs::write(&scen, serde_json::to_vec(s)?)?;
    let exe = std::env::current_exe()?;
    let ids = s.vehicle_ids();
    let mut children = Children(Vec::new());
    let plant_listener = UnixListener::bind(&plant_sock)?;
    let out = dir.join("split.mcap");
    children.0.push(spawn(
        &exe,
        &["bench-recorder"],
        &[
            ("--socket", &recorder_sock),
            ("--out", &out),
            ("--scenario", &scen),
        ],
    )?);
    wait_for(&recorder_sock, children.0.last_mut().expect("just started"))?;
    children.0.push(spawn(
        &exe,
        &["bench-channel"],
        &[
            ("--socket", &channel_sock),
            ("--plant", &plant_sock),
            ("--recorder", &recorder_sock),
            ("--scenario", &scen),
        ],
    )?);
    wait_for(&channel_sock, children.0.last_mut().expect("just started"))?;
    let (_, mut to_recorder) = connect(&recorder_sock, PLANT)?;
    for &id in &ids {
        children.0.push(spawn(
            &exe,
            &["bench-agent", "--vehicle", &id.to_string()],
            &[
                ("--socket", &plant_sock),
                ("--channel", &channel_sock),
                ("--recorder", &recorder_sock),
                ("--scenario", &scen),
            ],
        )?);
    }
    let (mut agents, others) = sort_peers(accept(&plant_listener, ids.len() + 1)?, ids.len())?;
    let (_, mut from_channel, mut to_channel) = others
        .into_iter()
        .find(|(who, _, _)| *who == CHANNEL)
        .context("the channel did not connect")?;
    let mut sim = plant::Sim::new(s);
    let t0 = Instant::now();
    for k in 0..s.ticks() {
        let meas = sim.measurements();
        for (id, (_, w)) in agents.iter_mut().enumerate() {
            put(w, &[f64::from_bits(k)])?;
            put(w, &measured_to(&meas[id]))?;
            w.flush()?;
        }
        for (id, (r, _)) in agents.iter_mut().enumerate() {
            let [drive, steering, on] = get::<3>(r)?;
            if sim.simulated(id as VehicleId) {
                sim.set_command(id as VehicleId, [drive, steering], on != 0.0);
            }
        }
        let [done] = get::<1>(&mut from_channel)?;
        if done.to_bits() != k {
            bail!(
                "socket twin: the channel sent tick {} at tick {k}",
                done.to_bits()
            );
        }
        let truth = sim.truth();
        put(&mut to_recorder, &[truth.len() as f64])?;
        for x in &truth {
            put(&mut to_recorder, &truth_to(x))?;
        }
        to_recorder.flush()?;
        sim.step();
    }
    drop(to_recorder);
    // The log is part of the work: the rate counts until the recorder has finished it.
    let recorder = children.0.remove(0);
    let status = wait(recorder)?;
    let rate = s.ticks() as f64 / t0.elapsed().as_secs_f64();
    for (_, w) in agents.iter_mut() {
        put(w, &[f64::from_bits(END)])?;
        w.flush()?;
    }
    put(&mut to_channel, &[f64::from_bits(END)])?;
    to_channel.flush()?;
    if !status.success() {
        bail!("the socket twin's recorder failed ({status})");
    }
    for c in std::mem::take(&mut children.0) {
        let status = wait(c)?;
        if !status.success() {
            bail!("a process of the socket twin failed ({status})");
        }
    }
    for p in [&plant_sock, &channel_sock, &recorder_sock] {
        let _ = std::fs::remove_file(p);
    }
    Ok(rate)
}

/// Start a process of the twin: `fleet ROLE… --flag PATH…`.
fn spawn(exe: &Path, role: &[&str], paths: &[(&str, &Path)]) -> Result<Child> {
    let mut c = Command::new(exe);
    c.args(role).stdin(Stdio::null());
    for (flag, path) in paths {
        c.arg(flag).arg(path);
    }
    c.spawn()
        .with_context(|| format!("starting the socket twin's {}", role[0]))
}

/// The twin's processes; any still running when the bench gives up are killed.
struct Children(Vec<Child>);

fn wait(mut c: Child) -> Result<std::process::ExitStatus> {
    Ok(c.wait()?)
}

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Wait until `role`, a process of its own started just before, has bound its socket.
fn wait_for(sock: &Path, role: &mut Child) -> Result<()> {
    let t0 = Instant::now();
    while !sock.exists() {
        if let Some(status) = role.try_wait()? {
            bail!("socket twin: the process that was to bind {sock:?} ended first ({status})");
        }
        if t0.elapsed().as_secs() > 30 {
            bail!("socket twin: {sock:?} did not appear within 30 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    Ok(())
}
