//! The recorder process: listens to the run's bus and writes the log.
//!
//! It takes no part in the lock-step. It drains its subscribers (truth, agent outputs, links,
//! events), sleeping [`IDLE_WAIT`] whenever a drain brought nothing new, and files each sample
//! in its tick's bucket. A bucket is written when it is complete — the truth, one output per
//! agent 0…N (but an agent the plant has called dead, `process_died`, from that tick on) and the
//! links — and the plant has moved past it (its truth of tick k+1 is in; by
//! then every process has sent everything it had for tick k, events included), in a fixed order:
//! truth, agents by id, links, scene and frames when due, then the events of ticks ≤ k sorted by
//! (tick, role, source, seq), then the re-assignments of ticks ≤ k sorted by (tick, solver).
//! Arrival order therefore never reaches the file.
//!
//! A part that cannot come any more is given up, and the bucket written without it and counted
//! as incomplete: truth or links once a later tick's arrived (one publisher each, in order),
//! anything once the plant is [`FORCE_LAG_TICKS`] ahead (a dead or hung agent or channel), links
//! once the channel has gone.
//!
//! The recording ends after the last tick (0…ticks−1), on SIGINT/SIGTERM, or when the plant has
//! gone (no publisher on the truth service) and nothing arrived for [`PLANT_GONE_QUIET`]. It then
//! drains once more, writes what it holds — complete buckets and the available data of
//! incomplete ones, in tick order, then the remaining events — and finishes the file, so the
//! log is valid however the run ended. A recording that is not the whole run, or lost data, ends
//! with a `recorder` warning on `/events` saying so (beside the `recording` metadata).
//!
//! A plant that *died* (SIGKILL, a crash: its node is dead in the bus's liveness, asked at most
//! every [`LIVENESS_EVERY`] while nothing arrives) unpublishes nothing, so it is found through the
//! node list instead; the log then ends the same way, with a `process_died` event naming the
//! plant. The recorder's own death cannot be written down by itself: its scheduled crash
//! (`[[crashes]]`) SIGKILLs it before it writes the tick, and the launcher recovers what reached
//! the disk ([`crate::recover`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::PortFactory;
use plant::bus::{
    AgentOutput, Assignment, Bus, BusError, CrashSchedule, Event, EventKind, Ipc, Level,
    LinkSample, Ports, RECORDER_BUFFER, Role, TickHeader, TruthState,
};
use plant::scenario::{CrashProcess, Scenario};

use crate::error::Error;
use crate::laws::Laws;
use crate::writer::{End, LogWriter, Losses, Summary, TickData};

/// Sleep between drains that brought nothing.
pub const IDLE_WAIT: Duration = Duration::from_micros(500);
/// A bucket still missing parts is written once the plant is this many ticks ahead of it.
pub const FORCE_LAG_TICKS: u64 = 64;
/// With the plant gone, end after this long without any new sample.
pub const PLANT_GONE_QUIET: Duration = Duration::from_millis(500);
/// After the last tick, wait at most this long for the plant to leave (its last events).
pub const END_GRACE: Duration = Duration::from_secs(3);
/// After the plant's `end` event, the recording ends once nothing has arrived for this long.
pub const END_QUIET: Duration = Duration::from_millis(50);
/// While nothing arrives, how often the bus's liveness is asked whether the plant died.
pub const LIVENESS_EVERY: Duration = Duration::from_millis(100);
/// Buckets written between two drains at most, so that queues never fill while writing.
const BUCKETS_PER_PASS: usize = 64;
/// How far ahead of the next tick to write the recorder reads (see [`record`]). IMPORTANT: it
/// must exceed [`FORCE_LAG_TICKS`], or a tick waiting for a dead agent would never be forced
/// out and the recorder, the plant behind it, and the whole fleet would stall.
const MAX_PENDING: usize = 2 * FORCE_LAG_TICKS as usize;

/// One tick's samples as they arrive.
#[derive(Debug, Clone, Default)]
struct Bucket {
    truth: Option<(f64, Vec<TruthState>)>,
    agents: Vec<Option<AgentOutput>>,
    links: Option<(f64, Vec<LinkSample>)>,
}

/// Collects samples into per-tick buckets and decides when each can be written. Free of the
/// bus, so its decisions can be tested without processes.
#[derive(Debug, Clone)]
pub struct Collector {
    n_agents: usize,
    ticks: u64,
    period_s: f64,
    buckets: BTreeMap<u64, Bucket>,
    next: u64,
    newest_truth: Option<u64>,
    newest_link: Option<u64>,
    /// Newest tick read from each agent.
    newest_agent: Vec<Option<u64>>,
    /// Per agent: the tick from which its process is gone (the plant's `process_died`). Its
    /// outputs are not waited for from then on, and their absence is no loss.
    gone_from: Vec<Option<u64>>,
    events: BTreeMap<(u64, u32, u32, u32, u64), Event>,
    /// Re-assignments by (tick, solver, arrival), written with the events.
    assignments: BTreeMap<(u64, u32, u64), Assignment>,
    arrivals: u64,
    losses: Losses,
}

impl Collector {
    /// For a run of `ticks` ticks of `period_s` with agents 0…`n_agents`−1.
    pub fn new(n_agents: usize, ticks: u64, period_s: f64) -> Self {
        Self {
            n_agents,
            ticks,
            period_s,
            buckets: BTreeMap::new(),
            next: 0,
            newest_truth: None,
            newest_link: None,
            newest_agent: vec![None; n_agents],
            gone_from: vec![None; n_agents],
            events: BTreeMap::new(),
            assignments: BTreeMap::new(),
            arrivals: 0,
            losses: Losses::default(),
        }
    }

    /// For this scenario.
    pub fn for_scenario(s: &Scenario) -> Self {
        Self::new(s.n_followers() + 1, s.ticks(), s.timing.control_period_s)
    }

    fn bucket(&mut self, tick: u64) -> Option<&mut Bucket> {
        if tick >= self.ticks {
            self.losses.out_of_range += 1;
            return None;
        }
        if tick < self.next {
            self.losses.late_samples += 1;
            return None;
        }
        let n = self.n_agents;
        Some(self.buckets.entry(tick).or_insert_with(|| Bucket {
            agents: vec![None; n],
            ..Bucket::default()
        }))
    }

    /// The plant's truth of tick `tick`.
    pub fn add_truth(&mut self, tick: u64, t: f64, truth: &[TruthState]) {
        self.newest_truth = Some(self.newest_truth.map_or(tick, |n| n.max(tick)));
        if let Some(b) = self.bucket(tick) {
            if b.truth.is_some() {
                self.losses.late_samples += 1;
            } else {
                b.truth = Some((t, truth.to_vec()));
            }
        }
    }

    /// One agent's output.
    pub fn add_agent(&mut self, out: &AgentOutput) {
        let id = out.vehicle as usize;
        if id >= self.n_agents {
            self.losses.out_of_range += 1;
            return;
        }
        self.newest_agent[id] = Some(self.newest_agent[id].map_or(out.tick, |n| n.max(out.tick)));
        if let Some(b) = self.bucket(out.tick) {
            if b.agents[id].is_some() {
                self.losses.late_samples += 1;
            } else {
                b.agents[id] = Some(*out);
            }
        }
    }

    /// The channel's links of tick `tick`; a jump in ticks counts the skipped ones as gaps.
    pub fn add_links(&mut self, tick: u64, t: f64, links: &[LinkSample]) {
        let expected = self.newest_link.map_or(0, |n| n + 1);
        if tick > expected {
            self.losses.link_gaps += tick - expected;
        }
        self.newest_link = Some(self.newest_link.map_or(tick, |n| n.max(tick)));
        if let Some(b) = self.bucket(tick) {
            if b.links.is_some() {
                self.losses.late_samples += 1;
            } else {
                b.links = Some((t, links.to_vec()));
            }
        }
    }

    /// An event; it is written with the first bucket of a tick ≥ its own, or at the end.
    pub fn add_event(&mut self, e: &Event) {
        if e.role == Role::Plant as u32
            && e.kind == EventKind::ProcessDied as u32
            && let Some(g) = self.gone_from.get_mut(e.vehicle as usize)
        {
            *g = Some(g.map_or(e.tick, |t| t.min(e.tick)));
        }
        self.arrivals += 1;
        self.events
            .insert((e.tick, e.role, e.source, e.seq, self.arrivals), *e);
    }

    /// A re-assignment an agent solved (`/formation/assignment`); like an event, it is written
    /// with the first bucket of a tick ≥ its own, after that bucket's events, or at the end.
    pub fn add_assignment(&mut self, a: &Assignment) {
        self.arrivals += 1;
        self.assignments
            .insert((a.tick, a.solver, self.arrivals), *a);
    }

    /// Whether truth has arrived at all.
    pub fn started(&self) -> bool {
        self.newest_truth.is_some()
    }

    /// Whether links have arrived at all.
    pub fn links_started(&self) -> bool {
        self.newest_link.is_some()
    }

    /// Every tick of the run has been written.
    pub fn done(&self) -> bool {
        self.next >= self.ticks
    }

    /// Whether the newest truth, agent output and links read are each at most `ahead` ticks
    /// past the next tick to write: (truth, agents, links). A service that is further ahead is
    /// left unread for now, so that its queue, not the recorder's memory, holds the backlog.
    pub fn room(&self, ahead: u64) -> (bool, bool, bool) {
        let ok = |n: Option<u64>| n.is_none_or(|n| n < self.next + ahead);
        // IMPORTANT: iceoryx2 hands out one publisher's queue before the next, so the agents
        // have room until the slowest of them is ahead; judging by the fastest would stop
        // reading while another agent's sample of the next tick still waits in its queue.
        let slowest = self
            .newest_agent
            .iter()
            .zip(&self.gone_from)
            .filter(|(_, g)| g.is_none())
            .map(|(n, _)| n.unwrap_or(0))
            .min();
        (ok(self.newest_truth), ok(slowest), ok(self.newest_link))
    }

    /// Whether the plant's `end` event has been read.
    pub fn saw_end(&self) -> bool {
        // Its tick is the run's length, past every bucket: it stays held until the very end.
        self.events
            .values()
            .any(|e| e.role == Role::Plant as u32 && e.kind == EventKind::End as u32)
    }

    /// The next tick to write.
    pub fn next_tick(&self) -> u64 {
        self.next
    }

    /// What was lost so far.
    pub fn losses(&self) -> Losses {
        self.losses
    }

    /// Whether the bucket of tick k can be written now; `channel_gone`: the links will not come.
    fn ready(&self, k: u64, channel_gone: bool) -> bool {
        let Some(newest) = self.newest_truth else {
            return false;
        };
        let forced = newest >= k + FORCE_LAG_TICKS;
        if forced {
            return true;
        }
        let Some(b) = self.buckets.get(&k) else {
            return false;
        };
        let truth = b.truth.is_some() || newest > k;
        let agents = self.agents_in(b, k);
        let links = b.links.is_some() || self.newest_link.is_some_and(|n| n > k) || channel_gone;
        let moved_on = newest > k || k + 1 >= self.ticks;
        truth && agents && links && moved_on
    }

    /// Whether bucket `b` (of tick `k`) holds the output of every agent still alive at `k`.
    fn agents_in(&self, b: &Bucket, k: u64) -> bool {
        b.agents
            .iter()
            .zip(&self.gone_from)
            .all(|(a, g)| a.is_some() || g.is_some_and(|g| g <= k))
    }

    fn write_bucket<W: std::io::Write + std::io::Seek>(
        &mut self,
        k: u64,
        w: &mut LogWriter<W>,
        flush_events: bool,
    ) -> Result<(), Error> {
        let b = self.buckets.remove(&k);
        self.next = k + 1;
        if let Some(b) = b {
            let complete = b.truth.is_some() && b.links.is_some() && self.agents_in(&b, k);
            if !complete {
                self.losses.incomplete_buckets += 1;
            }
            let agents: Vec<AgentOutput> = b.agents.iter().flatten().copied().collect();
            let t = b
                .truth
                .as_ref()
                .map(|x| x.0)
                .or(b.links.as_ref().map(|x| x.0))
                .or(agents.first().map(|a| a.t))
                .unwrap_or(k as f64 * self.period_s);
            let truth = b.truth.as_ref().map_or(&[][..], |x| &x.1[..]);
            let links = b.links.as_ref().map_or(&[][..], |x| &x.1[..]);
            w.write_tick(&TickData {
                tick: k,
                t,
                truth,
                agents: &agents,
                links,
            })?;
        }
        // The last tick's events wait for the final drain, so that they are all sorted together.
        if flush_events && k + 1 < self.ticks {
            self.write_events(w, Some(k))?;
        }
        Ok(())
    }

    fn write_events<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut LogWriter<W>,
        upto: Option<u64>,
    ) -> Result<(), Error> {
        while let Some(entry) = self.events.first_entry() {
            if upto.is_some_and(|k| entry.key().0 > k) {
                break;
            }
            let e = entry.remove();
            w.write_event(&e)?;
        }
        while let Some(entry) = self.assignments.first_entry() {
            if upto.is_some_and(|k| entry.key().0 > k) {
                break;
            }
            let a = entry.remove();
            w.write_assignment(&a)?;
        }
        Ok(())
    }

    /// Write buckets that are ready, in tick order, at most `limit`; returns how many.
    pub fn write_ready<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut LogWriter<W>,
        limit: usize,
        channel_gone: bool,
    ) -> Result<usize, Error> {
        let mut n = 0;
        while n < limit && !self.done() && self.ready(self.next, channel_gone) {
            self.write_bucket(self.next, w, true)?;
            n += 1;
            // IMPORTANT: give way after every tick written. The recorder is the one process of
            // the run that has work for long stretches (a backlog of ticks); the others spin,
            // yielding, for their next sample. A yielding spinner is not woken when its sample
            // comes, so if the recorder kept its CPU for a scheduler slice (milliseconds), every
            // process queued behind it on that CPU would stall the lock-step for as long. Giving
            // way lets them run within one tick's writing (~18 µs); it raised the 4-follower
            // fleet from ~17 k to ~23 k ticks/s and made it steady (BENCHMARKS.md).
            std::thread::yield_now();
        }
        Ok(n)
    }

    /// At the end: write every bucket still held, in tick order, with what it has; then every
    /// remaining event, sorted.
    pub fn flush_all<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut LogWriter<W>,
    ) -> Result<(), Error> {
        while let Some((&k, _)) = self.buckets.first_key_value() {
            self.write_bucket(k, w, true)?;
        }
        self.write_events(w, None)
    }
}

type Sub<P, H> = Subscriber<Ipc, P, H>;

struct Subs {
    truth: Sub<[TruthState], TickHeader>,
    agents: Sub<AgentOutput, ()>,
    links: Sub<[LinkSample], TickHeader>,
    events: Sub<Event, ()>,
    assignment: Sub<Assignment, ()>,
    agents_per_tick: usize,
}

fn recv_err(service: &str) -> impl FnOnce(iceoryx2::port::ReceiveError) -> BusError + '_ {
    move |e| BusError::Iceoryx {
        what: "receive",
        service: service.into(),
        message: format!("{e:?}"),
    }
}

impl Subs {
    /// Like `drain`, but each per-tick service only while the collector has room for it
    /// ([`Collector::room`]), so the backlog stays in iceoryx2's queues and back-pressure holds
    /// the fleet to the recorder's pace.
    fn drain_bounded(&self, c: &mut Collector, ahead: u64) -> Result<usize, BusError> {
        let mut n = 0;
        loop {
            let (truth, agents, links) = c.room(ahead);
            let before = n;
            if truth && let Some(s) = self.truth.receive().map_err(recv_err("truth"))? {
                let h = *s.user_header();
                c.add_truth(h.tick, h.t, s.payload());
                n += 1;
            }
            if agents {
                for _ in 0..self.agents_per_tick {
                    let Some(s) = self.agents.receive().map_err(recv_err("agent output"))? else {
                        break;
                    };
                    c.add_agent(s.payload());
                    n += 1;
                }
            }
            if links && let Some(s) = self.links.receive().map_err(recv_err("links"))? {
                let h = *s.user_header();
                c.add_links(h.tick, h.t, s.payload());
                n += 1;
            }
            if n == before {
                break;
            }
        }
        n += self.drain(c, true)?;
        Ok(n)
    }

    /// Move everything waiting into the collector, unbounded: truth, then agents, then links,
    /// then events (last, so that an event sent before a tick's last part is seen with it).
    fn drain(&self, c: &mut Collector, events_only: bool) -> Result<usize, BusError> {
        let mut n = 0;
        if !events_only {
            while let Some(s) = self.truth.receive().map_err(recv_err("truth"))? {
                let h = *s.user_header();
                c.add_truth(h.tick, h.t, s.payload());
                n += 1;
            }
            while let Some(s) = self.agents.receive().map_err(recv_err("agent output"))? {
                c.add_agent(s.payload());
                n += 1;
            }
            while let Some(s) = self.links.receive().map_err(recv_err("links"))? {
                let h = *s.user_header();
                c.add_links(h.tick, h.t, s.payload());
                n += 1;
            }
        }
        while let Some(s) = self.events.receive().map_err(recv_err("events"))? {
            c.add_event(s.payload());
            n += 1;
        }
        // Sent, like events, before the agent's output of their tick.
        while let Some(s) = self
            .assignment
            .receive()
            .map_err(recv_err("formation/assignment"))?
        {
            c.add_assignment(s.payload());
            n += 1;
        }
        Ok(n)
    }
}

/// Record the run `prefix` of `scenario`, whose agents run `laws`, into the MCAP file `out`.
///
/// Opens the bus and creates the subscribers first thing (the plant waits for them before its
/// first tick), then records until the run ends (see the module documentation). However it
/// ends, the file is finished and valid; a bus failure is returned after finishing it.
pub fn run(prefix: &str, scenario: &Scenario, laws: &Laws, out: &Path) -> Result<Summary, Error> {
    let bus = Bus::open(prefix, "recorder", scenario.n_followers() + 1)?;
    let ports = bus.ports()?;
    let subs = Subs {
        truth: Ports::subscriber(&ports.truth, RECORDER_BUFFER, "truth")?,
        agents: Ports::subscriber(&ports.agent_output, RECORDER_BUFFER, "agent output")?,
        links: Ports::subscriber(&ports.links, 2 * RECORDER_BUFFER, "links")?,
        events: Ports::subscriber(&ports.events, RECORDER_BUFFER, "events")?,
        assignment: Ports::subscriber(&ports.assignment, RECORDER_BUFFER, "formation/assignment")?,
        agents_per_tick: scenario.n_followers() + 1,
    };
    let mut writer = LogWriter::create(out, scenario, laws)?;
    let mut c = Collector::for_scenario(scenario);
    let crash = CrashSchedule::new(scenario, CrashProcess::Recorder, None);
    // How the plant ended, when it ended before its last tick without its `end` event.
    let mut plant_died: Option<&'static str> = None;
    let outcome = record(
        &bus,
        &ports,
        &subs,
        &mut c,
        &mut writer,
        crash,
        &mut plant_died,
    );
    let end = match &outcome {
        Ok(end) => *end,
        Err(_) => End::BusError,
    };
    // A last look at the queues, then everything held goes to the file.
    if end != End::BusError {
        let _ = subs.drain(&mut c, false);
    }
    c.flush_all(&mut writer)?;
    if let Some(how) = plant_died {
        let k = c.next_tick();
        writer.write_event(&Event::new(
            k,
            k as f64 * scenario.timing.control_period_s,
            Role::Recorder,
            EventKind::ProcessDied,
            Level::Error,
            &format!(
                "the plant {how} after tick {}: the run ends here",
                k.saturating_sub(1)
            ),
        ))?;
    }
    // The log says so when it is not the whole run.
    let losses = c.losses();
    if end != End::Complete || losses.dropped() > 0 {
        let k = c.next_tick();
        let msg = format!(
            "recording {}: {} of {} ticks written, {} dropped ({} link gaps, {} incomplete ticks, {} late samples)",
            end.name(),
            writer.ticks_written(),
            scenario.ticks(),
            losses.dropped(),
            losses.link_gaps,
            losses.incomplete_buckets,
            losses.late_samples
        );
        let t = k as f64 * scenario.timing.control_period_s;
        writer.write_event(&Event::new(
            k,
            t,
            Role::Recorder,
            EventKind::Warning,
            Level::Warning,
            &msg,
        ))?;
    }
    let (summary, file) = writer.finish(losses, end)?;
    let file = file.into_inner().map_err(|e| Error::Io {
        path: out.into(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(Error::io(out))?;
    outcome?;
    Ok(summary)
}

/// After the plant's `end` event: read until nothing has come for [`END_QUIET`] (a send held up
/// by back-pressure may still be delivering to this subscriber), writing what is ready; the
/// caller flushes the rest.
fn finish_after_end(
    bus: &Bus,
    ports: &Ports,
    subs: &Subs,
    c: &mut Collector,
    w: &mut LogWriter<std::io::BufWriter<std::fs::File>>,
) -> Result<(), Error> {
    let mut quiet = Instant::now();
    while !c.done() {
        let got = subs.drain(c, false)?;
        let channel_gone =
            c.links_started() && ports.links.dynamic_config().number_of_publishers() == 0;
        let wrote = c.write_ready(w, usize::MAX, channel_gone)?;
        if got > 0 || wrote > 0 {
            quiet = Instant::now();
        } else if quiet.elapsed() >= END_QUIET {
            break;
        }
        if bus.node.wait(IDLE_WAIT).is_err() {
            break;
        }
    }
    Ok(())
}

fn record(
    bus: &Bus,
    ports: &Ports,
    subs: &Subs,
    c: &mut Collector,
    w: &mut LogWriter<std::io::BufWriter<std::fs::File>>,
    crash: CrashSchedule,
    plant_died: &mut Option<&'static str>,
) -> Result<End, Error> {
    let mut last_data = Instant::now();
    let plant_gone = || ports.truth.dynamic_config().number_of_publishers() == 0;
    let mut asked = Instant::now();
    loop {
        crash.check(c.next_tick());
        // IMPORTANT: read only as much as is written. Samples left in iceoryx2's queues hold the
        // fleet back (back-pressure); samples taken into memory would not, and a recorder slower
        // than the fleet would then grow without bound.
        let got = subs.drain_bounded(c, MAX_PENDING as u64)?;
        if got > 0 {
            last_data = Instant::now();
        }
        let channel_gone =
            c.links_started() && ports.links.dynamic_config().number_of_publishers() == 0;
        let wrote = c.write_ready(w, BUCKETS_PER_PASS, channel_gone)?;
        if c.done() {
            break;
        }
        if c.saw_end() {
            // The plant has closed its last tick, so every live process has sent all it will;
            // the last ticks of a dead agent would otherwise wait for a lag the plant never
            // builds up again (and the plant, lingering for the recorder, would wait too).
            finish_after_end(bus, ports, subs, c, w)?;
            return Ok(End::Complete);
        }
        let pause = if got == 0 && wrote == 0 {
            let quiet = c.started() && last_data.elapsed() >= PLANT_GONE_QUIET;
            if quiet && plant_gone() {
                // Its ports are gone: it ended, or it died and a process that left since
                // removed its remains (iceoryx2 cleans dead nodes up on the way out).
                if !c.saw_end() {
                    *plant_died = Some("ended before its last tick (its process is gone)");
                }
                return Ok(End::PlantGone);
            }
            // A killed plant stays a publisher on the truth service: ask the node list.
            if quiet && asked.elapsed() >= LIVENESS_EVERY {
                asked = Instant::now();
                if !bus.node_alive("plant") {
                    *plant_died = Some("died (its process is gone)");
                    return Ok(End::PlantGone);
                }
            }
            IDLE_WAIT
        } else {
            Duration::ZERO
        };
        if bus.node.wait(pause).is_err() {
            return Ok(End::Terminated);
        }
    }
    // Every tick is written; wait for the plant's `end` event, its last word (the producers stay
    // connected until the recorder has left, since iceoryx2 may drop what a departed publisher
    // left unread).
    let since = Instant::now();
    while !plant_gone() && !c.saw_end() && since.elapsed() < END_GRACE {
        subs.drain(c, true)?;
        if bus.node.wait(IDLE_WAIT).is_err() {
            break;
        }
    }
    Ok(End::Complete)
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::bus::truth_flags;

    fn truth(n: usize) -> Vec<TruthState> {
        (0..n)
            .map(|i| TruthState {
                vehicle: i as u32,
                flags: if i == 0 {
                    0
                } else {
                    truth_flags::SIMULATED | truth_flags::MOTORS_ON
                },
                ..Default::default()
            })
            .collect()
    }

    fn agent(id: u32, tick: u64) -> AgentOutput {
        AgentOutput {
            tick,
            t: tick as f64 * 0.01,
            vehicle: id,
            ..Default::default()
        }
    }

    #[test]
    fn a_bucket_waits_for_all_parts_and_the_next_truth() {
        let mut c = Collector::new(3, 10, 0.01);
        c.add_truth(0, 0.0, &truth(3));
        c.add_agent(&agent(0, 0));
        c.add_agent(&agent(1, 0));
        c.add_links(0, 0.0, &[]);
        assert!(!c.ready(0, false), "agent 2 missing");
        c.add_agent(&agent(2, 0));
        assert!(!c.ready(0, false), "the plant has not moved on");
        c.add_truth(1, 0.01, &truth(3));
        assert!(c.ready(0, false));
        assert!(!c.ready(1, false));
    }

    #[test]
    fn the_last_tick_needs_no_successor_and_gaps_are_counted() {
        let mut c = Collector::new(1, 2, 0.01);
        c.add_truth(1, 0.01, &truth(1));
        c.add_agent(&agent(0, 1));
        c.add_links(1, 0.01, &[]);
        assert_eq!(c.losses().link_gaps, 1);
        assert!(!c.ready(0, false), "agent 0 may still send tick 0");
        c.add_agent(&agent(0, 0));
        assert!(
            c.ready(0, false),
            "truth and links of tick 0 can no longer come"
        );
        c.next = 1;
        assert!(c.ready(1, false), "the last tick needs no successor");
        c.add_truth(5, 0.05, &truth(1));
        assert_eq!(c.losses().out_of_range, 1);
    }

    #[test]
    fn a_dead_agent_is_given_up_after_the_lag() {
        let mut c = Collector::new(2, 1000, 0.01);
        c.add_truth(0, 0.0, &truth(2));
        c.add_agent(&agent(0, 0));
        c.add_links(0, 0.0, &[]);
        c.add_truth(1, 0.01, &truth(2));
        assert!(!c.ready(0, false));
        c.add_truth(FORCE_LAG_TICKS, 0.0, &truth(2));
        assert!(c.ready(0, false));
    }

    #[test]
    fn an_agent_the_plant_calls_dead_is_not_waited_for_from_that_tick() {
        let mut c = Collector::new(2, 1000, 0.01);
        for k in 0..3 {
            c.add_truth(k, 0.0, &truth(2));
            c.add_agent(&agent(0, k));
            c.add_links(k, 0.0, &[]);
        }
        c.add_agent(&agent(1, 0));
        assert!(c.ready(0, false));
        assert!(!c.ready(1, false), "agent 1 may still answer tick 1");
        // The plant, after its deadline: agent 1 died before tick 1. Another role's word or
        // another event kind would not do.
        let died =
            |role, kind| Event::new(1, 0.01, role, kind, Level::Error, "agent 1 died").vehicle(1);
        c.add_event(&died(Role::Agent, EventKind::ProcessDied));
        c.add_event(&died(Role::Plant, EventKind::Warning));
        assert!(!c.ready(1, false));
        c.add_event(&died(Role::Plant, EventKind::ProcessDied));
        assert!(c.ready(1, false) && c.ready(0, false));
        let b = c.buckets[&1].clone();
        assert!(c.agents_in(&b, 1), "tick 1 counts as complete");
    }

    #[test]
    fn events_sort_by_tick_role_source_seq() {
        let mut c = Collector::new(1, 10, 0.01);
        let e = |tick, role, source, seq| {
            let mut e = Event::new(
                tick,
                tick as f64 * 0.01,
                role,
                EventKind::Warning,
                Level::Info,
                "x",
            );
            e.source = source;
            e.seq = seq;
            e
        };
        c.add_event(&e(2, Role::Agent, 1, 0));
        c.add_event(&e(1, Role::Agent, 2, 1));
        c.add_event(&e(1, Role::Agent, 2, 0));
        c.add_event(&e(1, Role::Plant, u32::MAX, 0));
        let order: Vec<_> = c
            .events
            .values()
            .map(|e| (e.tick, e.role, e.source, e.seq))
            .collect();
        assert_eq!(
            order,
            vec![
                (1, 1, u32::MAX, 0),
                (1, 4, 2, 0),
                (1, 4, 2, 1),
                (2, 4, 1, 0)
            ]
        );
    }
}
