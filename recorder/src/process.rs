//! The recorder process: listens to the run's bus and writes the log.
//!
//! It takes no part in the lock-step. It drains its subscribers (truth, agent outputs, links,
//! events), sleeping [`IDLE_WAIT`] whenever a drain brought nothing new, and files each sample
//! in its tick's bucket ([`Collector`]). A bucket is written when it is complete and the plant
//! has moved past it (by then every process has sent everything it had for tick k, events
//! included), in a fixed order: truth, agents by id, links, scene and frames when due, then the
//! events of ticks ≤ k sorted by (tick, role, source, seq), then the re-assignments of ticks ≤ k
//! sorted by (tick, solver). Arrival order therefore never reaches the file. A part that cannot
//! come any more is given up, counted message by message ([`crate::collect`]).
//!
//! *Back-pressure.* The recorder reads a service only while it is at most `MAX_PENDING` ticks
//! ahead of what it writes, so the backlog waits in iceoryx2's queues, whose publishers block
//! when a queue is full. A recorder that is slow, or stopped (SIGSTOP, a debugger), therefore
//! holds the fleet back rather than losing data: the plant blocks on its truth, whose queue
//! ([`RECORDER_BUFFER`]) is the shortest, before any agent blocks on its output (twice as long),
//! so no one waits on a deadline meanwhile, and the run resumes where it was, losslessly.
//!
//! The recording ends after the last tick (0…ticks−1), on SIGINT/SIGTERM, or when the plant has
//! gone (no publisher on the truth service) and nothing arrived for [`PLANT_GONE_QUIET`]. It then
//! drains what is queued once more, writes what it holds — complete buckets and the available
//! data of incomplete ones, in tick order, then the remaining events — and finishes the file, so
//! the log is valid however the run ended. A recording that is not the whole run, or lost data,
//! ends with a `recorder` warning on `/events` saying so (beside the `recording` metadata); the
//! launcher compares the ticks written with the plant's and fails the run when they differ.
//!
//! The file is written as the hidden partial file beside `out` ([`crate::logfile`]) and renamed
//! onto `out` only once finished, so `out` never holds a half-written log, and a file already
//! there is replaced by this run's log or not at all.
//!
//! A plant that *died* (SIGKILL, a crash: its node is dead in the bus's liveness, asked at most
//! every [`LIVENESS_EVERY`] while nothing arrives) unpublishes nothing, so it is found through the
//! node list instead; the log then ends the same way, with a `process_died` event naming the
//! plant. The recorder's own death cannot be written down by itself: its scheduled crash
//! (`[[crashes]]`) SIGKILLs it before it writes the tick, and the launcher recovers what reached
//! the partial file ([`crate::recover`]).

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::prelude::PortFactory;
use plant::bus::{
    ASSIGNMENT_BUFFER, AgentOutput, Assignment, Bus, BusError, CrashSchedule, Event, EventKind,
    Ipc, Level, LinkSample, Ports, RECORDER_BUFFER, Role, TickHeader, TruthState,
};
use plant::scenario::{CrashProcess, Scenario};

pub use crate::collect::{Collector, FORCE_LAG_TICKS};
use crate::error::Error;
use crate::laws::Laws;
use crate::logfile;
use crate::writer::{End, LogWriter, Summary};

/// Sleep between drains that brought nothing.
pub const IDLE_WAIT: Duration = Duration::from_micros(500);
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

type Sub<P, H> = Subscriber<Ipc, P, H>;

/// The recorder's subscribers; the live view ([`crate::live`]) reads through them too.
pub(crate) struct Subs {
    pub(crate) truth: Sub<[TruthState], TickHeader>,
    pub(crate) agents: Sub<AgentOutput, ()>,
    /// None for the live view: the links service has no subscriber slot to spare for it.
    pub(crate) links: Option<Sub<[LinkSample], TickHeader>>,
    pub(crate) events: Sub<Event, ()>,
    pub(crate) assignment: Sub<Assignment, ()>,
    pub(crate) agents_per_tick: usize,
}

impl Subs {
    /// The recorder's subscriptions, which the live view shares (without the links, when
    /// `links` is false). IMPORTANT: the agents' outputs before the truth. Tick k + 1's outputs
    /// are sent after the truth of k, so a late joiner's first tick after its first truth read is
    /// whole ([`Collector::join_late`]); before tick 0 the order does not matter.
    pub(crate) fn open(
        ports: &Ports,
        agents_per_tick: usize,
        links: bool,
    ) -> Result<Self, BusError> {
        // Twice the truth's queue: see "Back-pressure" in the module documentation.
        let agents = Ports::subscriber(&ports.agent_output, 2 * RECORDER_BUFFER, "agent output")?;
        Ok(Self {
            truth: Ports::subscriber(&ports.truth, RECORDER_BUFFER, "truth")?,
            agents,
            links: if links {
                Some(Ports::subscriber(
                    &ports.links,
                    2 * RECORDER_BUFFER,
                    "links",
                )?)
            } else {
                None
            },
            events: Ports::subscriber(&ports.events, RECORDER_BUFFER, "events")?,
            assignment: Ports::subscriber(
                &ports.assignment,
                ASSIGNMENT_BUFFER,
                "formation/assignment",
            )?,
            agents_per_tick,
        })
    }

    /// Connect to every publisher the recorder records, once they all exist: whether it did.
    /// Called before tick 0 until it does; the plant starts only once it has
    /// ([`plant::bus::Doorbells::recorder_listening`] says why a subscriber that exists is not
    /// enough). Every agent sends outputs and assignments, and every process of the run events.
    fn listen(&self, ports: &Ports) -> Result<bool, BusError> {
        let n = self.agents_per_tick;
        let all = ports.truth.dynamic_config().number_of_publishers() >= 1
            && ports.agent_output.dynamic_config().number_of_publishers() >= n
            && ports.assignment.dynamic_config().number_of_publishers() >= n
            && ports.events.dynamic_config().number_of_publishers() >= n + 2
            && (self.links.is_none() || ports.links.dynamic_config().number_of_publishers() >= 1);
        if !all {
            return Ok(false);
        }
        let connect = |service: &str, r: Result<(), ConnectionFailure>| {
            r.map_err(|e| BusError::Iceoryx {
                what: "connect",
                service: service.into(),
                message: format!("{e:?}"),
            })
        };
        connect("truth", self.truth.update_connections())?;
        connect("agent output", self.agents.update_connections())?;
        if let Some(l) = &self.links {
            connect("links", l.update_connections())?;
        }
        connect("events", self.events.update_connections())?;
        connect("formation/assignment", self.assignment.update_connections())?;
        Ok(true)
    }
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
            if links
                && let Some(l) = &self.links
                && let Some(s) = l.receive().map_err(recv_err("links"))?
            {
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
    pub(crate) fn drain(&self, c: &mut Collector, events_only: bool) -> Result<usize, BusError> {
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
            while let Some(l) = &self.links
                && let Some(s) = l.receive().map_err(recv_err("links"))?
            {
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

/// Record the run `prefix` of `scenario`, whose agents run `laws`, into the MCAP file `out`,
/// which gets `mode` ([`logfile::PRIVATE`] unless the user asked otherwise).
///
/// Opens the bus and creates the subscribers first thing (the plant waits for them before its
/// first tick), then records until the run ends (see the module documentation). However it
/// ends, the file is finished and valid. It is written as `out`'s partial file
/// ([`logfile::partial`]) and renamed onto `out` when finished; after a bus failure it is left
/// there, finished, and the error returned: the launcher recovers it as it does a dead
/// recorder's, with a note that says so.
pub fn run(
    prefix: &str,
    scenario: &Scenario,
    laws: &Laws,
    out: &Path,
    mode: u32,
) -> Result<Summary, Error> {
    let bus = Bus::open(prefix, "recorder", scenario.n_followers() + 1)?;
    let ports = bus.ports()?;
    let subs = Subs::open(&ports, scenario.n_followers() + 1, true)?;
    let part = logfile::partial(out, prefix);
    let mut writer = LogWriter::create(&part, scenario, laws)?;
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
    if end == End::Complete {
        wait_for_viewer(&bus, &ports, &subs, &mut c);
    }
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
            "recording {}: {} of {} ticks written, {} messages of them dropped ({} link gaps, {} incomplete ticks, {} late samples)",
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
        path: part.clone(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(Error::io(&part))?;
    outcome?;
    logfile::publish(&part, out, mode)?;
    Ok(summary)
}

/// Sleep `d` on the node; whether SIGINT or SIGTERM asked the recorder to stop.
///
/// IMPORTANT: iceoryx2 catches every catchable signal without `SA_RESTART`, so any of them — a
/// SIGCONT above all, when a stopped recorder resumes — cuts the sleep short, and `Node::wait`
/// calls that `Interrupt` just as it calls a Ctrl-C. Taken for a stop, it ended the recording
/// of every run whose recorder was paused (SIGSTOP, a debugger, a suspended terminal), and the
/// fleet ran on unrecorded. iceoryx2 keeps the last signal until it is asked for, so asking
/// again tells a termination request from any other signal.
pub(crate) fn stop_requested(bus: &Bus, d: Duration) -> bool {
    match bus.node.wait(d) {
        Ok(()) => false,
        Err(NodeWaitFailure::TerminationRequest) => true,
        Err(NodeWaitFailure::Interrupt) => bus.node.wait(Duration::ZERO).is_err(),
    }
}

/// The live view ([`crate::live`]) reports what it served on `/events` after the plant's end,
/// just before it leaves: wait for that, at most [`END_GRACE`], while another reader of the truth
/// (the viewer: the service has room for one besides the recorder) is still there.
fn wait_for_viewer(bus: &Bus, ports: &Ports, subs: &Subs, c: &mut Collector) {
    let since = Instant::now();
    while ports.truth.dynamic_config().number_of_subscribers() > 1 && since.elapsed() < END_GRACE {
        if subs.drain(c, true).is_err() || stop_requested(bus, IDLE_WAIT) {
            break;
        }
    }
}

/// After the plant's `end` event: read until nothing has come for [`END_QUIET`] (a send held up
/// by back-pressure may still be delivering to this subscriber), writing what is ready; the
/// caller flushes the rest. Returns whether SIGINT or SIGTERM cut it short.
fn finish_after_end(
    bus: &Bus,
    ports: &Ports,
    subs: &Subs,
    c: &mut Collector,
    w: &mut LogWriter<std::io::BufWriter<std::fs::File>>,
) -> Result<bool, Error> {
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
        if stop_requested(bus, IDLE_WAIT) {
            return Ok(!c.done());
        }
    }
    Ok(false)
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
    let mut listening = false;
    loop {
        if !listening && subs.listen(ports)? {
            listening = true;
            ports.bells.set_recorder_listening();
        }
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
            let stopped = finish_after_end(bus, ports, subs, c, w)?;
            return Ok(if stopped {
                End::Terminated
            } else {
                End::Complete
            });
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
        if stop_requested(bus, pause) {
            return Ok(End::Terminated);
        }
    }
    // Every tick is written; wait for the plant's `end` event, its last word (the producers stay
    // connected until the recorder has left, since iceoryx2 may drop what a departed publisher
    // left unread).
    let since = Instant::now();
    while !plant_gone() && !c.saw_end() && since.elapsed() < END_GRACE {
        subs.drain(c, true)?;
        if stop_requested(bus, IDLE_WAIT) {
            break;
        }
    }
    Ok(End::Complete)
}
