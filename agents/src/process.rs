//! The agent process: one vehicle's controller.
//!
//! Each tick k it wakes on the plant's `tick` event, takes its own measurement of t_k and its
//! neighbours' broadcasts of tick k − 1 as the channel delivered them (faded on follower links),
//! runs its law, and publishes one [`AgentOutput`]: the torque for the plant, its broadcast for
//! the channel, its reference and diagnostics for the recorder. A virtual leader (vehicle L) runs
//! no car: it publishes the reference of t_{k+1}, the instant at which the followers will use it.

use std::time::{Duration, Instant};

use plant::Scenario;
use plant::bus::{Bus, BusError, Measured, Ports, VehicleId, publisher, vehicle_name, wait_ready};

use crate::error::GainsError;
use crate::runtime::Agent;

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
    let bus_err = |source: BusError| AgentError::Bus {
        vehicle: name.clone(),
        source,
    };
    let n_agents = s.n_followers() + 1;
    let bus = Bus::open(prefix, &format!("agent-{name}"), n_agents).map_err(bus_err)?;
    let ports = bus.ports().map_err(bus_err)?;
    let meas = Ports::subscriber(&ports.measurements, 8, "measurements").map_err(bus_err)?;
    let links = Ports::subscriber(&ports.links, 8, "channel/links").map_err(bus_err)?;
    let tick_listener = Ports::listener(&ports.tick, "tick").map_err(bus_err)?;
    let out_pub = publisher(&ports.agent_output, "agents/output").map_err(bus_err)?;
    let events_pub = publisher(&ports.events, "events").map_err(bus_err)?;
    let assignment_pub = publisher(&ports.assignment, "formation/assignment").map_err(bus_err)?;
    let channel_inbox = Ports::notifier(&ports.channel_inbox, "channel/inbox").map_err(bus_err)?;

    let mut agent = Agent::new(s, me).map_err(|source| AgentError::Gains {
        vehicle: name.clone(),
        source,
    })?;

    let ticks = s.ticks();
    let link_wait = Duration::from_secs_f64(s.timing.deadline_ms / 1000.0);
    let mut newest_links: Option<u64> = None;
    let mut held: Vec<(u64, Vec<plant::bus::LinkSample>)> = Vec::new();
    let mut k = 0u64;
    let mut last_tick = Instant::now();
    while k < ticks {
        // Wait for the measurement of tick k (or newer, if this agent fell behind).
        let mut got: Option<(u64, Measured)> = None;
        loop {
            while let Some(sample) = meas.receive().map_err(|e| ice_err(&name, "receive", e))? {
                let h = *sample.user_header();
                if h.tick >= k {
                    let m = sample
                        .payload()
                        .get(me as usize)
                        .copied()
                        .unwrap_or_default();
                    got = Some((h.tick, m));
                }
            }
            if got.is_some() {
                break;
            }
            if last_tick.elapsed() > PLANT_TIMEOUT {
                return Err(AgentError::PlantGone(name.clone(), PLANT_TIMEOUT));
            }
            let ready = wait_ready(&tick_listener, Duration::from_millis(100), || {
                meas.has_samples().unwrap_or(true)
            })
            .map_err(bus_err)?;
            if !ready {
                bus.alive().map_err(bus_err)?;
            }
        }
        let (tick, m) = got.expect("loop exits with a measurement");
        last_tick = Instant::now();
        k = tick;

        // Links of tick k − 1 (and anything older still unread).
        // IMPORTANT: they may still be on their way here. The channel's publisher, held up by the
        // recorder's back-pressure, delivers to one subscriber after another, and the plant, which
        // it may have served first, has already moved on to tick k. Without them this tick would
        // use older neighbour data than the same seed used last time; so wait for them, polling
        // (this only happens under back-pressure), at most one deadline.
        let since = Instant::now();
        // IMPORTANT: the channel does not wait for a car that sends on no link, so Links(k) can
        // be here before that car steps tick k; hold such slices back to the next tick (using them
        // now would make the run depend on timing, and `Agent::hear` would mark them stale).
        let (now, later): (Vec<_>, Vec<_>) = held.drain(..).partition(|(t, _)| *t < k);
        held = later;
        for (t, l) in now {
            agent.hear(t, &l);
        }
        loop {
            while let Some(sample) = links.receive().map_err(|e| ice_err(&name, "receive", e))? {
                let tick = sample.user_header().tick;
                newest_links = Some(newest_links.map_or(tick, |n: u64| n.max(tick)));
                if tick >= k {
                    held.push((tick, sample.payload().to_vec()));
                } else {
                    agent.hear(tick, sample.payload());
                }
            }
            if k == 0 || newest_links.is_some_and(|n| n + 1 >= k) || since.elapsed() >= link_wait {
                break;
            }
            std::thread::sleep(Duration::from_micros(20));
        }
        let (out, events, assignment) = agent.step(k, m);
        for ev in events {
            events_pub
                .send_copy(ev)
                .map_err(|e| ice_err(&name, "send", e))?;
        }
        // Like events, before the output: the recorder writes tick k once every output of tick k
        // is in, and by then this is too.
        if let Some(a) = assignment {
            assignment_pub
                .send_copy(a)
                .map_err(|e| ice_err(&name, "send", e))?;
        }
        out_pub
            .send_copy(out)
            .map_err(|e| ice_err(&name, "send", e))?;
        // Only the channel is woken: it wakes the plant once it has every agent's output, which
        // saves the plant N wake-ups per tick.
        channel_inbox
            .notify()
            .map_err(|e| ice_err(&name, "notify", e))?;
        k += 1;
    }
    bus.linger_for_recorder(&ports, Duration::from_secs(30));
    Ok(ticks)
}

fn ice_err<E: std::fmt::Debug>(name: &str, what: &'static str, e: E) -> AgentError {
    AgentError::Bus {
        vehicle: name.into(),
        source: BusError::Iceoryx {
            what,
            service: "agent".into(),
            message: format!("{e:?}"),
        },
    }
}
