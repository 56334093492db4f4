//! A paused process is not a dead one: agents, the leader, the channel and the plant stopped
//! with a real SIGSTOP and continued with SIGCONT. Below the deadline the pause changes nothing
//! at all (lock-step waits, the log is the golden one); beyond it each missed tick is a
//! `deadline_missed` event (the car drives motors-off for exactly those ticks), the process is
//! taken back when it answers again, nobody is declared dead, and the followers end within their
//! scenario's bound.
//!
//! Before: iceoryx2's handler caught SIGCONT, and every resume failed a blocking call with EINTR
//! (a listener's wait read as SIGTERM, a send's back-pressure wait as `InternalError`): the
//! resumed process exited, and was then found dead.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::util::{TempDir, bin, describe, report, wait_for_role};

/// `fleet run SCENARIO --out OUT [extra…]` in `dir`, spawned.
fn spawn(dir: &Path, scenario: &str, out: &str, extra: &[&str]) -> Child {
    Command::new(bin())
        .args(["run", scenario, "--out", out])
        .args(extra)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet")
}

/// Wait until the run's log holds a couple of chunks (a few thousand ticks): it is ticking,
/// whatever the machine's load.
fn wait_ticking(log: &Path) {
    let t0 = Instant::now();
    while std::fs::metadata(log).map_or(0, |m| m.len()) < 2_000_000 {
        assert!(t0.elapsed() < Duration::from_secs(60), "the log never grew");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn signal(sig: &str, pids: &[u32]) {
    let mut cmd = Command::new("kill");
    cmd.arg(format!("-{sig}"));
    cmd.args(pids.iter().map(u32::to_string));
    assert!(cmd.status().unwrap().success(), "kill -{sig} {pids:?}");
}

/// Stop `pids`, wait `d`, continue them.
fn pause(pids: &[u32], d: Duration) {
    signal("STOP", pids);
    std::thread::sleep(d);
    signal("CONT", pids);
}

/// The pids of the channel, the plant and the agents of vehicles `vehicles` of run `launcher`.
fn roles(launcher: u32, vehicles: &[&str]) -> (u32, u32, Vec<u32>) {
    let channel = wait_for_role(launcher, &["channel"]);
    let plant = wait_for_role(launcher, &["plant"]);
    let agents = vehicles
        .iter()
        .map(|v| wait_for_role(launcher, &["--vehicle", v]))
        .collect();
    (channel, plant, agents)
}

fn succeeded(o: &Output, what: &str) {
    assert!(o.status.success(), "{}", describe(&["run", what], o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !err.contains("warning: agent") && !err.contains("warning: channel"),
        "a process ended during the run: {}",
        describe(&["run", what], o)
    );
}

/// (kind, role, vehicle, message) of every event.
fn events(log: &recorder::Log) -> Vec<(String, String, Option<String>, String)> {
    log.events
        .iter()
        .map(|e| {
            (
                e.data.kind.clone(),
                e.data.role.clone(),
                e.data.vehicle.clone(),
                e.data.message.clone(),
            )
        })
        .collect()
}

/// Whether the plant logged a missed deadline of `who` (a vehicle, or None for the channel),
/// and that it answered again afterwards.
fn missed_and_back(log: &recorder::Log, who: Option<&str>) -> bool {
    let ev = events(log);
    let from_plant = |kind: &str, text: &str| {
        ev.iter().position(|(k, r, v, m)| {
            k == kind && r == "plant" && v.as_deref() == who && m.contains(text)
        })
    };
    let missed = from_plant("deadline_missed", "missed the deadline");
    let back = from_plant("warning", "answers again");
    matches!((missed, back), (Some(m), Some(b)) if m < b)
}

/// No process was declared dead, no car excluded, each follower ends within the scenario's
/// bound (`expect.max_rms_error_m`).
fn nobody_dead_and_every_follower_back(dir: &Path, log_path: &Path) -> recorder::Log {
    let log = recorder::Log::load(log_path).unwrap();
    let died: Vec<_> = events(&log)
        .into_iter()
        .filter(|e| e.0 == "process_died" || e.3.contains("died"))
        .collect();
    assert!(
        died.is_empty(),
        "a paused process was taken for dead: {died:?}"
    );
    let bound = log.scenario.expect.max_rms_error_m.expect("a bound");
    let r = report(dir, log_path);
    for v in r["vehicles"].as_array().unwrap() {
        if v["role"] != "follower" {
            continue;
        }
        assert_eq!(v["excluded"], false, "{v}");
        let e = v["final_error_m"].as_f64().unwrap();
        assert!(
            e <= bound,
            "vehicle {} ends {e} m off (bound {bound} m)",
            v["id"]
        );
    }
    log
}

/// Ticks on which car `id`'s truth says its controller missed the deadline.
fn missed_ticks(log: &recorder::Log, id: &str) -> Vec<u64> {
    let period = log.run.control_period_s;
    log.states[id]
        .iter()
        .filter(|s| s.data.deadline_missed)
        .map(|s| (s.data.t / period).round() as u64)
        .collect()
}

/// The channel, the plant, agent 2 and the leader stopped 1.5 s together (each blocked in a
/// wait, where a resume used to fail it): below every deadline, so lock-step waits and the log
/// is the very one the golden test pins.
#[test]
fn a_pause_below_the_deadline_changes_nothing() {
    let dir = TempDir::new("pause-short");
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &[]);
    let (channel, plant, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"));
    // The channel first: the others then wait for its links or their next tick.
    signal("STOP", &[channel]);
    std::thread::sleep(Duration::from_millis(50));
    let mut others = agents.clone();
    others.push(plant);
    pause(&others, Duration::from_millis(1500));
    signal("CONT", &[channel]);
    let o = child.wait_with_output().unwrap();
    succeeded(&o, "ch3-formation (paused 1.5 s)");
    let log = recorder::Log::load(&dir.path("p.mcap")).unwrap();
    let odd: Vec<_> = events(&log)
        .into_iter()
        .filter(|e| e.0 != "start" && e.0 != "end" && e.1 != "recorder")
        .collect();
    assert!(
        odd.is_empty(),
        "a pause below the deadline left events: {odd:?}"
    );
    let golden: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(crate::util::root().join("tests/golden/outcomes.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        crate::golden::state_digests(&dir.path("p.mcap")),
        golden["ch3-formation"]["states"],
        "the paused run's states differ from the golden run's"
    );
}

/// Agent 2, then the leader, each stopped 0.4 s with a 200 ms deadline, then the channel 0.8 s: the
/// fleet carries on without the agent (its car motors-off for exactly the ticks it missed), it
/// skips to the newest tick when it resumes and is waited for again; the channel's absence
/// costs ticks their links. Every miss is logged, every process answers again.
#[test]
fn paused_processes_miss_their_deadlines_and_rejoin() {
    let dir = TempDir::new("pause-long");
    let extra = ["--duration", "45", "--set", "timing.deadline_ms=200"];
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &extra);
    let (channel, _, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"));
    // The channel past the plant's deadline, twice the channel's.
    for (pid, ms) in [(agents[0], 400), (agents[1], 400), (channel, 800)] {
        pause(&[pid], Duration::from_millis(ms));
        std::thread::sleep(Duration::from_millis(100));
    }
    let o = child.wait_with_output().unwrap();
    succeeded(&o, "ch3-formation (agent 2, L, channel paused)");
    let log = nobody_dead_and_every_follower_back(&dir.0, &dir.path("p.mcap"));
    for who in [Some("2"), Some("L"), None] {
        assert!(
            missed_and_back(&log, who),
            "{who:?}: no missed deadline, or no return, logged: {:?}",
            events(&log)
        );
    }
    // Motors off for one stretch of ticks (the pause), on again from its answer on.
    let missed = missed_ticks(&log, "2");
    assert!(missed.len() > 10, "car 2 missed {} ticks", missed.len());
    let (first, last) = (missed[0], *missed.last().unwrap());
    assert_eq!(
        missed.len() as u64,
        last - first + 1,
        "car 2 missed ticks outside its pause"
    );
    let back = (last + 1) as f64 * log.run.control_period_s;
    let after: Vec<_> = log.states["2"]
        .iter()
        .filter(|s| s.data.t >= back)
        .collect();
    assert!(
        after.len() > 1000 && after.iter().all(|s| s.data.alive),
        "car 2's motors after its return"
    );
}

/// Agent 2 and the leader stopped for 5 s, the channel for 5 s from just after its deadline
/// (so that the fleet does not race on for seconds of ticks meanwhile): each misses its
/// deadline, whichever order the timeouts take, then all three answer again, nobody is taken
/// for dead, and the followers end within their bound.
#[test]
fn a_five_second_pause_is_a_missed_deadline_and_everyone_rejoins() {
    let dir = TempDir::new("pause-5s");
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &[]);
    let (channel, _, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"));
    signal("STOP", &agents);
    std::thread::sleep(Duration::from_millis(2050));
    signal("STOP", &[channel]);
    std::thread::sleep(Duration::from_millis(2950));
    signal("CONT", &agents);
    std::thread::sleep(Duration::from_millis(2050));
    signal("CONT", &[channel]);
    let o = child.wait_with_output().unwrap();
    succeeded(&o, "ch3-formation (agent 2, L, channel paused 5 s)");
    let log = nobody_dead_and_every_follower_back(&dir.0, &dir.path("p.mcap"));
    for who in [Some("2"), Some("L"), None] {
        assert!(
            missed_and_back(&log, who),
            "{who:?}: no missed deadline, or no return, logged: {:?}",
            events(&log)
        );
    }
}
