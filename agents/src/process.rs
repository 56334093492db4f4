//! The agent process: one vehicle's controller.
//!
//! Each tick k it wakes on the plant's `tick` event, takes its own measurement of t_k and its
//! neighbours' broadcasts of tick k − 1 as the channel delivered them (faded on follower links),
//! runs its law, and publishes one [`AgentOutput`]: the torque for the plant, its broadcast for
//! the channel, its reference and diagnostics for the recorder. A virtual leader (vehicle L) runs
//! no car: it publishes the reference of t_{k+1}, the instant at which the followers will use it.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use plant::Scenario;
use plant::bus::{
    AgentOutput, Broadcast, Bus, BusError, Event, LEADER, LinkSample, MAX_DIAG, Measured, Ports, Role,
    VehicleId, publisher, vehicle_name, wait_ready,
};
use plant::scenario::LeaderKind;

use crate::control::{self, Input, Law, Neighbour};
use crate::error::GainsError;

/// Why an agent stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AgentError {
    /// The bus failed.
    #[error("agent {vehicle}: {source}")]
    Bus {
        /// Which agent.
        vehicle: String,
        /// What failed.
        source: BusError,
    },
    /// The law's gains were refused.
    #[error("agent {vehicle}: {source}")]
    Gains {
        /// Which agent.
        vehicle: String,
        /// What is wrong.
        source: GainsError,
    },
    /// The plant went away before the last tick.
    #[error("agent {0}: the plant is gone (no tick for {1:?})")]
    PlantGone(String, Duration),
}

/// How long an agent waits for a tick before it decides the plant is gone.
pub const PLANT_TIMEOUT: Duration = Duration::from_secs(90);

/// Run the controller of vehicle `me` in scenario `s` on the bus `prefix`.
pub fn run(prefix: &str, s: &Scenario, me: VehicleId) -> Result<u64, AgentError> {
    let name = vehicle_name(me);
    let bus_err = |source: BusError| AgentError::Bus { vehicle: name.clone(), source };
    let n_agents = s.n_followers() + 1;
    let bus = Bus::open(prefix, &format!("agent-{name}"), n_agents).map_err(bus_err)?;
    let ports = bus.ports().map_err(bus_err)?;
    let meas = Ports::subscriber(&ports.measurements, 8, "measurements").map_err(bus_err)?;
    let links = Ports::subscriber(&ports.links, 8, "channel/links").map_err(bus_err)?;
    let tick_listener = Ports::listener(&ports.tick, "tick").map_err(bus_err)?;
    let out_pub = publisher(&ports.agent_output, "agents/output").map_err(bus_err)?;
    let events_pub = publisher(&ports.events, "events").map_err(bus_err)?;
    let channel_inbox = Ports::notifier(&ports.channel_inbox, "channel/inbox").map_err(bus_err)?;

    let mut law: Option<Box<dyn Law>> = if me == LEADER {
        None
    } else {
        Some(control::build(s, me).map_err(|source| AgentError::Gains { vehicle: name.clone(), source })?)
    };
    let offset = s.follower(me).map(|f| f.offset).unwrap_or([0.0; 2]);
    // The links into this car, in the scenario's fixed order, and the last sample heard on each.
    let incoming: Vec<(VehicleId, VehicleId)> = s.links().into_iter().filter(|&(_, to)| to == me).collect();
    let mut heard: BTreeMap<VehicleId, (u64, LinkSample)> = BTreeMap::new();

    let ticks = s.ticks();
    let period = s.timing.control_period_s;
    let mut seq = 0u32;
    let mut k = 0u64;
    let mut last_tick = Instant::now();
    let mut current: Option<Measured> = None;
    while k < ticks {
        // Wait for the measurement of tick k (or newer, if this agent fell behind).
        let mut got: Option<(u64, Measured)> = None;
        loop {
            while let Some(sample) = meas.receive().map_err(|e| ice_err(&name, "receive", e))? {
                let h = *sample.user_header();
                if h.tick >= k {
                    let m = sample.payload().get(me as usize).copied().unwrap_or_default();
                    got = Some((h.tick, m));
                }
            }
            if got.is_some() {
                break;
            }
            if last_tick.elapsed() > PLANT_TIMEOUT {
                return Err(AgentError::PlantGone(name.clone(), PLANT_TIMEOUT));
            }
            let ready = wait_ready(&tick_listener, Duration::from_millis(100), || meas.has_samples().unwrap_or(true))
                .map_err(bus_err)?;
            if !ready {
                bus.alive().map_err(bus_err)?;
            }
        }
        let (tick, m) = got.expect("loop exits with a measurement");
        last_tick = Instant::now();
        k = tick;
        current = Some(m);
        let t = k as f64 * period;

        // Links of tick k − 1 (and anything older still unread).
        while let Some(sample) = links.receive().map_err(|e| ice_err(&name, "receive", e))? {
            let h = *sample.user_header();
            for l in sample.payload().iter().filter(|l| l.to == me && l.valid != 0) {
                heard.insert(l.from, (h.tick, *l));
            }
        }

        let mut out = AgentOutput { tick: k, t, vehicle: me, ..Default::default() };
        let mut events = Vec::new();
        match law.as_mut() {
            None => {
                // The leader.
                let b = if s.leader.kind == LeaderKind::Virtual {
                    control::leader::leader_broadcast(&s.leader.path, t + period)
                } else {
                    control::leader::leader_broadcast(&s.leader.path, t)
                };
                let now = control::leader::leader_broadcast(&s.leader.path, t);
                out.state = b;
                out.reference = [now.x, now.y, now.phi];
                out.motors_on = 1;
            }
            Some(law) => {
                let neighbours: Vec<Neighbour> = incoming
                    .iter()
                    .map(|&(from, _)| {
                        let weight = if from == LEADER { s.pinning(me) } else { s.adjacency(me, from) };
                        let offset = s.follower(from).map(|f| f.offset).unwrap_or([0.0; 2]);
                        match heard.get(&from) {
                            Some((tk, l)) => Neighbour {
                                id: from,
                                weight,
                                state: l.received,
                                delta_mean: l.delta_mean,
                                fresh: *tk + 1 == k,
                                offset,
                            },
                            None => Neighbour { id: from, weight, state: Broadcast::default(), delta_mean: 1.0, fresh: false, offset },
                        }
                    })
                    .collect();
                let (leader, followers): (Vec<&Neighbour>, Vec<&Neighbour>) =
                    neighbours.iter().partition(|n| n.id == LEADER);
                let followers: Vec<Neighbour> = followers.into_iter().cloned().collect();
                let input = Input {
                    t,
                    dt: period,
                    me,
                    offset,
                    meas: m,
                    leader: leader.first().copied().filter(|n| n.fresh || k == 0 || heard.contains_key(&LEADER)),
                    neighbours: &followers,
                };
                let o = law.step(&input);
                out.tau = o.tau;
                out.motors_on = o.motors_on as u32;
                out.reference = o.reference;
                let n_diag = control::diagnostic_names(law.name()).len().min(MAX_DIAG);
                out.n_diag = n_diag as u32;
                out.diag = o.diag;
                out.state = Broadcast {
                    x: m.x,
                    y: m.y,
                    phi: m.phi,
                    psi: m.psi,
                    v: m.v,
                    w: m.w,
                    vel: [m.v * m.phi.cos(), m.v * m.phi.sin()],
                    acc: [0.0; 2],
                    health: o.health,
                    fault_estimate: o.fault_estimate,
                    slot: o.slot,
                    team: 0,
                };
                events = o.events;
            }
        }
        for e in events {
            let mut ev = Event::new(k, t, Role::Agent, e.kind, e.level, &e.message).vehicle(me).value(e.value);
            ev.source = me;
            if let Some(c) = e.channel {
                ev = ev.channel(c as u32);
            }
            ev.seq = seq;
            seq += 1;
            events_pub.send_copy(ev).map_err(|e| ice_err(&name, "send", e))?;
        }
        out_pub.send_copy(out).map_err(|e| ice_err(&name, "send", e))?;
        // Only the channel is woken: it wakes the plant once it has every agent's output, which
        // saves the plant N wake-ups per tick.
        channel_inbox.notify().map_err(|e| ice_err(&name, "notify", e))?;
        k += 1;
    }
    let _ = current;
    Ok(ticks)
}

fn ice_err<E: std::fmt::Debug>(name: &str, what: &'static str, e: E) -> AgentError {
    AgentError::Bus {
        vehicle: name.into(),
        source: BusError::Iceoryx { what, service: "agent".into(), message: format!("{e:?}") },
    }
}
