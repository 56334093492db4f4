//! The agent process: one vehicle's controller.
//!
//! Each tick k it wakes on the plant's `tick` event, takes its own measurement of t_k and its
//! neighbours' broadcasts of tick k − 1 as the channel delivered them (faded on follower links),
//! runs its law, and publishes one [`AgentOutput`]: the torque for the plant, its broadcast for
//! the channel, its reference and diagnostics for the recorder. A virtual leader (vehicle L) runs
//! no car: it publishes the reference of t_{k+1}, the instant at which the followers will use it.
//!
//! # Liveness
//!
//! The agent asks the bus's liveness ([`Bus::node_alive`], iceoryx2's node list) only when
//! something went quiet, and hands the answer to [`Agent`], which decides what the law sees:
//!
//! - a neighbour's link carried `valid = 0` (the channel heard nothing from it): is its agent
//!   dead? Asked at the tick its link fell silent, so every receiver learns a death on the same
//!   tick (the one after the channel gave up on it) and DFTFC's cars re-assign together;
//! - the links of tick k − 1 are late: is the channel dead? If so the agent stops waiting for
//!   links, wakes the plant itself (nobody else will), and its law falls back on the leader;
//! - no tick for a wait slice: is the plant dead? If so there is nothing left to control and the
//!   agent ends with [`AgentError::PlantDied`].
//!
//! Silence alone ends nothing: a neighbour, the channel or the plant that is only paused or slow
//! is alive, and waited for or done without until it speaks again (only a plant that never sent
//! a first tick is given up on, after [`PLANT_TIMEOUT`]). An agent that was itself paused takes
//! the newest measurement when it resumes and answers that tick; the ticks it slept through are
//! gone (its car drove them motors-off), never replayed.
//!
//! A scheduled crash of this agent (`[[crashes]]`) SIGKILLs it on its tick, after it has read the
//! measurement and before it answers, as a controller that dies mid-tick would.

use std::time::{Duration, Instant};

use plant::Scenario;
use plant::bus::{
    Bell, Bus, BusError, CrashSchedule, DELIVERED_BUFFER, Measured, Ports, VehicleId, agent_node,
    publisher, vehicle_name, wait_ready,
};
use plant::scenario::CrashProcess;

use crate::control::Law;
use crate::error::GainsError;
use crate::runtime::{Agent, LawFailure};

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
    /// The plant sent no first tick.
    #[error("agent {0}: the plant never started (no tick for {1:?})")]
    PlantGone(String, Duration),
    /// The plant's process died (the bus's liveness says so) before the last tick.
    #[error("agent {0}: the plant died (its process is gone) after tick {1}")]
    PlantDied(String, u64),
    /// The law failed during the run; the car drove on switched off, excluded by the others,
    /// and the run went on to its end.
    #[error("{}", .0.message)]
    LawFailed(LawFailure),
}

impl AgentError {
    /// The exit status of an agent process that ends with this error: [`EXIT_LAW_FAILED`] for
    /// a law that failed, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            AgentError::LawFailed(_) => EXIT_LAW_FAILED,
            _ => 1,
        }
    }
}

/// The exit status of an agent whose law failed (the run itself went on to its end).
pub const EXIT_LAW_FAILED: i32 = 3;

/// No tick for this long: time to ask whether the plant is still there.
const TICK_SILENCE: Duration = Duration::from_millis(100);
/// How long the links of the previous tick may be late before the agent asks whether the
/// channel is still alive (and again every so long while they stay late).
const CHANNEL_CHECK: Duration = Duration::from_millis(20);

/// How long an agent waits for the first tick before it decides the plant never started.
pub const PLANT_TIMEOUT: Duration = Duration::from_secs(90);

/// Run the controller of vehicle `me` in scenario `s` on the bus `prefix`, its law from the
/// registry.
pub fn run(prefix: &str, s: &Scenario, me: VehicleId) -> Result<u64, AgentError> {
    let agent = Agent::new(s, me).map_err(|source| AgentError::Gains {
        vehicle: vehicle_name(me),
        source,
    })?;
    run_agent(prefix, s, me, agent)
}

/// Run vehicle `me`'s controller with `law`, built by the caller (a Python law: `python -m fleet
/// agent`); the same loop as [`run`].
pub fn run_with_law(
    prefix: &str,
    s: &Scenario,
    me: VehicleId,
    law: Box<dyn Law>,
) -> Result<u64, AgentError> {
    run_agent(prefix, s, me, Agent::with_law(s, me, Some(law)))
}

fn run_agent(
    prefix: &str,
    s: &Scenario,
    me: VehicleId,
    mut agent: Agent,
) -> Result<u64, AgentError> {
    let name = vehicle_name(me);
    let bus_err = |source: BusError| AgentError::Bus {
        vehicle: name.clone(),
        source,
    };
    let n_agents = s.n_followers() + 1;
    let bus = Bus::open(prefix, &format!("agent-{name}"), n_agents).map_err(bus_err)?;
    let ports = bus.ports().map_err(bus_err)?;
    let meas = Ports::subscriber(&ports.measurements, 8, "measurements").map_err(bus_err)?;
    let links = Ports::subscriber(&ports.delivered, DELIVERED_BUFFER, "channel/delivered")
        .map_err(bus_err)?;
    let out_pub = publisher(&ports.agent_output, "agents/output").map_err(bus_err)?;
    let events_pub = publisher(&ports.events, "events").map_err(bus_err)?;
    let assignment_pub = publisher(&ports.assignment, "formation/assignment").map_err(bus_err)?;
    let bells = &ports.bells;
    let sink = !s.links().iter().any(|&(from, _)| from == me);
    let crash = CrashSchedule::new(s, CrashProcess::Agent, Some(me));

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
            // Once the run has started, only the plant's death ends the wait, never its silence:
            // a paused plant resumes.
            if k == 0 && last_tick.elapsed() > PLANT_TIMEOUT {
                return Err(AgentError::PlantGone(name.clone(), PLANT_TIMEOUT));
            }
            let ready = wait_ready(bells, Bell::Tick, Duration::from_millis(100), || {
                meas.has_samples().unwrap_or(true)
            })
            .map_err(bus_err)?;
            // IMPORTANT: `ready` is also false after a wake-up by a signal; only a real silence
            // may cost a liveness question (a /proc read; a node list, which parses every node's
            // TOML, the first time and for a process found gone: `plant::bus` liveness.rs).
            if !ready && last_tick.elapsed() >= TICK_SILENCE {
                bus.alive().map_err(bus_err)?;
                // Before tick 0 the plant may simply not have started yet.
                if k > 0 && !bus.node_alive("plant") {
                    return Err(AgentError::PlantDied(name.clone(), k - 1));
                }
            }
        }
        let (tick, m) = got.expect("loop exits with a measurement");
        last_tick = Instant::now();
        k = tick;
        crash.check(k);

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
        let mut checked = since;
        let mut liveness = Vec::new();
        loop {
            while let Some(sample) = links.receive().map_err(|e| ice_err(&name, "receive", e))? {
                let tick = sample.user_header().tick;
                newest_links = Some(newest_links.map_or(tick, |n: u64| n.max(tick)));
                if tick >= k {
                    held.push((tick, agent.mine(sample.payload())));
                } else {
                    agent.hear(tick, sample.payload());
                }
            }
            if k == 0 || agent.channel_gone() || newest_links.is_some_and(|n| n + 1 >= k) {
                break;
            }
            let late = since.elapsed() >= link_wait;
            if late || checked.elapsed() >= CHANNEL_CHECK {
                checked = Instant::now();
                if !bus.node_alive("channel") {
                    liveness.push(agent.channel_died(k));
                    break;
                }
            }
            if late {
                break;
            }
            std::thread::sleep(Duration::from_micros(20));
        }
        // A neighbour's link fell silent: dead, or only late?
        for id in agent.suspects(k) {
            if !bus.node_alive(&agent_node(id)) {
                liveness.push(agent.neighbour_died(id, k));
            }
        }
        let was_failed = agent.failure().is_some();
        let (out, events, assignment) = agent.step(k, m);
        if let (false, Some(f)) = (was_failed, agent.failure()) {
            // Said at once, so that a long run's stderr shows it when it happens.
            eprintln!(
                "fleet: warning: {}; its motors are off from now on",
                f.message
            );
        }
        for ev in liveness.into_iter().chain(events) {
            events_pub
                .send_copy(ev)
                .map_err(|e| ice_err(&name, "send", e))?;
        }
        // Like events, before the output: the recorder writes tick k once every output of tick k
        // is in, and by then this is too.
        if let Some(a) = assignment {
            assignment_pub
                .send_copy(*a)
                .map_err(|e| ice_err(&name, "send", e))?;
        }
        out_pub
            .send_copy(out)
            .map_err(|e| ice_err(&name, "send", e))?;
        // Only the channel is woken, and only when it needs to look (`Doorbells::arrived`): it
        // wakes the plant once it has every agent's output, which saves the plant N wake-ups per
        // tick. Without a channel, the plant is woken directly; so is it by a car that sends on
        // no link (a sink of the graph, chapter 5's F2 and F3): the channel does not wait for
        // such a car and may have woken the plant already, and the plant, which waits for every
        // car's output, would otherwise sleep to its wait slice.
        if sink || agent.channel_gone() {
            bells.ring(Bell::Plant);
        } else if bells.arrived(k) {
            bells.ring(Bell::Channel);
        }
        k += 1;
    }
    bus.linger_for_recorder(&ports, Duration::from_secs(30));
    match agent.failure() {
        Some(f) => Err(AgentError::LawFailed(f.clone())),
        None => Ok(ticks),
    }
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
