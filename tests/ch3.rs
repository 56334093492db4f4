//! Chapter 3 (DFTFC) as real multi-process fleets: each of the chapter's outcomes asserted from
//! the run's log alone (`recorder::report::Log`, and `fleet report --json` for the report's own
//! fields), at the bundled 1 ms control period, with the bars the 10 ms runs meet beside them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use recorder::report::Log;

use crate::util::{self, TempDir, bin, describe, messages, report, root};

/// A `fleet run` in flight.
struct Running {
    args: Vec<String>,
    child: Child,
    out: PathBuf,
}

/// `fleet run <scenario file> --out <dir>/<out> [extra…]`, spawned (not waited for).
fn spawn(dir: &Path, scenario: &Path, out: &str, extra: &[&str]) -> Running {
    let out = dir.join(out);
    let mut args = vec![
        "run".to_string(),
        scenario.to_string_lossy().to_string(),
        "--out".into(),
        out.to_string_lossy().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let child = Command::new(bin())
        .args(&args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet");
    Running { args, child, out }
}

/// Wait for a run, assert it succeeded, load its log.
fn finish(r: Running) -> Log {
    let o = r.child.wait_with_output().expect("wait for fleet");
    let a: Vec<&str> = r.args.iter().map(String::as_str).collect();
    assert!(o.status.success(), "{}", describe(&a, &o));
    crate::util::load_log(&r.out)
}

fn bundled(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.toml"))
}

/// The bundled scenario `name` with a 10 ms control period, written into `dir`.
fn at_10ms(dir: &Path, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(bundled(name)).unwrap();
    assert!(
        text.contains("control_period_s = 0.001"),
        "{name} runs at 1 ms"
    );
    let path = dir.join(format!("{name}-10ms.toml"));
    std::fs::write(
        &path,
        text.replace("control_period_s = 0.001", "control_period_s = 0.01"),
    )
    .unwrap();
    path
}

/// Largest RMS position error of the followers in `ids` over [t0, end], m.
fn worst_rms(log: &Log, ids: &[&str], t0: f64) -> f64 {
    ids.iter()
        .map(|v| {
            log.rms_error(v, t0, f64::INFINITY)
                .unwrap_or_else(|| panic!("no error samples of vehicle {v} after {t0} s"))
        })
        .fold(0.0, f64::max)
}

/// Times of the events of `kind` about `vehicle`.
fn times(log: &Log, kind: &str, vehicle: &str) -> Vec<f64> {
    log.events_about(kind, vehicle).map(|e| e.t).collect()
}

/// Vehicles with an `excluded` event.
fn excluded(log: &Log) -> Vec<String> {
    let mut v: Vec<String> = log
        .events_of("excluded")
        .filter_map(|e| e.vehicle.clone())
        .collect();
    v.dedup();
    v
}

fn onset(log: &Log, vehicle: &str) -> f64 {
    let t = times(log, "fault_onset", vehicle);
    assert_eq!(t.len(), 1, "one fault onset on vehicle {vehicle}");
    t[0]
}

/// What ch3-partial-fault must show (for both control periods): the fault detected within
/// `detect_s`, classified partial, nobody excluded, no alarm on the healthy car or before the
/// onset, ≤ 2 cm from 20 s, never closer than 0.3 m. Returns (detection delay, worst RMS over
/// [15 s, end]).
fn partial_fault_holds(log: &Log, detect_s: f64) -> (f64, f64) {
    let t0 = onset(log, "1");
    let detected = times(log, "detected", "1");
    assert!(!detected.is_empty(), "the fault is never detected");
    assert!(
        detected[0] >= t0,
        "alarm before the fault at {} s",
        detected[0]
    );
    let delay = detected[0] - t0;
    assert!(
        delay <= detect_s,
        "detected {delay:.3} s after onset (bar {detect_s} s)"
    );
    assert!(
        times(log, "detected", "2").is_empty(),
        "false alarm on the healthy car"
    );
    assert!(
        excluded(log).is_empty(),
        "nobody is excluded: {:?}",
        excluded(log)
    );
    let classified: Vec<_> = log.events_about("classified", "1").collect();
    assert!(
        classified.iter().all(|e| e.message.starts_with("partial")),
        "{classified:?}"
    );
    let rms20 = worst_rms(log, &["1", "2"], 20.0);
    assert!(
        rms20 <= 0.02,
        "worst follower {:.1} mm RMS from 20 s",
        rms20 * 1e3
    );
    let sep = log
        .min_separation(f64::NEG_INFINITY, f64::INFINITY)
        .unwrap();
    assert!(sep >= 0.3, "cars {sep:.3} m apart");
    (delay, worst_rms(log, &["1", "2"], 15.0))
}

/// ch3-partial-fault, 1 ms: detected within 0.5 s; nobody excluded, no false alarm; ≤ 2 cm RMS
/// from 20 s and at most half of the `--baseline` run's over [15 s, end]; never closer than
/// 0.3 m. The report's `detected_at_s` and `recovered_at_s` are the agent's events.
#[test]
fn ch3_partial_fault_is_detected_and_accommodated() {
    let run = util::bundled("ch3-partial-fault.toml", &[]);
    let (log, base) = (
        run.load(),
        util::bundled("ch3-partial-fault.toml", &["--baseline"]).load(),
    );
    assert_eq!(log.scenario.control.law, "dftfc");
    assert!(base.scenario.control.baseline);

    let (delay, rms15) = partial_fault_holds(&log, 0.5);
    let base15 = worst_rms(&base, &["1", "2"], 15.0);
    println!(
        "ch3-partial-fault: detected {:.3} s after onset; worst RMS over [15 s, end] {:.2} mm \
         (baseline {:.2} mm, ratio {:.2}); from 20 s {:.2} mm",
        delay,
        rms15 * 1e3,
        base15 * 1e3,
        rms15 / base15,
        worst_rms(&log, &["1", "2"], 20.0) * 1e3
    );
    assert!(
        rms15 <= 0.5 * base15,
        "DFTFC {rms15} m vs baseline {base15} m over [15 s, end]"
    );
    // The baseline has no diagnosis at all.
    assert!(base.events_of("detected").next().is_none());
    assert!(excluded(&base).is_empty());

    // Algorithm 3.1 in the log: detected → classified partial → accommodated, health broadcast.
    let t0 = onset(&log, "1");
    let classified = times(&log, "classified", "1");
    let accommodated = times(&log, "accommodated", "1");
    assert_eq!((classified.len(), accommodated.len()), (1, 1));
    assert!(t0 < classified[0] && classified[0] <= accommodated[0]);
    let health = &log.diagnostics["1"];
    let h_end = health.last().unwrap().data.health;
    assert!(
        h_end > 0.4 && h_end < 0.8,
        "vehicle 1 broadcasts health {h_end}"
    );
    let est = health.last().unwrap().data.fault_estimate[0];
    assert!(
        (-0.14..=-0.08).contains(&est),
        "fault estimate {est} N·m for −0.1"
    );
    // The healthy cars slow to match (Fig. 3.5): the formation's time scale drops below 1.
    let kappa = log.diagnostics["2"]
        .last()
        .unwrap()
        .data
        .get("speed_factor")
        .unwrap();
    assert!(kappa < 0.95, "vehicle 2's speed factor {kappa}");

    // The report's fault entry comes from these events.
    let r = report(&run.dir, &run.log);
    let f = &r["faults"][0];
    assert_eq!(f["vehicle"], "1");
    assert!((f["detected_at_s"].as_f64().unwrap() - (t0 + delay)).abs() < 1e-9);
    assert!((f["recovered_at_s"].as_f64().unwrap() - accommodated[0]).abs() < 1e-9);
    assert!(
        r["vehicles"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v["excluded"] == false)
    );
}

/// ch3-severe-fault, 1 ms: vehicle 2 excluded within 2 s of onset, at rest at the end
/// (≤ 0.05 m/s), its motors off; vehicle 1 within 2 cm RMS from 25 s; never closer than 0.3 m.
#[test]
fn ch3_severe_fault_excludes_the_faulty_car() {
    let run = util::bundled("ch3-severe-fault.toml", &[]);
    let log = run.load();
    let t0 = onset(&log, "2");
    let ex = times(&log, "excluded", "2");
    assert_eq!(excluded(&log), vec!["2".to_string()]);
    assert_eq!(ex.len(), 1);
    let after = ex[0] - t0;
    assert!(after <= 2.0, "vehicle 2 excluded {after:.3} s after onset");
    let classified: Vec<_> = log.events_about("classified", "2").collect();
    assert!(
        classified.last().unwrap().message.starts_with("severe"),
        "{classified:?}"
    );
    let last = log.states["2"].last().unwrap();
    assert!(
        last.data.v.abs() <= 0.05,
        "vehicle 2 still at {} m/s",
        last.data.v
    );
    assert!(!last.data.alive, "vehicle 2's motors are off");
    let rms1 = worst_rms(&log, &["1"], 25.0);
    let sep = log
        .min_separation(f64::NEG_INFINITY, f64::INFINITY)
        .unwrap();
    println!(
        "ch3-severe-fault: excluded {after:.3} s after onset; vehicle 1 {:.2} mm RMS from 25 s; \
         vehicle 2 at {:.4} m/s at the end; min separation {sep:.3} m",
        rms1 * 1e3,
        last.data.v
    );
    assert!(rms1 <= 0.02, "vehicle 1 {:.1} mm RMS from 25 s", rms1 * 1e3);
    assert!(sep >= 0.3, "cars {sep:.3} m apart");
    // Vehicle 1 re-assigned itself to the one-car pattern; the report shows the exclusion.
    assert_eq!(log.assignments.len(), 1);
    assert_eq!(log.assignments[0].data.vehicles, vec!["1".to_string()]);
    let r = report(&run.dir, &run.log);
    let v2 = r["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["id"] == "2")
        .unwrap()
        .clone();
    assert_eq!(v2["excluded"], true);
    assert!((v2["excluded_at_s"].as_f64().unwrap() - ex[0]).abs() < 1e-9);
    assert!(
        r["faults"][0]["recovered_at_s"].is_null(),
        "an excluded car does not recover"
    );
}

/// Every permutation of 0..n.
fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for i in 0..=p.len() {
            let mut q = p.clone();
            q.insert(i, n - 1);
            out.push(q);
        }
    }
    out
}

/// ch3-reassignment, 1 ms: exactly one car excluded; every logged re-assignment is optimal for
/// the positions and slots it logged (brute force) and every healthy car logged the same one; the
/// three healthy cars within 2 cm RMS of their new slots from 15 s after the exclusion; never
/// closer than 0.3 m.
#[test]
fn ch3_reassignment_is_optimal_and_the_same_everywhere() {
    let log = util::bundled("ch3-reassignment.toml", &[]).load();
    assert_eq!(
        excluded(&log),
        vec!["3".to_string()],
        "exactly one car excluded"
    );
    let t_ex = times(&log, "excluded", "3")[0];
    assert!(!log.assignments.is_empty(), "no re-assignment logged");
    let cost = |a: &recorder::topics::AssignmentMsg, sigma: &[usize]| -> f64 {
        a.positions
            .iter()
            .zip(sigma)
            .map(|(p, &j)| (p.x - a.slots[j].x).powi(2) + (p.y - a.slots[j].y).powi(2))
            .sum()
    };
    for row in &log.assignments {
        let a = &row.data;
        let n = a.vehicles.len();
        assert_eq!(
            (a.positions.len(), a.slots.len(), a.assigned_slot.len()),
            (n, n, n)
        );
        let sigma: Vec<usize> = a.assigned_slot.iter().map(|&j| j as usize).collect();
        let mine = cost(a, &sigma);
        assert!(
            (mine - a.cost).abs() < 1e-9,
            "logged cost {} vs {mine}",
            a.cost
        );
        let best = permutations(n)
            .iter()
            .map(|p| cost(a, p))
            .fold(f64::INFINITY, f64::min);
        assert!(
            mine <= best + 1e-8,
            "solver {}: cost {mine} > optimum {best}",
            a.solver
        );
    }
    // One re-assignment, solved by each healthy car, identical everywhere.
    let mut solvers: Vec<&str> = log
        .assignments
        .iter()
        .map(|r| r.data.solver.as_str())
        .collect();
    solvers.sort_unstable();
    assert_eq!(solvers, ["1", "2", "4"]);
    let first = &log.assignments[0].data;
    assert_eq!(first.vehicles, ["1", "2", "4"]);
    for r in &log.assignments[1..] {
        let a = &r.data;
        assert_eq!(
            (&a.vehicles, &a.positions, &a.slots, &a.assigned_slot, a.t),
            (
                &first.vehicles,
                &first.positions,
                &first.slots,
                &first.assigned_slot,
                first.t
            )
        );
    }
    assert_eq!(times(&log, "reassigned", "1").len(), 1);
    // Each car holds the slot it was given: its reference is that slot of the pattern.
    for (i, v) in first.vehicles.iter().enumerate() {
        let slot = log.diagnostics[v.as_str()].last().unwrap().data.slot;
        assert_eq!(slot as u32, first.assigned_slot[i], "vehicle {v}");
    }
    let rms = worst_rms(&log, &["1", "2", "4"], t_ex + 15.0);
    let sep = log
        .min_separation(f64::NEG_INFINITY, f64::INFINITY)
        .unwrap();
    println!(
        "ch3-reassignment: vehicle 3 excluded at {t_ex:.3} s; assignment {:?} → slots {:?}, \
         cost {:.4} m²; worst RMS from {:.1} s {:.2} mm; min separation {sep:.3} m",
        first.vehicles,
        first.assigned_slot,
        first.cost,
        t_ex + 15.0,
        rms * 1e3
    );
    assert!(rms <= 0.02, "worst healthy car {:.1} mm RMS", rms * 1e3);
    assert!(sep >= 0.3, "cars {sep:.3} m apart");
}

/// The same three experiments at a 10 ms control period. The observer's filter and threshold
/// follow the period (0.58 Hz, 25 %), so detection is slower: the bars here are those 10 ms
/// meets (detected within 1.5 s, excluded within 3 s), the rest as at 1 ms.
#[test]
fn ch3_at_a_10_ms_control_period() {
    let dir = TempDir::new("ch3-10ms");
    let runs: Vec<Running> = ["ch3-partial-fault", "ch3-severe-fault", "ch3-reassignment"]
        .iter()
        .map(|n| spawn(&dir.0, &at_10ms(&dir.0, n), &format!("{n}.mcap"), &[]))
        .collect();
    let mut logs = runs.into_iter().map(finish);
    let (partial, severe, reassign) = (
        logs.next().unwrap(),
        logs.next().unwrap(),
        logs.next().unwrap(),
    );
    assert_eq!(partial.run.control_period_s, 0.01);
    let (delay, rms15) = partial_fault_holds(&partial, 1.5);
    let t0 = onset(&severe, "2");
    let ex = times(&severe, "excluded", "2");
    assert_eq!(excluded(&severe), ["2"]);
    assert!(
        ex[0] - t0 <= 3.0,
        "excluded {:.3} s after onset",
        ex[0] - t0
    );
    assert!(severe.states["2"].last().unwrap().data.v.abs() <= 0.05);
    assert!(worst_rms(&severe, &["1"], 25.0) <= 0.02);
    assert_eq!(excluded(&reassign), ["3"]);
    let t_ex = times(&reassign, "excluded", "3")[0];
    assert!(worst_rms(&reassign, &["1", "2", "4"], t_ex + 15.0) <= 0.02);
    for log in [&severe, &reassign] {
        assert!(
            log.min_separation(f64::NEG_INFINITY, f64::INFINITY)
                .unwrap()
                >= 0.3
        );
    }
    println!(
        "10 ms: partial detected {delay:.3} s after onset, worst RMS over [15 s, end] {:.2} mm; \
         severe excluded {:.3} s after onset; re-assignment worst RMS {:.2} mm",
        rms15 * 1e3,
        ex[0] - t0,
        worst_rms(&reassign, &["1", "2", "4"], t_ex + 15.0) * 1e3
    );
}

/// The same seed gives the same log, re-assignments included (they are written in a fixed
/// place: after the events of their tick, by solver): a run cut at 22 s, made now, holds exactly
/// the messages of the shared full run up to 21 s (the last second is left out: a shorter run
/// ends there, and says so; so are `/scene/path`, the leader's path drawn over the whole run,
/// and the run's start event at t = 0, which names its length).
#[test]
fn ch3_reassignment_log_is_deterministic() {
    let dir = TempDir::new("ch3-determinism");
    let full = util::bundled("ch3-reassignment.toml", &[]);
    let cut = finish(spawn(
        &dir.0,
        &bundled("ch3-reassignment"),
        "cut.mcap",
        &["--duration", "22"],
    ));
    assert_eq!(
        cut.assignments.len(),
        3,
        "the re-assignment happens within 22 s"
    );
    let early = |path: &Path| -> Vec<(String, u64, Vec<u8>)> {
        messages(path)
            .into_iter()
            .filter(|m| m.1 < 21_000_000_000 && m.0 != "/scene/path")
            .filter(|m| !(m.0.starts_with("/events") && m.1 == 0))
            .collect()
    };
    let (ma, mb) = (early(&full.log), early(&dir.path("cut.mcap")));
    assert_eq!(ma.len(), mb.len());
    for (i, (x, y)) in ma.iter().zip(&mb).enumerate() {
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
