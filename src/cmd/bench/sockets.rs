//! The Unix-socket twin of the fleet: the same lock-step over plain blocking Unix stream sockets,
//! doing the same recording work as the iceoryx2 fleet.
//!
//! The hub (this process) is the plant and the channel; one agent process per vehicle
//! (`fleet bench-agent`) answers each tick with its whole output (command, broadcast, reference,
//! diagnostics), as an iceoryx2 agent publishes it. A recorder thread in the hub writes every tick
//! through `recorder::LogWriter`, the recorder process's writer, behind a bounded queue: a slow
//! writer holds the lock-step back as the recorder's back-pressure holds the fleet back. It gets
//! its data without a socket hop (the iceoryx2 recorder reads shared memory), so if anything the
//! twin's recording is the cheaper. Left out: events and re-assignments (a handful per bench run;
//! the bench scenario has no faults).

use std::io::{BufReader, BufWriter, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use plant::Scenario;
use plant::bus::{AgentOutput, Broadcast, LinkSample, MAX_DIAG, Measured, TruthState, VehicleId};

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
    /// The channel's socket: the twin with the fleet's processes ([`super::split`]), where
    /// `--socket` is the plant's.
    #[arg(long, requires = "recorder")]
    channel: Option<PathBuf>,
    /// The recorder's socket (with `--channel`).
    #[arg(long, requires = "channel")]
    recorder: Option<PathBuf>,
}

pub(super) const END: u64 = u64::MAX;

/// Ticks the recorder thread may be behind the lock-step before the hub waits for it.
const RECORDER_QUEUE: usize = 64;

pub(super) fn put(w: &mut impl Write, xs: &[f64]) -> std::io::Result<()> {
    for x in xs {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

pub(super) fn get<const N: usize>(r: &mut impl Read) -> std::io::Result<[f64; N]> {
    let mut b = [0u8; 8];
    let mut out = [0.0; N];
    for x in out.iter_mut() {
        r.read_exact(&mut b)?;
        *x = f64::from_le_bytes(b);
    }
    Ok(out)
}

pub(super) const BROADCAST: usize = 15;

pub(super) fn broadcast_to(b: &Broadcast) -> [f64; BROADCAST] {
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

pub(super) fn broadcast_from(x: &[f64]) -> Broadcast {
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

/// A link on the wire: from, to, faded, valid, δ, δ*, what was sent and what is received.
pub(super) const LINK: usize = 6 + 2 * BROADCAST;

pub(super) fn link_to(l: &LinkSample) -> [f64; LINK] {
    let mut a = [0.0; LINK];
    a[..6].copy_from_slice(&[
        l.from as f64,
        l.to as f64,
        l.faded as f64,
        l.valid as f64,
        l.delta,
        l.delta_mean,
    ]);
    a[6..6 + BROADCAST].copy_from_slice(&broadcast_to(&l.sent));
    a[6 + BROADCAST..].copy_from_slice(&broadcast_to(&l.received));
    a
}

pub(super) fn link_from(a: &[f64; LINK]) -> LinkSample {
    LinkSample {
        from: a[0] as u32,
        to: a[1] as u32,
        faded: a[2] as u32,
        valid: a[3] as u32,
        delta: a[4],
        delta_mean: a[5],
        sent: broadcast_from(&a[6..6 + BROADCAST]),
        received: broadcast_from(&a[6 + BROADCAST..]),
    }
}

/// A measurement on the wire: vehicle, motors on, x, y, φ, ψ, v, w.
pub(super) const MEASURED: usize = 8;

pub(super) fn measured_to(m: &Measured) -> [f64; MEASURED] {
    [
        m.vehicle as f64,
        m.motors_on as f64,
        m.x,
        m.y,
        m.phi,
        m.psi,
        m.v,
        m.w,
    ]
}

pub(super) fn measured_from(m: &[f64; MEASURED]) -> Measured {
    Measured {
        vehicle: m[0] as u32,
        motors_on: m[1] as u32,
        x: m[2],
        y: m[3],
        phi: m[4],
        psi: m[5],
        v: m[6],
        w: m[7],
    }
}

/// An agent's answer on the wire: τ (2), motors on, the broadcast, the reference (3), the number
/// of diagnostics used and all of `diag`.
pub(super) const ANSWER: usize = 3 + BROADCAST + 3 + 1 + MAX_DIAG;

pub(super) fn answer_to(o: &AgentOutput) -> [f64; ANSWER] {
    let mut a = [0.0; ANSWER];
    a[..3].copy_from_slice(&[o.tau[0], o.tau[1], o.motors_on as f64]);
    a[3..3 + BROADCAST].copy_from_slice(&broadcast_to(&o.state));
    let r = 3 + BROADCAST;
    a[r..r + 3].copy_from_slice(&o.reference);
    a[r + 3] = o.n_diag as f64;
    a[r + 4..].copy_from_slice(&o.diag);
    a
}

pub(super) fn answer_from(a: &[f64; ANSWER], tick: u64, t: f64, vehicle: VehicleId) -> AgentOutput {
    let r = 3 + BROADCAST;
    let mut diag = [0.0; MAX_DIAG];
    diag.copy_from_slice(&a[r + 4..]);
    AgentOutput {
        tick,
        t,
        vehicle,
        motors_on: a[2] as u32,
        tau: [a[0], a[1]],
        state: broadcast_from(&a[3..3 + BROADCAST]),
        reference: [a[r], a[r + 1], a[r + 2]],
        n_diag: a[r + 3] as u32,
        diag,
    }
}

/// The agent side: read (tick, measurement, links of tick − 1), step, answer.
pub fn agent(a: AgentArgs) -> Result<i32> {
    let s: Scenario = serde_json::from_slice(&std::fs::read(&a.scenario)?)?;
    if let (Some(channel), Some(recorder)) = (&a.channel, &a.recorder) {
        return super::split::agent(&s, a.vehicle, &a.socket, channel, recorder);
    }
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
        let m = measured_from(&get::<MEASURED>(&mut r)?);
        links.clear();
        for _ in 0..n_links as usize {
            links.push(link_from(&get::<LINK>(&mut r)?));
        }
        if tick > 0 {
            agent.hear(tick - 1, &links);
        }
        let (out, _, _) = agent.step(tick, m);
        put(&mut w, &answer_to(&out))?;
        w.flush()?;
    }
}

/// One tick as the hub hands it to its recorder thread.
struct Tick {
    tick: u64,
    t: f64,
    truth: Vec<TruthState>,
    outputs: Vec<AgentOutput>,
    links: Vec<LinkSample>,
}

/// The recorder thread: write every tick it is given to `out`, then finish the file.
fn record(s: Scenario, out: PathBuf, ticks: mpsc::Receiver<Tick>) -> Result<()> {
    let mut w = recorder::LogWriter::create(&out, &s, &crate::laws::of(&s))?;
    for d in ticks {
        w.write_tick(&recorder::TickData {
            tick: d.tick,
            t: d.t,
            truth: &d.truth,
            agents: &d.outputs,
            links: &d.links,
        })?;
    }
    w.finish(recorder::Losses::default(), recorder::End::Complete)?;
    Ok(())
}

/// Ticks per second of the socket twin of scenario `s`, writing its log into `dir`.
pub fn run(s: &Scenario, dir: &Path) -> Result<f64> {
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
    let (to_recorder, queue) = mpsc::sync_channel(RECORDER_QUEUE);
    let recorder = {
        let (s, out) = (s.clone(), dir.join("sockets.mcap"));
        std::thread::spawn(move || record(s, out, queue))
    };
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
            put(w, &measured_to(&meas[id]))?;
            for l in mine {
                put(w, &link_to(l))?;
            }
            w.flush()?;
        }
        for (id, (r, _)) in conns.iter_mut().enumerate() {
            outputs[id] = answer_from(&get::<ANSWER>(r)?, k, t, id as VehicleId);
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
        let truth = sim.truth();
        sim.step();
        let tick = Tick {
            tick: k,
            t,
            truth,
            outputs: outputs.clone(),
            links: samples.clone(),
        };
        if to_recorder.send(tick).is_err() {
            break;
        }
    }
    drop(to_recorder);
    let recorded = recorder
        .join()
        .map_err(|_| anyhow!("the socket twin's recorder thread panicked"))?;
    // The log is part of the work: the rate counts until its last byte is written.
    let rate = s.ticks() as f64 / t0.elapsed().as_secs_f64();
    for (_, w) in conns.iter_mut() {
        put(w, &[f64::from_bits(END), 0.0])?;
        w.flush()?;
    }
    for mut c in children {
        let _ = c.wait();
    }
    let _ = std::fs::remove_file(&sock);
    recorded.context("the socket twin's recorder")?;
    Ok(rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_answer_carries_every_field_the_recorder_writes() {
        let mut o = AgentOutput {
            motors_on: 0,
            tau: [1.5, -2.5],
            reference: [3.0, 4.0, 0.5],
            n_diag: 3,
            ..AgentOutput::default()
        };
        o.state.x = 7.0;
        o.state.slot = 2;
        o.diag[0] = 0.25;
        o.diag[MAX_DIAG - 1] = -9.0;
        let back = answer_from(&answer_to(&o), 12, 0.012, 4);
        assert_eq!(back.tau, o.tau);
        assert_eq!(back.motors_on, 0);
        assert_eq!(back.reference, o.reference);
        assert_eq!(back.n_diag, 3);
        assert_eq!(back.diag, o.diag);
        assert_eq!((back.state.x, back.state.slot), (7.0, 2));
        assert_eq!((back.tick, back.vehicle), (12, 4));
    }
}
