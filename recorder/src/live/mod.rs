//! The live view (`fleet viewer`, started by `fleet run --live`): serves the running fleet to
//! Foxglove over the Foxglove WebSocket protocol (`foxglove.websocket.v1`, which the `foxglove`
//! crate's server calls `foxglove.sdk.v1`), with that crate's server behind a front door of
//! ours ([`front`]: the old name, and a count of what a slow client lost).
//!
//! It is a process of its own, a reader of the bus like the recorder and never part of the
//! lock-step or of the recorder's path. It subscribes once the recorder has (so that the plant
//! never starts on the viewer's subscriptions while the recorder's are still missing), joins the
//! run at the first tick it has whole ([`Collector::join_late`]), and files what it reads into ticks exactly as the
//! recorder does. Each tick goes through the recorder's own [`LogWriter`], made unchunked
//! ([`LogWriter::live`]), whose records [`stream::LiveStream`] hands to the server: the live
//! topics, schemas and messages are the log's, so the run's layout (`fleet layout`) works live.
//!
//! It reads its queues without bound, so it never holds the fleet back by what a client does:
//! each client's queue holds at most [`BACKLOG`] messages, and the oldest of a client that does
//! not keep up are dropped and counted ([`front`]). The viewer reports those and what it lost
//! itself (ticks it could not complete since it joined) on `/events` (role `viewer`, once a
//! second while either grows, and at the end) and in its summary for the launcher.
//!
//! A message that depends on what came before differs from the log's as far as the viewer was
//! not there: `/scene`'s trails begin where the viewer joined the run.
//!
//! The links service has no subscriber to spare (every agent, the recorder, and the channel's
//! own check take them all), so the live view carries no `/links/…` topics and no δ in `/plot`.

pub mod front;
pub mod stream;

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use iceoryx2::prelude::PortFactory;
use plant::bus::{Bus, Event, EventKind, Level, Role, publisher};
use plant::scenario::Scenario;
use serde::{Deserialize, Serialize};

use crate::collect::Collector;
use crate::error::Error;
use crate::laws::Laws;
use crate::process::{IDLE_WAIT, PLANT_GONE_QUIET, Subs, stop_requested};
use crate::writer::LogWriter;
use stream::LiveStream;

/// Messages queued per client before the oldest are dropped ([`front`]): the `foxglove`
/// crate's own default. With the socket buffers a client that stops reading holds about 3000
/// messages of the run (tests/live.rs): a tenth of a second of a 4-car run at 1 kHz (~30 messages
/// a tick), ~3 s of that test's run at 100 Hz.
pub const BACKLOG: usize = 1024;
/// The server's own queue per client, which the front empties at once: deep enough never to
/// fill, so that every drop is the front's and counted.
const SERVER_BACKLOG: usize = 1 << 16;
/// Ticks written between two reads of the bus at most.
const TICKS_PER_PASS: usize = 64;
/// How long the viewer waits for the recorder to subscribe before it gives up.
const RECORDER_WAIT: Duration = Duration::from_secs(30);
/// While losses grow, how often they are reported on `/events`.
const REPORT_EVERY: Duration = Duration::from_secs(1);
/// How long the server is given to hand its last messages to the clients' tasks.
const HANDOVER_WAIT: Duration = Duration::from_millis(200);
/// How long the viewer goes on writing to its clients after the run's end.
const DRAIN_WAIT: Duration = Duration::from_secs(2);
/// The default address of `--live`: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// What the live view did, for the launcher.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LiveSummary {
    /// The address served.
    pub addr: String,
    /// Client connections over the run.
    pub clients: u64,
    /// Ticks the viewer served (from the one it joined at).
    pub ticks: u64,
    /// Messages handed to the server while a client was subscribed to their topic.
    pub served: u64,
    /// Messages dropped for clients that did not read them in time.
    #[serde(default)]
    pub dropped: u64,
    /// Bus messages of the ticks served that the viewer did not get (as the recorder counts).
    pub lost: u64,
}

impl LiveSummary {
    /// The line the launcher prints and `/events` carries.
    pub fn line(&self) -> String {
        format!(
            "live view on ws://{}: {} client connections, {} ticks served, {} messages sent, {} dropped for slow clients, {} bus messages lost",
            self.addr, self.clients, self.ticks, self.served, self.dropped, self.lost
        )
    }
}

#[derive(Default)]
struct Clients {
    connections: AtomicU64,
}

impl ServerListener for Clients {
    fn on_client_connect(&self) {
        self.connections.fetch_add(1, Ordering::Relaxed);
    }
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {}
}

/// Serve the run `prefix` of `scenario` at `addr` until it ends (or SIGINT/SIGTERM).
pub fn run(
    prefix: &str,
    scenario: &Scenario,
    laws: &Laws,
    addr: SocketAddr,
) -> Result<LiveSummary, Error> {
    let live_err = |e: &dyn std::fmt::Display| Error::Live {
        addr: addr.to_string(),
        message: e.to_string(),
    };
    let listener = std::net::TcpListener::bind(addr).map_err(|e| live_err(&e))?;
    let ctx = foxglove::Context::new();
    let clients = Arc::new(Clients::default());
    let server = ctx
        .websocket_server()
        .name(format!("fleet {}", scenario.name))
        .bind("127.0.0.1", 0)
        .message_backlog_size(SERVER_BACKLOG)
        .listener(clients.clone())
        .start_blocking()
        .map_err(|e| live_err(&e))?;
    let backend = SocketAddr::from(([127, 0, 0, 1], server.port()));
    let front = front::start(listener, backend, BACKLOG);
    eprintln!("fleet viewer: serving ws://{addr}");
    let bus = Bus::open(prefix, "viewer", scenario.n_followers() + 1)?;
    let ports = bus.ports()?;
    // The recorder's last subscription: once it is there, the recorder has all of its own.
    bus.wait_until(RECORDER_WAIT, "the recorder's subscribers", || {
        ports.assignment.dynamic_config().number_of_subscribers() >= 1
    })?;
    // The links service has no subscriber slot to spare for the live view.
    let subs = Subs::open(&ports, scenario.n_followers() + 1, false)?;
    let events = publisher(&ports.events, "events")?;
    let stream = LiveStream::new(ctx.clone());
    let served = stream.served();
    let mut w = LogWriter::live(stream, scenario, laws, Path::new("live view"))?;
    let mut c = Collector::for_scenario(scenario);
    let mut summary = LiveSummary {
        addr: addr.to_string(),
        ..LiveSummary::default()
    };
    let mut seq = 0u32;
    let mut send = |c: &Collector, s: &LiveSummary, level: Level| {
        let k = c.next_tick();
        let mut e = Event::new(
            k,
            k as f64 * scenario.timing.control_period_s,
            Role::Viewer,
            EventKind::Warning,
            level,
            &s.line(),
        );
        e.seq = seq;
        seq += 1;
        // The report is the viewer's, not the run's: a full events queue must not stop it.
        let _ = events.send_copy(e);
    };
    let mut first_tick = None;
    let mut reported = (0, 0);
    let mut reported_at = Instant::now();
    let mut last_data = Instant::now();
    loop {
        let got = subs.drain(&mut c, false)?;
        if got > 0 {
            last_data = Instant::now();
        }
        if first_tick.is_none() && c.started() {
            c.join_late();
            first_tick = Some(c.next_tick());
        }
        // The links never come to the viewer (see the module documentation).
        let wrote = c.write_ready(&mut w, TICKS_PER_PASS, true)?;
        summary.lost = c.losses().dropped();
        summary.dropped = front.dropped();
        if (summary.lost, summary.dropped) != reported && reported_at.elapsed() >= REPORT_EVERY {
            summary.clients = clients.connections.load(Ordering::Relaxed);
            summary.served = served.load(Ordering::Relaxed);
            send(&c, &summary, Level::Warning);
            reported = (summary.lost, summary.dropped);
            reported_at = Instant::now();
        }
        if c.done() || c.saw_end() {
            break;
        }
        let idle = got == 0 && wrote == 0;
        if idle
            && c.started()
            && last_data.elapsed() >= PLANT_GONE_QUIET
            && ports.truth.dynamic_config().number_of_publishers() == 0
        {
            break;
        }
        if stop_requested(&bus, if idle { IDLE_WAIT } else { Duration::ZERO }) {
            break;
        }
    }
    c.flush_all(&mut w)?;
    summary.ticks = c.next_tick() - first_tick.unwrap_or(c.next_tick());
    summary.lost = c.losses().dropped();
    summary.dropped = front.dropped();
    summary.clients = clients.connections.load(Ordering::Relaxed);
    summary.served = served.load(Ordering::Relaxed);
    let level = if summary.lost > 0 || summary.dropped > 0 {
        Level::Warning
    } else {
        Level::Info
    };
    send(&c, &summary, level);
    // Leave the bus at once: the plant waits for its truth's readers to go before it ends.
    drop(subs);
    // The server hands what it was given to its client tasks asynchronously; stopping it at once
    // would discard the last ticks' messages of every client.
    std::thread::sleep(HANDOVER_WAIT);
    server.stop().wait_blocking();
    // What is queued for a client is written before the process ends; what a client that
    // stopped reading for good never took is counted (in the launcher's line, the run's log
    // being finished by now).
    summary.dropped += front.drain(DRAIN_WAIT);
    Ok(summary)
}
