//! `fleet run` as real processes.

use std::collections::BTreeSet;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{
    TempDir, bin, describe, fleet_ok, messages, python_validate, python_validate_every_message,
    report, shm_entries,
};

/// The topics every run's log must hold.
const TOPICS: &[&str] = &[
    "/plant/vehicles/1/state",
    "/plant/vehicles/2/state",
    "/agents/1/reference",
    "/agents/2/diagnostics",
    "/channel/links/L_1",
    "/channel/links/1_2",
    "/channel/links/2_1",
    "/events",
    "/scene",
    "/scene/path",
    "/tf",
];

/// Command lines of the live processes of the run started by launcher `pid`.
fn roles_of(pid: u32) -> BTreeSet<String> {
    let prefix = format!("fleet{pid}x");
    let mut roles = BTreeSet::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).to_string())
            .collect();
        if args.iter().any(|a| a.starts_with(&prefix)) && args.len() > 1 {
            let mut role = args[1].clone();
            if role == "agent"
                && let Some(i) = args.iter().position(|a| a == "--vehicle")
            {
                role = format!("agent {}", args[i + 1]);
            }
            roles.insert(role);
        }
    }
    roles
}

#[test]
fn default_run_is_a_fleet_of_processes_with_a_valid_log() {
    let dir = TempDir::new("default");
    let started = Instant::now();
    let child = Command::new(bin())
        .args(["run", "--out", "default.mcap"])
        .current_dir(&dir.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // While it runs, every role is its own OS process.
    let mut seen = BTreeSet::new();
    while started.elapsed() < Duration::from_secs(20) && seen.len() < 6 {
        seen.extend(roles_of(pid));
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", describe(&["run"], &out));
    let want: BTreeSet<String> = [
        "plant", "channel", "recorder", "agent L", "agent 1", "agent 2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert_eq!(seen, want, "processes seen during the run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("default.mcap"),
        "prints the log's path:\n{stdout}"
    );
    assert!(
        shm_entries(&format!("fleet{pid}x")).is_empty(),
        "shared memory left behind"
    );

    let log = dir.path("default.mcap");
    let counts = python_validate(&log);
    for t in TOPICS {
        assert!(
            counts["topics"][*t].as_u64().unwrap_or(0) > 0,
            "topic {t} missing: {counts}"
        );
    }

    // The report: its fields, and its numbers agree with the log.
    let r = report(&dir.0, &log);
    for key in [
        "scenario",
        "seed",
        "duration_s",
        "settle_s",
        "ticks",
        "vehicles",
        "min_separation_m",
        "faults",
        "messages",
        "dropped_messages",
    ] {
        assert!(r.get(key).is_some(), "report lacks {key}: {r}");
    }
    assert_eq!(r["ticks"].as_u64(), Some(30_000));
    assert_eq!(r["dropped_messages"].as_u64(), Some(0));
    for v in r["vehicles"].as_array().unwrap() {
        for key in [
            "id",
            "role",
            "excluded",
            "excluded_at_s",
            "rms_error_m",
            "max_error_m",
            "final_error_m",
            "max_error_whole_run_m",
        ] {
            assert!(v.get(key).is_some(), "vehicle entry lacks {key}: {v}");
        }
        if v["role"] == "follower" {
            let rms = v["rms_error_m"].as_f64().unwrap();
            assert!(
                rms < 0.05,
                "follower {} RMS error after 10 s is {rms} m",
                v["id"]
            );
        }
    }
    assert!(r["min_separation_m"].as_f64().unwrap() > 0.3);
    for (topic, n) in r["messages"].as_object().unwrap() {
        assert_eq!(
            counts["topics"][topic].as_u64(),
            n.as_u64(),
            "count of {topic}"
        );
    }
}

fn short_run(dir: &TempDir, out: &str, seed: &str) -> Vec<(String, u64, Vec<u8>)> {
    fleet_ok(
        &dir.0,
        &["run", "--duration", "2", "--seed", seed, "--out", out],
    );
    messages(&dir.path(out))
}

#[test]
fn same_seed_same_log_other_seed_differs() {
    let dir = TempDir::new("determinism");
    let a = short_run(&dir, "a.mcap", "7");
    let b = short_run(&dir, "b.mcap", "7");
    let c = short_run(&dir, "c.mcap", "8");
    // Every message of a whole run decodes in the official Python reader (the other tests'
    // longer logs are decoded in part, `python_validate`).
    let counts = python_validate_every_message(&dir.path("a.mcap"));
    assert_eq!(counts["topics"]["/plant/vehicles/1/state"], 2000);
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
    // Noise is random: the states and the diagnostics must differ with another seed.
    let differs = |topic: &str| {
        a.iter()
            .zip(&c)
            .any(|(x, y)| x.0 == topic && y.0 == topic && x.2 != y.2)
    };
    assert_eq!(a.len(), c.len());
    assert!(
        differs("/agents/1/diagnostics"),
        "seed changes nothing in the controllers' view"
    );
}

#[test]
fn two_fleets_at_once_do_not_see_each_other() {
    let dir = TempDir::new("parallel");
    let spawn = |out: &str, seed: &str| {
        Command::new(bin())
            .args(["run", "--duration", "3", "--seed", seed, "--out", out])
            .current_dir(&dir.0)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let a = spawn("a.mcap", "1");
    let b = spawn("b.mcap", "1");
    let (pa, pb) = (a.id(), b.id());
    let oa = a.wait_with_output().unwrap();
    let ob = b.wait_with_output().unwrap();
    assert!(oa.status.success(), "{}", describe(&["run a"], &oa));
    assert!(ob.status.success(), "{}", describe(&["run b"], &ob));
    // Same scenario and seed run side by side: each log is complete and they are identical,
    // which they would not be if one fleet had heard the other.
    let ma = messages(&dir.path("a.mcap"));
    let mb = messages(&dir.path("b.mcap"));
    assert_eq!(ma, mb);
    assert!(shm_entries(&format!("fleet{pa}x")).is_empty());
    assert!(shm_entries(&format!("fleet{pb}x")).is_empty());
}

/// `fleet <args>` in `dir`, spawned in its own process group, as a shell starts a foreground
/// job: a signal to the group (Ctrl-C) reaches every process of the run.
fn spawn_job(dir: &TempDir, args: &[&str]) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    Command::new(bin())
        .args(args)
        .current_dir(&dir.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap()
}

#[test]
fn ctrl_c_finishes_the_log_and_removes_shared_memory() {
    let dir = TempDir::new("ctrlc");
    let mut child = spawn_job(
        &dir,
        &["run", "--realtime", "--duration", "60", "--out", "int.mcap"],
    );
    let pid = child.id();
    std::thread::sleep(Duration::from_secs(3));
    let status = Command::new("kill")
        .args(["-INT", "--", &format!("-{pid}")])
        .status()
        .unwrap();
    assert!(status.success());
    let t0 = Instant::now();
    let code = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st.code();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "still running 5 s after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(code, Some(130), "exit status after SIGINT");
    assert!(
        roles_of(pid).is_empty(),
        "processes left: {:?}",
        roles_of(pid)
    );
    assert!(
        shm_entries(&format!("fleet{pid}x")).is_empty(),
        "shared memory left behind"
    );
    let counts = python_validate(&dir.path("int.mcap"));
    let states = counts["topics"]["/plant/vehicles/1/state"]
        .as_u64()
        .unwrap_or(0);
    // About 3 s at wall-clock pace, 1 kHz.
    assert!(states > 1000 && states < 10_000, "{states} states logged");
}

#[test]
fn a_killed_agent_is_logged_and_the_run_finishes() {
    let dir = TempDir::new("kill");
    let child = Command::new(bin())
        .args(["run", "--duration", "20", "--out", "kill.mcap"])
        .current_dir(&dir.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // Wait until the fleet runs, then SIGKILL vehicle 2's controller.
    let t0 = Instant::now();
    let victim = loop {
        let found = std::fs::read_dir("/proc").unwrap().flatten().find_map(|e| {
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let args: Vec<String> = cmd
                .split(|&b| b == 0)
                .map(|a| String::from_utf8_lossy(a).to_string())
                .collect();
            let ours = args.iter().any(|a| a.starts_with(&format!("fleet{pid}x")));
            let agent2 = args.windows(2).any(|w| w[0] == "--vehicle" && w[1] == "2");
            (ours && agent2)
                .then(|| e.file_name().to_string_lossy().parse::<i32>().ok())
                .flatten()
        });
        if let Some(p) = found {
            break p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "agent 2 never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        Command::new("kill")
            .args(["-KILL", &victim.to_string()])
            .status()
            .unwrap()
            .success()
    );
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        describe(&["run (agent 2 killed)"], &out)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("agent 2 was killed by signal 9"));
    assert!(
        roles_of(pid).is_empty(),
        "processes left: {:?}",
        roles_of(pid)
    );
    assert!(
        shm_entries(&format!("fleet{pid}x")).is_empty(),
        "shared memory left behind"
    );
    python_validate(&dir.path("kill.mcap"));
    let log = crate::util::load_log(&dir.path("kill.mcap"));
    let died: Vec<_> = log
        .events
        .iter()
        .filter(|e| e.data.kind == "process_died")
        .collect();
    assert_eq!(
        died.len(),
        1,
        "one death logged: {:?}",
        log.events
            .iter()
            .map(|e| &e.data.message)
            .collect::<Vec<_>>()
    );
    assert_eq!(died[0].data.vehicle.as_deref(), Some("2"));
    // The run went on to its end; car 2 coasted to a stop with its motors off.
    assert!(log.states["2"].last().unwrap().data.t > 19.9);
    let last = &log.states["2"].last().unwrap().data;
    assert!(
        last.v.abs() < 0.05 && !last.alive,
        "car 2 at the end: v = {}, alive = {}",
        last.v,
        last.alive
    );
}

/// CPU time (user + system) a process has used so far, in clock ticks of `/proc`.
fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name, which is in parentheses: state is field 3, utime 14.
    let rest: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or_default()
        .split_whitespace()
        .collect();
    let field = |n: usize| rest.get(n - 3).and_then(|v| v.parse::<u64>().ok());
    field(14).unwrap_or(0) + field(15).unwrap_or(0)
}

#[test]
fn a_stalled_fleet_sleeps_instead_of_spinning() {
    use crate::util::{run_pids, wait_for_role};
    let dir = TempDir::new("stall");
    // As fast as it goes (processes spin briefly between ticks), long enough not to end here.
    let mut child = spawn_job(&dir, &["run", "--duration", "600", "--out", "stall.mcap"]);
    let pid = child.id();
    let plant = wait_for_role(pid, &["plant"]);
    std::thread::sleep(Duration::from_millis(1500));
    let signal = |sig: &str, target: String| {
        assert!(
            Command::new("kill")
                .args([sig, "--", &target])
                .status()
                .unwrap()
                .success()
        );
    };
    // The clock stops: every other process waits for a tick that does not come.
    signal("-STOP", plant.to_string());
    std::thread::sleep(Duration::from_millis(500));
    let others: Vec<u32> = run_pids(pid).into_iter().filter(|&p| p != plant).collect();
    assert!(others.len() >= 5, "recorder, channel, 3 agents: {others:?}");
    let before: u64 = others.iter().map(|&p| cpu_ticks(p)).sum();
    let window = Duration::from_secs(2);
    std::thread::sleep(window);
    let used: u64 = others.iter().map(|&p| cpu_ticks(p)).sum::<u64>() - before;
    signal("-CONT", plant.to_string());
    signal("-INT", format!("-{pid}"));
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "still running after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let hz = 100.0; // USER_HZ on Linux
    let cpu_s = used as f64 / hz;
    println!(
        "stalled fleet: {} processes used {cpu_s:.2} s of CPU in {window:?}",
        others.len()
    );
    // Spinning, these processes would use both cores for the whole window (4 s of CPU);
    // blocked on their listeners they wake only to check for signals and liveness.
    assert!(
        cpu_s <= 0.25 * window.as_secs_f64(),
        "{} processes used {cpu_s:.2} s of CPU in {window:?} while the plant was stopped",
        others.len()
    );
    assert!(shm_entries(&format!("fleet{pid}x")).is_empty());
}
