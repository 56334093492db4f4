//! `recorder::run` on a real iceoryx2 bus, in one test process: a thread plays plant, agents and
//! channel (no child processes), the recorder runs in another.

mod readers;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::PortFactory as _;
use plant::bus::{
    AgentOutput, Broadcast, Bus, Event, EventKind, Level, LinkSample, Ports, Role, TruthState,
    publisher, send_slice, truth_flags,
};
use plant::scenario::Scenario;
use recorder::End;
use recorder::report::Log;

const SCENARIO: &str = r#"
name = "bus"
duration_s = 0.2
seed = 3

[timing]
plant_step_s = 0.01
control_period_s = 0.01

[leader.path]
kind = "line"
speed = 0.5

[[followers]]
id = 1
offset = [-0.5, 0.0]

[[followers]]
id = 2
offset = [-1.0, 0.0]

[record]
scene_hz = 20.0
"#;

fn scenario() -> Scenario {
    let s = Scenario::parse(SCENARIO, Path::new("bus.toml")).unwrap();
    s.validate(Path::new("bus.toml")).unwrap();
    s
}

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("recorder-bus");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Play plant, agents and channel for ticks `0..upto`, then leave.
fn fake_fleet(prefix: &str, s: &Scenario, upto: u64) {
    let n = s.n_followers() + 1;
    let bus = Bus::open(prefix, "fake", n).unwrap();
    let ports = bus.ports().unwrap();
    let truth = Ports::slice_publisher(&ports.truth, n, "truth").unwrap();
    let links = Ports::slice_publisher(&ports.links, s.links().len(), "links").unwrap();
    let outputs = publisher(&ports.agent_output, "outputs").unwrap();
    let events = publisher(&ports.events, "events").unwrap();
    bus.wait_until(Duration::from_secs(20), "the recorder", || {
        ports.truth.dynamic_config().number_of_subscribers() >= 1
            && ports.agent_output.dynamic_config().number_of_subscribers() >= 1
            && ports.links.dynamic_config().number_of_subscribers() >= 1
            && ports.events.dynamic_config().number_of_subscribers() >= 1
    })
    .unwrap();
    for k in 0..upto {
        let t = k as f64 * 0.01;
        // Agents: events first, then outputs (as the agents do), in reverse id order.
        for id in (0..n as u32).rev() {
            if id == 2 && k == 5 {
                let mut e = Event::new(
                    k,
                    t,
                    Role::Agent,
                    EventKind::Detected,
                    Level::Warning,
                    "residual",
                )
                .vehicle(2);
                e.source = 2;
                events.send_copy(e).unwrap();
            }
            let out = AgentOutput {
                tick: k,
                t,
                vehicle: id,
                reference: [0.5 * t - 0.5 * id as f64, 0.0, 0.0],
                state: Broadcast {
                    health: 1.0,
                    ..Default::default()
                },
                ..Default::default()
            };
            outputs.send_copy(out).unwrap();
        }
        let ls: Vec<LinkSample> = s
            .links()
            .into_iter()
            .map(|(from, to)| LinkSample {
                from,
                to,
                valid: 1,
                delta: 1.0,
                delta_mean: 1.0,
                ..Default::default()
            })
            .collect();
        send_slice(&links, k, t, &ls).unwrap();
        let cars: Vec<TruthState> = (0..n as u32)
            .map(|id| TruthState {
                vehicle: id,
                flags: if id == 0 {
                    0
                } else {
                    truth_flags::SIMULATED | truth_flags::MOTORS_ON
                },
                x: 0.5 * t - 0.5 * id as f64 + 0.01 * id as f64,
                ..Default::default()
            })
            .collect();
        send_slice(&truth, k, t, &cars).unwrap();
        let e = Event::new(
            k,
            t,
            Role::Plant,
            EventKind::Warning,
            Level::Debug,
            &format!("tick {k}"),
        );
        events.send_copy(e).unwrap();
    }
    if upto < s.ticks() {
        // Leaving early: give the recorder time to read what was sent first. iceoryx2 may drop
        // what a departed publisher left unread, and this test is about noticing the departure,
        // not about that race (without it, the test hung about once in 15 runs).
        std::thread::sleep(Duration::from_millis(300));
    }
    if upto == s.ticks() {
        // As the real plant does: its last word, then stay until the recorder has read it all.
        let end = Event::new(
            upto,
            upto as f64 * 0.01,
            Role::Plant,
            EventKind::End,
            Level::Info,
            "end",
        );
        events.send_copy(end).unwrap();
        bus.linger_for_recorder(&ports, Duration::from_secs(10));
    }
}

fn record(name: &str, upto: u64) -> (recorder::Summary, Log, Duration) {
    let s = scenario();
    let prefix = format!("rectest{}{name}", std::process::id());
    let out = out_dir().join(format!("{name}.mcap"));
    let started = Instant::now();
    let rec = {
        let (prefix, s, out) = (prefix.clone(), s.clone(), out.clone());
        std::thread::spawn(move || {
            recorder::run(
                &prefix,
                &s,
                &recorder::laws::Laws::default(),
                &out,
                recorder::logfile::PRIVATE,
            )
        })
    };
    fake_fleet(&prefix, &s, upto);
    let summary = rec.join().unwrap().unwrap();
    let took = started.elapsed();
    plant::bus::remove_leftovers(&prefix);
    readers::mcap_core(&out);
    (summary, Log::load(&out).unwrap(), took)
}

#[test]
fn records_a_whole_run_in_tick_order() {
    let (summary, log, _) = record("whole", 20);
    assert_eq!(summary.end, End::Complete);
    assert_eq!(
        (summary.ticks_written, summary.dropped),
        (20, 0),
        "{summary:?}"
    );
    assert_eq!(log.counts["/plant/vehicles/1/state"], 20);
    assert_eq!(log.counts["/agents/L/diagnostics"], 20);
    assert_eq!(log.counts["/channel/links/2_1"], 20);
    assert_eq!(log.counts["/scene"], 4, "20 Hz at 10 ms: every 5th tick");
    assert_eq!(log.counts["/events"], 22);
    // Events sorted: each tick's plant event, and the agent's detection at tick 5 after the
    // plant's (role plant < agent).
    let ticks: Vec<u64> = log.events.iter().map(|e| e.data.tick).collect();
    assert!(ticks.windows(2).all(|w| w[0] <= w[1]), "{ticks:?}");
    let at5: Vec<&str> = log
        .events
        .iter()
        .filter(|e| e.data.tick == 5)
        .map(|e| e.data.role.as_str())
        .collect();
    assert_eq!(at5, ["plant", "agent"]);
    assert!((log.rms_error("1", 0.0, 1.0).unwrap() - 0.01).abs() < 1e-12);
    assert_eq!(log.recording.as_ref().unwrap().end, End::Complete);
}

#[test]
fn a_plant_that_leaves_early_still_gives_a_finished_log() {
    let (summary, log, took) = record("early", 7);
    assert_eq!(summary.end, End::PlantGone);
    assert_eq!(summary.ticks_written, 7);
    assert_eq!(log.counts["/plant/vehicles/2/state"], 7);
    assert_eq!(log.recording.as_ref().unwrap().end, End::PlantGone);
    let last = &log.events.last().unwrap().data;
    assert_eq!(
        (last.role.as_str(), last.kind.as_str()),
        ("recorder", "warning")
    );
    assert!(
        last.message
            .starts_with("recording plant_gone: 7 of 20 ticks written"),
        "{}",
        last.message
    );
    assert!(took < Duration::from_secs(15), "took {took:?}");
}
