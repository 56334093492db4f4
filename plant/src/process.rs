//! The plant process: the run's clock.
//!
//! Each tick k: publish every car's measurement of t_k and wake the agents; gather the agents'
//! commands of tick k and the channel's links of tick k (each has until the deadline; a car whose
//! controller is late gets motors off for that tick, and the event is logged); publish the truth
//! of tick k for the recorder; integrate [t_k, t_{k+1}).
//!
//! Services: publishes `measurements`, `truth`, `events` and rings the agents' doorbell;
//! subscribes to `agents/output` and `channel/links`, sleeps on its own doorbell, which the
//! channel rings (the agents only once the channel has died, and the cars that send on no link):
//! the channel publishes a tick's links once it holds every agent's output of that tick, so one
//! wake-up tells the plant that everything has arrived. The plant's own deadline is twice the
//! channel's, so that a late agent is reported by the channel first and the tick still closes.
//!
//! # When a process is late
//!
//! Silence alone never kills: a process is late until the bus's liveness says it is gone.
//!
//! - *An agent* that missed a deadline gets its car's motors off for that tick, one
//!   `deadline_missed` event per stretch of missed ticks, and is not waited for while it stays
//!   silent. Any output from it, even of a tick already closed (a paused process resumes on the
//!   tick it stopped at, then skips to the newest), or the channel hearing it, means it is back:
//!   it is waited for again from that tick, and its first answer in time is logged ("answers
//!   again").
//! - *The channel*: a tick without its links within the deadline is logged, and the tick closes
//!   without them; the next tick waits for them again, and their return is logged.
//!
//! # When a process dies
//!
//! The plant learns of deaths through the bus's liveness ([`Bus::node_alive`], iceoryx2's node
//! list), asked only when someone has gone quiet, and logs each one once (`process_died`):
//!
//! - *An agent* that missed a deadline and whose node is dead gets its car's motors off for the
//!   rest of the run and is never waited for again (its neighbours learn it from the same node
//!   list when its links go silent, see `agents::process`).
//! - *The channel*: when no links came for a wait slice and the channel's node is dead, the plant
//!   removes its stale ports (its full queue would otherwise hold every agent's output back),
//!   logs it, and from then on closes each tick on the agents' outputs alone (the agents wake the
//!   plant themselves once they have seen the channel die). One wait slice, once, not one
//!   deadline per tick.
//! - *The plant itself* crashes on its scheduled tick (`[[crashes]]`) like a `kill -9`; the
//!   others notice it through the node list and end (see the recorder and the launcher).

use std::time::{Duration, Instant};

use iceoryx2::service::port_factory::PortFactory as _;

use crate::bus::{
    AgentOutput, Bell, Bus, BusError, CrashSchedule, DELIVERED_BUFFER, Event, EventKind, Level,
    Ports, Role, agent_node, publisher, send_slice, vehicle_name, wait_ready,
};
use crate::scenario::CrashProcess;
use crate::{Scenario, Sim};

/// How the plant paces the run.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Sleep so that tick k starts no earlier than k T_c after the first.
    pub realtime: bool,
    /// Created (empty) once every process has connected, just before tick 0. A process that
    /// dies before it created its iceoryx2 node is invisible to the plant's liveness, so only the
    /// launcher, which sees it exit, can end the wait; this file tells it the wait is over.
    pub started: Option<std::path::PathBuf>,
    /// A file whose first 8 bytes get the tick under way (little-endian u64) every
    /// [`PROGRESS_EVERY`] ticks, for the launcher's progress bar; none when nobody watches.
    pub progress: Option<std::path::PathBuf>,
}

/// Ticks between two writes of [`Options::progress`]: a write(2) per 100 ticks is lost in the
/// lock-step's wake-ups.
pub const PROGRESS_EVERY: u64 = 100;

/// What a finished run looked like from the plant.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Ticks simulated.
    pub ticks: u64,
    /// Commands that missed their deadline.
    pub missed: u64,
    /// How fast the ticks went by on the wall clock.
    pub timing: Timing,
}

/// The plant's wall-clock pace: the fleet's speed as the clock of the run saw it, without the
/// start-up, the connection of the processes and the recorder's finish. Never written into the
/// log (the log is a pure function of the scenario and the seed); `fleet bench` reads it.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Timing {
    /// Ticks simulated.
    pub ticks: u64,
    /// Wall time from the start of tick 0 to the end of the last tick, s.
    pub wall_s: f64,
    /// Ticks per window of `window_rates`.
    pub window_ticks: u64,
    /// Ticks per second of each whole window of `window_ticks` consecutive ticks, in order.
    pub window_rates: Vec<f64>,
    /// Commands that missed their deadline ([`Outcome::missed`]).
    #[serde(default)]
    pub missed: u64,
    /// At wall-clock pace (`realtime`), ticks that started more than one control period after
    /// they were due: the fleet had fallen behind 1 / T_c. Always 0 otherwise.
    #[serde(default)]
    pub late_ticks: u64,
}

impl Timing {
    /// Mean ticks per second over the whole loop.
    pub fn rate(&self) -> f64 {
        self.ticks as f64 / self.wall_s.max(1e-9)
    }

    /// The `q`-quantile (0…1) of the window rates, if there is a window.
    pub fn window_quantile(&self, q: f64) -> Option<f64> {
        let mut w = self.window_rates.clone();
        w.sort_by(f64::total_cmp);
        let i = ((w.len().checked_sub(1)?) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        w.get(i).copied()
    }
}

/// Ticks per window of [`Timing::window_rates`].
pub const TIMING_WINDOW: u64 = 1000;

/// How often (ticks) an agent that fell silent alive is looked up again in the bus's liveness.
const RECHECK_SILENT: u64 = 64;

/// How long the plant waits for every process of the run to connect.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(60);

/// Run the plant of scenario `s` on the bus `prefix`.
pub fn run(prefix: &str, s: &Scenario, opts: &Options) -> Result<Outcome, BusError> {
    let n_agents = s.n_followers() + 1;
    let bus = Bus::open(prefix, "plant", n_agents)?;
    let ports = bus.ports()?;
    let slots = n_agents;
    let meas_pub = Ports::slice_publisher(&ports.measurements, slots, "measurements")?;
    let truth_pub = Ports::slice_publisher(&ports.truth, slots, "truth")?;
    let events_pub = publisher(&ports.events, "events")?;
    let outputs = Ports::subscriber(&ports.agent_output, 64, "agents/output")?;
    let links = Ports::subscriber(&ports.delivered, DELIVERED_BUFFER, "channel/delivered")?;
    let bells = &ports.bells;

    // Start only when every process of the run is connected: a sample sent before a subscriber
    // exists is lost to it, and so is one that finds the recorder's queue full before the
    // recorder's end of it is attached (`Doorbells::recorder_listening`).
    // A process that dies before tick 0 would never connect: say so at once, not after the
    // timeout (asked every tenth of a second; the poll below is every millisecond).
    let mut polls = 0u32;
    let mut died: Option<String> = None;
    bus.wait_until(
        CONNECT_TIMEOUT,
        "every process of the run to connect",
        || {
            polls += 1;
            if polls.is_multiple_of(100)
                && let Some(d) = bus.dead_nodes().into_iter().next()
            {
                died = Some(d);
                return true;
            }
            let m = ports.measurements.dynamic_config();
            let o = ports.agent_output.dynamic_config();
            let l = ports.delivered.dynamic_config();
            let log = ports.links.dynamic_config();
            m.number_of_subscribers() >= n_agents
                && o.number_of_publishers() >= n_agents
                && o.number_of_subscribers() >= 3
                && l.number_of_publishers() >= 1
                && l.number_of_subscribers() > n_agents
                && log.number_of_publishers() >= 1
                && log.number_of_subscribers() >= 1
                && ports.truth.dynamic_config().number_of_subscribers() >= 1
                && ports.events.dynamic_config().number_of_subscribers() >= 1
                && bells.recorder_listening()
        },
    )?;
    if let Some(d) = died {
        return Err(BusError::DiedBeforeStart(d));
    }
    if let Some(path) = &opts.started {
        std::fs::write(path, b"").map_err(|source| BusError::Write {
            path: path.clone(),
            source,
        })?;
    }

    let mut sim = Sim::new(s);
    let ticks = s.ticks();
    let period = s.timing.control_period_s;
    let deadline = Duration::from_secs_f64(s.timing.deadline_ms / 1000.0) * 2;
    let mut seq = 0u32;
    let emit = |e: Event, seq: &mut u32| -> Result<(), BusError> {
        let mut e = e;
        e.seq = *seq;
        *seq += 1;
        events_pub
            .send_copy(e)
            .map(|_| ())
            .map_err(|err| BusError::Iceoryx {
                what: "send",
                service: "events".into(),
                message: format!("{err:?}"),
            })
    };
    emit(
        Event::new(
            0,
            0.0,
            Role::Plant,
            EventKind::Start,
            Level::Info,
            &format!(
                "run of {} started: {} followers, {} ticks of {} s, seed {}",
                s.name,
                s.n_followers(),
                ticks,
                period,
                s.seed
            ),
        ),
        &mut seq,
    )?;

    let mut missed = 0u64;
    let mut late_ticks = 0u64;
    let wall0 = Instant::now();
    let mut window_rates = Vec::with_capacity((ticks / TIMING_WINDOW) as usize);
    let mut window0 = wall0;
    let mut got = vec![false; slots];
    // Agents that missed a deadline and have sent nothing since (not waited for); those that
    // missed one and have not answered a tick in time since (their return is logged); those whose
    // process died.
    let mut silent = vec![false; slots];
    let mut absent = vec![false; slots];
    // Senders whose output of this tick the channel heard.
    let mut heard = vec![false; slots];
    let mut dead = vec![false; slots];
    // Agents that send on some link: the channel reports whether it heard them. One that sends on
    // none (a sink of the graph, e.g. chapter 5's F2 and F3) is never "heard", so it must be
    // waited for like any other, or its command is dropped whenever it arrives after the links.
    let mut sends = vec![false; slots];
    for (from, _) in s.links() {
        if let Some(x) = sends.get_mut(from as usize) {
            *x = true;
        }
    }
    let crash = CrashSchedule::new(s, CrashProcess::Plant, None);
    // The channel's process is gone: ticks close on the agents' outputs alone.
    let mut channel_dead = false;
    // The channel missed a deadline and has not delivered a tick in time since.
    let mut channel_late = false;
    let progress = opts
        .progress
        .as_ref()
        .and_then(|p| std::fs::OpenOptions::new().write(true).open(p).ok());
    for k in 0..ticks {
        if k > 0 && k.is_multiple_of(TIMING_WINDOW) {
            let now = Instant::now();
            window_rates.push(TIMING_WINDOW as f64 / (now - window0).as_secs_f64().max(1e-9));
            window0 = now;
        }
        crash.check(k);
        if let Some(f) = &progress
            && k.is_multiple_of(PROGRESS_EVERY)
        {
            use std::os::unix::fs::FileExt;
            // Only a progress bar: a failed write costs it an update, never the run.
            let _ = f.write_at(&k.to_le_bytes(), 0);
        }
        let t = sim.t();
        if opts.realtime {
            let due = Duration::from_secs_f64(k as f64 * period);
            let now = wall0.elapsed();
            if let Some(wait) = due.checked_sub(now) {
                std::thread::sleep(wait);
            } else if now - due > Duration::from_secs_f64(period) {
                late_ticks += 1;
            }
        }
        send_slice(&meas_pub, k, t, &sim.measurements())?;
        bells.ring(Bell::Tick);

        got.iter_mut().for_each(|g| *g = false);
        let mut links_done = false;
        heard.iter_mut().for_each(|h| *h = false);
        let until = Instant::now() + deadline;
        loop {
            while let Some(sample) = outputs.receive().map_err(|e| BusError::Iceoryx {
                what: "receive",
                service: "agents/output".into(),
                message: format!("{e:?}"),
            })? {
                let o: &AgentOutput = sample.payload();
                // Outputs of an older tick come from a controller that missed its deadline. Any
                // output proves it there again (a paused process resumed, a slow one caught up):
                // it is waited for again from this tick on; its car drove motors-off only for
                // the ticks it missed.
                if o.tick < k && (o.vehicle as usize) < slots {
                    silent[o.vehicle as usize] = false;
                }
                if o.tick == k && (o.vehicle as usize) < slots {
                    got[o.vehicle as usize] = true;
                    if sim.simulated(o.vehicle) {
                        let finite = o.tau.iter().all(|x| x.is_finite());
                        let tau = if finite { o.tau } else { [0.0; 2] };
                        sim.set_command(o.vehicle, tau, o.motors_on != 0 && finite);
                        if !finite {
                            emit(
                                Event::new(
                                    k,
                                    t,
                                    Role::Plant,
                                    EventKind::Warning,
                                    Level::Error,
                                    &format!(
                                        "agent {} commanded a non-finite torque {:?}: motors off",
                                        vehicle_name(o.vehicle),
                                        o.tau
                                    ),
                                )
                                .vehicle(o.vehicle),
                                &mut seq,
                            )?;
                        }
                    }
                }
            }
            while let Some(sample) = links.receive().map_err(|e| BusError::Iceoryx {
                what: "receive",
                service: "channel/links".into(),
                message: format!("{e:?}"),
            })? {
                if sample.user_header().tick == k {
                    links_done = true;
                    for l in sample.payload().iter().filter(|l| l.valid != 0) {
                        if let Some(h) = heard.get_mut(l.from as usize) {
                            *h = true;
                        }
                    }
                }
            }
            // The channel publishes tick k's links once it holds every agent's output of tick k,
            // or once it has given up on a silent one. IMPORTANT: an output the channel heard may
            // still be on its way here — a publisher blocked by the recorder's back-pressure
            // delivers to one subscriber after another — so wait for every sender it heard.
            // A car already known silent (missed an earlier deadline, or dead) is not waited for,
            // unless the channel heard it this tick: then it is back, and its output on its way.
            // Without a channel nobody says whom it heard: every live agent is waited for.
            let settled = (0..slots).all(|i| {
                got[i]
                    || dead[i]
                    || (silent[i] && !heard[i])
                    || (!channel_dead && sends[i] && !heard[i])
            });
            if (links_done || channel_dead) && settled {
                break;
            }
            let now = Instant::now();
            if now >= until {
                break;
            }
            let slice = (until - now).min(Duration::from_millis(100));
            let ready = wait_ready(bells, Bell::Plant, slice, || {
                links.has_samples().unwrap_or(true) || outputs.has_samples().unwrap_or(true)
            })?;
            // IMPORTANT: `ready` is also false after a wake-up for something this loop does not
            // wait for (a sink's output already in, a signal); only a whole silent slice may cost
            // liveness questions (a /proc read; a node list, which parses every node's TOML, the
            // first time: bus/liveness.rs).
            if !ready && now.elapsed() >= slice {
                bus.alive()?;
                // A whole wait slice without links: is the channel still there?
                if !links_done && !channel_dead && !bus.node_alive("channel") {
                    channel_dead = true;
                    // Its agents/output queue is full soon and back-pressure would stall every
                    // agent on it: its ports must leave the services.
                    bus.remove_dead("channel");
                    emit(
                        Event::new(
                            k,
                            t,
                            Role::Plant,
                            EventKind::ProcessDied,
                            Level::Error,
                            &format!(
                                "the channel died (its process is gone) at tick {k}: no links from now on, agents fall back on the leader's term"
                            ),
                        ),
                        &mut seq,
                    )?;
                }
                // Without a channel, a dead agent would cost the full deadline: ask directly.
                if channel_dead {
                    for i in 0..slots {
                        if !got[i]
                            && !silent[i]
                            && !dead[i]
                            && !bus.node_alive(&agent_node(i as u32))
                        {
                            dead[i] = true;
                        }
                    }
                }
            }
        }
        for (id, ok) in got.iter().enumerate() {
            let id = id as u32;
            if *ok {
                silent[id as usize] = false;
                if absent[id as usize] && !dead[id as usize] {
                    absent[id as usize] = false;
                    emit(
                        Event::new(
                            k,
                            t,
                            Role::Plant,
                            EventKind::Warning,
                            Level::Info,
                            &format!("agent {} answers again from tick {k}", vehicle_name(id)),
                        )
                        .vehicle(id),
                        &mut seq,
                    )?;
                }
                continue;
            }
            missed += 1;
            if sim.simulated(id) {
                if dead[id as usize] {
                    sim.set_command(id, [0.0; 2], false);
                } else {
                    sim.miss_deadline(id);
                }
            }
            if silent[id as usize] {
                continue;
            }
            silent[id as usize] = true;
            absent[id as usize] = true;
            if dead[id as usize] || !bus.node_alive(&agent_node(id)) {
                dead[id as usize] = true;
                if sim.simulated(id) {
                    sim.set_command(id, [0.0; 2], false);
                }
                let what = if sim.simulated(id) {
                    "its car's motors are off for good"
                } else {
                    "it runs no car; its neighbours stop hearing it"
                };
                emit(
                    Event::new(
                        k,
                        t,
                        Role::Plant,
                        EventKind::ProcessDied,
                        Level::Error,
                        &format!(
                            "agent {} died (its process is gone) before tick {k}: {what}",
                            vehicle_name(id)
                        ),
                    )
                    .vehicle(id),
                    &mut seq,
                )?;
            } else {
                let what = if sim.simulated(id) {
                    "motors off until it answers again"
                } else {
                    "it runs no car; its neighbours keep its last broadcast"
                };
                emit(
                    Event::new(
                        k,
                        t,
                        Role::Plant,
                        EventKind::DeadlineMissed,
                        Level::Warning,
                        &format!(
                            "agent {} missed the deadline of tick {k}: {what}",
                            vehicle_name(id)
                        ),
                    )
                    .vehicle(id),
                    &mut seq,
                )?;
            }
        }
        if links_done && channel_late {
            channel_late = false;
            emit(
                Event::new(
                    k,
                    t,
                    Role::Plant,
                    EventKind::Warning,
                    Level::Info,
                    &format!("the channel answers again from tick {k}"),
                ),
                &mut seq,
            )?;
        }
        if !links_done && !channel_dead {
            channel_late = true;
            emit(
                Event::new(
                    k,
                    t,
                    Role::Plant,
                    EventKind::DeadlineMissed,
                    Level::Warning,
                    &format!(
                        "the channel missed the deadline of tick {k}: receivers keep their last data"
                    ),
                ),
                &mut seq,
            )?;
        }
        send_slice(&truth_pub, k, t, &sim.truth())?;
        for e in sim.step() {
            emit(e, &mut seq)?;
        }
        if k % 1024 == 0 {
            bus.alive()?;
        }
        // A controller that fell silent alive and died since would otherwise never be named.
        if k % RECHECK_SILENT == 0 {
            for i in 0..slots {
                if silent[i] && !dead[i] && !bus.node_alive(&agent_node(i as u32)) {
                    dead[i] = true;
                    if sim.simulated(i as u32) {
                        sim.set_command(i as u32, [0.0; 2], false);
                    }
                    emit(
                        Event::new(k, t, Role::Plant, EventKind::ProcessDied, Level::Error, &format!(
                            "agent {} died (its process is gone) while silent: its car's motors are off for good",
                            vehicle_name(i as u32)
                        ))
                        .vehicle(i as u32),
                        &mut seq,
                    )?;
                }
            }
        }
    }
    let timing = Timing {
        ticks,
        wall_s: wall0.elapsed().as_secs_f64(),
        window_ticks: TIMING_WINDOW,
        window_rates,
        missed,
        late_ticks,
    };
    emit(
        Event::new(
            ticks,
            sim.t(),
            Role::Plant,
            EventKind::End,
            Level::Info,
            &format!("run ended after {ticks} ticks; {missed} missed deadlines"),
        ),
        &mut seq,
    )?;
    bus.linger_for_recorder(&ports, Duration::from_secs(30));
    Ok(Outcome {
        ticks,
        missed,
        timing,
    })
}
