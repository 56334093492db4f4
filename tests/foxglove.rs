//! Every bundled scenario's log, opened as a user opens it: in Foxglove Studio 1.48 (the last
//! open-source build) in headless chromium, with the layout `fleet run` wrote beside it
//! (`tests/foxglove/open-studio.mjs` drives it).
//!
//! Ignored by a plain `cargo test`: `tests/run.sh` runs it on its own after the rest of the
//! suite, so that Foxglove's page loads (tens of seconds each on two cores) do not compete with
//! the fleets of other tests. Screenshots are kept in `target/foxglove/`; the README's is
//! `target/foxglove/ch3-reassignment.png`.

use std::process::Command;

use std::time::Duration;

use crate::util::{TempDir, bin, bundled, foxglove_dir, root};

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

/// A running fleet's live view (`fleet run --live`), opened as a user opens it: Foxglove Studio
/// 1.48 in headless chromium connects over the Foxglove WebSocket protocol (it offers only
/// `foxglove.websocket.v1`), with the layout of an earlier run of the scenario, lists the run's
/// topics, and its 3D panel moves with the cars (`tests/foxglove/open-live.mjs`). The screenshot
/// is `target/foxglove/live-ch3-reassignment.png`.
#[test]
#[ignore = "run by tests/run.sh on its own: a real Foxglove in headless chromium"]
fn a_live_run_opens_in_foxglove_and_its_cars_move() {
    let dir = TempDir::new("foxglove-live");
    let shots = root().join("target/foxglove");
    std::fs::create_dir_all(&shots).unwrap();
    let layout = bundled("ch3-reassignment.toml", &[])
        .dir
        .join("ch3-reassignment.layout.json");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    // Long enough for Studio to start on a busy machine; ended by Ctrl-C once it has looked.
    let mut run = Command::new(bin())
        .current_dir(&dir.0)
        .args(["run", "ch3-reassignment", "--realtime", "--duration", "120"])
        .args(["--live", &addr, "--out", "live.mcap"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let shot = shots.join("live-ch3-reassignment.png");
    let out = Command::new("node")
        .arg(foxglove_dir().join("open-live.mjs"))
        .arg(format!("ws://{addr}"))
        .arg(&layout)
        .arg(&shot)
        .env("FOXGLOVE_LIVE_TIMEOUT_S", "90")
        .output()
        .expect("node");
    // SAFETY: kill(2) on our own child: Ctrl-C, which ends the run and finishes its log.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = run.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the run did not end on Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(run.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let result: serde_json::Value = stdout
        .lines()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!(
                "no result from open-live.mjs:\n{stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    eprintln!("live: {result}");
    assert!(
        out.status.success() && result["ok"] == true,
        "Foxglove did not show the live run: {result}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        status.code(),
        Some(130),
        "Ctrl-C ends the run with 130: {stderr}"
    );
    assert!(
        stderr.contains(&format!("live view on ws://{addr}: 1 client connections")),
        "the launcher's line: {stderr}"
    );
}
