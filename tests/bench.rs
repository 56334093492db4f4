//! `fleet bench` compares like with like: the iceoryx2 fleet, the in-process simulation and the
//! two Unix-socket twins compute the same lock-step and write the same log, so a rate ratio
//! between them is a ratio of transports and process structures, not of work. (Speed itself is
//! measured by `fleet bench`, never asserted here.)

use std::collections::BTreeMap;

use crate::util::{TempDir, fleet_ok, messages};

/// A log's messages per topic, in log-time order, for the topics every side writes each tick.
fn per_tick_topics(path: &std::path::Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let mut by_topic: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for (topic, time, data) in messages(path) {
        // Events and re-assignments are the fleet's alone (the twins leave them out); the scene
        // is drawn from the same truth, but carries the fleet's event colours.
        if topic.starts_with("/events") || topic.starts_with("/assignment") {
            continue;
        }
        by_topic.entry(topic).or_default().push((time, data));
    }
    for v in by_topic.values_mut() {
        v.sort();
    }
    by_topic
}

#[test]
fn the_fleet_the_in_process_run_and_both_socket_twins_write_the_same_log() {
    let dir = TempDir::new("bench-logs");
    let logs = dir.path("logs");
    let logs_arg = logs.to_str().expect("utf-8 path");
    fleet_ok(
        &dir.0,
        &[
            "bench",
            "--followers",
            "3",
            "--duration",
            "0.3",
            "--logs",
            logs_arg,
        ],
    );
    let size = logs.join("3-followers");
    let reference = per_tick_topics(&size.join("inprocess.mcap"));
    assert!(
        reference.len() >= 20
            && reference
                .iter()
                .filter(|(t, _)| t.ends_with("/state") || t.starts_with("/channel/links/"))
                .all(|(_, v)| v.len() == 300),
        "the in-process log holds every tick of the states and links: {:?}",
        reference
            .iter()
            .map(|(t, v)| (t, v.len()))
            .collect::<Vec<_>>()
    );
    for other in ["short.mcap", "split.mcap", "sockets.mcap"] {
        let log = per_tick_topics(&size.join(other));
        assert_eq!(
            log.keys().collect::<Vec<_>>(),
            reference.keys().collect::<Vec<_>>(),
            "{other}: the same topics as the in-process run"
        );
        for (topic, msgs) in &reference {
            let theirs = &log[topic];
            assert_eq!(theirs.len(), msgs.len(), "{other} {topic}: message count");
            let first_diff = msgs.iter().zip(theirs).position(|(a, b)| a != b);
            assert_eq!(first_diff, None, "{other} {topic}: first differing message");
        }
    }
}
