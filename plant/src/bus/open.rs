//! Opening the run's services with limits sized from the fleet, and waiting on them.
//!
//! Every process opens every service with the same settings (`open_or_create`), so whichever
//! starts first creates it. The run's prefix (`Config.global.prefix`) keeps parallel runs apart;
//! the launcher removes everything under it when the run ends ([`super::remove_leftovers`]).
//!
//! Waiting: the lock-step's waits are [`super::wait_ready`]'s (`wait.rs`); [`Bus::wait_until`]
//! polls a condition, sleeping a millisecond between looks, for the waits off the lock-step's
//! path (start-up, the end of a run). The bus's liveness ([`Bus::node_alive`],
//! [`Bus::remove_dead`]) is iceoryx2's node list, asked only when someone has gone quiet and
//! remembered (`liveness.rs`); a node is dead when its process is gone, never because it is
//! silent. [`handle_signals`] keeps a
//! stopped and continued process working: SIGINT and SIGTERM end a process, SIGSTOP/SIGCONT only
//! pause it.

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe as ps;

use super::doorbell::Doorbells;
use super::liveness::Liveness;
use super::names;
use super::{AgentOutput, Assignment, Event, LinkSample, Measured, TickHeader, TruthState};

/// The iceoryx2 service flavour of every port: inter-process.
pub type Ipc = ipc::Service;

/// Something went wrong on the bus; names the service.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    /// iceoryx2 refused an operation.
    #[error("bus: {what} `{service}`: {message}")]
    Iceoryx {
        /// What was tried (open, publisher, subscriber, send, …).
        what: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's words.
        message: String,
    },
    /// The other processes of the run did not show up in time.
    #[error("bus: timed out after {0:?} waiting for {1}")]
    Timeout(Duration, String),
    /// SIGINT or SIGTERM.
    #[error("bus: termination requested")]
    Terminated,
    /// A process this one cannot run without died (its node is dead on the bus).
    #[error("bus: the {0} died (its process is gone) after tick {1}")]
    Died(String, u64),
    /// A process of the run died before the run started (its node, named here, is dead).
    #[error("bus: `{0}` died (its process is gone) before the run started")]
    DiedBeforeStart(String),
    /// A file the launcher watches could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn ice<E: std::fmt::Debug>(what: &'static str, service: &str) -> impl FnOnce(E) -> BusError {
    let service = service.to_string();
    move |e| BusError::Iceoryx {
        what,
        service,
        message: format!("{e:?}"),
    }
}

/// How often an `open_or_create` that failed as a pause inside it makes it fail is tried again.
const PAUSED_RETRIES: usize = 3;

/// How long a service that another process is still creating is waited for.
const STALLED_CREATION: Duration = Duration::from_secs(60);

/// Why an `open_or_create` failed, as far as trying again goes.
enum Failed {
    /// As if the service did not exist: a pause inside this process's own call.
    Paused,
    /// Another process is creating it and has not finished (it may be stopped), or a signal
    /// that was no termination request (a SIGCONT) cut the wait short.
    Stalled,
    /// For good.
    Other,
}

/// `attempt` (a service's `open_or_create`), tried again while its failure says a process was
/// paused.
///
/// IMPORTANT: iceoryx2's `open_or_create` gives up once its creation timeout, counted in wall
/// time from its start, has passed, and reports the first error it saw. A process stopped inside
/// it for longer (SIGSTOP, a debugger) — its open found nothing, the others created the service
/// meanwhile, its create then found it there — fails with `DoesNotExist` for a service that
/// exists. Found by `fleet stress ch3-formation --targets recorder --signals stop --pause-min 10
/// --pause-max 10 --seed 8` (run 43: the recorder stopped 30 ms into its start for 10 s, and the
/// run failed). Tried again, the service opens. The other way round, a process stopped while
/// *it* creates a service makes everyone else's open fail with `HangsInCreation` after a
/// second, and its own open is cut short by the SIGCONT that resumes it (`Interrupt`):
/// `--delay-max 0.05 --seed 3`, 2 runs of 12. Those are waited out for [`STALLED_CREATION`],
/// unless a termination was asked for.
fn opened<T, E: std::fmt::Debug>(
    node: &Node<Ipc>,
    name: &str,
    failed: fn(&E) -> Failed,
    open: impl Fn(iceoryx2::service::builder::Builder<Ipc>) -> Result<T, E>,
) -> Result<T, BusError> {
    let service = ServiceName::new(name).map_err(ice("service name", name))?;
    let mut tries = 0;
    let since = Instant::now();
    loop {
        match open(node.service_builder(&service)) {
            Ok(t) => return Ok(t),
            Err(e) => match failed(&e) {
                Failed::Paused if tries < PAUSED_RETRIES => tries += 1,
                Failed::Stalled
                    if since.elapsed() < STALLED_CREATION && !termination_requested() =>
                {
                    std::thread::sleep(Duration::from_millis(10));
                }
                _ => return Err(ice("open", name)(e)),
            },
        }
    }
}

fn ps_failed(e: &PublishSubscribeOpenOrCreateError) -> Failed {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    match e {
        E::PublishSubscribeOpenError(O::DoesNotExist) | E::SystemInFlux => Failed::Paused,
        E::PublishSubscribeOpenError(O::HangsInCreation | O::Interrupt)
        | E::PublishSubscribeCreateError(C::HangsInCreation | C::Interrupt) => Failed::Stalled,
        _ => Failed::Other,
    }
}

/// One process's handle on the run's bus.
pub struct Bus {
    /// The node of this process.
    pub node: Node<Ipc>,
    /// Agents in the run (leader and followers).
    pub n_agents: usize,
    /// The run's prefix.
    pub prefix: String,
    /// Each node's process, as the node list last showed it ([`Bus::node_alive`]).
    liveness: Liveness,
}

/// The typed port factories of a run.
pub struct Ports {
    /// Plant → agents.
    pub measurements: ps::PortFactory<Ipc, [Measured], TickHeader>,
    /// Plant → recorder.
    pub truth: ps::PortFactory<Ipc, [TruthState], TickHeader>,
    /// Agents → plant, channel, recorder.
    pub agent_output: ps::PortFactory<Ipc, AgentOutput, ()>,
    /// Channel → recorder: every link of a tick, for the log (a long queue).
    pub links: ps::PortFactory<Ipc, [LinkSample], TickHeader>,
    /// Channel → agents, plant: the same slice, as the fleet hears it (a short queue).
    ///
    /// IMPORTANT: two services, not one with the recorder's queue: iceoryx2 sizes a publisher's
    /// pool for every subscriber holding the longest queue the service allows, and the slice
    /// has a sample per link, so one service cost (N + 2) × 2 × [`RECORDER_BUFFER`] × links
    /// samples, 2.9 GB of /dev/shm mapped at 16 cars of a complete graph, growing with N³.
    pub delivered: ps::PortFactory<Ipc, [LinkSample], TickHeader>,
    /// Anyone → recorder.
    pub events: ps::PortFactory<Ipc, Event, ()>,
    /// Agents → recorder: formation re-assignments (eq. 3.50).
    pub assignment: ps::PortFactory<Ipc, Assignment, ()>,
    /// The lock-step's wake-ups: plant → agents, agents → channel, channel (and some agents) →
    /// plant (`doorbell.rs`).
    pub bells: Doorbells,
}

/// How many ticks the recorder may lag behind before back-pressure slows the fleet: its queue of
/// truth; its queues of agent outputs and links are twice as long, so that the plant is the
/// process a slow or stopped recorder holds back.
pub const RECORDER_BUFFER: usize = 1024;

/// The agents' and the plant's queue of links ([`Ports::delivered`]). The lock-step lets the
/// channel run at most one tick ahead of either (it needs every agent's output of the tick,
/// and the agents need the plant's measurements), so a short queue never overflows.
pub const DELIVERED_BUFFER: usize = 8;

/// The recorder's queue of re-assignments from each car. A car sends one per exclusion, so a
/// short queue blocks a car only when this many exclusions fall within the recorder's lag; a
/// queue of [`RECORDER_BUFFER`] would make the assignment pools, whose samples list the whole
/// team, grow with the square of the team ([`super::MAX_FOLLOWERS`]).
pub const ASSIGNMENT_BUFFER: usize = 32;

impl Bus {
    /// The iceoryx2 config every run starts from (iceoryx2's defaults); it fixes the root path
    /// [`super::leftovers`] searches.
    pub fn base_config() -> Config {
        Config::default()
    }

    /// The iceoryx2 config of a run: [`Bus::base_config`] but for its prefix.
    pub fn config(prefix: &str) -> Result<Config, BusError> {
        let mut config = Self::base_config();
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(ice("prefix", prefix))?;
        Ok(config)
    }

    /// Create this process's node for the run `prefix` with `n_agents` agents.
    pub fn open(prefix: &str, node_name: &str, n_agents: usize) -> Result<Self, BusError> {
        handle_signals();
        let config = Self::config(prefix)?;
        let name = NodeName::new(node_name).map_err(ice("node name", node_name))?;
        let node = NodeBuilder::new()
            .config(&config)
            .name(&name)
            .create::<Ipc>()
            .map_err(ice("node", node_name))?;
        Ok(Self {
            node,
            n_agents,
            prefix: prefix.into(),
            liveness: Liveness::default(),
        })
    }

    fn nodes(&self) -> usize {
        self.n_agents + 5
    }

    /// Open (or create) every service of the run.
    pub fn ports(&self) -> Result<Ports, BusError> {
        let n = self.n_agents;
        let nodes = self.nodes();
        let node = &self.node;
        let measurements = opened(node, names::MEASUREMENTS, ps_failed, |b| {
            b.publish_subscribe::<[Measured]>()
                .user_header::<TickHeader>()
                // A late or dead agent must never stall the plant: it skips to the newest tick.
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(8)
                .history_size(0)
                .max_publishers(1)
                .max_subscribers(n + 1)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let truth = opened(node, names::TRUTH, ps_failed, |b| {
            b.publish_subscribe::<[TruthState]>()
                .user_header::<TickHeader>()
                // IMPORTANT: the recorder must not lose data, and iceoryx2's default overflow drops
                // silently; back-pressure instead slows the fleet down to the recorder's pace.
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(RECORDER_BUFFER)
                .history_size(0)
                .max_publishers(1)
                .max_subscribers(2)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let agent_output = opened(node, names::AGENT_OUTPUT, ps_failed, |b| {
            b.publish_subscribe::<AgentOutput>()
                .enable_safe_overflow(false)
                // IMPORTANT: twice the truth's queue. A stalled recorder must block the plant (on its
                // truth, between two ticks), not an agent: an agent blocked on its output would
                // leave the plant waiting out the deadline, and the run would switch that car's
                // motors off for as long as the recorder was stopped.
                .subscriber_max_buffer_size(2 * RECORDER_BUFFER)
                .history_size(0)
                .max_publishers(n)
                .max_subscribers(4)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let links = opened(node, names::LINKS, ps_failed, |b| {
            b.publish_subscribe::<[LinkSample]>()
                .user_header::<TickHeader>()
                // A dead agent must not stall the channel; the recorder counts any gap it sees. Its
                // queue is twice the others': back-pressure on the truth lets the plant run at most
                // RECORDER_BUFFER ticks ahead of the recorder, so links never overflow it.
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(2 * RECORDER_BUFFER)
                .history_size(0)
                .max_publishers(1)
                .max_subscribers(2)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let delivered = opened(node, names::DELIVERED, ps_failed, |b| {
            b.publish_subscribe::<[LinkSample]>()
                .user_header::<TickHeader>()
                // As the measurements: a late or dead agent skips to the newest tick.
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(DELIVERED_BUFFER)
                .history_size(0)
                .max_publishers(1)
                .max_subscribers(n + 1)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let events = opened(node, names::EVENTS, ps_failed, |b| {
            b.publish_subscribe::<Event>()
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(RECORDER_BUFFER)
                .history_size(0)
                .max_publishers(n + 4)
                .max_subscribers(2)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        let assignment = opened(node, names::ASSIGNMENT, ps_failed, |b| {
            b.publish_subscribe::<Assignment>()
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(ASSIGNMENT_BUFFER)
                .history_size(0)
                .max_publishers(n)
                .max_subscribers(2)
                .max_nodes(nodes)
                .open_or_create()
        })?;
        Ok(Ports {
            measurements,
            truth,
            agent_output,
            links,
            delivered,
            events,
            assignment,
            bells: Doorbells::open(&self.prefix)?,
        })
    }

    /// Names of this run's nodes whose process died without cleaning up (a crash, SIGKILL).
    /// iceoryx2 notices a dead node only when someone looks, so whoever needs to know asks.
    pub fn dead_nodes(&self) -> Vec<String> {
        use iceoryx2::node::{NodeState, NodeView};
        let mut dead = Vec::new();
        let _ = Node::<Ipc>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state
                && let Some(d) = view.details()
            {
                dead.push(d.name().to_string());
            }
            CallbackProgression::Continue
        });
        dead
    }

    /// Whether a process whose node is called `name` is alive on this run's bus. A node is dead
    /// only when iceoryx2 says so: its process no longer holds the node's lock (it died: SIGKILL,
    /// a crash), or someone already removed its stale resources. A stopped or slow process still
    /// holds its lock, so it is alive however long it has been silent. Doubt counts as alive, so
    /// that it never kills a car: a node whose state or details cannot be read (permissions, an
    /// internal error), or a list that failed part-way.
    ///
    /// This is the bus's liveness: every process that must know whether another one is there
    /// asks here, when that other one has gone quiet. The node list is asked once per node; a
    /// process it showed alive is then looked up in `/proc` (see `liveness.rs`), and only one
    /// found gone there is asked of the list again.
    pub fn node_alive(&self, name: &str) -> bool {
        self.liveness.alive(self.node.config(), name)
    }

    /// Remove what the dead node `name` left on the bus: its ports leave every service, so that
    /// publishers stop waiting for its queues (back-pressure would otherwise stall them once a
    /// dead subscriber's queue is full). Returns whether a dead node of that name was found.
    pub fn remove_dead(&self, name: &str) -> bool {
        remove_dead_node(self.node.config(), name)
    }

    /// After its last tick a producer waits (at most `timeout`) until the recorder has left the
    /// run: iceoryx2 may drop what a departed publisher left unread, and the log must have it all.
    pub fn linger_for_recorder(&self, ports: &Ports, timeout: Duration) {
        let _ = self.wait_until(timeout, "the recorder to finish", || {
            ports.truth.dynamic_config().number_of_subscribers() == 0
        });
    }

    /// Ok unless SIGINT/SIGTERM arrived (checks without sleeping).
    pub fn alive(&self) -> Result<(), BusError> {
        self.sleep(Duration::ZERO)
    }

    /// Sleep `d`; an error only when SIGINT/SIGTERM arrived. A sleep cut short by another
    /// signal (a stop and continue) is no termination.
    fn sleep(&self, d: Duration) -> Result<(), BusError> {
        use iceoryx2::node::NodeWaitFailure;
        match self.node.wait(d) {
            Err(NodeWaitFailure::Interrupt) if !termination_requested() => Ok(()),
            Err(_) => Err(BusError::Terminated),
            Ok(()) => Ok(()),
        }
    }

    /// Poll `ready` every millisecond (sleeping, not spinning) until it holds or `timeout` passes.
    pub fn wait_until(
        &self,
        timeout: Duration,
        what: &str,
        mut ready: impl FnMut() -> bool,
    ) -> Result<(), BusError> {
        let start = Instant::now();
        loop {
            if ready() {
                return Ok(());
            }
            if start.elapsed() > timeout {
                return Err(BusError::Timeout(timeout, what.into()));
            }
            self.sleep(Duration::from_millis(1))?;
        }
    }
}

/// [`Bus::remove_dead`] for one who has no node on the bus of `config` (the launcher).
pub fn remove_dead_node(config: &Config, name: &str) -> bool {
    use iceoryx2::node::{NodeState, NodeView};
    let mut dead = Vec::new();
    let _ = Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state
            && view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == name)
        {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    let found = !dead.is_empty();
    for view in dead {
        let _ = view.blocking_remove_stale_resources(Duration::from_secs(1));
    }
    found
}

/// Install the signal handling of a run's process (once; [`Bus::open`] does it too): SIGINT and
/// SIGTERM are remembered for the loops to end on ([`Bus::alive`]); SIGCONT and SIGTSTP keep
/// their default actions, so that a process can be paused and resumed (`kill -STOP`/`-CONT`,
/// Ctrl-Z and `fg`) like any other. A role calls it first thing, so that a SIGTERM sent before
/// its bus exists (its launcher died) is remembered rather than fatal.
///
/// IMPORTANT: iceoryx2's signal handler, installed on the first termination check, catches every
/// non-fatal signal, SIGCONT and SIGTSTP included, without `SA_RESTART`. Every resume then ran a
/// handler, and a handler makes each blocking call fail with EINTR: the back-pressure wait inside
/// a send (`send: InternalError`), a sleep, a listener's wait (read as SIGTERM). A paused
/// process died of being resumed, and was then rightly found dead. Ctrl-Z was caught, too.
/// The handler is installed here first, so that it cannot take them back later; once only,
/// since installing it asks for (and forgets) a termination already requested.
pub fn handle_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = termination_requested();
        // SAFETY: signal(2) with SIG_DFL installs no code; nothing else in the fleet handles these.
        unsafe {
            libc::signal(libc::SIGCONT, libc::SIG_DFL);
            libc::signal(libc::SIGTSTP, libc::SIG_DFL);
        }
    });
}

/// A publisher of a fixed-size message whose sends block rather than drop (see [`Bus::ports`]).
pub fn publisher<P>(
    f: &ps::PortFactory<Ipc, P, ()>,
    what: &str,
) -> Result<Publisher<Ipc, P, ()>, BusError>
where
    P: std::fmt::Debug + ZeroCopySend + IceoryxSend + 'static,
{
    f.publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(ice("publisher", what))
}

/// Helpers for the typed ports every process uses.
impl Ports {
    /// A slice publisher of `len` elements with blocking back-pressure.
    pub fn slice_publisher<T>(
        f: &ps::PortFactory<Ipc, [T], TickHeader>,
        len: usize,
        what: &str,
    ) -> Result<Publisher<Ipc, [T], TickHeader>, BusError>
    where
        T: std::fmt::Debug + ZeroCopySend + Default + Copy + 'static,
    {
        f.publisher_builder()
            .initial_max_slice_len(len.max(1))
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(ice("publisher", what))
    }

    /// A subscriber with the given queue length.
    pub fn subscriber<P, H>(
        f: &ps::PortFactory<Ipc, P, H>,
        buffer: usize,
        what: &str,
    ) -> Result<Subscriber<Ipc, P, H>, BusError>
    where
        P: std::fmt::Debug + IceoryxSend + ?Sized + 'static,
        H: std::fmt::Debug + ZeroCopySend + 'static,
    {
        f.subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(ice("subscriber", what))
    }
}

/// Send a slice message of `items` with tick header.
pub fn send_slice<T>(
    p: &Publisher<Ipc, [T], TickHeader>,
    tick: u64,
    t: f64,
    items: &[T],
) -> Result<(), BusError>
where
    T: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let sample = p
        .loan_slice_uninit(items.len())
        .map_err(ice("loan", "slice"))?;
    let mut sample = sample.write_from_slice(items);
    *sample.user_header_mut() = TickHeader { tick, t };
    sample.send().map_err(ice("send", "slice"))?;
    Ok(())
}

/// Whether SIGINT or SIGTERM reached this process (iceoryx2's handler keeps the last one).
/// Asked only after an interrupted wait, since asking forgets the signal: the caller must end.
pub(super) fn termination_requested() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::Measured;

    fn prefix(name: &str) -> String {
        format!("fleettest{}{}_", std::process::id(), name)
    }

    #[test]
    fn slices_travel_with_their_tick_and_limits_follow_the_fleet() {
        let p = prefix("slices");
        {
            let bus = Bus::open(&p, "test", 3).unwrap();
            let ports = bus.ports().unwrap();
            let publ = Ports::slice_publisher(&ports.measurements, 4, "m").unwrap();
            let sub = Ports::subscriber(&ports.measurements, 8, "m").unwrap();
            let items: Vec<Measured> = (0..4)
                .map(|i| Measured {
                    vehicle: i,
                    x: i as f64,
                    ..Default::default()
                })
                .collect();
            send_slice(&publ, 42, 0.042, &items).unwrap();
            let s = sub.receive().unwrap().expect("a sample");
            assert_eq!(s.user_header().tick, 42);
            assert_eq!(s.payload(), &items[..]);
            // Three agents may publish their outputs, a fourth may not: limits come from the fleet.
            let pubs: Vec<_> = (0..3)
                .map(|_| publisher(&ports.agent_output, "o").unwrap())
                .collect();
            assert!(publisher(&ports.agent_output, "o").is_err());
            drop(pubs);
        }
        crate::bus::remove_leftovers(&p);
    }

    fn event(i: u64) -> crate::bus::Event {
        use crate::bus::{Event, EventKind, Level, Role};
        Event::new(i, 0.0, Role::Plant, EventKind::Warning, Level::Info, "e")
    }

    /// Why the recorder attaches before the plant starts (`Doorbells::recorder_listening`): a
    /// subscriber that exists but has never received does not hold a blocking publisher back.
    /// The publisher fills its queue and then drops, without waiting and without an error.
    #[test]
    fn a_subscriber_that_never_received_loses_what_outgrows_its_queue() {
        let p = prefix("unattached");
        {
            let bus = Bus::open(&p, "test", 1).unwrap();
            let ports = bus.ports().unwrap();
            let sub = Ports::subscriber(&ports.events, 4, "e").unwrap();
            let publ = publisher(&ports.events, "e").unwrap();
            for i in 0..10 {
                publ.send_copy(event(i)).unwrap();
            }
            let mut got = 0;
            while sub.receive().unwrap().is_some() {
                got += 1;
            }
            assert_eq!(got, 4, "only the first queue's worth arrives");
        }
        crate::bus::remove_leftovers(&p);
    }

    /// ... and once it has attached (`update_connections`, as `Subs::listen` does), the same
    /// publisher waits for it when its queue is full: back-pressure.
    #[test]
    fn an_attached_subscriber_holds_a_blocking_publisher_back() {
        use std::sync::atomic::{AtomicU32, Ordering::SeqCst};
        use std::sync::{Arc, Barrier};
        let p = prefix("attached");
        {
            let bus = Bus::open(&p, "test", 1).unwrap();
            let ports = bus.ports().unwrap();
            let sub = Ports::subscriber(&ports.events, 4, "e").unwrap();
            let sent = Arc::new(AtomicU32::new(0));
            let created = Arc::new(Barrier::new(2));
            let attached = Arc::new(Barrier::new(2));
            let sender = {
                let (p, sent, created, attached) =
                    (p.clone(), sent.clone(), created.clone(), attached.clone());
                std::thread::spawn(move || {
                    let bus = Bus::open(&p, "sender", 1).unwrap();
                    let ports = bus.ports().unwrap();
                    let publ = publisher(&ports.events, "e").unwrap();
                    created.wait();
                    attached.wait();
                    for i in 0..6 {
                        publ.send_copy(event(i)).unwrap();
                        sent.fetch_add(1, SeqCst);
                    }
                })
            };
            created.wait();
            use iceoryx2::port::update_connections::UpdateConnections;
            sub.update_connections().unwrap();
            attached.wait();
            std::thread::sleep(Duration::from_millis(300));
            assert_eq!(sent.load(SeqCst), 4, "the fifth send waits for room");
            let mut got = 0;
            while got < 6 {
                if sub.receive().unwrap().is_some() {
                    got += 1;
                }
            }
            sender.join().unwrap();
            assert_eq!(sent.load(SeqCst), 6);
        }
        crate::bus::remove_leftovers(&p);
    }

    #[test]
    fn runs_with_different_prefixes_do_not_meet() {
        let (a, b) = (prefix("iso_a"), prefix("iso_b"));
        {
            let bus_a = Bus::open(&a, "a", 1).unwrap();
            let bus_b = Bus::open(&b, "b", 1).unwrap();
            let pa = bus_a.ports().unwrap();
            let pb = bus_b.ports().unwrap();
            let publ = Ports::slice_publisher(&pa.measurements, 1, "m").unwrap();
            let sub_b = Ports::subscriber(&pb.measurements, 8, "m").unwrap();
            let sub_a = Ports::subscriber(&pa.measurements, 8, "m").unwrap();
            send_slice(&publ, 1, 0.001, &[Measured::default()]).unwrap();
            assert!(sub_a.receive().unwrap().is_some());
            assert!(sub_b.receive().unwrap().is_none());
        }
        crate::bus::remove_leftovers(&a);
        crate::bus::remove_leftovers(&b);
    }
}
