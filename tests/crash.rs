//! Process faults as first-class events: a process of a running fleet dies — scheduled by
//! `[[crashes]]` (it SIGKILLs itself on its tick) or killed from outside — and the fleet does
//! what README.md ("When a process dies") promises: a dead agent's neighbours re-assign (DFTFC),
//! a dead channel leaves every car on the leader's term, a dead plant or recorder ends the run
//! with a clear message; the log stays readable (recovered when its recorder died), names the
//! death on `/events`, and no process and nothing in /dev/shm is left behind.
//!
//! Ctrl-C at `--realtime` is `fleet_run::ctrl_c_finishes_the_log_and_removes_shared_memory`.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::util::{
    TempDir, alive, bin, children_of, crash_scenario, describe, fleet, messages, partial_with,
    python_validate, report, run_pids, shm_entries, wait_for_role,
};

/// A run of `scenario` writing `out` in `dir`, spawned.
fn spawn(dir: &Path, scenario: &Path, out: &str) -> Child {
    Command::new(bin())
        .args(["run", &scenario.to_string_lossy(), "--out", out])
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet")
}

/// Wait for a run, watching which processes it had; then check that none is left and that its
/// shared memory is gone.
fn finish(child: Child) -> Output {
    let pid = child.id();
    let mut seen = BTreeSet::new();
    seen.extend(run_pids(pid));
    let out = child.wait_with_output().expect("wait for fleet");
    let left: Vec<u32> = seen.iter().copied().filter(|&p| alive(p)).collect();
    assert!(left.is_empty(), "processes left: {left:?}");
    assert!(
        run_pids(pid).is_empty(),
        "processes left: {:?}",
        run_pids(pid)
    );
    let shm = shm_entries(&format!("fleet{pid}x"));
    assert!(shm.is_empty(), "shared memory left behind: {shm:?}");
    out
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Events of one kind, as (t, role, vehicle, message).
fn events(log: &recorder::Log, kind: &str) -> Vec<(f64, String, Option<String>, String)> {
    log.events
        .iter()
        .filter(|e| e.data.kind == kind)
        .map(|e| {
            (
                e.data.t,
                e.data.role.clone(),
                e.data.vehicle.clone(),
                e.data.message.clone(),
            )
        })
        .collect()
}

fn all_messages(log: &recorder::Log) -> Vec<String> {
    log.events.iter().map(|e| e.data.message.clone()).collect()
}

/// What a dead vehicle-3 agent must leave in a DFTFC fleet's log: one death naming it, every
/// remaining car re-assigning without it (the same answer), and the three re-formed by the end.
fn check_reassigned(log: &recorder::Log, end_s: f64) -> f64 {
    let died = events(log, "process_died");
    assert_eq!(died.len(), 1, "one death: {:?}", all_messages(log));
    assert_eq!(died[0].2.as_deref(), Some("3"), "{died:?}");
    let t_death = died[0].0;
    let after: Vec<_> = log
        .assignments
        .iter()
        .filter(|a| a.data.t >= t_death)
        .collect();
    let solvers: BTreeSet<&str> = after.iter().map(|a| a.data.solver.as_str()).collect();
    assert_eq!(
        solvers,
        ["1", "2", "4"].into_iter().collect(),
        "every remaining car re-assigns: {:?}",
        all_messages(log)
    );
    for a in &after {
        assert_eq!(a.data.vehicles, ["1", "2", "4"], "vehicle 3 left out");
        assert_eq!(
            a.data.assigned_slot, after[0].data.assigned_slot,
            "one answer"
        );
    }
    for v in ["1", "2", "4"] {
        let rms = log
            .rms_error(v, end_s - 2.0, end_s)
            .expect("errors at the end");
        assert!(rms < 0.05, "vehicle {v} off its new slot: RMS {rms} m");
    }
    // Car 3 coasted to a stop, motors off.
    let last = &log.states["3"].last().unwrap().data;
    assert!(last.v.abs() < 0.05 && !last.alive, "car 3: {last:?}");
    t_death
}

const AGENT_3_AT_2S: &str = "\n[[crashes]]\nprocess = \"agent\"\nvehicle = 3\nstart_s = 2.0\n";

#[test]
fn a_scheduled_agent_crash_is_logged_the_rest_reassign_and_the_log_repeats() {
    let dir = TempDir::new("crash-agent");
    let s = crash_scenario(&dir.0, "s.toml", 12.0, AGENT_3_AT_2S);
    let o = finish(spawn(&dir.0, &s, "a.mcap"));
    assert!(
        o.status.success(),
        "{}",
        describe(&["run (agent 3 crashes)"], &o)
    );
    assert!(
        stderr(&o).contains("agent 3 was killed by signal 9"),
        "{}",
        stderr(&o)
    );
    python_validate(&dir.path("a.mcap"));
    let log = crate::util::load_log(&dir.path("a.mcap"));
    let t = check_reassigned(&log, 12.0);
    assert!((t - 2.0).abs() < 1e-9, "dies on its tick, t = {t}");
    // The report counts the dead car out of the formation from its death on.
    let r = report(&dir.0, &dir.path("a.mcap"));
    let v3 = r["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["id"] == "3")
        .expect("vehicle 3 in the report");
    assert_eq!(v3["excluded"], true, "{v3}");
    let at = v3["excluded_at_s"].as_f64().unwrap();
    assert!((2.0..2.1).contains(&at), "excluded at {at} s");
    // Outputs a dead agent never sent are not losses: the recorder stops waiting for them.
    assert_eq!(r["dropped_messages"], 0, "{}", r["dropped_messages"]);
    assert!(
        all_messages(&log)
            .iter()
            .any(|m| m.contains("vehicle 3's agent died")),
        "the neighbours say they learnt it"
    );
    // Keyed on ticks: the same scenario and seed give the same log, death included.
    let o = finish(spawn(&dir.0, &s, "b.mcap"));
    assert!(o.status.success(), "{}", describe(&["run again"], &o));
    let (a, b) = (messages(&dir.path("a.mcap")), messages(&dir.path("b.mcap")));
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(
            x == y,
            "message {i} differs: {} @{} vs {} @{}",
            x.0,
            x.1,
            y.0,
            y.1
        );
    }
}

#[test]
fn an_external_sigkill_of_an_agent_is_the_same_case() {
    let dir = TempDir::new("crash-kill3");
    // Longer than the scheduled case: the kill lands anywhere in the first seconds, and how
    // long re-forming takes depends on where on the circle the cars are then.
    let s = crash_scenario(&dir.0, "s.toml", 16.0, "");
    let child = spawn(&dir.0, &s, "k.mcap");
    let victim = wait_for_role(child.id(), &["--vehicle", "3"]);
    // Kill it once the fleet runs, whatever the machine's load (a fixed sleep is not): a log
    // past 1 MB is half a simulated second of ticks (about 1.7 MB/s). Before tick 0 the plant
    // would still be waiting for the dead agent to connect.
    partial_with(&dir.0, 1_000_000);
    assert!(
        Command::new("kill")
            .args(["-KILL", &victim.to_string()])
            .status()
            .unwrap()
            .success()
    );
    let o = finish(child);
    assert!(
        o.status.success(),
        "{}",
        describe(&["run (agent 3 killed)"], &o)
    );
    assert!(stderr(&o).contains("agent 3 was killed by signal 9"));
    python_validate(&dir.path("k.mcap"));
    let log = crate::util::load_log(&dir.path("k.mcap"));
    let died = events(&log, "process_died");
    assert!(
        died.first().is_some_and(|d| d.0 < 6.0),
        "killed too late to see the re-formation: {died:?}"
    );
    check_reassigned(&log, 16.0);
}

/// An agent killed as soon as it is spawned, most likely before it made its iceoryx2 node: the
/// plant, waiting for it to connect, cannot see it die, and before the launcher told it the run
/// would wait for the plant's 60 s connect timeout. Now the launcher ends the run at once.
#[test]
fn an_agent_dead_before_tick_0_fails_the_run_at_once_naming_it() {
    let dir = TempDir::new("crash-early");
    let s = crash_scenario(&dir.0, "s.toml", 4.0, "");
    let child = spawn(&dir.0, &s, "e.mcap");
    let victim = wait_for_role(child.id(), &["--vehicle", "2"]);
    assert!(
        Command::new("kill")
            .args(["-KILL", &victim.to_string()])
            .status()
            .unwrap()
            .success()
    );
    let o = finish(child);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", describe(&["run"], &o));
    // Whichever saw it first: the launcher (no node yet) or the plant (a dead node).
    assert!(
        err.contains("agent 2 was killed by signal 9 before the run started")
            || err.contains("died (its process is gone) before the run started"),
        "{err}"
    );
    assert!(!err.contains("timed out"), "{err}");
}

#[test]
fn a_dead_channel_leaves_every_car_on_the_leader_and_the_run_finishes() {
    let dir = TempDir::new("crash-channel");
    let s = crash_scenario(
        &dir.0,
        "s.toml",
        6.0,
        "\n[[crashes]]\nprocess = \"channel\"\nstart_s = 2.0\n",
    );
    let o = finish(spawn(&dir.0, &s, "c.mcap"));
    assert!(
        o.status.success(),
        "{}",
        describe(&["run (channel crashes)"], &o)
    );
    assert!(
        stderr(&o).contains("channel was killed by signal 9"),
        "{}",
        stderr(&o)
    );
    let counts = python_validate(&dir.path("c.mcap"));
    assert_eq!(
        counts["topics"]["/plant/vehicles/1/state"].as_u64(),
        Some(6000)
    );
    let log = crate::util::load_log(&dir.path("c.mcap"));
    let died = events(&log, "process_died");
    assert_eq!(died.len(), 1, "{:?}", all_messages(&log));
    assert!(
        died[0].3.contains("channel") && died[0].1 == "plant",
        "{died:?}"
    );
    assert!((died[0].0 - 2.0).abs() < 1e-9, "{died:?}");
    // No link after the death, and every car tracks its slot on the leader's term alone.
    let link = &log.links["1_2"];
    assert!(
        link.last().unwrap().data.t < 2.0,
        "links after the channel died"
    );
    for v in ["1", "2", "3", "4"] {
        let rms = log.rms_error(v, 3.0, 6.0).expect("errors");
        assert!(rms < 0.05, "vehicle {v} without the channel: RMS {rms} m");
    }
    assert!(
        all_messages(&log)
            .iter()
            .filter(|m| m.contains("tracking my slot on the leader's path alone"))
            .count()
            >= 4,
        "{:?}",
        all_messages(&log)
    );
    // Keyed on ticks here too: the death, the fallback and the log repeat message for message.
    let o = finish(spawn(&dir.0, &s, "d.mcap"));
    assert!(o.status.success(), "{}", describe(&["run again"], &o));
    assert!(
        messages(&dir.path("c.mcap")) == messages(&dir.path("d.mcap")),
        "logs differ"
    );
}

#[test]
fn a_dead_recorder_fails_the_run_clearly_and_its_log_is_recovered() {
    let dir = TempDir::new("crash-recorder");
    let s = crash_scenario(
        &dir.0,
        "s.toml",
        6.0,
        "\n[[crashes]]\nprocess = \"recorder\"\nstart_s = 3.0\n",
    );
    let o = finish(spawn(&dir.0, &s, "r.mcap"));
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        describe(&["run (recorder crashes)"], &o)
    );
    let err = stderr(&o);
    assert!(
        err.contains("run failed: the recorder was killed by signal 9")
            && err.contains("recovered"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let counts = python_validate(&dir.path("r.mcap"));
    let states = counts["topics"]["/plant/vehicles/1/state"]
        .as_u64()
        .unwrap();
    assert!(states > 0 && states <= 3000, "{states} states kept");
    let log = crate::util::load_log(&dir.path("r.mcap"));
    let died = events(&log, "process_died");
    assert_eq!(died.len(), 1, "{:?}", all_messages(&log));
    assert!(
        died[0]
            .3
            .contains("recovered after the recorder was killed by signal 9"),
        "{died:?}"
    );

    // `fleet recover` does the same for a file cut anywhere.
    let bytes = std::fs::read(dir.path("r.mcap")).unwrap();
    std::fs::write(dir.path("cut.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    dir.unreadable("cut.mcap");
    let args = ["recover", "cut.mcap", "--out", "fixed.mcap"];
    let o = fleet(&dir.0, &args);
    assert!(o.status.success(), "{}", describe(&args, &o));
    let fixed = python_validate(&dir.path("fixed.mcap"));
    let kept = fixed["topics"]["/plant/vehicles/1/state"].as_u64().unwrap();
    assert!(kept > 0 && kept < states, "{kept} of {states} states kept");
}

#[test]
fn a_dead_plant_fails_the_run_clearly_and_the_recorder_finishes_the_log() {
    let dir = TempDir::new("crash-plant");
    let s = crash_scenario(
        &dir.0,
        "s.toml",
        6.0,
        "\n[[crashes]]\nprocess = \"plant\"\nstart_s = 3.0\n",
    );
    let t0 = Instant::now();
    let o = finish(spawn(&dir.0, &s, "p.mcap"));
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        describe(&["run (plant crashes)"], &o)
    );
    let err = stderr(&o);
    assert!(
        err.contains("run failed: the plant was killed by signal 9"),
        "{err}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(30),
        "took {:?}",
        t0.elapsed()
    );
    let counts = python_validate(&dir.path("p.mcap"));
    assert_eq!(
        counts["topics"]["/plant/vehicles/1/state"].as_u64(),
        Some(3000)
    );
    let log = crate::util::load_log(&dir.path("p.mcap"));
    let died = events(&log, "process_died");
    assert_eq!(died.len(), 1, "{:?}", all_messages(&log));
    assert!(
        died[0].1 == "recorder" && died[0].3.starts_with("the plant "),
        "{died:?}"
    );
}

/// `kill -9` of the launcher itself: its processes get SIGTERM (`PR_SET_PDEATHSIG`) and end,
/// the recorder finishing the log, and the last one out removes what the launcher would have:
/// within 5 s no process of the run is alive and nothing of its prefix is left in /dev/shm,
/// iceoryx2's root or the temp dir (the run directory). Before, the children ran the run to its
/// end without their launcher and left a `global_mgmt` segment and the run directory behind.
#[test]
fn a_killed_launcher_leaves_no_process_and_nothing_on_disk() {
    let dir = TempDir::new("orphans");
    let mut launcher = Command::new(bin())
        .args([
            "run",
            "ch3-reassignment",
            "--duration",
            "25",
            "--out",
            "o.mcap",
        ])
        .current_dir(&dir.0)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn fleet");
    let pid = launcher.id();
    let children: BTreeSet<u32> = ["recorder", "channel", "plant"]
        .iter()
        .map(|r| wait_for_role(pid, &[r]))
        .collect();
    // Ticking: the log, a partial file while the run lasts, holds its first chunk.
    partial_with(&dir.0, 1_000_000);
    // The process the user started waits for its copy in a session of its own, which launches
    // the run (src/session.rs): that copy must go too.
    let copies = children_of(pid);
    launcher.kill().unwrap();
    launcher.wait().unwrap();
    let killed = Instant::now();
    let prefix = format!("fleet{pid}x");
    let in_tmp = || -> Vec<String> {
        std::fs::read_dir(std::env::temp_dir())
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with(&prefix))
            .collect()
    };
    loop {
        let mut procs = run_pids(pid);
        procs.extend(copies.iter().copied().filter(|&p| alive(p)));
        let shm = shm_entries(&prefix);
        let tmp = in_tmp();
        if procs.is_empty() && shm.is_empty() && tmp.is_empty() {
            break;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "5 s after the launcher's death: processes {procs:?}, iceoryx2 files {shm:?}, in the \
             temp dir {tmp:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(children.iter().all(|&p| !alive(p)), "{children:?}");
    // The recorder finished the log: indexed, with its summary, short of the run's end.
    let counts = python_validate(&dir.path("o.mcap"));
    assert_eq!(counts["_summary"], true, "{counts}");
    let log = crate::util::load_log(&dir.path("o.mcap"));
    let written = log
        .recording
        .as_ref()
        .expect("recording metadata")
        .ticks_written;
    assert!(written > 0 && written < 25_000, "{written} ticks written");
}
