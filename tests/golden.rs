//! Every bundled scenario's outcome, pinned: the digest of each `/plant/vehicles/*/state` topic
//! and every number of its report, against `tests/golden/outcomes.json`. A change that moves code
//! must not move a car; one that means to change an outcome re-records the file (`FLEET_BLESS=1 cargo test --release --test tests
//! golden`) and says why in its commit.

use crate::util::*;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

const GOLDEN: &str = "tests/golden/outcomes.json";

/// FNV-1a, 64 bits: a digest needs no crate, only to change when a byte does.
fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Per state topic: message count and the digest of its payloads in log order.
pub(crate) fn state_digests(log: &std::path::Path) -> Value {
    let mut d: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for (topic, _, data) in messages(log) {
        if topic.starts_with("/plant/vehicles/") && topic.ends_with("/state") {
            let e = d.entry(topic).or_insert((0, 0xcbf2_9ce4_8422_2325));
            e.0 += 1;
            e.1 = fnv1a(e.1, &data);
        }
    }
    Value::Object(
        d.into_iter()
            .map(|(t, (n, h))| (t, json!({"messages": n, "digest": format!("{h:016x}")})))
            .collect(),
    )
}

/// Every leaf of `want` is in `got` at the same place with the same value; `got` may have more.
fn contains(want: &Value, got: &Value, at: &str, diffs: &mut Vec<String>) {
    match (want, got) {
        (Value::Object(w), Value::Object(g)) => {
            for (k, v) in w {
                match g.get(k) {
                    Some(gv) => contains(v, gv, &format!("{at}.{k}"), diffs),
                    None => diffs.push(format!("{at}.{k}: gone (was {v})")),
                }
            }
        }
        (Value::Array(w), Value::Array(g)) if w.len() == g.len() => {
            for (i, (a, b)) in w.iter().zip(g).enumerate() {
                contains(a, b, &format!("{at}[{i}]"), diffs);
            }
        }
        (w, g) if w == g => {}
        (w, g) => diffs.push(format!("{at}: {w} became {g}")),
    }
}

#[test]
fn every_bundled_scenario_keeps_its_outcome() {
    let dir = TempDir::new("golden");
    let path = root().join(GOLDEN);
    let bless = std::env::var_os("FLEET_BLESS").is_some();
    let was: Option<Value> = std::fs::read_to_string(&path)
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    // The scenarios pinned are the file's (the thesis' eight): a large bundled scenario added
    // later is pinned only by a deliberate bless of a file without it, not by every CI run.
    let mut scenarios: Vec<String> = match &was {
        Some(Value::Object(m)) => m.keys().cloned().collect(),
        _ => std::fs::read_dir(root().join("scenarios"))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().to_string())
            .collect(),
    };
    scenarios.sort();
    let mut now = Map::new();
    for name in scenarios {
        // The runs the chapter tests and tests/foxglove.rs read too.
        let run = bundled(&format!("{name}.toml"), &[]);
        now.insert(
            name,
            json!({"states": state_digests(&run.log), "report": report(&dir.0, &run.log)}),
        );
    }
    let now = Value::Object(now);
    if bless {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(&now).unwrap() + "\n").unwrap();
        return;
    }
    let was = was.unwrap_or_else(|| panic!("{GOLDEN} is missing: bless it (FLEET_BLESS=1)"));
    let mut diffs = Vec::new();
    contains(&was, &now, "", &mut diffs);
    assert!(
        diffs.is_empty(),
        "outcomes moved against {GOLDEN}:\n{}",
        diffs.join("\n")
    );
}
