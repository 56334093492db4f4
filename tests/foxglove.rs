//! Every bundled scenario's log, opened as a user opens it: in Foxglove Studio 1.48 (the last
//! open-source build) in headless chromium, with the layout `fleet run` wrote beside it
//! (`tests/foxglove/open-studio.mjs` drives it).
//!
//! Ignored by a plain `cargo test`: `tests/run.sh` runs it on its own after the rest of the
//! suite, so that Foxglove's page loads (tens of seconds each on two cores) do not compete with
//! the fleets of other tests. Screenshots are kept in `target/foxglove/`; the README's is
//! `target/foxglove/ch3-reassignment.png`.

use std::process::Command;

use crate::util::{TempDir, bundled, foxglove_dir, root};

/// The bundled scenarios (`fleet scenarios`).
const BUNDLED: [&str; 8] = [
    "ch3-formation",
    "ch3-partial-fault",
    "ch3-severe-fault",
    "ch3-reassignment",
    "ch4-fading",
    "ch4-fading-faults",
    "ch5-fading-disturbance",
    "ch5-figure8",
];

#[test]
#[ignore = "run by tests/run.sh on its own: a real Foxglove in headless chromium"]
fn every_bundled_scenario_opens_in_foxglove_with_its_layout() {
    let dir = TempDir::new("foxglove");
    let shots = root().join("target/foxglove");
    std::fs::create_dir_all(&shots).unwrap();
    let mut manifest = Vec::new();
    for name in BUNDLED {
        // The same runs as the rest of the suite's (made now if this runs alone).
        let run = bundled(&format!("{name}.toml"), &[]);
        assert!(
            run.stdout.contains(&format!("layout: {name}.layout.json")),
            "fleet run names the layout it wrote:\n{}",
            run.stdout
        );
        manifest.push(serde_json::json!({
            "mcap": run.log,
            "layout": run.dir.join(format!("{name}.layout.json")),
            "screenshot": shots.join(format!("{name}.png")),
        }));
    }
    let manifest_path = dir.path("manifest.json");
    std::fs::write(&manifest_path, serde_json::to_vec(&manifest).unwrap()).unwrap();

    let out = Command::new("node")
        .arg(foxglove_dir().join("open-studio.mjs"))
        .arg(&manifest_path)
        // A log takes 35-60 s here (two page loads); room for a slower or busier machine.
        .env("FOXGLOVE_LOG_TIMEOUT_S", "180")
        .output()
        .expect("node");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let results: Vec<serde_json::Value> = stdout
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert_eq!(
        results.len(),
        BUNDLED.len(),
        "one result per log:\n{stdout}\n{stderr}"
    );
    let mut failures = Vec::new();
    for (name, r) in BUNDLED.iter().zip(&results) {
        let problems = r["problems"]["count"].as_u64();
        let console = r["consoleErrors"].as_array().map_or(usize::MAX, Vec::len);
        let drawn: Vec<u64> = r["threeD"]
            .as_array()
            .map(|a| a.iter().filter_map(|p| p["diffPixels"].as_u64()).collect())
            .unwrap_or_default();
        let plots = r["plots"].as_array().cloned().unwrap_or_default();
        let empty: Vec<&str> = plots
            .iter()
            .filter(|p| p["ok"] != true)
            .filter_map(|p| p["panel"].as_str())
            .collect();
        eprintln!(
            "{name}: ready {}, problems {problems:?}, console errors {console}, 3D pixels {drawn:?}, \
             plots {} ({} empty), {} s",
            r["ready"],
            plots.len(),
            empty.len(),
            r["seconds"]
        );
        let ok = r["ok"] == true
            && r["ready"] == true
            && problems == Some(0)
            && console == 0
            && !drawn.is_empty()
            && drawn.iter().all(|&d| d > 200)
            && plots.len() >= 2
            && empty.is_empty();
        if !ok {
            failures.push(format!("{name}: {r}"));
        }
    }
    assert!(
        failures.is_empty(),
        "logs Foxglove does not show as it should:\n{}\n--- stderr:\n{stderr}",
        failures.join("\n")
    );
}
