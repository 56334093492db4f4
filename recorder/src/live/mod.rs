//! The live view (`fleet viewer`, started by `fleet run --live`): serves the running fleet to
//! Foxglove over the Foxglove WebSocket protocol (`foxglove.websocket.v1`), with the `foxglove`
//! crate's server.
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
//! the server queues at most [`BACKLOG`] messages per client and drops the oldest of a client
//! that does not keep up. The viewer counts what it lost itself (ticks it could not complete
//! since it joined) and reports it on `/events` (role `viewer`, once a second while it grows and
//! at the end) and in its summary for the launcher.
//!
//! A message that depends on what came before differs from the log's as far as the viewer was
//! not there: `/scene`'s trails begin where the viewer joined the run.
//!
//! The links service has no subscriber to spare (every agent, the recorder, and the channel's
//! own check take them all), so the live view carries no `/links/…` topics and no δ in `/plot`.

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

/// Messages the server queues per client before it drops the oldest.
pub const BACKLOG: usize = 4096;
/// Ticks written between two reads of the bus at most.
const TICKS_PER_PASS: usize = 64;
/// How long the viewer waits for the recorder to subscribe before it gives up.
const RECORDER_WAIT: Duration = Duration::from_secs(30);
/// While losses grow, how often they are reported on `/events`.
const REPORT_EVERY: Duration = Duration::from_secs(1);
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
    /// Bus messages of the ticks served that the viewer did not get (as the recorder counts).
    pub lost: u64,
}

impl LiveSummary {
    /// The line the launcher prints and `/events` carries.
    pub fn line(&self) -> String {
        format!(
            "live view on ws://{}: {} client connections, {} ticks served, {} messages sent to clients, {} bus messages lost",
            self.addr, self.clients, self.ticks, self.served, self.lost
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
    let ctx = foxglove::Context::new();
    let clients = Arc::new(Clients::default());
    let server = ctx
        .websocket_server()
        .name(format!("fleet {}", scenario.name))
        .bind(addr.ip().to_string(), addr.port())
        .message_backlog_size(BACKLOG)
        .listener(clients.clone())
        .start_blocking()
        .map_err(|e| live_err(&e))?;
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
    let mut reported_lost = 0;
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
        if summary.lost > reported_lost && reported_at.elapsed() >= REPORT_EVERY {
            summary.clients = clients.connections.load(Ordering::Relaxed);
            summary.served = served.load(Ordering::Relaxed);
            send(&c, &summary, Level::Warning);
            reported_lost = summary.lost;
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
    summary.clients = clients.connections.load(Ordering::Relaxed);
    summary.served = served.load(Ordering::Relaxed);
    let level = if summary.lost > 0 {
        Level::Warning
    } else {
        Level::Info
    };
    send(&c, &summary, level);
    // Leave the bus at once: the plant waits for its truth's readers to go before it ends.
    drop(subs);
    let _ = server.stop();
    Ok(summary)
}
