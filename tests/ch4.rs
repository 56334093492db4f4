//! Chapter 4 (FTCC) as real multi-process fleets: each of the chapter's outcomes asserted from
//! the run's log alone.

use recorder::report::Log;

use crate::util::{bundled, report};

/// Every link out of the leader is clean on every logged tick.
fn leader_links_are_clean(log: &Log) {
    let mut seen = 0;
    for (name, rows) in log.links.iter().filter(|(n, _)| n.starts_with("L_")) {
        assert!(!rows.is_empty(), "link {name} has no samples");
        for r in rows {
            assert!(
                !r.data.faded && r.data.delta == 1.0 && r.data.delta_mean == 1.0,
                "leader link {name} faded at t = {}",
                r.data.t
            );
        }
        seen += 1;
    }
    assert!(seen > 0, "no leader link in the log");
}

fn rms(log: &Log, vehicle: &str, t0: f64) -> f64 {
    log.rms_error(vehicle, t0, f64::INFINITY)
        .unwrap_or_else(|| panic!("no error samples of vehicle {vehicle} after {t0} s"))
}

/// ch4-fading (SMC under fading only): every follower within 5 cm RMS from 10 s; both follower
/// links faded with the configured law; the leader's links clean.
#[test]
fn ch4_fading_tracks_within_5_cm() {
    let run = bundled("ch4-fading.toml", &[]);
    let log = run.load();
    assert_eq!(log.scenario.control.law, "ftcc_smc");
    assert_eq!(log.scenario.record.every_ticks, 1);
    for v in ["1", "2"] {
        let e = rms(&log, v, 10.0);
        println!("ch4-fading: follower {v} RMS from 10 s = {:.1} mm", e * 1e3);
        assert!(e <= 0.05, "follower {v}: RMS {e} m from 10 s");
    }
    leader_links_are_clean(&log);
    for link in ["1_2", "2_1"] {
        let d: Vec<f64> = log.links[link].iter().map(|r| r.data.delta).collect();
        every_tick_logged(&log, link);
        assert!(
            log.links[link]
                .iter()
                .all(|r| r.data.faded && r.data.delta_mean == 0.45)
        );
        let (mean, sd) = mean_sd(&d);
        assert!(
            (mean - 0.45).abs() < 0.01 && (sd - 0.05).abs() < 0.005,
            "link {link}: δ mean {mean}, sd {sd}"
        );
    }
    // The report agrees with the log.
    let r = report(&run.dir, &run.log);
    assert_eq!(r["scenario"], "ch4-fading");
}

/// One δ per tick on `link` (`record.every_ticks = 1`), but for what the recorder itself reports
/// lost: on a loaded machine it can fall behind and drop whole ticks, and says so.
fn every_tick_logged(log: &Log, link: &str) {
    let n = log.links[link].len() as u64;
    let lost = log.dropped();
    assert!(
        n + lost >= log.run.ticks && n <= log.run.ticks,
        "link {link}: {n} samples of {} ticks, {lost} reported lost",
        log.run.ticks
    );
    assert!(
        n as f64 >= 0.99 * log.run.ticks as f64,
        "link {link}: only {n} of {} ticks logged",
        log.run.ticks
    );
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// ch4-fading-faults (ITSM under fading and faults), and the same run with `--baseline`: every
/// follower within 5 cm RMS from 13 s; the faulted vehicle 1's RMS over [8 s, end] at most half
/// the baseline's; link 2 → 1's δ after 8 s has mean 0.45 ± 0.03, lies in (0, 1] and varies; it is
/// clean before 8 s; the leader's links are never faded.
#[test]
fn ch4_fading_faults_accommodates_and_halves_the_baseline_error() {
    let run = bundled("ch4-fading-faults.toml", &[]);
    let ft = run.load();
    let base = bundled("ch4-fading-faults.toml", &["--baseline"]).load();
    assert_eq!(ft.scenario.control.law, "ftcc_itsm");
    assert!(!ft.scenario.control.baseline && base.scenario.control.baseline);
    assert_eq!(ft.scenario.record.every_ticks, 1);

    for v in ["1", "2"] {
        let e = rms(&ft, v, 13.0);
        println!(
            "ch4-fading-faults: follower {v} RMS from 13 s = {:.1} mm (baseline {:.1} mm)",
            e * 1e3,
            rms(&base, v, 13.0) * 1e3
        );
        assert!(e <= 0.05, "follower {v}: RMS {e} m from 13 s");
    }
    let (with, without) = (rms(&ft, "1", 8.0), rms(&base, "1", 8.0));
    println!(
        "vehicle 1 RMS over [8 s, end]: {:.1} mm with the fault terms, {:.1} mm without",
        with * 1e3,
        without * 1e3
    );
    assert!(
        with <= 0.5 * without,
        "vehicle 1: {with} m with the fault terms, {without} m without"
    );

    // Each of the four faults of vehicle 1 at 8 s is reported with its own kind.
    let r = report(&run.dir, &run.log);
    let mut kinds: Vec<(String, String)> = r["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .map(|f| {
            (
                f["channel"].as_str().unwrap_or_default().to_string(),
                f["kind"].as_str().unwrap_or_default().to_string(),
            )
        })
        .collect();
    kinds.sort();
    let want: Vec<(String, String)> = [
        ("drive", "additive"),
        ("drive", "multiplicative"),
        ("steering", "additive"),
        ("steering", "multiplicative"),
    ]
    .iter()
    .map(|(c, k)| (c.to_string(), k.to_string()))
    .collect();
    assert_eq!(kinds, want, "reported faults");

    for log in [&ft, &base] {
        leader_links_are_clean(log);
        let rows = &log.links["2_1"];
        every_tick_logged(log, "2_1");
        let before: Vec<_> = rows.iter().filter(|r| r.data.t < 8.0 - 1e-9).collect();
        assert!(
            !before.is_empty() && before.iter().all(|r| !r.data.faded && r.data.delta == 1.0),
            "link 2_1 faded before 8 s"
        );
        let after: Vec<f64> = rows
            .iter()
            .filter(|r| r.data.t >= 8.0 - 1e-9)
            .map(|r| r.data.delta)
            .collect();
        assert!(
            rows.iter()
                .filter(|r| r.data.t >= 8.0 - 1e-9)
                .all(|r| r.data.faded && r.data.delta_mean == 0.45)
        );
        let (mean, sd) = mean_sd(&after);
        println!(
            "link 2_1 after 8 s: {} samples, δ mean {mean:.5}, sd {sd:.5}, range [{:.4}, {:.4}]",
            after.len(),
            after.iter().copied().fold(1.0, f64::min),
            after.iter().copied().fold(0.0, f64::max)
        );
        assert!((mean - 0.45).abs() <= 0.03, "δ mean {mean}");
        assert!(
            after.iter().all(|d| *d > 0.0 && *d <= 1.0),
            "δ outside (0, 1]"
        );
        assert!(
            sd > 0.04 && sd < 0.06,
            "δ does not vary as configured: sd {sd}"
        );
        // Link 1 → 2 is not faded in this scenario.
        assert!(
            log.links["1_2"]
                .iter()
                .all(|r| !r.data.faded && r.data.delta == 1.0)
        );
    }
    assert!(ft.min_separation(0.0, f64::INFINITY).unwrap() > 0.3);
}
