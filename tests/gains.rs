//! Every gain of every law, refused by name when it is not a number: for each law, a bundled
//! scenario of that law, and each key of `[control.gains]` the law reads — defaults included, not
//! only the keys the bundled files write (`agents::control::gain_keys`) — `fleet check <scenario>
//! --set control.gains.<key>=nan`, `=inf` and `=-inf` (for a two-channel gain also `[nan, x]`
//! and `[x, nan]`, x its other default) exits with status 2 and names `control.gains.<key>`.
//!
//! `--set` creates a key the file does not mention (src/overrides.rs), so a default-only gain is
//! set exactly like a written one. A non-numeric gain (a flag, a frame, an exponent pair) is
//! refused as a type error; it is tried too.

use std::path::PathBuf;

use agents::control::{self, gains::GainKey};

use crate::util::{TempDir, describe, fleet, root};

/// One bundled scenario per law of the registry, found by reading `control.law` of each file;
/// a law no bundled scenario runs is tried on the default one (`--set control.law=…`, which
/// [`with_law`] adds), so that a new law is its file and its registry entry alone.
fn scenario_per_law() -> Vec<(&'static str, PathBuf)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    control::LAWS
        .iter()
        .map(|spec| {
            let law = &spec.name;
            let file = files
                .iter()
                .find(|f| {
                    plant::Scenario::load(f)
                        .unwrap_or_else(|e| panic!("{e}"))
                        .control
                        .law
                        == *law
                })
                .cloned()
                .unwrap_or_else(|| root().join("scenarios/ch3-formation.toml"));
            (*law, file)
        })
        .collect()
}

/// `args` with `--set control.law=LAW` after the scenario (a no-op for a file that runs it).
fn with_law(law: &str, args: &[&str]) -> Vec<String> {
    let mut out: Vec<String> = args[..2].iter().map(|a| a.to_string()).collect();
    out.push("--set".into());
    out.push(format!("control.law=\"{law}\""));
    out.extend(args[2..].iter().map(|a| a.to_string()));
    out
}

/// The values to try for `g`: NaN and both infinities, and for a two-channel gain each channel
/// NaN beside a legal other channel.
fn bad_values(g: &GainKey) -> Vec<String> {
    let mut v: Vec<String> = ["nan", "inf", "-inf"].map(String::from).to_vec();
    if g.channels() == 2 {
        let other = |j: usize| {
            g.default
                .as_ref()
                .and_then(|d| d.as_array()?.get(j).cloned())
                .map_or("1.0".to_string(), |x| x.to_string())
        };
        v.push(format!("[nan, {}]", other(1)));
        v.push(format!("[{}, nan]", other(0)));
    }
    v
}

#[test]
fn every_gain_of_every_law_refuses_nan_and_infinities_by_name() {
    let dir = TempDir::new("gains");
    let laws = scenario_per_law();
    let failures: Vec<String> = std::thread::scope(|scope| {
        let jobs: Vec<_> = laws
            .iter()
            .map(|(law, file)| {
                let dir = &dir.0;
                scope.spawn(move || {
                    let keys = control::gain_keys(law);
                    assert!(!keys.is_empty(), "{law}: no gain keys");
                    let file = file.to_string_lossy().to_string();
                    let mut failures = Vec::new();
                    let mut tried = 0;
                    for g in &keys {
                        for value in bad_values(g) {
                            let set = format!("control.gains.{}={value}", g.key);
                            let args =
                                with_law(law, &["check", file.as_str(), "--set", set.as_str()]);
                            let args: Vec<&str> = args.iter().map(String::as_str).collect();
                            let out = fleet(dir, &args);
                            tried += 1;
                            let err = String::from_utf8_lossy(&out.stderr);
                            let named = format!("control.gains.{}", g.key);
                            if out.status.code() != Some(2)
                                || !err.contains(&named)
                                || err.contains("panicked")
                            {
                                failures.push(format!("{law}: {}", describe(&args, &out)));
                            }
                        }
                    }
                    (tried, failures)
                })
            })
            .collect();
        let mut all = Vec::new();
        let mut tried = 0;
        for j in jobs {
            let (n, f) = j.join().expect("a law's thread");
            tried += n;
            all.extend(f);
        }
        assert!(tried > 400, "only {tried} settings tried");
        all
    });
    assert!(
        failures.is_empty(),
        "{} settings not refused by name:\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

/// The list is every key a law accepts: a key outside it is refused as unknown, and each key in
/// it, set to its own default, passes `fleet check`.
#[test]
fn the_key_lists_are_what_the_laws_accept() {
    let dir = TempDir::new("gainkeys");
    for (law, file) in scenario_per_law() {
        let file = file.to_string_lossy().to_string();
        let keys = control::gain_keys(law);
        let args = with_law(
            law,
            &[
                "check",
                file.as_str(),
                "--set",
                "control.gains.no_such_gain=1.0",
            ],
        );
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = fleet(&dir.0, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}", describe(&args, &out));
        for g in &keys {
            assert!(err.contains(g.key), "{law}: `{}` not listed\n{err}", g.key);
        }
        // Every default at once is what the law runs without any gain written.
        let mut args: Vec<String> = with_law(law, &["check", file.as_str()]);
        for g in keys.iter().filter(|g| g.default.is_some()) {
            let d = g
                .default
                .as_ref()
                .map(|d| d.to_string())
                .unwrap_or_default();
            args.push("--set".into());
            args.push(format!("control.gains.{}={d}", g.key));
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = fleet(&dir.0, &args);
        assert!(out.status.success(), "{}", describe(&args, &out));
    }
}
