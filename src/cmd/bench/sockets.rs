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
use plant::bus::{AgentOutput, LinkSample, TruthState, VehicleId};

use super::wire::{
    ANSWER, END, LINK, MEASURED, answer_from, answer_to, by_receiver, get, link_from, link_to,
    measured_from, measured_to, put,
};

/// Ticks the recorder thread may be behind the lock-step before the hub waits for it.
const RECORDER_QUEUE: usize = 64;

/// The agent side: read (tick, measurement, links of tick − 1), step, answer.
pub fn agent(s: &Scenario, me: VehicleId, socket: &Path) -> Result<i32> {
    let mut agent = agents::runtime::Agent::new(s, me)?;
    let stream = UnixStream::connect(socket).context("connecting to the bench hub")?;
    let mut r = BufReader::new(stream.try_clone()?);
    let mut w = BufWriter::new(stream);
    w.write_all(&me.to_le_bytes())?;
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
    let mut w = recorder::LogWriter::create(&out, &s, &crate::laws::of(&s, &Default::default()))?;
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
        let mut by_receiver = by_receiver(&samples, conns.len());
        for (id, (_, w)) in conns.iter_mut().enumerate() {
            let mine = std::mem::take(&mut by_receiver[id]);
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
