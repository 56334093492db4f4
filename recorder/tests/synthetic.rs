//! A synthetic run — five ticks of made-up data for a virtual leader and two followers — written
//! with the writer, read back with the report, numbers checked by hand; and determinism: the
//! same data, written twice or collected in another arrival order, gives the same bytes.

mod readers;

use std::io::Cursor;
use std::path::{Path, PathBuf};

use plant::bus::{
    AgentOutput, Assignment, Broadcast, Event, EventKind, Level, LinkSample, Role, TruthState,
    truth_flags,
};
use plant::scenario::Scenario;
use recorder::laws::{InternalsPlot, Law, Laws};
use recorder::process::Collector;
use recorder::report::{Digest, Log, Report, VehicleRole};
use recorder::writer::{End, LogWriter, Losses, TickData};

const SCENARIO: &str = r#"
name = "synthetic"
duration_s = 0.05
seed = 7

[timing]
plant_step_s = 0.01
control_period_s = 0.01

[leader.path]
kind = "circle"
speed = 0.5
omega = 0.25

[[followers]]
id = 1
offset = [-0.5, 0.5]

[[followers]]
id = 2
offset = [-0.5, -0.5]

[[faults]]
vehicle = 2
channel = "drive"
kind = "additive"
start_s = 0.02

[record]
every_ticks = 1
scene_hz = 50.0
trail_s = 1.0

[expect]
settle_s = 0.02
"#;

/// Follower 1's position error along x at each tick, m.
const E1: [f64; 5] = [0.3, 0.2, 0.1, 0.05, 0.0];
/// Follower 2's position error along y at each tick, m.
const E2: [f64; 5] = [0.0, 0.0, 0.04, 0.03, 0.01];

fn scenario() -> Scenario {
    let s = Scenario::parse(SCENARIO, Path::new("synthetic.toml")).unwrap();
    s.validate(Path::new("synthetic.toml")).unwrap();
    s
}

struct Tick {
    tick: u64,
    t: f64,
    truth: Vec<TruthState>,
    agents: Vec<AgentOutput>,
    links: Vec<LinkSample>,
}

fn car(id: u32, x: f64, y: f64) -> TruthState {
    TruthState {
        vehicle: id,
        flags: truth_flags::SIMULATED | truth_flags::MOTORS_ON,
        x,
        y,
        phi: 0.1,
        v: 0.5,
        tau_cmd: [0.1, 0.0],
        tau_applied: [0.1, 0.0],
        ..Default::default()
    }
}

fn agent(id: u32, tick: u64, t: f64, reference: [f64; 3], health: f64) -> AgentOutput {
    let mut diag = [0.0; plant::bus::MAX_DIAG];
    diag[..3].copy_from_slice(&[id as f64, tick as f64, -1.5]);
    AgentOutput {
        tick,
        t,
        vehicle: id,
        motors_on: 1,
        tau: [0.1, 0.0],
        state: Broadcast {
            x: reference[0],
            y: reference[1],
            health,
            slot: id as i32 - 1,
            team: 2,
            ..Default::default()
        },
        reference,
        n_diag: 3,
        diag,
    }
}

fn ticks(s: &Scenario) -> Vec<Tick> {
    (0..s.ticks())
        .map(|k| {
            let t = k as f64 * 0.01;
            let x = 0.1 * k as f64;
            let (y1, y2) = (1.0, -1.0 + 0.1 * k as f64);
            let c1 = car(1, x, y1);
            let c2 = car(2, x, y2);
            let truth = vec![
                TruthState {
                    vehicle: 0,
                    ..Default::default()
                },
                c1,
                c2,
            ];
            let health2 = if k >= 3 { 0.5 } else { 1.0 };
            let agents = vec![
                agent(0, k, t, [x + 0.5, 0.0, 0.0], 1.0),
                agent(1, k, t, [x - E1[k as usize], y1, 0.0], 1.0),
                agent(2, k, t, [x, y2 - E2[k as usize], 0.0], health2),
            ];
            let links = s
                .links()
                .into_iter()
                .map(|(from, to)| {
                    let sent = agents[from as usize].state;
                    let faded = from != 0;
                    let delta = if faded { 0.9 } else { 1.0 };
                    let received = Broadcast {
                        x: sent.x * delta,
                        y: sent.y * delta,
                        ..sent
                    };
                    LinkSample {
                        from,
                        to,
                        faded: faded as u32,
                        valid: 1,
                        delta,
                        delta_mean: delta,
                        sent,
                        received,
                    }
                })
                .collect();
            Tick {
                tick: k,
                t,
                truth,
                agents,
                links,
            }
        })
        .collect()
}

fn events() -> Vec<Event> {
    let mut start = Event::new(
        0,
        0.0,
        Role::Launcher,
        EventKind::Start,
        Level::Info,
        "run started",
    );
    start.seq = 0;
    let onset = Event::new(
        2,
        0.02,
        Role::Plant,
        EventKind::FaultOnset,
        Level::Info,
        "additive fault on vehicle 2 drive: 0.5000",
    )
    .vehicle(2)
    .channel(0)
    .value(0.5);
    let mut detected = Event::new(
        3,
        0.03,
        Role::Agent,
        EventKind::Detected,
        Level::Warning,
        "residual over threshold",
    )
    .vehicle(2)
    .channel(0)
    .value(0.42);
    detected.source = 2;
    let mut excluded = Event::new(
        4,
        0.04,
        Role::Agent,
        EventKind::Excluded,
        Level::Error,
        "vehicle 2 leaves the formation",
    )
    .vehicle(2);
    excluded.source = 1;
    vec![start, onset, detected, excluded]
}

/// A re-assignment of tick 4 as each healthy car (1 and 2) solved it, solver 2's first.
fn assignments() -> Vec<Assignment> {
    [2, 1]
        .map(|solver| {
            let mut a = Assignment {
                tick: 4,
                t: 0.04,
                solver,
                n: 2,
                cost: 0.25,
                ..Default::default()
            };
            a.vehicles[..2].copy_from_slice(&[1, 2]);
            a.positions[..2].copy_from_slice(&[[0.0, 1.0], [0.0, -1.0]]);
            a.offsets[..2].copy_from_slice(&[[0.0, 0.5], [0.0, -0.5]]);
            a.slots[..2].copy_from_slice(&[[0.0, 0.5], [0.0, -0.5]]);
            a.assigned_slot[..2].copy_from_slice(&[0, 1]);
            a
        })
        .to_vec()
}

/// The laws of the synthetic run, as `fleet recorder` would describe them (names made up: the
/// recorder takes whatever it is given).
fn laws(s: &Scenario) -> Laws {
    let names = |n: &[&str]| n.iter().map(|x| (*x).to_string()).collect();
    let law = |diagnostics| Law {
        diagnostics,
        plots: vec![InternalsPlot {
            title: "consensus".into(),
            series: vec![("diag.err_along".into(), "along".into())],
        }],
    };
    Laws {
        agents: s
            .vehicle_ids()
            .into_iter()
            .map(|id| (id, if id == 0 { "leader" } else { "formation" }.to_string()))
            .collect(),
        laws: [
            ("leader".to_string(), law(names(&["x_ref", "y_ref"]))),
            (
                "formation".to_string(),
                law(names(&["err_along", "err_cross", "err_heading"])),
            ),
        ]
        .into(),
    }
}

/// Write the synthetic run straight through the writer.
fn write_direct(s: &Scenario) -> Vec<u8> {
    write_ticks_in(s, false)
}

/// Write the synthetic run straight through the writer, its ticks last to first if `reverse`
/// (no recorder writes that: it stands for a file in another order).
fn write_ticks_in(s: &Scenario, reverse: bool) -> Vec<u8> {
    let mut w = LogWriter::new(Cursor::new(Vec::new()), s, &laws(s), Path::new("memory")).unwrap();
    let evs = events();
    let mut all = ticks(s);
    if reverse {
        all.reverse();
    }
    for d in all {
        w.write_tick(&TickData {
            tick: d.tick,
            t: d.t,
            truth: &d.truth,
            agents: &d.agents,
            links: &d.links,
        })
        .unwrap();
        for e in evs.iter().filter(|e| e.tick == d.tick) {
            w.write_event(e).unwrap();
        }
        let mut asg: Vec<Assignment> = assignments()
            .into_iter()
            .filter(|a| a.tick == d.tick)
            .collect();
        asg.sort_by_key(|a| a.solver);
        for a in &asg {
            w.write_assignment(a).unwrap();
        }
    }
    let (summary, cur) = w.finish(Losses::default(), End::Complete).unwrap();
    assert_eq!(summary.ticks_written, 5);
    assert_eq!(summary.dropped, 0);
    cur.into_inner()
}

/// Feed the synthetic run through the recorder's collector, samples arriving in `order`.
fn write_collected(s: &Scenario, reverse_arrival: bool) -> Vec<u8> {
    let mut w = LogWriter::new(Cursor::new(Vec::new()), s, &laws(s), Path::new("memory")).unwrap();
    let mut c = Collector::for_scenario(s);
    let mut data = ticks(s);
    let mut evs = events();
    if reverse_arrival {
        for d in &mut data {
            d.agents.reverse();
        }
        evs.reverse();
        // Events may arrive before the truth of their tick; links before the agents.
        for e in &evs {
            c.add_event(e);
        }
        for a in assignments().iter().rev() {
            c.add_assignment(a);
        }
        for d in &data {
            c.add_links(d.tick, d.t, &d.links);
            for a in &d.agents {
                c.add_agent(a);
            }
            c.add_truth(d.tick, d.t, &d.truth);
            c.write_ready(&mut w, usize::MAX, false).unwrap();
        }
    } else {
        for d in &data {
            c.add_truth(d.tick, d.t, &d.truth);
            for a in &d.agents {
                c.add_agent(a);
            }
            c.add_links(d.tick, d.t, &d.links);
            for e in evs.iter().filter(|e| e.tick == d.tick) {
                c.add_event(e);
            }
            for a in assignments().iter().filter(|a| a.tick == d.tick) {
                c.add_assignment(a);
            }
            c.write_ready(&mut w, usize::MAX, false).unwrap();
        }
    }
    assert!(c.done());
    c.flush_all(&mut w).unwrap();
    let (summary, cur) = w.finish(c.losses(), End::Complete).unwrap();
    assert_eq!(summary.dropped, 0, "{:?}", summary.losses);
    cur.into_inner()
}

fn messages(bytes: &[u8]) -> Vec<(String, u32, u64, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.into_owned(),
            )
        })
        .collect()
}

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("recorder-synthetic");
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn same_data_same_bytes() {
    let s = scenario();
    let a = write_direct(&s);
    let b = write_direct(&s);
    assert_eq!(messages(&a), messages(&b));
    assert!(a == b, "two writes of the same data differ");
    let c = write_collected(&s, false);
    let d = write_collected(&s, true);
    assert_eq!(messages(&c), messages(&d), "arrival order reached the file");
    assert!(c == d);
    // The collector flushes the last tick's events at the end; otherwise the same messages.
    let mut ma = messages(&a);
    let mut mc = messages(&c);
    ma.sort();
    mc.sort();
    assert_eq!(ma, mc);
}

#[test]
fn the_report_s_digest_of_a_file_is_the_digest_of_the_loaded_log() {
    let s = scenario();
    for (name, reverse) in [("in-order.mcap", false), ("reversed.mcap", true)] {
        let path = out_dir().join(name);
        std::fs::write(&path, write_ticks_in(&s, reverse)).unwrap();
        let log = Log::load(&path).unwrap();
        let digest = Digest::load(&path).unwrap();
        assert_eq!(digest, Digest::of(&log), "{name}");
        assert_eq!(
            Report::from_digest(&digest),
            Report::from_log(&log),
            "{name}"
        );
        assert!(digest.errors.values().all(|e| !e.is_empty()), "{name}");
        assert!(digest.min_separation.is_some(), "{name}");
    }
}

#[test]
fn report_from_synthetic_log() {
    let s = scenario();
    let path = out_dir().join("synthetic.mcap");
    std::fs::write(&path, write_collected(&s, false)).unwrap();
    let log = Log::load(&path).unwrap();
    assert_eq!(log.scenario, s);
    assert_eq!(log.run.seed, 7);
    assert_eq!(log.run.ticks, 5);
    assert_eq!(log.recording.as_ref().unwrap().end, End::Complete);

    // 5 ticks × (2 states, 3 references, 3 diagnostics, 2 errors, 4 links); scene every 2
    // ticks (50 Hz at 10 ms): ticks 0, 2, 4; 4 events on each event topic.
    let want: Vec<(&str, u64)> = vec![
        ("/plant/vehicles/1/state", 5),
        ("/plant/vehicles/2/state", 5),
        ("/agents/L/reference", 5),
        ("/agents/1/reference", 5),
        ("/agents/2/reference", 5),
        ("/agents/L/diagnostics", 5),
        ("/agents/1/diagnostics", 5),
        ("/agents/2/diagnostics", 5),
        ("/agents/1/error", 5),
        ("/agents/2/error", 5),
        ("/channel/links/L_1", 5),
        ("/channel/links/L_2", 5),
        ("/channel/links/2_1", 5),
        ("/channel/links/1_2", 5),
        ("/events", 4),
        ("/events/structured", 4),
        ("/formation/assignment", 2),
        ("/plot", 3),
        ("/scene", 3),
        // A fault onset and an exclusion, each marked where its car was.
        ("/scene/marks", 2),
        ("/scene/path", 1),
        ("/tf", 3),
    ];
    let want: std::collections::BTreeMap<String, u64> =
        want.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    assert_eq!(log.counts, want);

    // Both solvers' copies of the re-assignment, in solver order whatever the arrival order.
    let solvers: Vec<&str> = log
        .assignments
        .iter()
        .map(|a| a.data.solver.as_str())
        .collect();
    assert_eq!(solvers, ["1", "2"]);
    let a = &log.assignments[0];
    assert_eq!(a.log_time_ns, 40_000_000);
    assert_eq!(
        (a.data.vehicles.clone(), a.data.assigned_slot.clone()),
        (vec!["1".to_string(), "2".into()], vec![0, 1])
    );
    assert_eq!((a.data.slots[1].x, a.data.slots[1].y), (0.0, -0.5));

    // RMS over [settle = 0.02 s, end]: ticks 2, 3, 4.
    let rms1 = ((0.1f64.powi(2) + 0.05f64.powi(2) + 0.0) / 3.0).sqrt();
    let rms2 = ((0.04f64.powi(2) + 0.03f64.powi(2) + 0.01f64.powi(2)) / 3.0).sqrt();
    let close = |a: Option<f64>, b: f64| assert!((a.unwrap() - b).abs() < 1e-12, "{a:?} vs {b}");
    close(log.rms_error("1", 0.02, f64::INFINITY), rms1);
    close(log.rms_error("2", 0.02, f64::INFINITY), rms2);
    // Arbitrary windows.
    close(
        log.rms_error("1", 0.0, 0.015),
        ((0.09f64 + 0.04) / 2.0).sqrt(),
    );
    close(log.rms_error("1", 0.035, 0.045), 0.0);
    assert_eq!(log.rms_error("1", 1.0, 2.0), None);
    close(log.max_error("1", 0.0, 1.0), 0.3);
    // Cars at y = 1 and y = −1 + 0.1 k, same x.
    close(log.min_separation(f64::NEG_INFINITY, f64::INFINITY), 1.6);
    close(log.min_separation(0.0, 0.005), 2.0);

    let r = Report::from_log(&log);
    assert_eq!(r.scenario, "synthetic");
    assert_eq!(r.ticks, 5);
    assert_eq!(r.dropped_messages, 0);
    assert_eq!(r.vehicles.len(), 2, "a virtual leader is no car");
    let (v1, v2) = (&r.vehicles[0], &r.vehicles[1]);
    assert_eq!(
        (v1.id.as_str(), v1.role, v1.excluded),
        ("1", VehicleRole::Follower, false)
    );
    close(v1.rms_error_m, rms1);
    close(v1.max_error_m, 0.1);
    close(v1.max_error_whole_run_m, 0.3);
    close(v1.final_error_m, 0.0);
    assert!(v2.excluded);
    close(v2.excluded_at_s, 0.04);
    close(v2.rms_error_m, rms2);
    close(v2.final_error_m, 0.01);
    assert_eq!(r.faults.len(), 1);
    let f = &r.faults[0];
    assert_eq!(
        (f.vehicle.as_str(), f.channel.as_str(), f.kind.as_str()),
        ("2", "drive", "additive")
    );
    close(Some(f.onset_s), 0.02);
    close(f.detected_at_s, 0.03);
    assert_eq!(f.recovered_at_s, None, "the run ends before 1 s under 2 cm");
    close(f.peak_error_m, 0.04);

    // The report serializes to exactly the agreed fields.
    let v = serde_json::to_value(&r).unwrap();
    assert_eq!(v["settle_s"], 0.02, "the window of rms and max is named");
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys.len(), 11);
    for k in [
        "scenario",
        "seed",
        "duration_s",
        "settle_s",
        "ticks",
        "ticks_expected",
        "vehicles",
        "min_separation_m",
        "faults",
        "messages",
        "dropped_messages",
    ] {
        assert!(v.get(k).is_some(), "report lacks {k}");
    }
    let table = recorder::table(&r);
    assert!(
        table.contains("synthetic")
            && table.contains("follower")
            && table.contains("over t ∈ [0.02 s, end]"),
        "{table}"
    );
    eprintln!("{table}");

    // Diagnostics keep the agent's entries under the law's names (n_diag = 3 of them).
    let laws = laws(&log.scenario);
    let keys = recorder::topics::diag_keys(laws.diagnostic_names("formation"));
    assert_eq!(keys[0], "err_along");
    assert_eq!(
        recorder::report::laws_of(&path).unwrap(),
        Some(laws.clone()),
        "kept in the log"
    );
    let d = &log.diagnostics["2"][3].data;
    assert_eq!((d.health, d.slot), (0.5, 1));
    let values: Vec<(&str, f64)> = d.values.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    let mut want = vec![
        (keys[0].as_str(), 2.0),
        (keys[1].as_str(), 3.0),
        (keys[2].as_str(), -1.5),
    ];
    want.sort_by(|a, b| a.0.cmp(b.0));
    assert_eq!(values, want, "read back sorted by key");
    let leader_keys = recorder::topics::diag_keys(laws.diagnostic_names("leader"));
    assert_eq!(log.diagnostics["L"][0].data.get(&leader_keys[0]), Some(0.0));
    // Links: the faded one shows δ.
    let l = &log.links["2_1"][0].data;
    assert!(l.faded && (l.delta - 0.9).abs() < 1e-15);
    // Events: structured fields.
    let e = &log.events[2].data;
    assert_eq!(
        (
            e.kind.as_str(),
            e.role.as_str(),
            e.source.as_deref(),
            e.vehicle.as_deref(),
            e.channel.as_deref()
        ),
        ("detected", "agent", Some("2"), Some("2"), Some("drive"))
    );
}

#[test]
fn scene_and_frames() {
    let s = scenario();
    let bytes = write_direct(&s);
    let mut scenes = Vec::new();
    let mut tfs = Vec::new();
    let mut logs = Vec::new();
    let mut paths = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding != "json" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/scene/path" => paths.push(v),
            "/scene" => {
                assert_eq!(
                    m.channel.schema.as_ref().unwrap().name,
                    "foxglove.SceneUpdate"
                );
                scenes.push(v)
            }
            "/tf" => tfs.push(v),
            "/events" => logs.push(v),
            _ => {}
        }
    }
    let last = scenes.last().unwrap();
    let ids: Vec<&str> = last["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        ["vehicle_L", "vehicle_1", "trail_1", "vehicle_2", "trail_2",]
    );
    let ent = |id: &str| {
        last["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == id)
            .unwrap()
            .clone()
    };
    // A trail keeps a point every 0.1 s and ends at the car: 40 ms in, its first point and now.
    assert_eq!(
        ent("trail_1")["lines"][0]["points"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // Follower 2 is partially faulty from tick 3: orange.
    assert_eq!(ent("vehicle_2")["cubes"][0]["color"]["r"], 1.0);
    assert_eq!(ent("vehicle_1")["texts"][0]["text"], "1");
    // The reference path has its own topic, written at t = 0 (and every simulated second).
    assert_eq!(paths.len(), 1);
    assert_eq!(paths[0]["entities"][0]["id"], "reference_path");
    assert!(
        paths[0]["entities"][0]["lines"][0]["points"]
            .as_array()
            .unwrap()
            .len()
            > 2
    );
    assert_eq!(
        last["entities"][0]["timestamp"],
        serde_json::json!({"sec": 0, "nsec": 40_000_000})
    );
    let frames: Vec<(&str, &str)> = tfs[0]["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["parent_frame_id"].as_str().unwrap(),
                t["child_frame_id"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        frames,
        [
            ("world", "vehicle_L"),
            ("world", "vehicle_1"),
            ("world", "vehicle_2")
        ]
    );
    assert_eq!(logs[2]["name"], "agent 2");
    assert_eq!(logs[1]["name"], "plant");
    assert_eq!(logs[2]["level"], 3);
    assert_eq!(
        logs[2]["timestamp"],
        serde_json::json!({"sec": 0, "nsec": 30_000_000})
    );
}

/// The official Python reader and `@mcap/core`'s indexed reader, the one Foxglove is built on,
/// accept the file and count what the summary counts.
#[test]
fn official_readers_accept_the_log() {
    let s = scenario();
    let path = out_dir().join("python.mcap");
    std::fs::write(&path, write_collected(&s, false)).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validate_mcap.py");
    let python = readers::test_tool("FLEET_TEST_PYTHON", "target/test-env/venv/bin/python");
    let stdout = readers::stdout_of(std::process::Command::new(python).arg(&script).arg(&path));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["_summary"], true);
    let counts: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(v["topics"].clone()).unwrap();
    assert_eq!(counts, Log::load(&path).unwrap().counts);

    let stdout = readers::mcap_core(&path);
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let ts: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(v["topics"].clone()).unwrap();
    let nonzero: std::collections::BTreeMap<String, u64> =
        counts.into_iter().filter(|(_, n)| *n > 0).collect();
    assert_eq!(
        ts.into_iter()
            .filter(|(_, n)| *n > 0)
            .collect::<std::collections::BTreeMap<_, _>>(),
        nonzero
    );
}
