//! Per-tick buckets: which samples of a tick have come, when the tick can be written, and what
//! was lost. Free of the bus, so that its decisions are tested without processes; the recorder
//! process ([`crate::process`]) feeds it what it reads and writes what it hands out.
//!
//! A bucket is written when it is complete — the truth, one output per agent 0…N (but an agent
//! the plant has called dead, `process_died`, from that tick on) and the links — and the plant
//! has moved past it (its truth of tick k+1 is in). A part that cannot come any more is given
//! up: truth or links once a later tick's arrived (one publisher each, in order), anything once
//! the plant is [`FORCE_LAG_TICKS`] ahead, links once the channel has gone. Every part given up
//! is counted, one per bus message ([`Losses::missing_samples`]), and so is every part of a tick
//! passed over whole.

use std::collections::BTreeMap;

use plant::bus::{AgentOutput, Assignment, Event, EventKind, LinkSample, Role, TruthState};
use plant::scenario::Scenario;

use crate::error::Error;
use crate::writer::{LogWriter, Losses, TickData};

/// A bucket still missing parts is written once the plant is this many ticks ahead of it.
pub const FORCE_LAG_TICKS: u64 = 64;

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
    /// The first tick whose links will not come: the channel had gone when it was due.
    links_gone_from: Option<u64>,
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
            links_gone_from: None,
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

    /// For a reader that joined a run under way (the live view), once, when its first truth has
    /// come: start at the tick after it, the first one whose every part was sent after it had
    /// subscribed (if it subscribed to the agents' outputs before the truth), so that the ticks
    /// before count neither as written nor as lost.
    pub fn join_late(&mut self) {
        if let Some(k) = self.newest_truth {
            self.next = k + 1;
            self.buckets.retain(|&t, _| t > k);
        }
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

    /// Bus messages tick `k` should have: its truth, the output of every agent alive at `k`, and
    /// its links unless the channel had gone.
    fn expected(&self, k: u64) -> u64 {
        let agents = self
            .gone_from
            .iter()
            .filter(|g| g.is_none_or(|g| g > k))
            .count() as u64;
        let links = u64::from(self.links_gone_from.is_none_or(|g| k < g));
        1 + agents + links
    }

    /// Of those, the ones bucket `b` of tick `k` lacks.
    fn missing(&self, b: &Bucket, k: u64) -> u64 {
        let agents = b
            .agents
            .iter()
            .zip(&self.gone_from)
            .filter(|(a, g)| a.is_none() && g.is_none_or(|g| g > k))
            .count() as u64;
        let links = u64::from(b.links.is_none() && self.links_gone_from.is_none_or(|g| k < g));
        u64::from(b.truth.is_none()) + agents + links
    }

    fn write_bucket<W: std::io::Write + std::io::Seek>(
        &mut self,
        k: u64,
        w: &mut LogWriter<W>,
        flush_events: bool,
    ) -> Result<(), Error> {
        // Ticks passed over without a bucket: nothing of them came.
        for skipped in self.next..k {
            self.losses.missing_samples += self.expected(skipped);
        }
        let b = self.buckets.remove(&k);
        self.next = k + 1;
        if let Some(b) = b {
            let missing = self.missing(&b, k);
            if missing > 0 {
                self.losses.incomplete_buckets += 1;
                self.losses.missing_samples += missing;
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
        } else {
            self.losses.missing_samples += self.expected(k);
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
        if channel_gone && self.links_gone_from.is_none() {
            self.links_gone_from = Some(self.newest_link.map_or(0, |n| n + 1));
        }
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

    /// At the end: write every bucket still held up to the newest truth read, in tick order,
    /// with what it has; then every remaining event, sorted.
    ///
    /// The recording ends with the plant's last truth it read. A later tick's samples (agents
    /// answer a tick before the plant closes it) are of a tick in flight, which the log does not
    /// hold: written, they would make a tick of one agent's output, counted as held and as all
    /// its other parts lost.
    pub fn flush_all<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut LogWriter<W>,
    ) -> Result<(), Error> {
        let last = self.newest_truth;
        while let Some((&k, _)) = self.buckets.first_key_value() {
            if last.is_none_or(|n| k > n) {
                self.buckets.clear();
                break;
            }
            self.write_bucket(k, w, true)?;
        }
        self.write_events(w, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::bus::{Level, truth_flags};
    use std::io::Cursor;
    use std::path::Path;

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

    fn writer(c: &Collector) -> LogWriter<Cursor<Vec<u8>>> {
        let text = "name = \"t\"\nduration_s = 0.1\n[leader]\npath = { kind = \"circle\", speed = 1.0, omega = 0.5 }\n[[followers]]\nid = 1\n";
        let s = Scenario::parse(text, Path::new("t.toml")).unwrap();
        s.validate(Path::new("t.toml")).unwrap();
        assert_eq!(s.n_followers() + 1, c.n_agents);
        let laws = crate::laws::Laws::default();
        LogWriter::new(Cursor::new(Vec::new()), &s, &laws, Path::new("memory")).unwrap()
    }

    #[test]
    fn every_missing_message_is_counted_once() {
        let mut c = Collector::new(2, 100, 0.01);
        let mut w = writer(&c);
        let full = |c: &mut Collector, k: u64| {
            c.add_truth(k, 0.0, &truth(2));
            c.add_agent(&agent(0, k));
            c.add_agent(&agent(1, k));
            c.add_links(k, 0.0, &[]);
        };
        full(&mut c, 0);
        // Tick 1: agent 1's output and the links never come; tick 2 never comes at all.
        c.add_truth(1, 0.0, &truth(2));
        c.add_agent(&agent(0, 1));
        for k in 3..3 + FORCE_LAG_TICKS {
            full(&mut c, k);
        }
        c.write_ready(&mut w, usize::MAX, false).unwrap();
        // Ticks 1 and 2 forced out, then 3… written until the one the plant has not passed.
        assert_eq!(c.next_tick(), 2 + FORCE_LAG_TICKS);
        let l = c.losses();
        // Tick 1: two; tick 2: truth, two outputs, links.
        assert_eq!(l.missing_samples, 2 + 4, "{l:?}");
        assert_eq!((l.incomplete_buckets, l.link_gaps, l.dropped()), (1, 2, 6));
        // The links of tick 1 after all: late, and no second count.
        c.add_links(1, 0.0, &[]);
        assert_eq!((c.losses().late_samples, c.losses().dropped()), (1, 6));
    }

    #[test]
    fn a_late_reader_starts_after_its_first_truth_and_owes_nothing_before() {
        let mut c = Collector::new(2, 100, 0.01);
        let mut w = writer(&c);
        // Subscribed during tick 5: agent 0's output of tick 5 went out before.
        c.add_agent(&agent(1, 5));
        c.add_truth(5, 0.05, &truth(2));
        c.join_late();
        for k in 6..9 {
            c.add_truth(k, 0.0, &truth(2));
            c.add_agent(&agent(0, k));
            c.add_agent(&agent(1, k));
            c.add_links(k, 0.0, &[]);
        }
        c.write_ready(&mut w, usize::MAX, false).unwrap();
        // 6 and 7 written; 8 waits for the plant to move on.
        assert_eq!((c.next_tick(), w.ticks_written()), (8, 2));
        assert_eq!(c.losses().dropped(), 0, "{:?}", c.losses());
    }

    #[test]
    fn the_recording_ends_with_the_newest_truth() {
        let mut c = Collector::new(2, 100, 0.01);
        let mut w = writer(&c);
        for k in 0..3 {
            c.add_truth(k, 0.0, &truth(2));
            c.add_agent(&agent(0, k));
            c.add_agent(&agent(1, k));
            c.add_links(k, 0.0, &[]);
        }
        // Agent 0 has answered ticks 3 and 4, which the plant never closed.
        c.add_agent(&agent(0, 3));
        c.add_agent(&agent(0, 4));
        c.write_ready(&mut w, usize::MAX, false).unwrap();
        c.flush_all(&mut w).unwrap();
        assert_eq!((w.ticks_written(), c.losses()), (3, Losses::default()));
    }

    #[test]
    fn a_dead_agent_and_a_gone_channel_owe_nothing() {
        let mut c = Collector::new(2, 100, 0.01);
        let mut w = writer(&c);
        let died = Event::new(
            1,
            0.01,
            Role::Plant,
            EventKind::ProcessDied,
            Level::Error,
            "x",
        );
        c.add_event(&died.vehicle(1));
        for k in 0..3 {
            c.add_truth(k, 0.0, &truth(2));
            c.add_agent(&agent(0, k));
            if k == 0 {
                c.add_agent(&agent(1, k));
                c.add_links(k, 0.0, &[]);
            }
        }
        c.write_ready(&mut w, usize::MAX, true).unwrap();
        assert_eq!(c.next_tick(), 2);
        assert_eq!(c.losses(), Losses::default());
    }
}
