//! The channel process: every vehicle-to-vehicle link of a run.
//!
//! Each tick k it gathers the [`AgentOutput`] of tick k of every sender, builds one
//! [`LinkSample`] per link of [`Scenario::links`] (faded by the [`Schedule`], eq. 4.11), publishes
//! them as one slice on `fleet/channel/links` and wakes the plant. The agents read that slice at
//! tick k + 1, the recorder logs it.
//!
//! Services: subscribes to `fleet/agents/output`, publishes `fleet/channel/links`,
//! `fleet/channel/delivered` and `fleet/events`. Sleeps on the channel's doorbell, rings the
//! plant's, and tells the agents how many outputs each tick waits for, so that only the first and
//! the completing one ring (`plant::bus::Doorbells`).
//!
//! # Deadline and silent senders
//!
//! The deadline clock of tick k starts when the first output of tick k (from any agent) arrives:
//! that moment is when the agents started tick k, however long the plant took before (the
//! recorder's back-pressure may hold the plant for a while, and that must not make a sender
//! "silent"). A sender whose output of tick k has not come `timing.deadline_ms` later is
//! *silent*: its links of tick k are published with `valid = 0`, a Warning event names it (once
//! per silence), and later ticks no longer wait for it, so a dead agent costs the fleet one
//! deadline, not one per tick. Any output from a silent sender, even of a tick that has passed,
//! proves it alive again: from then on the channel waits for it as before.
//!
//! The channel waits indefinitely (waking every 100 ms to check for SIGINT/SIGTERM) while no agent
//! at all has produced tick k: with every agent gone there is nothing to carry, and the launcher
//! ends the run.
//!
//! # Dead processes
//!
//! A sender that is late for a whole wait slice is looked up in the bus's liveness
//! ([`Bus::node_alive`]): if its process is gone it is *dead* — silent for good, at once rather
//! than after the deadline, and its Warning says it died. Its receivers read the same `valid = 0`
//! links and ask the same node list (`agents::process`), which is how they learn of the death;
//! the wire carries nothing new. A dead plant (no tick for a wait slice after the run started,
//! and its node gone) ends the channel with [`BusError::Died`]. The channel's own scheduled
//! crash (`[[crashes]]`) SIGKILLs it at the top of its tick; what its receivers then do is in
//! docs/channel.md ("When the channel dies").

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use plant::Scenario;
use plant::bus::{
    AgentOutput, Bell, Broadcast, Bus, BusError, CrashSchedule, Event, EventKind, Ipc, Level,
    LinkSample, Ports, RECORDER_BUFFER, Role, VehicleId, agent_node, publisher, send_slice,
    vehicle_name, wait_ready,
};
use plant::scenario::CrashProcess;

use crate::error::Error;
use crate::fading::{Schedule, fade};

/// Longest single wait on the doorbell: how often the loop checks for SIGINT/SIGTERM.
pub const WAIT_SLICE: Duration = Duration::from_millis(100);

/// How often (ticks) a sender that fell silent alive is looked up again in the bus's liveness.
const RECHECK_SILENT: u64 = 64;

/// How often (in ticks) the loop checks for SIGINT/SIGTERM while data keeps it busy.
const ALIVE_EVERY: u64 = 1024;

/// What a run looked like from the channel.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct Outcome {
    /// Ticks published (the scenario's `ticks()` after a full run).
    pub ticks: u64,
    /// Link samples published, `ticks × links`.
    pub samples: u64,
    /// Link samples published with `valid = 0` (sender silent).
    pub silent_samples: u64,
    /// Link samples published with `faded = 1`.
    pub faded_samples: u64,
    /// Each time a sender fell silent: (sender, tick).
    pub silences: Vec<(VehicleId, u64)>,
    /// Each fading onset announced: (from, to, tick).
    pub fading_onsets: Vec<(VehicleId, VehicleId, u64)>,
    /// Agent outputs dropped: of a tick already published, of an unknown vehicle, or a second
    /// output of the same vehicle and tick.
    pub discarded: u64,
}

/// Run the channel of `scenario` on the bus `prefix` until its last tick.
///
/// Returns `Err(Error::Bus(BusError::Terminated))` on SIGINT/SIGTERM (the channel holds nothing
/// that needs finishing) and other errors when the bus fails.
pub fn run(prefix: &str, scenario: &Scenario) -> Result<Outcome, Error> {
    let bus = Bus::open(prefix, "channel", scenario.n_followers() + 1)?;
    let ports = bus.ports()?;
    let mut channel = Channel::new(scenario);
    let bells = &ports.bells;
    // Before any publisher: the plant starts tick 0 only once they exist.
    bells.expect(0, channel.waits_for());
    let outputs = Ports::subscriber(&ports.agent_output, RECORDER_BUFFER, "agents/output")?;
    let links_pub = Ports::slice_publisher(&ports.links, channel.links.len(), "channel/links")?;
    let delivered_pub =
        Ports::slice_publisher(&ports.delivered, channel.links.len(), "channel/delivered")?;
    let events_pub = publisher(&ports.events, "events")?;
    let deadline = Duration::from_secs_f64(scenario.timing.deadline_ms / 1000.0);
    let period = scenario.timing.control_period_s;
    let crash = CrashSchedule::new(scenario, CrashProcess::Channel, None);

    for k in 0..scenario.ticks() {
        crash.check(k);
        let t = k as f64 * period;
        // Gather tick k. The plant waits for every process to connect before tick 0, so nothing
        // needs doing before this loop.
        let mut first_seen: Option<Instant> = None;
        loop {
            drain(&outputs, &mut channel, k)?;
            if first_seen.is_none() && channel.seen(k) {
                first_seen = Some(Instant::now());
            }
            let wait = match first_seen {
                None => WAIT_SLICE,
                Some(t0) => {
                    let elapsed = t0.elapsed();
                    if channel.complete(k) {
                        break;
                    }
                    if elapsed >= deadline {
                        // One last look, so that a dead sender is called dead however slowly
                        // this machine got here.
                        find_dead(&bus, &mut channel, k);
                        break;
                    }
                    (deadline - elapsed).min(WAIT_SLICE)
                }
            };
            // IMPORTANT: a ring only says "look": the data is in the subscriber, drained above
            // after every wake-up, and most outputs ring nobody (`Doorbells::arrived`).
            let waited = Instant::now();
            // The spin looks at the tick's count, not at each output: at 16 cars and more a
            // tick outlasts the spin, which then ends (and the policy soon stops spinning: the
            // completing agent rings), instead of waking for output after output.
            let woken = wait_ready(bells, Bell::Channel, wait, || {
                outputs.has_samples().unwrap_or(true) && bells.all_in(k)
            })?;
            // IMPORTANT: `woken` is also false after a wake-up by a signal; only a whole silent
            // slice may cost liveness questions, one per sender asked (a /proc read; a node list,
            // which parses every node's TOML, the first time: `plant::bus` liveness.rs).
            if !woken && waited.elapsed() >= wait {
                bus.alive()?;
                if first_seen.is_some() {
                    find_dead(&bus, &mut channel, k);
                } else if k > 0 && !bus.node_alive("plant") {
                    // No tick for a wait slice and the clock is gone: nothing more will come.
                    return Err(BusError::Died("plant".into(), k.saturating_sub(1)).into());
                }
            }
        }

        // A sender that fell silent alive and died since: say so, once.
        if k % RECHECK_SILENT == 0 {
            for id in channel.silent_alive() {
                if !bus.node_alive(&agent_node(id)) {
                    channel.mark_dead(id);
                    let e = channel.died_while_silent(id, k, t);
                    events_pub.send_copy(e).map_err(|e| Error::Port {
                        what: "send",
                        port: "fleet/events",
                        tick: k,
                        message: format!("{e:?}"),
                    })?;
                }
            }
        }
        let (samples, events) = channel.publish(k, t, deadline);
        for e in events {
            events_pub.send_copy(e).map_err(|e| Error::Port {
                what: "send",
                port: "fleet/events",
                tick: k,
                message: format!("{e:?}"),
            })?;
        }
        send_slice(&delivered_pub, k, t, &samples)?;
        send_slice(&links_pub, k, t, &samples)?;
        // Before the plant can start tick k + 1, so that its agents know whom the channel needs.
        bells.expect(k + 1, channel.waits_for());
        bells.ring(Bell::Plant);
        if k % ALIVE_EVERY == ALIVE_EVERY - 1 {
            bus.alive()?;
        }
    }
    bus.linger_for_recorder(&ports, Duration::from_secs(30));
    Ok(channel.outcome)
}

/// Mark dead every sender still missing from tick `k` whose process is gone.
fn find_dead(bus: &Bus, channel: &mut Channel, k: u64) {
    for id in channel.missing(k) {
        if !bus.node_alive(&agent_node(id)) {
            channel.mark_dead(id);
        }
    }
}

/// Move every waiting agent output into `channel`.
fn drain(
    outputs: &Subscriber<Ipc, AgentOutput, ()>,
    channel: &mut Channel,
    k: u64,
) -> Result<(), Error> {
    while let Some(sample) = outputs.receive().map_err(|e| Error::Port {
        what: "receive",
        port: "fleet/agents/output",
        tick: k,
        message: format!("{e:?}"),
    })? {
        channel.put(sample.payload(), k);
    }
    Ok(())
}

/// What a silent link carries: zeros, health 0 (excluded), slot −1 (none), beside `valid = 0`.
pub fn silent_broadcast() -> Broadcast {
    Broadcast {
        slot: -1,
        ..Broadcast::default()
    }
}

/// The channel's state between ticks, without any I/O (so that it can be tested in-process).
#[derive(Debug)]
struct Channel {
    seed: u64,
    schedule: Schedule,
    links: Vec<(VehicleId, VehicleId)>,
    /// Per vehicle id: sends on at least one link.
    senders: Vec<bool>,
    /// Per vehicle id: declared silent and not heard since.
    silent: Vec<bool>,
    /// Per vehicle id: its process is gone (silent for good, never waited for again).
    dead: Vec<bool>,
    /// Broadcasts of the ticks not yet published, per vehicle id.
    pending: BTreeMap<u64, Vec<Option<Broadcast>>>,
    /// (link index, fading entry) pairs whose onset was announced.
    announced: BTreeSet<(usize, usize)>,
    seq: u32,
    outcome: Outcome,
}

impl Channel {
    fn new(scenario: &Scenario) -> Self {
        let links = scenario.links();
        let slots = scenario
            .vehicle_ids()
            .into_iter()
            .chain(links.iter().flat_map(|&(a, b)| [a, b]))
            .max()
            .map_or(1, |m| m as usize + 1);
        let mut senders = vec![false; slots];
        for &(from, _) in &links {
            senders[from as usize] = true;
        }
        Self {
            seed: scenario.seed,
            schedule: Schedule::new(scenario),
            links,
            senders,
            silent: vec![false; slots],
            dead: vec![false; slots],
            pending: BTreeMap::new(),
            announced: BTreeSet::new(),
            seq: 0,
            outcome: Outcome::default(),
        }
    }

    /// Keep `o` if its tick is `current` or later; any output revives a silent sender.
    fn put(&mut self, o: &AgentOutput, current: u64) {
        let id = o.vehicle as usize;
        if id >= self.senders.len() {
            self.outcome.discarded += 1;
            return;
        }
        self.silent[id] = false;
        if o.tick < current {
            self.outcome.discarded += 1;
            return;
        }
        let slots = self.senders.len();
        let slot = &mut self
            .pending
            .entry(o.tick)
            .or_insert_with(|| vec![None; slots])[id];
        if slot.is_some() {
            self.outcome.discarded += 1;
        } else {
            *slot = Some(o.state);
        }
    }

    /// Whether some agent has produced tick `k` (or a later one) yet.
    fn seen(&self, k: u64) -> bool {
        self.pending.range(k..).next().is_some()
    }

    /// Whether a tick waits for vehicle `id`: it sends on a link and is not known to be silent
    /// or dead. The one definition, for [`Self::complete`] and for the count the agents ring by
    /// ([`Self::waits_for`]): the two must agree, or the completing output would ring nobody.
    fn waited_for(&self, id: usize) -> bool {
        self.senders[id] && !self.silent[id] && !self.dead[id]
    }

    /// How many senders a tick waits for.
    fn waits_for(&self) -> usize {
        (0..self.senders.len())
            .filter(|&id| self.waited_for(id))
            .count()
    }

    /// Whether every sender not known to be silent or dead has delivered tick `k`.
    fn complete(&self, k: u64) -> bool {
        // Asked on every wake-up of the hot loop: no allocation.
        self.missing_iter(k).next().is_none()
    }

    /// The senders not known to be silent or dead that have not delivered tick `k`.
    fn missing(&self, k: u64) -> Vec<VehicleId> {
        self.missing_iter(k).collect()
    }

    fn missing_iter(&self, k: u64) -> impl Iterator<Item = VehicleId> + '_ {
        let heard = self.pending.get(&k);
        (0..self.senders.len())
            .filter(|&id| self.waited_for(id))
            .filter(move |&id| heard.is_none_or(|h| h[id].is_none()))
            .map(|id| id as VehicleId)
    }

    /// Senders declared silent (alive when they fell silent) not known dead.
    fn silent_alive(&self) -> Vec<VehicleId> {
        (0..self.senders.len())
            .filter(|&id| self.senders[id] && self.silent[id] && !self.dead[id])
            .map(|id| id as VehicleId)
            .collect()
    }

    /// The event of a silent sender found dead at tick `k` (time `t`).
    fn died_while_silent(&mut self, id: VehicleId, k: u64, t: f64) -> Event {
        let mut e = Event::new(
            k,
            t,
            Role::Channel,
            EventKind::Warning,
            Level::Warning,
            &format!(
                "agent {} died (its process is gone) while silent: its links carry valid = 0 for good",
                vehicle_name(id)
            ),
        )
        .vehicle(id);
        e.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        e
    }

    /// Sender `id`'s process is gone: silent from now on, for good.
    fn mark_dead(&mut self, id: VehicleId) {
        if let Some(d) = self.dead.get_mut(id as usize) {
            *d = true;
        }
    }

    /// The samples of tick `k` (time `t`) and the events that go with them; forgets tick `k` and
    /// anything older.
    fn publish(&mut self, k: u64, t: f64, deadline: Duration) -> (Vec<LinkSample>, Vec<Event>) {
        let heard = self
            .pending
            .remove(&k)
            .unwrap_or_else(|| vec![None; self.senders.len()]);
        self.pending = self.pending.split_off(&(k + 1));
        let mut events = Vec::new();
        for (id, (silent, got)) in self.silent.iter_mut().zip(&heard).enumerate() {
            if self.senders[id] && got.is_none() && !*silent {
                *silent = true;
                let id = id as VehicleId;
                self.outcome.silences.push((id, k));
                let to: Vec<String> = self
                    .links
                    .iter()
                    .filter(|&&(from, _)| from == id)
                    .map(|&(_, to)| vehicle_name(to))
                    .collect();
                let message = if self.dead[id as usize] {
                    format!(
                        "agent {} died (its process is gone) before tick {k}: its links to {} carry valid = 0 for good",
                        vehicle_name(id),
                        to.join(", ")
                    )
                } else {
                    format!(
                        "no broadcast from {} for tick {k} within {} ms: its links to {} carry valid = 0 until it is heard again",
                        vehicle_name(id),
                        deadline.as_millis(),
                        to.join(", ")
                    )
                };
                events.push(
                    Event::new(
                        k,
                        t,
                        Role::Channel,
                        EventKind::Warning,
                        Level::Warning,
                        &message,
                    )
                    .vehicle(id),
                );
            }
        }
        let mut samples = Vec::with_capacity(self.links.len());
        for (i, &(from, to)) in self.links.iter().enumerate() {
            let sent = heard[from as usize];
            let mut s = fade(
                self.seed,
                &self.schedule,
                from,
                to,
                k,
                t,
                &sent.unwrap_or_else(silent_broadcast),
            );
            if sent.is_none() {
                s.valid = 0;
                self.outcome.silent_samples += 1;
            }
            if let Some(imp) = self.schedule.at(from, to, t) {
                self.outcome.faded_samples += 1;
                if self.announced.insert((i, imp.entry)) {
                    self.outcome.fading_onsets.push((from, to, k));
                    events.push(
                        Event::new(k, t, Role::Channel, EventKind::FadingOnset, Level::Info, &format!(
                            "link {} → {} fades: δ ~ N(δ* = {}, σ = {}) on (0, 1], E[δ] = {:.4} (fading[{}])",
                            vehicle_name(from),
                            vehicle_name(to),
                            imp.law.delta_star,
                            imp.law.sigma,
                            imp.law.expectation(),
                            imp.entry
                        ))
                        .vehicle(to)
                        .value(imp.law.delta_star),
                    );
                }
            }
            samples.push(s);
        }
        for e in &mut events {
            e.seq = self.seq;
            self.seq = self.seq.wrapping_add(1);
        }
        self.outcome.ticks = k + 1;
        self.outcome.samples += samples.len() as u64;
        (samples, events)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::fading::fade_broadcast;

    const SCENARIO: &str = r#"
        name = "three"
        duration_s = 0.01
        seed = 5

        [leader]
        path = { kind = "circle", speed = 1.35, omega = 0.5 }

        [[followers]]
        id = 1

        [[followers]]
        id = 2

        [[followers]]
        id = 3

        [graph]
        a = [[0, 1, 0], [1, 0, 0], [1, 0, 0]]
        b = [1, 0, 0]

        [[fading]]
        from = 1
        mean = 0.45
        sigma = 0.2
        start_s = 0.0025
        end_s = 0.0055

        [[fading]]
        from = 1
        to = 2
        mean = 0.8
        start_s = 0.0045
    "#;

    fn scenario() -> Scenario {
        let s = Scenario::parse(SCENARIO, Path::new("t.toml")).expect("parses");
        s.validate(Path::new("t.toml")).expect("valid");
        s
    }

    fn output(vehicle: VehicleId, tick: u64) -> AgentOutput {
        let x = f64::from(vehicle) + tick as f64 / 1000.0;
        AgentOutput {
            tick,
            vehicle,
            state: Broadcast {
                x,
                y: -x,
                phi: 0.5,
                v: 1.0,
                health: 1.0,
                slot: vehicle as i32,
                team: 3,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn outputs_of_older_ticks_are_discarded_and_newer_ones_kept() {
        let s = scenario();
        let mut c = Channel::new(&s);
        assert_eq!(c.links, vec![(0, 1), (2, 1), (1, 2), (1, 3)]);
        assert!(!c.seen(4));
        c.put(&output(1, 3), 4);
        assert!(!c.seen(4));
        c.put(&output(1, 5), 4);
        assert!(
            c.seen(4),
            "a newer output shows the fleet has started tick 4"
        );
        for v in [0, 1, 2] {
            c.put(&output(v, 4), 4);
        }
        assert!(c.complete(4), "vehicle 3 sends on no link: not waited for");
        c.put(&output(1, 4), 4);
        c.put(&output(9, 4), 4);
        assert_eq!(c.outcome.discarded, 3);
        let (samples, events) = c.publish(4, 0.004, Duration::from_secs(2));
        assert!(samples.iter().all(|s| s.valid == 1));
        assert_eq!(samples[1].sent, output(2, 4).state);
        // Tick 5's output of vehicle 1 is still there.
        assert!(c.seen(5));
        assert!(!c.complete(5));
        assert_eq!(c.pending.get(&5).unwrap()[1], Some(output(1, 5).state));
        // Fading of links 1 → 2 and 1 → 3 starts at 2.5 ms (tick 3), but tick 4 is the first
        // published here.
        assert_eq!(
            events
                .iter()
                .filter(|e| e.event_kind() == EventKind::FadingOnset)
                .count(),
            2
        );
    }

    #[test]
    fn silent_senders_give_invalid_links_warn_once_and_revive() {
        let s = scenario();
        let mut c = Channel::new(&s);
        let deadline = Duration::from_millis(2000);
        // Tick 0: vehicle 2 says nothing.
        c.put(&output(0, 0), 0);
        c.put(&output(1, 0), 0);
        assert!(!c.complete(0));
        let (samples, events) = c.publish(0, 0.0, deadline);
        let by_link: Vec<(VehicleId, VehicleId, u32)> =
            samples.iter().map(|s| (s.from, s.to, s.valid)).collect();
        assert_eq!(by_link, vec![(0, 1, 1), (2, 1, 0), (1, 2, 1), (1, 3, 1)]);
        assert_eq!(samples[1].sent, silent_broadcast());
        assert_eq!(samples[1].received, silent_broadcast());
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].event_kind(), EventKind::Warning);
        assert_eq!(events[0].vehicle, 2);
        assert!(
            events[0].message().contains("no broadcast from 2"),
            "{}",
            events[0].message()
        );
        // Tick 1: still silent, no second warning, and the tick does not wait for it.
        c.put(&output(0, 1), 1);
        c.put(&output(1, 1), 1);
        assert!(c.complete(1));
        let (samples, events) = c.publish(1, 0.001, deadline);
        assert_eq!(samples[1].valid, 0);
        assert!(events.is_empty());
        // A late output of tick 1 proves it alive: tick 2 waits for it again.
        c.put(&output(2, 1), 2);
        c.put(&output(0, 2), 2);
        c.put(&output(1, 2), 2);
        assert!(!c.complete(2));
        c.put(&output(2, 2), 2);
        assert!(c.complete(2));
        let (samples, _) = c.publish(2, 0.002, deadline);
        assert!(samples.iter().all(|s| s.valid == 1));
        assert_eq!(c.outcome.silences, vec![(2, 0)]);
        assert_eq!(c.outcome.silent_samples, 2);
    }

    #[test]
    fn a_dead_sender_is_not_waited_for_and_its_warning_says_it_died() {
        let s = scenario();
        let mut c = Channel::new(&s);
        c.put(&output(0, 0), 0);
        c.put(&output(1, 0), 0);
        assert_eq!(c.missing(0), vec![2]);
        c.mark_dead(2);
        assert!(c.complete(0), "a dead sender is not waited for");
        let (samples, events) = c.publish(0, 0.0, Duration::from_secs(2));
        assert_eq!(samples[1].valid, 0);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].vehicle, 2);
        assert!(
            events[0].message().contains("agent 2 died"),
            "{}",
            events[0].message()
        );
        // Never waited for again, never warned about again, and not in the count the agents
        // ring by: the tick is complete on the output that makes the count.
        assert_eq!(c.waits_for(), 2);
        c.put(&output(0, 1), 1);
        assert!(!c.complete(1));
        c.put(&output(1, 1), 1);
        assert!(c.complete(1));
        let (_, events) = c.publish(1, 0.001, Duration::from_secs(2));
        assert!(events.is_empty());
    }

    #[test]
    fn fading_onsets_are_announced_once_per_schedule_entry() {
        let s = scenario();
        let mut c = Channel::new(&s);
        let mut onsets = Vec::new();
        for k in 0..s.ticks() {
            for v in 0..=3 {
                c.put(&output(v, k), k);
            }
            assert!(c.complete(k));
            let t = k as f64 * s.timing.control_period_s;
            let (samples, events) = c.publish(k, t, Duration::from_secs(2));
            for e in events {
                assert_eq!(e.event_kind(), EventKind::FadingOnset);
                assert_eq!(Role::from_u32(e.role), Role::Channel);
                onsets.push((k, e.vehicle, e.value, e.message().to_string()));
            }
            for smp in &samples {
                // Leader links are clean, and the received state is the faded sent one.
                if smp.from == 0 {
                    assert_eq!((smp.faded, smp.delta), (0, 1.0));
                }
                assert_eq!(smp.received, fade_broadcast(smp.delta, &smp.sent));
            }
        }
        let short: Vec<(u64, u32, f64)> = onsets.iter().map(|o| (o.0, o.1, o.2)).collect();
        // Entry 0 (1 → every receiver, 2.5 ms to 5.5 ms) on links 1 → 2 and 1 → 3; entry 1 (1 → 2
        // from 4.5 ms) takes over 1 → 2 once entry 0 ends.
        assert_eq!(short, vec![(3, 2, 0.45), (3, 3, 0.45), (6, 2, 0.8)]);
        assert!(
            onsets[0].3.contains("1 → 2") && onsets[0].3.contains("σ = 0.2"),
            "{}",
            onsets[0].3
        );
        assert!(onsets[0].3.len() <= 160);
        assert_eq!(c.outcome.ticks, s.ticks());
        assert_eq!(c.outcome.samples, 4 * s.ticks());
        // Ticks 3, 4, 5 on two links, then 6…9 on 1 → 2.
        assert_eq!(c.outcome.faded_samples, 3 * 2 + 4);
    }
}
