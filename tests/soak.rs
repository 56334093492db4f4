//! `fleet soak` at a small size, so the command that backs docs/robustness.md is itself tested:
//! a real fleet passes it, and a run it cannot judge fails it rather than passing by default.

use crate::util::{TempDir, describe, fleet};

#[test]
fn a_small_soak_passes_with_every_process_in_its_table() {
    let dir = TempDir::new("soak-pass");
    // IMPORTANT: 7 s of wall time cannot tell growth from warm-up: on a loaded machine the
    // recorder's buffers (pending ticks under back-pressure, the chunk being compressed) reach
    // their size late in so short a run, by up to ~1.2 MiB. The tolerance here is the command's
    // check, not the soak's verdict on memory, which is docs/robustness.md's 600 s run.
    let args = [
        "soak",
        "--followers",
        "4",
        "--duration",
        "30",
        "--sample-every",
        "0.2",
        "--tolerance-kib",
        "8192",
    ];
    let out = fleet(&dir.0, &args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", describe(&args, &out));
    assert!(text.contains("\nsoak: PASS"), "{}", describe(&args, &out));
    for p in [
        "plant", "channel", "recorder", "agent L", "agent 1", "agent 2", "agent 3", "agent 4",
    ] {
        assert!(
            text.contains(&format!("\n| {p} | ")),
            "no row for {p}:\n{text}"
        );
    }
    assert!(!text.contains("agent 5"), "{text}");
    assert!(
        text.contains("/dev/shm entries") && text.contains("after the run: 0 entries"),
        "{text}"
    );
}

#[test]
fn a_soak_too_short_to_judge_fails() {
    let dir = TempDir::new("soak-short");
    // One sample a minute of a run that lasts seconds: no running phase to judge.
    let args = [
        "soak",
        "--followers",
        "2",
        "--duration",
        "3",
        "--sample-every",
        "60",
    ];
    let out = fleet(&dir.0, &args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{}", describe(&args, &out));
    assert!(
        text.contains("\nsoak: FAIL") && text.contains("samples with every process alive"),
        "{}",
        describe(&args, &out)
    );
    let args = ["soak", "--sample-every", "0"];
    let out = fleet(&dir.0, &args);
    assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
}
