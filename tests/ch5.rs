//! Chapter 5 (AFTCC) as real multi-process fleets, each of the chapter's outcomes asserted
//! from the run's log alone; and the adaptive gain over a run ten times as long, in process.

use plant::Scenario;
use recorder::report::Log;

use crate::util::{bundled, root};

fn rms(log: &Log, vehicle: &str, t0: f64) -> f64 {
    log.rms_error(vehicle, t0, f64::INFINITY)
        .unwrap_or_else(|| panic!("no error samples of vehicle {vehicle} after {t0} s"))
}

/// Every follower within 5 cm RMS from 10 s, and the whole scene (every car, every logged tick)
/// within about 1.5 m of the origin.
fn tracks_near_the_origin(log: &Log, what: &str) {
    for v in ["1", "2", "3"] {
        let e = rms(log, v, 10.0);
        println!("{what}: follower {v} RMS from 10 s = {:.1} mm", e * 1e3);
        assert!(e <= 0.05, "{what}: follower {v} RMS {e} m from 10 s");
    }
    let far = log
        .states
        .values()
        .flatten()
        .map(|r| r.data.x.hypot(r.data.y))
        .fold(0.0, f64::max);
    println!("{what}: farthest car from the origin {far:.3} m");
    assert!(far <= 1.6, "{what}: a car went {far} m from the origin");
}

/// The links out of F1 (to F2 and F3) are faded on every tick, δ in (0, 1] and varying around
/// δ* = 0.45; the leader's link to F1 is clean on every tick.
fn links_out_of_f1_faded_leader_clean(log: &Log) {
    for link in ["1_2", "1_3"] {
        let rows = &log.links[link];
        assert!(
            rows.len() as f64 >= 0.99 * log.run.ticks as f64,
            "link {link}: {} samples",
            rows.len()
        );
        assert!(
            rows.iter()
                .all(|r| r.data.faded && r.data.delta_mean == 0.45),
            "link {link} not faded throughout"
        );
        let d: Vec<f64> = rows.iter().map(|r| r.data.delta).collect();
        assert!(
            d.iter().all(|x| *x > 0.0 && *x <= 1.0),
            "link {link}: δ outside (0, 1]"
        );
        let n = d.len() as f64;
        let mean = d.iter().sum::<f64>() / n;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        println!(
            "link {link}: {} samples, δ mean {mean:.4}, sd {sd:.4}",
            d.len()
        );
        assert!(
            (mean - 0.45).abs() < 0.01 && (sd - 0.05).abs() < 0.01,
            "link {link}: δ mean {mean}, sd {sd}"
        );
    }
    let rows = &log.links["L_1"];
    assert!(!rows.is_empty());
    assert!(
        rows.iter()
            .all(|r| !r.data.faded && r.data.delta == 1.0 && r.data.delta_mean == 1.0),
        "the leader's link to F1 is faded"
    );
    assert!(
        !log.links.keys().any(|k| k == "L_2" || k == "L_3"),
        "F2 or F3 hears the leader"
    );
}

/// `/agents/<id>/diagnostics` carries s, σ and the switching term of each follower, by name.
fn diagnostics_name_the_adaptation(log: &Log) {
    for v in ["1", "2", "3"] {
        let rows = &log.diagnostics[v];
        let last = &rows.last().expect("diagnostics").data;
        for name in ["s_v", "s_w", "sigma_v", "sigma_w", "switch_v", "switch_w"] {
            assert!(
                last.get(name).is_some_and(f64::is_finite),
                "follower {v}: no `{name}` in {:?}",
                last.values
            );
        }
        let sigma = rows
            .iter()
            .filter_map(|r| r.data.get("sigma_v"))
            .fold(0.0, f64::max);
        println!(
            "follower {v}: largest σ_v {sigma:.3} m/s², last {:.3}",
            last.get("sigma_v").unwrap()
        );
        assert!(
            sigma > 0.0 && sigma <= 0.5 + 1e-9,
            "follower {v}: σ_v up to {sigma}"
        );
    }
}

/// ch5-figure8 (section 5.4), and the same run with `--baseline`: every follower within 5 cm RMS
/// from 10 s and the scene within ~1.5 m of the origin; F2's RMS over [5 s, end] at most half the
/// baseline's; F1's outgoing links faded, the leader's link clean; the adaptation in the log.
#[test]
fn ch5_figure8_tracks_and_halves_the_faulted_followers_baseline_error() {
    let log = bundled("ch5-figure8.toml", &[]).load();
    let base = bundled("ch5-figure8.toml", &["--baseline"]).load();
    assert_eq!(log.scenario.control.law, "aftcc");
    assert!(!log.scenario.control.baseline && base.scenario.control.baseline);
    tracks_near_the_origin(&log, "ch5-figure8");
    let (with, without) = (rms(&log, "2", 5.0), rms(&base, "2", 5.0));
    println!(
        "F2 RMS over [5 s, end]: {:.1} mm adaptive, {:.1} mm constant gain",
        with * 1e3,
        without * 1e3
    );
    assert!(
        with <= 0.5 * without,
        "F2: {with} m adaptive, {without} m with the constant gain"
    );
    links_out_of_f1_faded_leader_clean(&log);
    diagnostics_name_the_adaptation(&log);
    // The baseline's gain never moves.
    for v in ["1", "2", "3"] {
        assert!(
            base.diagnostics[v]
                .iter()
                .all(|r| r.data.get("sigma_v") == Some(0.1))
        );
    }
}

/// ch5-fading-disturbance (section 5.3.1): fading and disturbances, no actuator fault.
#[test]
fn ch5_fading_disturbance_tracks_within_5_cm() {
    let log = bundled("ch5-fading-disturbance.toml", &[]).load();
    assert_eq!(log.scenario.control.law, "aftcc");
    assert!(log.scenario.faults.is_empty() && log.scenario.disturbances.len() == 3);
    tracks_near_the_origin(&log, "ch5-fading-disturbance");
    links_out_of_f1_faded_leader_clean(&log);
    diagnostics_name_the_adaptation(&log);
}

/// σ_i stays bounded over a run ten times ch5-figure8's length: for every follower and channel,
/// σ over the second half never exceeds what it reached over [T/10, T/2] (plus 10 %), and the
/// last quarter's mean is no higher than the second quarter's (plus 10 %): no drift.
#[test]
fn ch5_sigma_stays_bounded_over_ten_scenario_lengths() {
    let path = root().join("scenarios/ch5-figure8.toml");
    let mut s = Scenario::load(&path).unwrap();
    s.duration_s *= 10.0;
    let t_end = s.duration_s;
    let names = agents::control::diagnostic_names("aftcc");
    let ix = ["sigma_v", "sigma_w"].map(|n| names.iter().position(|x| *x == n).unwrap());
    // Per follower and channel: max over [T/10, T/2], max over [T/2, T], mean over the second and
    // the last quarter.
    let mut stats = [[[0.0f64; 4]; 2]; 3];
    let mut counts = [0u64; 2];
    fleet::inprocess::simulate(&s, |v| {
        let q = v.t / t_end;
        for id in 1..=3 {
            for (c, &k) in ix.iter().enumerate() {
                let x = v.outputs[id].diag[k];
                let st = &mut stats[id - 1][c];
                assert!(
                    x.is_finite() && x >= 0.0,
                    "σ not finite or negative at t = {}",
                    v.t
                );
                if (0.1..0.5).contains(&q) {
                    st[0] = st[0].max(x);
                } else if q >= 0.5 {
                    st[1] = st[1].max(x);
                }
                if (0.25..0.5).contains(&q) {
                    st[2] += x;
                } else if q >= 0.75 {
                    st[3] += x;
                }
            }
        }
        if (0.25..0.5).contains(&q) {
            counts[0] += 1;
        } else if q >= 0.75 {
            counts[1] += 1;
        }
    })
    .unwrap();
    for (id, per) in stats.iter().enumerate() {
        for (c, st) in per.iter().enumerate() {
            let (early, late) = (st[2] / counts[0] as f64, st[3] / counts[1] as f64);
            println!(
                "follower {} σ[{c}]: max {:.3} over [T/10, T/2], {:.3} over [T/2, T]; mean {early:.3} over the second \
                 quarter, {late:.3} over the last",
                id + 1,
                st[0],
                st[1]
            );
            assert!(
                st[1] <= 1.1 * st[0] + 1e-6,
                "follower {} σ[{c}] grew: {} then {}",
                id + 1,
                st[0],
                st[1]
            );
            assert!(
                late <= 1.1 * early + 1e-6,
                "follower {} σ[{c}] drifts: {early} then {late}",
                id + 1
            );
        }
    }
}
