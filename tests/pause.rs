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
use std::time::Duration;

use crate::util::{TempDir, bin, describe, partial_with, report, wait_for_role};

/// Every tenth tick in the log: the runs past the deadline are judged on their events and a
/// decimated trace, and a tenth of the log is a tenth of the time spent reading it.
const SMALL_LOG: &str = "record.every_ticks=10";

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

/// Wait until the run's log — while it runs, the recorder's partial file beside `log`
/// ([`partial_with`]) — holds `bytes` (a chunk is written per MB: about a thousand ticks of a
/// whole log, nine thousand of a [`SMALL_LOG`]): it is ticking, whatever the machine's load.
fn wait_ticking(log: &Path, bytes: u64) {
    partial_with(log.parent().expect("a log in a directory"), bytes);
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
    let log = crate::util::load_log(log_path);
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

/// The channel, the plant, agent 2 and the leader stopped 1.5 s together (each blocked in a
/// wait, where a resume used to fail it): below every deadline, so lock-step waits and the log
/// is the very one the golden test pins.
#[test]
fn a_pause_below_the_deadline_changes_nothing() {
    let dir = TempDir::new("pause-short");
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &[]);
    let (channel, plant, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"), 2_000_000);
    // The channel first: the others then wait for its links or their next tick.
    signal("STOP", &[channel]);
    std::thread::sleep(Duration::from_millis(50));
    let mut others = agents.clone();
    others.push(plant);
    pause(&others, Duration::from_millis(1500));
    signal("CONT", &[channel]);
    let o = child.wait_with_output().unwrap();
    succeeded(&o, "ch3-formation (paused 1.5 s)");
    let log = crate::util::load_log(&dir.path("p.mcap"));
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

/// Agent 2, then the leader, each stopped 1.5 s with a 1 s deadline (long enough that a
/// loaded machine misses none), then the channel 2.5 s (past the plant's deadline, twice the
/// channel's): the fleet carries on without the agent, its car motors-off for the ticks it
/// missed and only those; it skips to the newest tick when it resumes and is waited for again.
/// Every miss is logged, every process answers again.
#[test]
fn paused_processes_miss_their_deadlines_and_rejoin() {
    let dir = TempDir::new("pause-long");
    let extra = [
        "--duration",
        "75",
        "--set",
        "timing.deadline_ms=1000",
        "--set",
        SMALL_LOG,
    ];
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &extra);
    let (channel, _, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"), 1_000_000);
    for (pid, ms) in [(agents[0], 1500), (agents[1], 1500), (channel, 2500)] {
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
    // Motors off on exactly the ticks it missed (the scenario has no fault), on at the end.
    let states = &log.states["2"];
    let missed = states.iter().filter(|s| s.data.deadline_missed).count();
    assert!(missed > 10, "car 2 missed {missed} ticks");
    let odd: Vec<_> = states
        .iter()
        .filter(|s| s.data.alive == s.data.deadline_missed)
        .map(|s| s.data.t)
        .collect();
    assert!(
        odd.is_empty(),
        "car 2's motors and its missed ticks disagree at t = {odd:?}"
    );
    assert!(states.last().unwrap().data.alive);
}

/// Pauses of 5 s and more, ordered so that each one misses a deadline whatever the timing and
/// the fleet does not race on for long without them. The channel is stopped first: the plant is
/// then stuck on a tick whose links never come, and 200 ms later every agent has sent its output
/// of that tick. Agent 2 and the leader are stopped then; the stuck tick closes on the plant's
/// deadline (2 × 1.25 s, the channel's miss), the next one waits for the two agents and closes
/// on the deadline again (their misses, 5 s after the channel stopped). The agents continue
/// 5 s after they stopped, the channel 5.3 s after it stopped: all three answer again, nobody is
/// taken for dead, and the followers end within their bound.
///
/// IMPORTANT: the channel is stopped first. With the agents stopped first, an agent that
/// had already sent the tick's output missed nothing when the channel's own deadline closed that
/// tick before the channel was stopped, and the fleet ran on for seconds of ticks without the
/// channel while it was still stopped (a follower then ended 0.13 m off in a 30 s run), one run
/// in two or three.
#[test]
fn five_second_pauses_are_missed_deadlines_and_everyone_rejoins() {
    let dir = TempDir::new("pause-5s");
    let extra = [
        "--duration",
        "60",
        "--set",
        "timing.deadline_ms=1250",
        "--set",
        SMALL_LOG,
    ];
    let child = spawn(&dir.0, "ch3-formation", "p.mcap", &extra);
    let (channel, _, agents) = roles(child.id(), &["2", "L"]);
    wait_ticking(&dir.path("p.mcap"), 1_000_000);
    signal("STOP", &[channel]);
    std::thread::sleep(Duration::from_millis(200));
    signal("STOP", &agents);
    std::thread::sleep(Duration::from_millis(5000));
    signal("CONT", &agents);
    std::thread::sleep(Duration::from_millis(100));
    signal("CONT", &[channel]);
    let o = child.wait_with_output().unwrap();
    succeeded(
        &o,
        "ch3-formation (channel 5.3 s, agent 2 and L 5 s paused)",
    );
    let log = nobody_dead_and_every_follower_back(&dir.0, &dir.path("p.mcap"));
    for who in [Some("2"), Some("L"), None] {
        assert!(
            missed_and_back(&log, who),
            "{who:?}: no missed deadline, or no return, logged: {:?}",
            events(&log)
        );
    }
}
