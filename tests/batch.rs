//! `fleet batch` campaigns and `--set` as their users run them: real fleets, the files they
//! leave (summary.csv, aggregate.csv, aggregate.json), bad keys refused before any run, and
//! `[[draws]]` resolved deterministically. Runs are shortened with `--set duration_s` where the
//! assertion allows, so the file stays well under a minute on 2 cores.

use std::collections::BTreeMap;
use std::path::Path;

use plant::Scenario;

use crate::util::{TempDir, describe, fleet, fleet_ok, root};

/// RFC 4180 CSV: quoted fields may hold commas, doubled quotes and line breaks.
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let (mut rows, mut row, mut field) = (Vec::new(), Vec::new(), String::new());
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\r') => {}
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    assert!(!quoted, "unterminated quote");
    if !field.is_empty() || !row.is_empty() {
        row.push(field);
        rows.push(row);
    }
    rows
}

/// The CSV at `path` as (header, rows as column → value).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<BTreeMap<String, String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut rows = parse_csv(&text);
    let header = rows.remove(0);
    let maps = rows
        .into_iter()
        .map(|r| {
            assert_eq!(
                r.len(),
                header.len(),
                "a row with the wrong number of fields"
            );
            header.iter().cloned().zip(r).collect()
        })
        .collect();
    (header, maps)
}

fn scenario(name: &str) -> String {
    root()
        .join("scenarios")
        .join(format!("{name}.toml"))
        .to_string_lossy()
        .to_string()
}

/// Eight seeds of ch4-fading-faults (cut to 14 s, one second past its `settle_s`): eight rows
/// and a header, one status each, the aggregate printed and saved with the success rate the
/// rows give, and the logs gone.
#[test]
fn batch_of_eight_seeds_summarises_and_aggregates() {
    let dir = TempDir::new("batch-eight");
    let s = scenario("ch4-fading-faults");
    let args = [
        "batch",
        &s,
        "--seeds",
        "8",
        "--set",
        "duration_s=14",
        "--out",
        "camp",
    ];
    let out = fleet_ok(&dir.0, &args);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let (header, rows) = read_csv(&dir.path("camp/summary.csv"));
    assert_eq!(rows.len(), 8, "{}", describe(&args, &out));
    assert_eq!(
        &header[..4],
        ["seed", "duration_s", "status", "reason"],
        "{header:?}"
    );
    for col in [
        "v1_rms_error_m",
        "v2_final_error_m",
        "min_separation_m",
        "fault0_onset_s",
        "command",
    ] {
        assert!(
            header.iter().any(|h| h == col),
            "no column {col}: {header:?}"
        );
    }
    let seeds: Vec<&str> = rows.iter().map(|r| r["seed"].as_str()).collect();
    assert_eq!(seeds, ["1", "2", "3", "4", "5", "6", "7", "8"]);
    let passes = rows.iter().filter(|r| r["status"] == "pass").count();
    for r in &rows {
        assert!(
            ["pass", "fail"].contains(&r["status"].as_str()),
            "seed {}: {} {}",
            r["seed"],
            r["status"],
            r["reason"]
        );
        assert_eq!(r["status"] == "fail", !r["reason"].is_empty());
        assert!(r["v1_rms_error_m"].parse::<f64>().unwrap() > 0.0);
        assert!(
            r["command"].starts_with("fleet run ")
                && r["command"].contains(&format!("--seed {}", r["seed"]))
                && r["command"].contains("--set duration_s=14"),
            "{}",
            r["command"]
        );
    }
    let rate = passes as f64 / 8.0;
    let (_, agg) = read_csv(&dir.path("camp/aggregate.csv"));
    assert_eq!(agg.len(), 1);
    assert_eq!(agg[0]["runs"], "8");
    assert_eq!(agg[0]["pass"], passes.to_string());
    assert!((agg[0]["success_rate"].parse::<f64>().unwrap() - rate).abs() < 1e-12);
    let mean_rms: f64 = rows
        .iter()
        .map(|r| r["v1_rms_error_m"].parse::<f64>().unwrap())
        .sum::<f64>()
        / 8.0;
    let agg_rms: f64 = agg[0]["v1_rms_error_m_mean"].parse().unwrap();
    assert!((agg_rms - mean_rms).abs() <= 1e-12 * mean_rms.max(1.0));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path("camp/aggregate.json")).unwrap())
            .unwrap();
    assert_eq!(json[0]["runs"], 8);
    assert!((json[0]["success_rate"].as_f64().unwrap() - rate).abs() < 1e-12);
    assert!(
        stdout.contains(&format!("{:.1}%", 100.0 * rate)) && stdout.contains("duration_s=14"),
        "the aggregate is printed:\n{stdout}"
    );
    let logs: Vec<_> = std::fs::read_dir(dir.path("camp/logs")).unwrap().collect();
    assert!(logs.is_empty(), "logs left without --keep-logs: {logs:?}");
    println!("8 seeds of ch4-fading-faults (14 s): {passes} pass\n{stdout}");
}

/// Two values of one key give two rows per seed; a run too short for `settle_s` fails the RMS
/// criterion by name, and its row's command re-runs it by hand to the same verdict. A key the
/// scenario does not have ends the campaign before any run, naming the key.
#[test]
fn batch_set_crosses_values_and_refuses_bad_keys() {
    let dir = TempDir::new("batch-set");
    let s = scenario("ch4-fading-faults");
    let args = [
        "batch",
        &s,
        "--seeds",
        "2",
        "--set",
        "duration_s=9,14",
        "--out",
        "camp",
        "--keep-logs",
    ];
    let out = fleet_ok(&dir.0, &args);
    let (_, rows) = read_csv(&dir.path("camp/summary.csv"));
    assert_eq!(rows.len(), 4, "{}", describe(&args, &out));
    let cells: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (r["duration_s"].as_str(), r["seed"].as_str()))
        .collect();
    assert_eq!(cells, [("9", "1"), ("9", "2"), ("14", "1"), ("14", "2")]);
    for r in rows.iter().filter(|r| r["duration_s"] == "9") {
        // settle_s = 13 s: a 9 s run has no error samples to judge.
        assert_eq!(r["status"], "fail");
        assert!(r["reason"].contains("max_rms_error_m"), "{}", r["reason"]);
    }
    let (_, agg) = read_csv(&dir.path("camp/aggregate.csv"));
    assert_eq!(agg.len(), 2);
    assert_eq!(
        (agg[0]["duration_s"].as_str(), agg[0]["pass"].as_str()),
        ("9", "0")
    );
    assert!(agg[0]["failed_criteria"].contains("max_rms_error_m=2"));
    assert_eq!(std::fs::read_dir(dir.path("camp/logs")).unwrap().count(), 4);

    // The failed row, re-run by hand with its own command, fails the same way.
    let cmd: Vec<&str> = rows[0]["command"].split(' ').collect();
    assert_eq!(cmd[0], "fleet");
    let again = fleet_ok(&dir.0, &cmd[1..]);
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(
        text.contains("expect: FAIL") && text.contains("max_rms_error_m"),
        "{text}"
    );

    for (bad, named) in [
        ("control.gains.alpha=1,2", "alpha"),
        ("nonsense.key=1", "nonsense"),
        ("fading.3.sigma=0.1", "fading"),
        ("duration_s=fast", "duration_s"),
    ] {
        let args = ["batch", &s, "--seeds", "2", "--set", bad, "--out", "bad"];
        let out = fleet(&dir.0, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
        assert!(err.contains(named), "the error names `{named}`: {err}");
        assert!(!dir.path("bad/summary.csv").exists(), "a run started");
    }
}

/// The partial-fault scenario with its fault drawn: onset in [10, 20] s, size in
/// [−0.12, −0.08] N·m, car 1 or 2.
fn draws_scenario(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario("ch3-partial-fault")).unwrap();
    let (head, expect) = text.split_at(text.find("[expect]").unwrap());
    let path = dir.join("drawn.toml");
    std::fs::write(
        &path,
        format!(
            "{head}[[draws]]\nfaults = [0]\nstart_s = [10.0, 20.0]\nvehicle = [1, 2]\n\
             signal = {{ constant = [-0.12, -0.08] }}\n\n{expect}"
        ),
    )
    .unwrap();
    path
}

/// `[[draws]]` resolve when the scenario is loaded: the same seed gives the same faults, other
/// seeds other faults, every value within its range; a campaign runs exactly those; a bad
/// range is refused naming its key.
#[test]
fn draws_resolve_deterministically_within_their_ranges() {
    let dir = TempDir::new("batch-draws");
    let path = draws_scenario(&dir.0);
    let resolved = |seed: u64| {
        let mut s = Scenario::load(&path).unwrap();
        s.seed = seed;
        s.resolve_draws(&path).unwrap();
        s.faults[0].clone()
    };
    assert_eq!(resolved(1), resolved(1));
    assert_eq!(Scenario::load(&path).unwrap().faults[0], resolved(1));
    let faults: Vec<_> = (1..=20).map(resolved).collect();
    for f in &faults {
        assert!((10.0..=20.0).contains(&f.start_s), "onset {}", f.start_s);
        assert!(
            (-0.12..=-0.08).contains(&f.signal.constant),
            "size {}",
            f.signal.constant
        );
        assert!([1, 2].contains(&f.vehicle));
        assert_eq!(f.kind, plant::scenario::FaultKind::Additive);
    }
    assert_ne!(faults[0], faults[1], "seeds 1 and 2 drew the same fault");
    for v in [1, 2] {
        assert!(
            faults.iter().any(|f| f.vehicle == v),
            "vehicle {v} never drawn in 20 seeds"
        );
    }

    // The campaign's rows show the same draws (runs cut to 0.3 s: only the draw matters here).
    let p = path.to_string_lossy().to_string();
    let args = [
        "batch",
        &p,
        "--seeds",
        "3",
        "--set",
        "duration_s=0.3",
        "--out",
        "camp",
    ];
    let out = fleet_ok(&dir.0, &args);
    let (_, rows) = read_csv(&dir.path("camp/summary.csv"));
    assert_eq!(rows.len(), 3, "{}", describe(&args, &out));
    for (r, f) in rows.iter().zip(&faults) {
        assert_eq!(r["draw0_vehicle"], f.vehicle.to_string());
        assert_eq!(r["draw0_start_s"].parse::<f64>().unwrap(), f.start_s);
        assert_eq!(
            r["draw0_signal_constant"].parse::<f64>().unwrap(),
            f.signal.constant
        );
    }

    // `fleet check --seed N` prints what seed N draws, without running anything.
    let out = fleet_ok(&dir.0, &["check", &p, "--seed", "2"]);
    let text = String::from_utf8_lossy(&out.stdout);
    let f = &faults[1];
    let want = format!(
        "faults[0]: vehicle {}, drive, additive from {:.3} s (drawn by draws[0], seed 2): constant {:.4}",
        f.vehicle, f.start_s, f.signal.constant
    );
    assert!(text.contains(&want), "{text}\nwanted: {want}");

    let text = std::fs::read_to_string(&path).unwrap();
    for (from, to, key) in [
        (
            "start_s = [10.0, 20.0]",
            "start_s = [20.0, 10.0]",
            "draws[0].start_s",
        ),
        ("vehicle = [1, 2]", "vehicle = [1, 7]", "draws[0].vehicle"),
        ("faults = [0]", "faults = [4]", "draws[0].faults"),
        ("signal = { constant", "signal = { size", "size"),
    ] {
        let bad = dir.path("bad.toml");
        std::fs::write(&bad, text.replace(from, to)).unwrap();
        let b = bad.to_string_lossy().to_string();
        let out = fleet(&dir.0, &["check", &b]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(key), "{to}: the error names `{key}`: {err}");
    }
}
