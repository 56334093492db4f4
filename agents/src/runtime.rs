//! One vehicle's controller between the bus and its law: what the agent process runs each tick,
//! free of I/O so the in-process simulation and the tests run exactly the same code.
//!
//! Each tick k it takes the car's own measurement of t_k and the neighbours' broadcasts of tick
//! k − 1 as the channel delivered them, builds the law's [`Input`], and turns the law's
//! [`Output`](crate::control::Output) into the one [`AgentOutput`] the process publishes. A
//! virtual leader (vehicle L) runs no law: it publishes the reference of t_{k+1}, the instant at
//! which the followers will use it.

use std::collections::BTreeMap;

use plant::Scenario;
use plant::bus::{
    self, AgentOutput, Broadcast, Event, LEADER, LinkSample, MAX_DIAG, MAX_FOLLOWERS, Measured,
    Role, VehicleId,
};
use plant::scenario::{LeaderKind, Path2};

use crate::assignment::Assignment;
use crate::control::{self, Input, Law, Neighbour};
use crate::error::GainsError;

struct Link {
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
    heard: BTreeMap<VehicleId, (u64, LinkSample)>,
    seq: u32,
}

impl Agent {
    /// The controller of vehicle `me` in `s` (the leader's when `me` is [`LEADER`]).
    pub fn new(s: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let law = if me == LEADER {
            None
        } else {
            Some(control::build(s, me)?)
        };
        let incoming = s
            .links()
            .into_iter()
            .filter(|&(_, to)| to == me)
            .map(|(from, _)| Link {
                from,
                weight: if from == LEADER {
                    s.pinning(me)
                } else {
                    s.adjacency(me, from)
                },
                offset: s.follower(from).map(|f| f.offset).unwrap_or([0.0; 2]),
            })
            .collect();
        Ok(Self {
            me,
            law,
            leader_path: s.leader.path.clone(),
            leader_kind: s.leader.kind,
            offset: s.follower(me).map(|f| f.offset).unwrap_or([0.0; 2]),
            wheelbase: s.vehicle.l,
            team: s.n_followers() as u32,
            period: s.timing.control_period_s,
            incoming,
            heard: BTreeMap::new(),
            seq: 0,
        })
    }

    /// The name of the law this agent runs.
    pub fn law_name(&self) -> &'static str {
        self.law
            .as_ref()
            .map_or(control::leader::NAME, |l| l.name())
    }

    /// Take the channel's samples of tick `tick`; keeps the valid ones addressed to this car.
    pub fn hear(&mut self, tick: u64, links: &[LinkSample]) {
        for l in links.iter().filter(|l| l.to == self.me && l.valid != 0) {
            self.heard.insert(l.from, (tick, *l));
        }
    }

    /// Run tick `k` on measurement `m`; returns the output to publish, the law's events and the
    /// re-assignment it solved this tick, if any (for `fleet/formation/assignment`).
    pub fn step(
        &mut self,
        k: u64,
        m: Measured,
    ) -> (AgentOutput, Vec<Event>, Option<bus::Assignment>) {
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
        let neighbour = |l: &Link| match heard.get(&l.from) {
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
        let leader = self
            .incoming
            .iter()
            .find(|l| l.from == LEADER)
            .filter(|l| heard.contains_key(&l.from))
            .map(neighbour);
        let followers: Vec<Neighbour> = self
            .incoming
            .iter()
            .filter(|l| l.from != LEADER)
            .map(neighbour)
            .collect();
        let input = Input {
            t,
            dt: self.period,
            me: self.me,
            offset: self.offset,
            meas: m,
            leader: leader.as_ref(),
            neighbours: &followers,
        };
        let o = law.step(&input);
        out.tau = o.tau;
        out.motors_on = o.motors_on as u32;
        out.reference = o.reference;
        out.n_diag = control::diagnostic_names(law.name()).len().min(MAX_DIAG) as u32;
        out.diag = o.diag;
        out.state = control::follower_broadcast(&m, &o, self.wheelbase, self.team);
        let events = o
            .events
            .into_iter()
            .map(|e| {
                let mut ev = Event::new(k, t, Role::Agent, e.kind, e.level, &e.message)
                    .vehicle(self.me)
                    .value(e.value);
                ev.source = self.me;
                if let Some(c) = e.channel {
                    ev = ev.channel(c as u32);
                }
                ev.seq = self.seq;
                self.seq += 1;
                ev
            })
            .collect();
        let assignment = o.assignment.as_ref().map(|a| to_bus(k, a));
        (out, events, assignment)
    }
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
