//! `fleet run --live`: a real Foxglove WebSocket client (tungstenite) against the real viewer
//! process of a real fleet. Short: two runs of 6.5 s at wall-clock pace.
//!
//! The watching client offers the protocol under its published name alone,
//! `foxglove.websocket.v1`, as Foxglove Studio 1.x does, and is answered under it; the stalled one
//! offers both names, as current Foxglove does, and gets `foxglove.sdk.v1`, the name the
//! `foxglove` crate's server (0.30) knows (`recorder::live::front`).

use std::collections::{BTreeMap, BTreeSet};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

use crate::util::*;

/// Long enough for a client to connect, and to stall for [`STALL`] while the run goes on.
const DURATION_S: &str = "6.5";
const STALL: Duration = Duration::from_secs(5);
const STATE: &str = "/plant/vehicles/1/state";
const EVENTS: [&str; 2] = ["/events", "/events/structured"];

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A Foxglove WebSocket client: connected, with the server's channels by topic.
struct Client {
    ws: WebSocket<TcpStream>,
    /// topic → the advertisement (id, encoding, schemaName, schemaEncoding, …).
    channels: BTreeMap<String, Value>,
    /// subscription id → topic.
    subs: BTreeMap<u32, String>,
}

impl Client {
    /// Connect to `addr` (retrying while the viewer starts), offering the subprotocols `offer`
    /// and expecting `answer`, and read until `want` is advertised.
    fn connect(addr: &str, offer: &str, answer: &str, want: &[&str]) -> Client {
        Self::connect_with(addr, offer, answer, want, None)
    }

    /// [`Client::connect`] with a receive buffer of `rcvbuf` bytes: on loopback the kernel
    /// would otherwise buffer megabytes for a client that does not read (tcp_rmem's maximum
    /// here is 32 MiB), a whole test run.
    fn connect_with(
        addr: &str,
        offer: &str,
        answer: &str,
        want: &[&str],
        rcvbuf: Option<libc::c_int>,
    ) -> Client {
        let start = Instant::now();
        let stream = loop {
            match TcpStream::connect(addr) {
                Ok(s) => break s,
                Err(e) if start.elapsed() > Duration::from_secs(20) => {
                    panic!("no live view at {addr}: {e}")
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        if let Some(bytes) = rcvbuf {
            use std::os::fd::AsRawFd;
            // SAFETY: setsockopt on our open socket, with a pointer to a live c_int and its size.
            let r = unsafe {
                libc::setsockopt(
                    stream.as_raw_fd(),
                    libc::SOL_SOCKET,
                    libc::SO_RCVBUF,
                    (&bytes as *const libc::c_int).cast(),
                    std::mem::size_of::<libc::c_int>() as libc::socklen_t,
                )
            };
            assert_eq!(r, 0, "SO_RCVBUF: {}", std::io::Error::last_os_error());
        }
        let mut req = format!("ws://{addr}").into_client_request().unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", offer.parse().unwrap());
        let (ws, resp) = tungstenite::client(req, stream).expect("WebSocket handshake");
        assert_eq!(
            resp.headers()["Sec-WebSocket-Protocol"],
            answer,
            "offered {offer}"
        );
        let mut c = Client {
            ws,
            channels: BTreeMap::new(),
            subs: BTreeMap::new(),
        };
        while !want.iter().all(|t| c.channels.contains_key(*t)) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "never advertised: {want:?}; got {:?}",
                c.channels.keys()
            );
            c.next();
        }
        c
    }

    /// Read one message; returns (topic, log time, payload) for message data.
    fn next(&mut self) -> Option<(String, u64, Vec<u8>)> {
        self.try_next().expect("reading the live view")
    }

    /// [`Client::next`], or why the connection ended (the run's end closes it).
    fn try_next(&mut self) -> Result<Option<(String, u64, Vec<u8>)>, tungstenite::Error> {
        Ok(match self.ws.read()? {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).unwrap();
                if v["op"] == "advertise" {
                    for ch in v["channels"].as_array().unwrap() {
                        let topic = ch["topic"].as_str().unwrap().to_string();
                        self.channels.insert(topic, ch.clone());
                    }
                }
                None
            }
            // Message data: opcode 1, subscription id (u32), log time (u64), payload.
            Message::Binary(b) if b[0] == 1 => {
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                Some((self.subs[&id].clone(), t, b[13..].to_vec()))
            }
            _ => None,
        })
    }

    fn subscribe(&mut self, topics: &[String]) {
        let base = self.subs.len() as u32;
        let subs: Vec<Value> = topics
            .iter()
            .enumerate()
            .map(|(i, t)| json!({"id": base + i as u32, "channelId": self.channels[t]["id"]}))
            .collect();
        for (i, t) in topics.iter().enumerate() {
            self.subs.insert(base + i as u32, t.clone());
        }
        let msg = json!({"op": "subscribe", "subscriptions": subs}).to_string();
        self.ws.send(Message::text(msg)).unwrap();
    }
}

/// Per topic: (messages, FNV-1a of their payloads in log order).
fn digests(log: &Path) -> BTreeMap<String, (u64, u64)> {
    let mut d = BTreeMap::new();
    for (topic, _, data) in messages(log) {
        let e = d.entry(topic).or_insert((0u64, 0xcbf2_9ce4_8422_2325u64));
        e.0 += 1;
        e.1 = data.iter().fold(e.1, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
    }
    d
}

/// The cars' (x, y) in a `/scene` update, by entity id.
fn cars(scene: &[u8]) -> BTreeMap<String, (f64, f64)> {
    let v: Value = serde_json::from_slice(scene).unwrap();
    v["entities"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| {
            let p = &e["cubes"].get(0)?["pose"]["position"];
            Some((
                e["id"].as_str()?.to_string(),
                (p["x"].as_f64()?, p["y"].as_f64()?),
            ))
        })
        .collect()
}

#[test]
fn a_live_view_serves_the_logs_topics_and_a_stalled_client_changes_nothing_but_events() {
    let dir = TempDir::new("live");
    let addr = format!("127.0.0.1:{}", free_port());
    let args = |out: &str| -> Vec<String> {
        // A 10 ms control period: at wall-clock pace a controller then has 100 ms to answer, and
        // a busy machine does not make it miss a deadline (a miss changes the log, `--live` or
        // not, and the two logs could not be compared).
        [
            "run",
            "ch3-formation",
            "--duration",
            DURATION_S,
            "--realtime",
            "--set",
            "timing.control_period_s=0.01",
            "--out",
            out,
        ]
        .map(String::from)
        .to_vec()
    };
    let mut live_args = args("live.mcap");
    live_args.extend(["--live".to_string(), addr.clone()]);
    let run = std::process::Command::new(bin())
        .current_dir(&dir.0)
        .args(&live_args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();

    // A client that watches /scene and a car's state, and one that subscribes to everything and
    // then stops reading.
    let old = "foxglove.websocket.v1";
    let mut watcher = Client::connect(&addr, old, old, &["/scene", STATE]);
    let both = "foxglove.websocket.v1, foxglove.sdk.v1";
    let mut stalled = Client::connect_with(
        &addr,
        both,
        "foxglove.sdk.v1",
        &["/scene", STATE],
        Some(32 * 1024),
    );
    let all: Vec<String> = stalled.channels.keys().cloned().collect();
    stalled.subscribe(&all);
    watcher.subscribe(&["/scene".to_string(), STATE.to_string()]);
    let advertised = watcher.channels.clone();
    let mut got: Vec<(String, u64, Vec<u8>)> = Vec::new();
    let start = Instant::now();
    // Reading may end early: on a loaded machine the processes can take seconds to start, and
    // the run's end closes the connection (enough messages are asserted below).
    while start.elapsed() < Duration::from_secs(2) {
        match watcher.try_next() {
            Ok(m) => got.extend(m),
            Err(e) => {
                eprintln!("the live view closed after {:?}: {e}", start.elapsed());
                break;
            }
        }
    }
    std::thread::sleep(STALL.saturating_sub(start.elapsed()));
    drop(watcher);
    // The stalled client reads again, to the run's end: the connection still works.
    let mut after_stall = 0;
    while let Ok(m) = stalled.try_next() {
        after_stall += usize::from(m.is_some());
    }
    eprintln!("the stalled client read {after_stall} messages after its stall");
    assert!(
        after_stall > 0,
        "the stalled client got nothing after its stall"
    );
    let out = run.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        describe(
            &live_args.iter().map(String::as_str).collect::<Vec<_>>(),
            &out
        )
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("live view on ws://{addr}: 2 client connections")),
        "the launcher's line: {stderr}"
    );
    let reference = args("plain.mcap");
    fleet_ok(
        &dir.0,
        &reference.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let (live, plain) = (dir.path("live.mcap"), dir.path("plain.mcap"));

    // The live channels are the log's: same topics, encodings and schema names.
    let log_channels = mcap_channels(&live);
    for (topic, ch) in &advertised {
        let (enc, schema) = &log_channels[topic];
        assert_eq!(
            (
                ch["encoding"].as_str().unwrap(),
                ch["schemaName"].as_str().unwrap()
            ),
            (enc.as_str(), schema.as_str()),
            "{topic}"
        );
    }
    // Live messages are the log's at the same log time: the state byte for byte, the scene's cars
    // where the log has them (its trails begin where the viewer joined the run).
    let logged: BTreeSet<(String, u64, Vec<u8>)> = messages(&live).into_iter().collect();
    let log_scenes: BTreeMap<u64, Vec<u8>> = messages(&live)
        .into_iter()
        .filter(|m| m.0 == "/scene")
        .map(|m| (m.1, m.2))
        .collect();
    let states = got.iter().filter(|m| m.0 == STATE).count();
    let scenes: Vec<_> = got.iter().filter(|m| m.0 == "/scene").collect();
    assert!(
        states > 50 && scenes.len() > 5,
        "{states} states, {} scenes in 2 s",
        scenes.len()
    );
    for m in &got {
        if m.0 == "/scene" {
            assert_eq!(cars(&m.2), cars(&log_scenes[&m.1]), "/scene at {} ns", m.1);
        } else {
            assert!(logged.contains(m), "{} at {} ns is not the log's", m.0, m.1);
        }
    }
    // …and the cars move.
    let (first, last) = (cars(&scenes[0].2), cars(&scenes[scenes.len() - 1].2));
    let moved = first
        .iter()
        .filter(|(id, (x, y))| {
            last.get(*id)
                .is_some_and(|(x2, y2)| (x2 - x).hypot(y2 - y) > 0.1)
        })
        .count();
    assert!(
        moved >= 2,
        "cars that moved over {} s: {moved} ({first:?} → {last:?})",
        (scenes[scenes.len() - 1].1 - scenes[0].1) as f64 * 1e-9
    );

    // The log is the run's, the viewer and the stalled client aside: /events alone differs.
    let (mut a, mut b) = (digests(&live), digests(&plain));
    let viewer_events: Vec<String> = messages(&live)
        .into_iter()
        .filter(|m| m.0 == "/events")
        .map(|m| String::from_utf8_lossy(&m.2).to_string())
        .filter(|e| e.contains("live view on ws://"))
        .collect();
    assert!(!viewer_events.is_empty(), "no viewer report on /events");
    assert!(
        viewer_events
            .iter()
            .all(|e| e.contains("bus messages lost")),
        "{viewer_events:?}"
    );
    // The stalled client lost messages (5 s of every topic, ~5000 messages, more than its queue
    // and its socket's buffers hold), and the viewer counted them.
    let count = |after: &str| -> u64 {
        viewer_events
            .last()
            .and_then(|e| e.split(after).next())
            .and_then(|e| e.rsplit(", ").next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no count before {after:?} in {viewer_events:?}"))
    };
    let (sent, dropped) = (count(" messages sent"), count(" dropped for slow clients"));
    assert!(
        dropped > 0,
        "nothing dropped for the stalled client: {viewer_events:?}"
    );
    // It subscribed to every topic first, so every message sent was sent to it: it read each one
    // that was not dropped, but for what the server may still discard when it stops at the
    // run's end (its hand-over to the client's task is asynchronous; a few a run here, none
    // in most): 1 % of the messages at most.
    let accounted = after_stall as u64 + dropped;
    assert!(
        accounted <= sent && sent - accounted <= sent / 100,
        "read {after_stall} + dropped {dropped} against {sent} sent"
    );
    for t in EVENTS {
        a.remove(t);
        b.remove(t);
    }
    if a != b {
        let differ: Vec<&String> = a.keys().filter(|t| a.get(*t) != b.get(*t)).collect();
        // A missed deadline changes a log, `--live` or not: say so when it happened.
        let misses = |log: &Path| {
            messages(log)
                .into_iter()
                .filter(|m| m.0 == "/events/structured")
                .filter(|m| String::from_utf8_lossy(&m.2).contains("deadline_missed"))
                .count()
        };
        panic!(
            "topics other than /events differ with --live: {differ:?}; deadline misses: {} live, {} plain",
            misses(&live),
            misses(&plain)
        );
    }
}

/// Each channel of a log: topic → (message encoding, schema name).
fn mcap_channels(log: &Path) -> BTreeMap<String, (String, String)> {
    let bytes = std::fs::read(log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| {
            let schema = c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            (c.topic.clone(), (c.message_encoding.clone(), schema))
        })
        .collect()
}
