//! The verdict of a run against its scenario's `[expect]` criteria.

use plant::bus::{parse_vehicle, vehicle_name};

use super::summary::{Report, VehicleReport, VehicleRole};

/// The criteria of `expect` that the run of `r` failed, one line each, each starting with the
/// criterion's key (`max_rms_error_m: …`); empty when it passed every one (see
/// [`plant::scenario::Expect`] for what each means). The one verdict of `fleet run`,
/// `fleet batch` and the tests, so that they can never disagree about a run.
///
/// A criterion that cannot be evaluated fails: a follower without error samples after
/// `settle_s` has not shown it tracks, and a fault that was never detected was not detected in
/// time.
pub fn check(r: &Report, expect: &plant::scenario::Expect) -> Vec<String> {
    use plant::scenario::Excluded;
    let mut fails = Vec::new();
    let followers: Vec<&VehicleReport> = r
        .vehicles
        .iter()
        .filter(|v| v.role == VehicleRole::Follower)
        .collect();
    let in_formation = || followers.iter().filter(|v| !v.excluded);
    let bound =
        |fails: &mut Vec<String>, key: &str, what: &str, max: f64, x: Option<f64>, v: &str| {
            match x {
                None => fails.push(format!(
                    "{key}: vehicle {v} has no {what} (no error samples{})",
                    if key == "max_rms_error_m" {
                        format!(" after settle_s = {} s", expect.settle_s)
                    } else {
                        String::new()
                    }
                )),
                // A NaN fails too: it is no evidence of tracking.
                Some(x) if x.is_nan() || x > max => {
                    fails.push(format!("{key}: vehicle {v} {what} {x:.4} m > {max} m"))
                }
                Some(_) => {}
            }
        };
    if let Some(max) = expect.max_rms_error_m {
        for v in in_formation() {
            let what = format!("RMS error after {} s", expect.settle_s);
            bound(
                &mut fails,
                "max_rms_error_m",
                &what,
                max,
                v.rms_error_m,
                &v.id,
            );
        }
    }
    if let Some(max) = expect.max_final_error_m {
        for v in in_formation() {
            bound(
                &mut fails,
                "max_final_error_m",
                "final error",
                max,
                v.final_error_m,
                &v.id,
            );
        }
    }
    if let (Some(min), Some(sep)) = (expect.min_separation_m, r.min_separation_m)
        && (sep.is_nan() || sep < min)
    {
        fails.push(format!(
            "min_separation_m: cars came within {sep:.3} m < {min} m"
        ));
    }
    let excluded: Vec<&str> = followers
        .iter()
        .filter(|v| v.excluded)
        .map(|v| v.id.as_str())
        .collect();
    let mut faulty: Vec<&str> = r.faults.iter().map(|f| f.vehicle.as_str()).collect();
    faulty.sort_unstable_by_key(|v| (parse_vehicle(v), v.to_string()));
    faulty.dedup();
    if let Some(want) = &expect.excluded {
        let (want, what): (Vec<String>, &str) = match want {
            Excluded::These(ids) => {
                let mut ids = ids.clone();
                ids.sort_unstable();
                ids.dedup();
                (ids.into_iter().map(vehicle_name).collect(), "")
            }
            Excluded::Faulty(_) => (
                faulty.iter().map(|v| v.to_string()).collect(),
                " (the faulty ones)",
            ),
        };
        let mut got: Vec<String> = excluded.iter().map(|v| v.to_string()).collect();
        got.sort_unstable_by_key(|v| (parse_vehicle(v), v.clone()));
        if got != want {
            fails.push(format!(
                "excluded: vehicles [{}] excluded, expected exactly [{}]{what}",
                got.join(", "),
                want.join(", ")
            ));
        }
    }
    if let Some(max) = expect.max_exclusions
        && excluded.len() > max
    {
        fails.push(format!(
            "max_exclusions: {} vehicles excluded ([{}]) > {max}",
            excluded.len(),
            excluded.join(", ")
        ));
    }
    if let Some(max) = expect.max_detection_s {
        // Faults of one vehicle that start together (a multiplicative and an additive part) are
        // one event to its detector: judge each (vehicle, onset) once.
        let mut seen: Vec<(&str, f64)> = Vec::new();
        for f in &r.faults {
            if seen
                .iter()
                .any(|(v, t)| *v == f.vehicle && (t - f.onset_s).abs() < 1e-9)
            {
                continue;
            }
            seen.push((&f.vehicle, f.onset_s));
            match f.detected_at_s {
                None => fails.push(format!(
                    "max_detection_s: the fault on vehicle {} ({} {}) at {:.3} s was never detected",
                    f.vehicle, f.channel, f.kind, f.onset_s
                )),
                Some(t) if t - f.onset_s > max => fails.push(format!(
                    "max_detection_s: the fault on vehicle {} at {:.3} s was detected {:.3} s after its onset > {max} s",
                    f.vehicle,
                    f.onset_s,
                    t - f.onset_s
                )),
                Some(_) => {}
            }
        }
    }
    if let Some(max) = expect.max_exclusion_s {
        for v in followers.iter().filter(|v| v.excluded) {
            let onset = r
                .faults
                .iter()
                .filter(|f| f.vehicle == v.id)
                .map(|f| f.onset_s)
                .reduce(f64::min);
            match (onset, v.excluded_at_s) {
                (None, _) => fails.push(format!(
                    "max_exclusion_s: vehicle {} was excluded without a fault",
                    v.id
                )),
                (Some(t0), Some(t)) if t - t0 > max => fails.push(format!(
                    "max_exclusion_s: vehicle {} was excluded {:.3} s after its fault's onset > {max} s",
                    v.id,
                    t - t0
                )),
                _ => {}
            }
        }
    }
    fails
}
