//! Bad input: each ends with exit status 2, a message naming the key or line, and no panic.

use crate::util::{TempDir, describe, fleet, shm_entries};

const GOOD: &str = r#"
name = "t"
duration_s = 1.0
[leader]
path = { kind = "circle", speed = 1.35, omega = 0.5, start = [0.0, -2.7] }
[[followers]]
id = 1
offset = [0.0, 0.5]
[[followers]]
id = 2
offset = [0.0, -0.5]
"#;

fn check_fails(name: &str, text: Option<&str>, must_mention: &[&str]) {
    let dir = TempDir::new(name);
    let file = dir.path("s.toml");
    if let Some(text) = text {
        std::fs::write(&file, text).unwrap();
    }
    let f = file.to_string_lossy().to_string();
    for cmd in ["check", "run"] {
        let args = [cmd, f.as_str()];
        let out = fleet(&dir.0, &args);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
        assert!(!err.contains("panicked"), "{}", describe(&args, &out));
        for m in must_mention {
            assert!(
                err.contains(m),
                "stderr should mention {m:?}:\n{}",
                describe(&args, &out)
            );
        }
    }
}

#[test]
fn the_good_scenario_passes_check() {
    let dir = TempDir::new("good");
    std::fs::write(dir.path("s.toml"), GOOD).unwrap();
    let out = fleet(&dir.0, &["check", "s.toml"]);
    assert!(out.status.success(), "{}", describe(&["check"], &out));
}

#[test]
fn missing_file() {
    check_fails("missing", None, &["s.toml", "No such file"]);
}

#[test]
fn broken_toml_names_the_line() {
    let text = GOOD.replace("duration_s = 1.0", "duration_s = = 1.0");
    check_fails("broken", Some(&text), &["s.toml:3:"]);
}

#[test]
fn wrong_type_names_the_key_and_line() {
    let text = GOOD.replace("duration_s = 1.0", "duration_s = \"long\"");
    check_fails("wrongtype", Some(&text), &["s.toml:3:", "invalid type"]);
}

#[test]
fn unknown_key_is_refused() {
    let text = GOOD.replace("duration_s = 1.0", "duration_s = 1.0\nduraton = 3");
    check_fails(
        "unknown",
        Some(&text),
        &["s.toml:4:", "unknown field `duraton`"],
    );
}

#[test]
fn unknown_gain_is_refused() {
    let text = format!("{GOOD}\n[control]\nlaw = \"formation\"\ngains = {{ k_nonsense = 1.0 }}\n");
    check_fails("unknowngain", Some(&text), &["k_nonsense"]);
}

#[test]
fn unknown_law_is_refused() {
    let text = format!("{GOOD}\n[control]\nlaw = \"pid\"\n");
    check_fails("unknownlaw", Some(&text), &["pid"]);
}

#[test]
fn impossible_graph_is_refused() {
    // Follower 2 hears only follower 1 and follower 1 hears only follower 2: nobody hears the
    // leader, so L_m + B is singular.
    let text = format!("{GOOD}\n[graph]\na = [[0, 1], [1, 0]]\nb = [0, 0]\n");
    check_fails("graph", Some(&text), &["graph", "spanning tree"]);
}

#[test]
fn nan_is_refused() {
    let text = GOOD.replace("duration_s = 1.0", "duration_s = nan");
    check_fails("nan", Some(&text), &["duration_s"]);
}

/// A refused scenario is refused before anything exists: no process, no shared memory. (This only
/// shows that validation comes first; that a run which fails *after* its processes and shared
/// memory exist leaves nothing either is what `tests/crash.rs` checks, for every process that
/// can die.)
/// A NaN in either entry of a two-channel gain is refused naming the gain, for every law that
/// has such gains (`f64::min` drops a NaN, so a check on the smaller entry passed it).
#[test]
fn a_nan_gain_is_refused_naming_it() {
    let dir = TempDir::new("nan-gain");
    for (scenario, key, value) in [
        ("ch3-severe-fault", "alpha", "[nan,3.4]"),
        ("ch3-severe-fault", "obs_k3", "[1.0,nan]"),
        ("ch3-formation", "k_c", "[nan,2.0]"),
        ("ch4-fading", "c", "[nan,1.0]"),
    ] {
        let set = format!("control.gains.{key}={value}");
        for cmd in ["check", "run"] {
            let args = [cmd, scenario, "--set", set.as_str()];
            let out = fleet(&dir.0, &args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
            assert!(
                err.contains(key) && err.contains("NaN"),
                "{}",
                describe(&args, &out)
            );
        }
    }
}

#[test]
fn a_refused_run_starts_nothing() {
    let dir = TempDir::new("noshm");
    std::fs::write(dir.path("s.toml"), GOOD.replace("id = 2", "id = 3")).unwrap();
    let child = std::process::Command::new(crate::util::bin())
        .args(["run", "s.toml"])
        .current_dir(&dir.0)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("followers"));
    // A run's prefix is fleet<launcher pid>x…
    let left = shm_entries(&format!("fleet{pid}x"));
    assert!(left.is_empty(), "left behind: {left:?}");
    let run_dir = std::env::temp_dir();
    let runs: Vec<_> = std::fs::read_dir(&run_dir)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&format!("fleet{pid}x"))
        })
        .collect();
    assert!(runs.is_empty(), "a run directory was created: {runs:?}");
}

#[test]
fn a_bad_crash_is_refused_naming_the_key() {
    let crash = |body: &str| format!("{GOOD}\n[[crashes]]\n{body}\n");
    check_fails(
        "crash-vehicle",
        Some(&crash("process = \"agent\"\nvehicle = 9\nstart_s = 0.5")),
        &["crashes[0].vehicle", "no vehicle 9"],
    );
    check_fails(
        "crash-novehicle",
        Some(&crash("process = \"agent\"\nstart_s = 0.5")),
        &["crashes[0].vehicle"],
    );
    check_fails(
        "crash-channel-vehicle",
        Some(&crash("process = \"channel\"\nvehicle = 1\nstart_s = 0.5")),
        &["crashes[0].vehicle", "only an agent crash"],
    );
    check_fails(
        "crash-late",
        Some(&crash("process = \"plant\"\nstart_s = 1.0")),
        &["crashes[0].start_s", "within the run"],
    );
    check_fails(
        "crash-kind",
        Some(&crash("process = \"radio\"\nstart_s = 0.5")),
        &["unknown variant `radio`"],
    );
    check_fails(
        "crash-twice",
        Some(&format!(
            "{}[[crashes]]\nprocess = \"recorder\"\nstart_s = 0.2\n",
            crash("process = \"recorder\"\nstart_s = 0.5")
        )),
        &["crashes[1]", "already kills"],
    );
}

#[test]
fn scenarios_lists_the_bundled_ones() {
    let dir = TempDir::new("list");
    let out = fleet(&dir.0, &["scenarios"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("ch3-formation"), "{s}");
}

/// `fleet ARGS` in `dir`, which must end within 10 s with exit status 2 and a message naming
/// each of `mentions`, never clap's or serde's words for it.
fn refused_at_once(dir: &std::path::Path, args: &[&str], mentions: &[&str]) {
    use std::time::{Duration, Instant};
    let mut child = std::process::Command::new(crate::util::bin())
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("fleet {} still running after 10 s", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", describe(args, &out));
    for m in mentions {
        assert!(
            err.contains(m),
            "should mention {m:?}: {}",
            describe(args, &out)
        );
    }
    for not in ["unexpected argument", "invalid type", "panicked"] {
        assert!(!err.contains(not), "{}", describe(args, &out));
    }
}

/// A run of no tick (shorter than half a period, or a period that dwarfs the run) used to leave
/// the plant waiting forever for its first tick; a negative `--duration` was an unknown flag.
#[test]
fn a_run_of_no_tick_is_refused_at_once_naming_the_key() {
    let dir = TempDir::new("no-tick");
    for cmd in ["check", "run"] {
        refused_at_once(
            &dir.0,
            &[cmd, "ch3-formation", "--duration", "0.0004"],
            &["duration_s", "no tick"],
        );
        refused_at_once(
            &dir.0,
            &[
                cmd,
                "ch3-formation",
                "--set",
                "timing.control_period_s=1e308",
            ],
            &["timing.control_period_s", "at most 1 s", "1e308"],
        );
        refused_at_once(
            &dir.0,
            &[cmd, "ch3-formation", "--duration", "-5"],
            &["duration_s", "positive", "-5"],
        );
        refused_at_once(
            &dir.0,
            &[cmd, "ch3-formation", "--set", "timing.deadline_ms=1e308"],
            &["timing.deadline_ms", "at most"],
        );
    }
}

/// A finite number can still be absurd: a start at x = 1e308 passed and gave a 300-digit
/// separation. Positions, speeds, headings and path parameters are refused by key with their
/// range (and the number in scientific notation).
#[test]
fn absurd_magnitudes_are_refused_naming_the_key_and_the_range() {
    let dir = TempDir::new("magnitudes");
    for (set, key, range) in [
        (
            "followers.0.initial.x=1e308",
            "followers[1].initial.x",
            "±1000 m",
        ),
        (
            "followers.1.initial.v=-1e9",
            "followers[2].initial.v",
            "±50 m/s",
        ),
        (
            "followers.0.initial.phi_deg=1e308",
            "followers[1].initial.phi_deg",
            "±360°",
        ),
        (
            "followers.0.offset=[0.0,1e5]",
            "followers[1].offset",
            "±1000 m",
        ),
        ("leader.path.speed=1e9", "leader.path.speed", "±50 m/s"),
        ("leader.path.omega=1e6", "leader.path.omega", "±100 rad/s"),
        (
            "leader.path.start=[1e308,0.0]",
            "leader.path.start",
            "±1000 m",
        ),
        ("leader.path.heading0=1e308", "leader.path.heading0", "rad"),
        ("noise.position_m=1e300", "noise.position_m", "±10 m"),
    ] {
        for cmd in ["check", "run"] {
            refused_at_once(&dir.0, &[cmd, "ch3-formation", "--set", set], &[key, range]);
        }
    }
    // The message shows a huge number as such, not as its 309 digits.
    let out = fleet(
        &dir.0,
        &[
            "check",
            "ch3-formation",
            "--set",
            "followers.0.initial.x=1e308",
        ],
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("got 1e308"));
}
