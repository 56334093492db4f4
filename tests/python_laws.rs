//! Laws written in Python (`python:PATH:CLASS`), run by the `fleet` module (agents/python) in
//! the interpreter `tests/run.sh` installs it into: the port of `formation` drives the cars the
//! Rust law drives, a mixed team meets its expect, and every bad law ends in its message, its
//! exit status, a whole log and nothing left in /dev/shm.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::util::*;

/// The interpreter with the `fleet` module (`tests/run.sh` builds and installs it).
fn python() -> String {
    test_python().display().to_string()
}

fn law(file: &str, class: &str) -> String {
    format!("python:{}:{class}", root().join(file).display())
}

/// `fleet ARGS --python <test python>` in `dir`, spawned so that its run's prefix is known;
/// returns the output and the iceoryx2 files the run left.
fn run(dir: &Path, args: &[&str]) -> (Output, Vec<String>) {
    let py = python();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--python", &py]);
    let child = Command::new(bin())
        .args(&all)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet");
    let pid = child.id();
    let out = child.wait_with_output().expect("wait for fleet");
    (out, shm_entries(&format!("fleet{pid}x")))
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout:\n{}\n--- stderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Every follower's position over the run, by vehicle name.
fn positions(log: &Path) -> std::collections::BTreeMap<String, Vec<(u64, f64, f64)>> {
    let l = load_log(log);
    l.states
        .iter()
        .filter(|(name, _)| name.as_str() != "L")
        .map(|(name, rows)| {
            (
                name.clone(),
                rows.iter()
                    .map(|r| (r.log_time_ns, r.data.x, r.data.y))
                    .collect(),
            )
        })
        .collect()
}

/// The largest distance between the two runs' cars at the same instant, m.
fn largest_difference(a: &Path, b: &Path) -> f64 {
    let (pa, pb) = (positions(a), positions(b));
    assert_eq!(pa.keys().collect::<Vec<_>>(), pb.keys().collect::<Vec<_>>());
    let mut worst = 0.0f64;
    for (name, ra) in &pa {
        let rb = &pb[name];
        assert_eq!(ra.len(), rb.len(), "{name}: state count");
        for (x, y) in ra.iter().zip(rb) {
            assert_eq!(x.0, y.0, "{name}: log times");
            worst = worst.max((x.1 - y.1).hypot(x.2 - y.2));
        }
    }
    worst
}

fn report_json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(out)))
}

/// The verdicts of a report: excluded or not, per car, and whether the expect passed.
fn verdicts(report: &serde_json::Value) -> Vec<(String, bool)> {
    report["vehicles"]
        .as_array()
        .expect("vehicles")
        .iter()
        .map(|v| {
            (
                v["id"].as_str().unwrap_or("").to_string(),
                v["excluded"].as_bool().unwrap_or(false),
            )
        })
        .collect()
}

/// `examples/laws/formation.py` on `scenario` (every follower in Python) against the Rust
/// `formation` law on the same scenario and seed: the same trajectories, to 1 µm, and the same
/// report verdicts.
fn formation_port_matches(scenario: &str, duration: &str) {
    let dir = TempDir::new(&format!("py-formation-{scenario}"));
    let (rs, py) = (dir.path("rust.mcap"), dir.path("python.mcap"));
    let set_rs = "control.law=\"formation\"".to_string();
    let set_py = format!(
        "control.law=\"{}\"",
        law("examples/laws/formation.py", "Formation")
    );
    let mut verdict = Vec::new();
    for (set, out) in [(&set_rs, &rs), (&set_py, &py)] {
        let args = [
            "run",
            scenario,
            "--duration",
            duration,
            "--set",
            set,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        let (o, left) = run(&dir.0, &args);
        assert!(o.status.success(), "{}", text(&o));
        assert!(left.is_empty(), "left in /dev/shm: {left:?}");
        let report = report_json(&o);
        verdict.push((
            verdicts(&report),
            String::from_utf8_lossy(&o.stderr).contains("expect: pass"),
        ));
    }
    // The layout written beside the log plots the Python law's own internals, by their names.
    let layout = std::fs::read_to_string(dir.path("python.layout.json")).expect("layout");
    assert!(
        layout.contains("Formation internals") && layout.contains("diag.err_along"),
        "the layout has no plot of the Python law's diagnostics"
    );
    let worst = largest_difference(&rs, &py);
    assert!(
        worst <= 1e-6,
        "{scenario}: the Python port drifts {worst:e} m from the Rust law"
    );
    assert_eq!(verdict[0], verdict[1], "{scenario}: verdicts differ");
}

#[test]
fn the_python_port_of_formation_drives_as_the_rust_law_on_ch3_formation() {
    formation_port_matches("ch3-formation", "30");
}

#[test]
fn the_python_port_of_formation_drives_as_the_rust_law_on_ch3_reassignment() {
    formation_port_matches("ch3-reassignment", "50");
}

fn mixed_scenario(dir: &TempDir, law_file: &str, class: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("tests/laws/mixed.toml")).expect("mixed.toml");
    // The fixture's own law on car 2, replaced by `law_file`'s class, by absolute path.
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("law = \"python:") {
            out.push_str(&format!("law = \"{}\"\n", law(law_file, class)));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    let p = dir.path("mixed.toml");
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn a_mixed_team_with_one_python_car_meets_its_expect() {
    let dir = TempDir::new("py-mixed");
    let scenario = mixed_scenario(&dir, "examples/laws/pd_consensus.py", "PdConsensus");
    let log = dir.path("mixed.mcap");
    let (o, left) = run(
        &dir.0,
        &[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            log.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("expect: pass"), "{}", text(&o));
    // The report names each car's law.
    assert!(
        stdout.contains("pd_consensus.py:PdConsensus (python)") && stdout.contains("dftfc"),
        "{stdout}"
    );
    // The layout plots each law's internals for the cars that run it: DFTFC's for car 1, the
    // Python law's own diagnostics for car 2.
    let layout = std::fs::read_to_string(dir.path("mixed.layout.json")).expect("layout");
    assert!(
        layout.contains("DFTFC residual") && layout.contains("PdConsensus internals"),
        "{layout}"
    );
    assert!(layout.contains(r#"{id==\"2\"}.diag.e_along"#), "{layout}");
}

#[test]
fn a_python_law_that_raises_is_excluded_and_the_team_re_forms() {
    let dir = TempDir::new("py-raises");
    let scenario = mixed_scenario(&dir, "tests/laws/raises.py", "Raises");
    let log = dir.path("raises.mcap");
    let (o, left) = run(
        &dir.0,
        &[
            "run",
            scenario.to_str().unwrap(),
            "--json",
            "--out",
            log.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    // The message: the vehicle, t, the file and line of the raise, the exception.
    assert!(
        err.contains("vehicle 2") && err.contains("t = 5.000 s"),
        "{err}"
    );
    assert!(
        err.contains("raises.py:") && err.contains("RuntimeError: boom"),
        "{err}"
    );
    // The log is whole and finished; car 2 excluded at 5 s, the others not.
    let report = report_json(&o);
    let cars: Vec<(String, bool)> = verdicts(&report);
    for (id, excluded) in &cars {
        assert_eq!(*excluded, id == "2", "{id}: {report}");
    }
    let l = load_log(&log);
    assert_whole(&l);
    assert!(
        l.events
            .iter()
            .any(|e| e.data.message.contains("failed at t = 5.000 s")),
        "no law_failed event"
    );
    // The team re-formed without car 2: a re-assignment after 5 s.
    assert!(
        l.assignments.iter().any(|a| a.log_time_ns >= 5_000_000_000),
        "no re-assignment after the failure"
    );
}

/// The log was finished by its recorder and holds every tick of the run.
fn assert_whole(l: &recorder::Log) {
    let r = l.recording.as_ref().expect("the recorder finished the log");
    assert_eq!(r.ticks_written, l.run.ticks, "the log holds every tick");
}

/// A bad law in a short run of `ch3-formation` with every follower on it: the exit status, a
/// piece of the message, nothing left behind.
fn bad_law(file: &str, class: &str, duration: &str, code: i32, says: &[&str]) {
    let dir = TempDir::new(&format!("py-bad-{class}"));
    let set = format!("control.law=\"{}\"", law(file, class));
    let log = dir.path("bad.mcap");
    let (o, left) = run(
        &dir.0,
        &[
            "run",
            "ch3-formation",
            "--duration",
            duration,
            "--set",
            &set,
            "--out",
            log.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(code), "{}", text(&o));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    for s in says {
        assert!(err.contains(s), "{s:?} not in:\n{}", text(&o));
    }
    if code == 3 {
        // The run went on to its end: the log is whole.
        let l = load_log(&log);
        assert_whole(&l);
    } else {
        assert!(!log.exists(), "no log for a run that never started");
    }
}

#[test]
fn a_law_that_returns_nan_is_switched_off() {
    bad_law(
        "tests/laws/nan.py",
        "Nan",
        "3",
        3,
        &["vehicle 1", "non-finite", "tau[0] = NaN", "t = 1.000 s"],
    );
}

#[test]
fn a_law_that_returns_the_wrong_shape_is_switched_off() {
    bad_law(
        "tests/laws/wrong_shape.py",
        "WrongShape",
        "3",
        3,
        &["vehicle 1", "tau", "wrong_shape.py:"],
    );
}

#[test]
fn a_law_that_names_an_unknown_field_is_switched_off() {
    bad_law(
        "tests/laws/unknown_field.py",
        "UnknownField",
        "3",
        3,
        &["vehicle 1", "speed", "unknown_field.py:"],
    );
}

#[test]
fn a_law_slower_than_its_deadline_is_late_and_rejoins() {
    let dir = TempDir::new("py-slow");
    let set = format!("control.law=\"{}\"", law("tests/laws/slow.py", "Slow"));
    let log = dir.path("slow.mcap");
    // A deadline of 20 ms against a step that sleeps 50 ms every 200 ticks.
    let (o, left) = run(
        &dir.0,
        &[
            "run",
            "ch3-formation",
            "--duration",
            "3",
            "--set",
            &set,
            "--set",
            "timing.deadline_ms=20",
            "--out",
            log.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    let l = load_log(&log);
    let missed = l
        .events
        .iter()
        .filter(|e| e.data.kind == "deadline_missed")
        .count();
    assert!(missed > 0, "no missed deadline logged");
    // It rejoined: its last command has the motors on.
    let last = l.diagnostics["1"].last().expect("diagnostics");
    assert!(last.data.motors_on, "car 1 never rejoined");
}

#[test]
fn a_law_stuck_forever_is_late_and_the_run_still_ends() {
    bad_law(
        "tests/laws/stuck.py",
        "Stuck",
        "3",
        3,
        &["vehicle 1's law was stuck in its step", "vehicle 2"],
    );
}

#[test]
fn a_python_law_that_cannot_load_is_bad_input_before_anything_starts() {
    for (file, class, says) in [
        (
            "tests/laws/missing.py",
            "Missing",
            &["no such file", "missing.py"][..],
        ),
        (
            "tests/laws/syntax_error.py",
            "SyntaxError",
            &["syntax_error.py:", "SyntaxError"][..],
        ),
        (
            "tests/laws/no_class.py",
            "NoSuchClass",
            &["no_class.py", "NoSuchClass"][..],
        ),
        (
            "tests/laws/no_step.py",
            "NoStep",
            &["no_step.py", "step"][..],
        ),
        (
            "tests/laws/needs_module.py",
            "NeedsModule",
            &["needs_module.py:", "pip install"][..],
        ),
    ] {
        bad_law(file, class, "1", 2, says);
    }
}

#[test]
fn an_interpreter_without_the_fleet_module_is_bad_input() {
    let dir = TempDir::new("py-interp");
    let set = format!(
        "control.law=\"{}\"",
        law("examples/laws/formation.py", "Formation")
    );
    for (python, says) in [
        ("/no/such/python", "cannot be started"),
        // The system's python, which has no `fleet` module.
        ("/usr/bin/python3", "no `fleet` module"),
    ] {
        if python.starts_with("/usr") && !Path::new(python).exists() {
            continue;
        }
        let out = fleet(
            &dir.0,
            &["check", "ch3-formation", "--set", &set, "--python", python],
        );
        assert_eq!(out.status.code(), Some(2), "{}", describe(&[python], &out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says) && err.contains("--python"), "{err}");
    }
}

#[test]
fn fleet_check_lists_each_vehicles_law() {
    let dir = TempDir::new("py-check");
    let scenario = mixed_scenario(&dir, "examples/laws/pd_consensus.py", "PdConsensus");
    let py = python();
    let out = fleet_ok(
        &dir.0,
        &["check", scenario.to_str().unwrap(), "--python", &py],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("laws: dftfc") && stdout.contains("PdConsensus (2)"),
        "{stdout}"
    );
    assert!(stdout.contains("class PdConsensus"), "{stdout}");
}

/// The type stubs and the field table are what the module prints from its one definition.
#[test]
fn the_stubs_and_the_api_table_are_generated_from_the_module() {
    let py = python();
    for (what, file) in [
        ("stubs", "agents/python/python/fleet/__init__.pyi"),
        ("table", "docs/python-api.md"),
    ] {
        let out = Command::new(&py)
            .args(["-m", "fleet", what])
            .output()
            .expect("python -m fleet");
        assert!(out.status.success(), "{}", text(&out));
        let generated = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            generated.lines().count() > 20,
            "`python -m fleet {what}` printed almost nothing"
        );
        let committed = std::fs::read_to_string(root().join(file)).expect(file);
        assert!(
            committed.contains(generated.trim()),
            "{file} is not `python -m fleet {what}`'s output: regenerate it"
        );
    }
}

/// The README's law ("Your own controller") is one a user can copy and run: at most 30 lines,
/// and it drives the default scenario to its expect.
#[test]
fn the_readmes_python_law_runs_as_written() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let section = readme
        .split("## Your own controller")
        .nth(1)
        .expect("a \"Your own controller\" section");
    let code = section
        .split("```python\n")
        .nth(1)
        .and_then(|c| c.split("```").next())
        .expect("a python block");
    assert!(code.lines().count() <= 30, "{} lines", code.lines().count());
    let dir = TempDir::new("py-readme");
    std::fs::write(dir.path("my_law.py"), code).unwrap();
    let log = dir.path("readme.mcap");
    let (o, left) = run(
        &dir.0,
        &[
            "run",
            "ch3-formation",
            "--set",
            "control.law=\"python:my_law.py:Slot\"",
            "--out",
            log.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("expect: pass"),
        "{}",
        text(&o)
    );
}

/// `fleet batch --set control.law=…` compares a Python law with a Rust one over seeds: each row
/// names its law and the command that reproduces it names the interpreter.
#[test]
fn a_campaign_compares_a_python_law_with_a_rust_law() {
    let dir = TempDir::new("py-batch");
    let py = python();
    let set = format!(
        "control.law=\"{}\",\"formation\"",
        law("examples/laws/formation.py", "Formation")
    );
    let args = [
        "batch",
        "ch3-formation",
        "--seeds",
        "1",
        "--set",
        &set,
        "--set",
        "duration_s=12",
        "--python",
        &py,
        "--out",
        "camp",
    ];
    let out = fleet_ok(&dir.0, &args);
    let csv = std::fs::read_to_string(dir.path("camp/summary.csv")).expect("summary.csv");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{}", describe(&args, &out));
    assert!(
        rows[0].contains("formation.py:Formation (python)") && rows[0].contains("--python"),
        "{}",
        rows[0]
    );
    assert!(rows.iter().all(|r| r.contains(",pass,")), "{csv}");
}
