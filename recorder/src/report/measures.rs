//! The report's measures, written once for [`super::Log`] and [`super::Digest`]: over a car's
//! error series, over the cars' positions at one log time, over the events.

use plant::bus::{parse_vehicle, vehicle_name};
use plant::scenario::Scenario;

use crate::topics::EventMsg;
use crate::writer::simulated;

/// The simulated cars of `scenario` and those among `with_states`, by id (leader first).
pub(super) fn cars<'a>(
    scenario: &Scenario,
    with_states: impl Iterator<Item = &'a String>,
) -> Vec<String> {
    let mut ids: Vec<u32> = scenario
        .vehicle_ids()
        .into_iter()
        .filter(|&id| simulated(scenario, id))
        .collect();
    for name in with_states {
        if let Some(id) = parse_vehicle(name)
            && !ids.contains(&id)
        {
            ids.push(id);
        }
    }
    ids.sort_unstable();
    ids.into_iter().map(vehicle_name).collect()
}

/// RMS of the errors of `series` over t ∈ [t0, t1] (`None` without samples there).
pub(super) fn rms(series: &[(f64, f64)], t0: f64, t1: f64) -> Option<f64> {
    let (n, sum) = series
        .iter()
        .filter(|(t, _)| *t >= t0 && *t <= t1)
        .fold((0usize, 0.0), |(n, s), (_, e)| (n + 1, s + e * e));
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// Largest error of `series` over t ∈ [t0, t1].
pub(super) fn max(series: &[(f64, f64)], t0: f64, t1: f64) -> Option<f64> {
    series
        .iter()
        .filter(|(t, _)| *t >= t0 && *t <= t1)
        .map(|(_, e)| *e)
        .reduce(f64::max)
}

/// When the errors of `series`, from `from` on, first stay below `band` for `hold` seconds.
pub(super) fn recovered_at(series: &[(f64, f64)], from: f64, band: f64, hold: f64) -> Option<f64> {
    let mut start: Option<f64> = None;
    for &(t, e) in series.iter().filter(|(t, _)| *t >= from - 1e-9) {
        if e.is_nan() || e >= band {
            start = None;
            continue;
        }
        let s = *start.get_or_insert(t);
        if t - s >= hold - 1e-9 {
            return Some(s);
        }
    }
    None
}

/// The smallest distance between two of `cars` (`None` with fewer than two).
pub(super) fn closest_pair(cars: &[[f64; 2]]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (i, a) in cars.iter().enumerate() {
        for b in &cars[i + 1..] {
            best = min_of(best, Some((a[0] - b[0]).hypot(a[1] - b[1])));
        }
    }
    best
}

/// The smaller of two, either absent.
pub(super) fn min_of(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Events of this kind among `events`.
pub(super) fn events_of<'a>(
    events: impl Iterator<Item = &'a EventMsg> + 'a,
    kind: &'a str,
) -> impl Iterator<Item = &'a EventMsg> + 'a {
    events.filter(move |e| e.kind == kind)
}

/// Events of this kind about `vehicle` among `events`: its `vehicle` field names it or, if that
/// is empty, an agent of that vehicle sent it.
pub(super) fn events_about<'a>(
    events: impl Iterator<Item = &'a EventMsg> + 'a,
    kind: &'a str,
    vehicle: &'a str,
) -> impl Iterator<Item = &'a EventMsg> + 'a {
    events_of(events, kind).filter(move |e| subject(e) == Some(vehicle))
}

fn subject(e: &EventMsg) -> Option<&str> {
    e.vehicle.as_deref().or(if e.role == "agent" {
        e.source.as_deref()
    } else {
        None
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_pair_and_the_windows_of_a_series() {
        assert_eq!(closest_pair(&[]), None);
        assert_eq!(closest_pair(&[[0.0, 0.0]]), None);
        assert_eq!(
            closest_pair(&[[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]),
            Some(1.0)
        );
        let s = [
            (0.0, 3.0),
            (1.0, 4.0),
            (2.0, 0.01),
            (3.0, 0.01),
            (4.0, 0.01),
        ];
        assert_eq!(max(&s, 0.5, 10.0), Some(4.0));
        assert_eq!(rms(&s, 0.0, 1.0), Some((12.5f64).sqrt()));
        assert_eq!(rms(&s, 5.0, 6.0), None);
        assert_eq!(recovered_at(&s, 0.0, 0.02, 2.0), Some(2.0));
        assert_eq!(recovered_at(&s, 0.0, 0.02, 3.0), None);
    }
}
