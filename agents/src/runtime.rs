//! One vehicle's controller between the bus and its law: what the agent process runs each tick,
//! free of I/O so the in-process simulation and the tests run exactly the same code.
//!
//! Each tick k it takes the car's own measurement of t_k and the neighbours' broadcasts of tick
//! k − 1 as the channel delivered them, builds the law's [`Input`], and turns the law's
//! [`Output`](crate::control::Output) into the one [`AgentOutput`] the process publishes. A
//! virtual leader (vehicle L) runs no law: it publishes the reference of t_{k+1}, the instant at
//! which the followers will use it.
//!
//! # Dead neighbours, dead channel
//!
//! The process tells the agent what the bus's liveness (iceoryx2's node list) said; the agent
//! decides what its law then sees, one rule for every law:
//!
//! - *A dead neighbour* ([`Agent::neighbour_died`]) is presented every tick as a fresh broadcast
//!   with health 0 and no slot, at the place it was last heard, standing still (its motors are
//!   off and it brakes to rest). Health 0 is how every law already treats an excluded car:
//!   DFTFC excludes it and re-assigns the formation over the remaining cars (eq. 3.49–3.50),
//!   the consensus laws drop it from their sums, Stage 1 keeps avoiding it where it was.
//! - *A dead leader agent* is replaced by its broadcast computed here: the virtual leader's
//!   broadcast is a pure function of the scenario's path and the tick, so nothing is lost.
//! - *A dead channel* ([`Agent::channel_died`]): no neighbour data will ever come again, and
//!   holding the last one would pull the car toward where its neighbours were. The law sees no
//!   follower neighbours and the leader's broadcast computed here, pinned with weight 1 (A = 0,
//!   B = I: L_m + B stays non-singular, Lemma 1, whatever the graph's pinning was), i.e. every
//!   follower tracks its own slot on the leader's path (docs/channel.md, "When the channel
//!   dies").

use std::collections::{BTreeMap, BTreeSet};

use plant::Scenario;
use plant::bus::{
    self, AgentOutput, Broadcast, Event, EventKind, LEADER, Level, LinkSample, MAX_DIAG,
    MAX_FOLLOWERS, Measured, Role, VehicleId,
};
use plant::scenario::{LeaderKind, Path2};

use crate::assignment::Assignment;
use crate::control::{self, Input, Law, Neighbour};
use crate::error::GainsError;

struct Link {
    /// Where the link sits in the channel's slice, which holds one sample per link of
    /// [`Scenario::links`] in that order.
    slot: usize,
    from: VehicleId,
    weight: f64,
    offset: [f64; 2],
}

/// A vehicle's controller with its view of the network.
pub struct Agent {
    me: VehicleId,
    law: Option<Box<dyn Law>>,
    leader_path: Path2,
    leader_kind: LeaderKind,
    offset: [f64; 2],
    wheelbase: f64,
    team: u32,
    period: f64,
    incoming: Vec<Link>,
    /// Links of the whole team: the length of the channel's slice.
    team_links: usize,
    heard: BTreeMap<VehicleId, (u64, LinkSample)>,
    /// Senders whose link to this car carried `valid = 0`: since which tick, and when the bus's
    /// liveness was last asked about them.
    silent_since: BTreeMap<VehicleId, (u64, Option<u64>)>,
    /// Neighbours whose process is gone.
    dead: BTreeSet<VehicleId>,
    /// The channel's process is gone.
    channel_gone: bool,
    /// How many of `Output::diag` the law names.
    n_diag: u32,
    /// The law failed: from then on the car is switched off and presented as excluded.
    failed: Option<LawFailure>,
    /// The last reference the law gave, held once it has failed.
    last_reference: [f64; 3],
    seq: u32,
}

/// A law that failed ([`crate::control::Law::step`] gave an error, or an output with a number
/// that is not finite): when, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct LawFailure {
    /// The tick it failed at.
    pub tick: u64,
    /// t of that tick, s.
    pub t: f64,
    /// What went wrong, where (for a Python law, the traceback's last frame).
    pub message: String,
}

/// How often (ticks) a neighbour that stays silent is looked up again in the bus's liveness.
const RECHECK_SILENT: u64 = 64;

impl Agent {
    /// The controller of vehicle `me` in `s` (the leader's when `me` is [`LEADER`]).
    pub fn new(s: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let law = if me == LEADER {
            None
        } else {
            Some(control::build(s, me)?)
        };
        Ok(Self::with_law(s, me, law))
    }

    /// The controller of vehicle `me` in `s` running `law` (None: the leader's), built by the
    /// caller: a law the registry does not build, a Python class.
    pub fn with_law(s: &Scenario, me: VehicleId, law: Option<Box<dyn Law>>) -> Self {
        let all = s.links();
        let incoming = all
            .iter()
            .enumerate()
            .filter(|&(_, &(_, to))| to == me)
            .map(|(slot, &(from, _))| Link {
                slot,
                from,
                weight: if from == LEADER {
                    s.pinning(me)
                } else {
                    s.adjacency(me, from)
                },
                offset: s.follower(from).map(|f| f.offset).unwrap_or([0.0; 2]),
            })
            .collect();
        let n_diag = law
            .as_ref()
            .map_or(0, |l| l.diagnostic_names().len().min(MAX_DIAG)) as u32;
        Self {
            me,
            law,
            leader_path: s.leader.path.clone(),
            leader_kind: s.leader.kind,
            offset: s.follower(me).map(|f| f.offset).unwrap_or([0.0; 2]),
            wheelbase: s.vehicle.l,
            team: s.n_followers() as u32,
            period: s.timing.control_period_s,
            incoming,
            team_links: all.len(),
            heard: BTreeMap::new(),
            silent_since: BTreeMap::new(),
            dead: BTreeSet::new(),
            channel_gone: false,
            n_diag,
            failed: None,
            last_reference: [0.0; 3],
            seq: 0,
        }
    }

    /// The name of the law this agent runs.
    pub fn law_name(&self) -> &str {
        self.law
            .as_ref()
            .map_or(control::leader::NAME, |l| l.name())
    }

    /// The law's failure, once it has failed.
    pub fn failure(&self) -> Option<&LawFailure> {
        self.failed.as_ref()
    }

    /// Take the channel's samples of tick `tick`; keeps the valid ones addressed to this car and
    /// notes when a sender's link fell silent. `links` is the channel's whole slice, or any part
    /// of it ([`Agent::mine`]).
    ///
    /// Why not filter the slice: it holds every link of the team, and each car scanning all of
    /// them made the agents' work per tick grow with the square of the team (190 samples of
    /// 256 bytes at 64 cars, read by each of 65 agents: 3.2 MB a tick). The channel's whole
    /// slice is read by place; any other slice is filtered.
    pub fn hear(&mut self, tick: u64, links: &[LinkSample]) {
        let by_place = links.len() == self.team_links
            && self.incoming.iter().all(|l| links[l.slot].to == self.me);
        if by_place {
            for i in 0..self.incoming.len() {
                self.take(tick, links[self.incoming[i].slot]);
            }
        } else {
            let me = self.me;
            for l in links.iter().filter(|l| l.to == me) {
                self.take(tick, *l);
            }
        }
    }

    /// This car's samples of the channel's slice `links`, to keep for a later tick.
    pub fn mine(&self, links: &[LinkSample]) -> Vec<LinkSample> {
        links.iter().filter(|l| l.to == self.me).copied().collect()
    }

    fn take(&mut self, tick: u64, l: LinkSample) {
        if l.valid != 0 {
            self.heard.insert(l.from, (tick, l));
            self.silent_since.remove(&l.from);
        } else {
            self.silent_since.entry(l.from).or_insert((tick, None));
        }
    }

    /// Neighbours to look up in the bus's liveness before tick `k`: those whose link fell silent
    /// since the last tick (heard at tick k − 1 in the normal case, so every receiver asks on the
    /// same tick), and every [`RECHECK_SILENT`] ticks those that stayed silent. Each one returned
    /// counts as asked at tick `k`.
    pub fn suspects(&mut self, k: u64) -> Vec<VehicleId> {
        let mut out = Vec::new();
        for (id, (_, asked)) in self.silent_since.iter_mut() {
            if self.dead.contains(id) {
                continue;
            }
            if asked.is_none_or(|a| k >= a + RECHECK_SILENT) {
                *asked = Some(k);
                out.push(*id);
            }
        }
        out
    }

    /// Neighbour `id`'s process is gone (the bus's liveness says so): from tick `k` on it is
    /// presented to the law as excluded (see the module documentation). Returns the event.
    pub fn neighbour_died(&mut self, id: VehicleId, k: u64) -> Event {
        self.dead.insert(id);
        let what = if id == LEADER {
            "the leader's broadcast is computed here from its path"
        } else {
            "treated as excluded (health 0): out of consensus and re-assignment"
        };
        self.event(
            Event::new(
                k,
                k as f64 * self.period,
                Role::Agent,
                EventKind::Warning,
                Level::Warning,
                &format!(
                    "vehicle {}'s agent died (its process is gone): {what}",
                    bus::vehicle_name(id)
                ),
            )
            .vehicle(id),
        )
    }

    /// The channel's process is gone: from tick `k` on the law sees the leader's term alone (see
    /// the module documentation). Returns the event.
    pub fn channel_died(&mut self, k: u64) -> Event {
        self.channel_gone = true;
        self.event(
            Event::new(
                k,
                k as f64 * self.period,
                Role::Agent,
                EventKind::Warning,
                Level::Warning,
                "the channel died (its process is gone): no neighbour data; tracking my slot on the leader's path alone",
            )
            .vehicle(self.me),
        )
    }

    /// Whether this agent knows the channel is gone.
    pub fn channel_gone(&self) -> bool {
        self.channel_gone
    }

    fn event(&mut self, mut ev: Event) -> Event {
        ev.source = self.me;
        ev.seq = self.seq;
        self.seq += 1;
        ev
    }

    /// Run tick `k` on measurement `m`; returns the output to publish, the law's events and the
    /// re-assignment it solved this tick, if any (for `fleet/formation/assignment`). Boxed: the
    /// bus form holds [`MAX_FOLLOWERS`] cars (7 KiB), and every tick would move it, `None` or not.
    pub fn step(
        &mut self,
        k: u64,
        m: Measured,
    ) -> (AgentOutput, Vec<Event>, Option<Box<bus::Assignment>>) {
        let t = k as f64 * self.period;
        let mut out = AgentOutput {
            tick: k,
            t,
            vehicle: self.me,
            ..Default::default()
        };
        let Some(law) = self.law.as_mut() else {
            let ahead = if self.leader_kind == LeaderKind::Virtual {
                t + self.period
            } else {
                t
            };
            let now = control::leader::leader_broadcast(&self.leader_path, t);
            out.state = control::leader::leader_broadcast(&self.leader_path, ahead);
            out.reference = [now.x, now.y, now.phi];
            return (out, Vec::new(), None);
        };
        let heard = &self.heard;
        let dead = &self.dead;
        let neighbour = |l: &Link| match heard.get(&l.from) {
            // Excluded, standing where it was last heard (see the module documentation).
            _ if dead.contains(&l.from) => {
                let last = heard
                    .get(&l.from)
                    .map(|(_, s)| s.received)
                    .unwrap_or_default();
                Neighbour {
                    id: l.from,
                    weight: l.weight,
                    state: Broadcast {
                        x: last.x,
                        y: last.y,
                        phi: last.phi,
                        psi: last.psi,
                        health: 0.0,
                        slot: -1,
                        ..Broadcast::default()
                    },
                    delta_mean: heard.get(&l.from).map_or(1.0, |(_, s)| s.delta_mean),
                    fresh: true,
                    offset: l.offset,
                }
            }
            Some((tick, s)) => Neighbour {
                id: l.from,
                weight: l.weight,
                state: s.received,
                delta_mean: s.delta_mean,
                fresh: tick + 1 == k,
                offset: l.offset,
            },
            None => Neighbour {
                id: l.from,
                weight: l.weight,
                state: Broadcast::default(),
                delta_mean: 1.0,
                fresh: false,
                offset: l.offset,
            },
        };
        let leader_link = self.incoming.iter().find(|l| l.from == LEADER);
        let leader = if self.channel_gone || dead.contains(&LEADER) {
            // Computed here, exactly as the leader agent would have sent it; pinned when the
            // channel is gone, since the leader's is then the only term left.
            Some(Neighbour {
                id: LEADER,
                weight: if self.channel_gone {
                    1.0
                } else {
                    leader_link.map_or(0.0, |l| l.weight)
                },
                state: leader_heard(&self.leader_path, self.leader_kind, self.period, k),
                delta_mean: 1.0,
                fresh: true,
                offset: [0.0; 2],
            })
            .filter(|l| l.weight != 0.0)
        } else {
            leader_link
                .filter(|l| heard.contains_key(&l.from))
                .map(neighbour)
        };
        let followers: Vec<Neighbour> = if self.channel_gone {
            Vec::new()
        } else {
            self.incoming
                .iter()
                .filter(|l| l.from != LEADER)
                .map(neighbour)
                .collect()
        };
        let input = Input {
            t,
            dt: self.period,
            me: self.me,
            offset: self.offset,
            meas: m,
            leader: leader.as_ref(),
            neighbours: &followers,
        };
        let result = if self.failed.is_some() {
            None
        } else {
            Some(law.step(&input).map_err(|e| e.message).and_then(|o| {
                match non_finite(&o, self.n_diag as usize) {
                    Some(what) => Err(format!("returned a non-finite number: {what}")),
                    None => Ok(o),
                }
            }))
        };
        let mut events = Vec::new();
        let o = match result {
            Some(Ok(o)) => o,
            Some(Err(why)) => {
                let message = format!(
                    "vehicle {}'s law `{}` failed at t = {t:.3} s: {why}",
                    bus::vehicle_name(self.me),
                    law.name()
                );
                let ev = Event::new(
                    k,
                    t,
                    Role::Agent,
                    EventKind::LawFailed,
                    Level::Error,
                    &message,
                )
                .vehicle(self.me);
                events.push(self.event(ev));
                let ev = Event::new(
                    k,
                    t,
                    Role::Agent,
                    EventKind::Excluded,
                    Level::Error,
                    &format!(
                        "vehicle {} switched off: its law failed; the others exclude it",
                        bus::vehicle_name(self.me)
                    ),
                )
                .vehicle(self.me);
                events.push(self.event(ev));
                self.failed = Some(LawFailure {
                    tick: k,
                    t,
                    message,
                });
                self.switched_off()
            }
            None => self.switched_off(),
        };
        self.last_reference = o.reference;
        out.tau = o.tau;
        out.motors_on = o.motors_on as u32;
        out.reference = o.reference;
        out.n_diag = self.n_diag;
        out.diag = o.diag;
        out.state = control::follower_broadcast(&m, &o, self.wheelbase, self.team);
        for e in o.events {
            let mut ev = Event::new(k, t, Role::Agent, e.kind, e.level, &e.message)
                .vehicle(self.me)
                .value(e.value);
            if let Some(c) = e.channel {
                ev = ev.channel(c as u32);
            }
            events.push(self.event(ev));
        }
        let assignment = o.assignment.as_ref().map(|a| Box::new(to_bus(k, a)));
        (out, events, assignment)
    }
}

impl Agent {
    /// What a car whose law failed answers: motors off, health 0, no slot, the last reference.
    fn switched_off(&self) -> control::Output {
        control::Output {
            tau: [0.0; 2],
            motors_on: false,
            health: 0.0,
            fault_estimate: [0.0; 2],
            slot: -1,
            reference: self.last_reference,
            ..Default::default()
        }
    }
}

/// The first number of `o` that is not finite, named (`tau[0] = NaN`); `n_diag` of `diag` count.
fn non_finite(o: &control::Output, n_diag: usize) -> Option<String> {
    let fields: [(&str, &[f64]); 5] = [
        ("tau", &o.tau),
        ("health", std::slice::from_ref(&o.health)),
        ("fault_estimate", &o.fault_estimate),
        ("reference", &o.reference),
        ("diag", &o.diag[..n_diag.min(MAX_DIAG)]),
    ];
    fields.iter().find_map(|(name, values)| {
        values
            .iter()
            .position(|v| !v.is_finite())
            .map(|i| match name {
                &"health" => format!("health = {}", values[i]),
                _ => format!("{name}[{i}] = {}", values[i]),
            })
    })
}

/// What the leader agent broadcast at tick k − 1, computed as it computes it: a pure function of
/// its path and the tick.
fn leader_heard(path: &Path2, kind: LeaderKind, period: f64, k: u64) -> Broadcast {
    let t = k.saturating_sub(1) as f64 * period;
    let ahead = if kind == LeaderKind::Virtual {
        t + period
    } else {
        t
    };
    control::leader::leader_broadcast(path, ahead)
}

/// The bus form of a re-assignment solved at tick `k` (at most [`MAX_FOLLOWERS`] cars).
fn to_bus(k: u64, a: &Assignment) -> bus::Assignment {
    let mut m = bus::Assignment {
        tick: k,
        t: a.t,
        solver: a.solver,
        cost: a.cost,
        ..Default::default()
    };
    let n = a.vehicles.len().min(MAX_FOLLOWERS);
    m.n = n as u32;
    for i in 0..n {
        m.vehicles[i] = a.vehicles[i];
        m.positions[i] = a.positions[i];
        m.offsets[i] = a.offsets.get(i).copied().unwrap_or_default();
        m.slots[i] = a.slots.get(i).copied().unwrap_or_default();
        m.assigned_slot[i] = a.assigned_slot[i] as u32;
    }
    m
}
