//! The run report ([`Report`]): per car its errors over [`Report::settle_s`, end] and the whole
//! run, its exclusion; per injected fault its detection, recovery and peak error; the run's
//! smallest separation and the recorder's losses, condensed from a [`Log`].

use std::collections::BTreeMap;
use std::path::Path;

use plant::bus::{LEADER, parse_vehicle};
use plant::scenario::FaultKind;
use serde::{Deserialize, Serialize};

use super::digest::Digest;
use super::log::Log;
use crate::error::Error;

/// A recovered error stays below this, m.
pub const RECOVERY_BAND_M: f64 = 0.02;
/// … for this long, s.
pub const RECOVERY_HOLD_S: f64 = 1.0;

/// A vehicle's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleRole {
    /// L.
    Leader,
    /// 1…N.
    Follower,
}

/// One car in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleReport {
    /// `L` or 1…N.
    pub id: String,
    /// Leader or follower.
    pub role: VehicleRole,
    /// It left the formation.
    pub excluded: bool,
    /// When, s.
    pub excluded_at_s: Option<f64>,
    /// RMS position error over [`Report::settle_s`, end], m.
    pub rms_error_m: Option<f64>,
    /// Largest position error over [`Report::settle_s`, end], m.
    pub max_error_m: Option<f64>,
    /// Position error at the end, m.
    pub final_error_m: Option<f64>,
    /// Largest position error over the whole run, the start included, m.
    pub max_error_whole_run_m: Option<f64>,
    /// The law its agent ran, from the log's `laws` metadata (None for a log without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<String>,
}

/// One injected fault in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// The faulty car.
    pub vehicle: String,
    /// `drive` or `steering`.
    pub channel: String,
    /// `additive`, `multiplicative`, `severe` (`unknown` if the scenario does not say).
    pub kind: String,
    /// Onset, s.
    pub onset_s: f64,
    /// First detection at or after the onset, s.
    pub detected_at_s: Option<f64>,
    /// When the error settled back (see the module documentation), s.
    pub recovered_at_s: Option<f64>,
    /// Largest error from onset to recovery (or the end), m.
    pub peak_error_m: Option<f64>,
}

/// The run report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Where the window of every vehicle's `rms_error_m` and `max_error_m` starts
    /// (`expect.settle_s`): they cover t ∈ [settle_s, end], s.
    pub settle_s: f64,
    /// Ticks the log holds ([`Log::ticks_held`]).
    pub ticks: u64,
    /// Ticks the run has: more than `ticks` when the log is not the whole run (0 in a report
    /// saved before this field existed).
    #[serde(default)]
    pub ticks_expected: u64,
    /// Simulated cars, leader first.
    pub vehicles: Vec<VehicleReport>,
    /// Smallest distance between two cars, whole run, m.
    pub min_separation_m: Option<f64>,
    /// Injected faults, by onset.
    pub faults: Vec<FaultReport>,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages the recorder dropped.
    pub dropped_messages: u64,
}

impl Report {
    /// The report of a loaded log.
    pub fn from_log(log: &Log) -> Self {
        Self::from_digest(&Digest::of(log))
    }

    /// The report of a digested log.
    pub fn from_digest(log: &Digest) -> Self {
        let s = &log.scenario;
        let settle = s.expect.settle_s;
        let vehicles = log
            .cars()
            .into_iter()
            .map(|name| {
                // Left the formation: excluded by the law, or its agent died (its car brakes to
                // rest and every neighbour treats it as excluded, see `agents::runtime`).
                let first = |kind| log.events_about(kind, &name).map(|e| e.t).next();
                let excluded_at_s = match (first("excluded"), first("process_died")) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                VehicleReport {
                    role: if parse_vehicle(&name) == Some(LEADER) {
                        VehicleRole::Leader
                    } else {
                        VehicleRole::Follower
                    },
                    excluded: excluded_at_s.is_some(),
                    excluded_at_s,
                    rms_error_m: log.rms_error(&name, settle, f64::INFINITY),
                    max_error_m: log.max_error(&name, settle, f64::INFINITY),
                    final_error_m: log.final_error(&name),
                    max_error_whole_run_m: log.max_error(&name, f64::NEG_INFINITY, f64::INFINITY),
                    law: None,
                    id: name,
                }
            })
            .collect();
        let tol = (2.0 * s.timing.control_period_s).max(1e-6);
        let faults = log
            .events_of("fault_onset")
            .map(|e| {
                let vehicle = e.vehicle.clone().unwrap_or_else(|| "?".into());
                let channel = e.channel.clone().unwrap_or_else(|| "unknown".into());
                let id = parse_vehicle(&vehicle);
                // The plant names the kind first in the onset's message; the scenario is asked
                // only for a log that does not. IMPORTANT: the message, not the schedule, tells
                // two faults of one channel starting together apart (ch4-fading-faults has a
                // multiplicative and an additive fault on each channel at 8 s).
                let named = e
                    .message
                    .split_whitespace()
                    .next()
                    .and_then(FaultKind::from_name)
                    .map(|k| k.name().to_string());
                let kind = named
                    .or_else(|| {
                        s.faults
                            .iter()
                            .filter(|f| {
                                Some(f.vehicle) == id
                                    && f.channel.name() == channel
                                    && (f.start_s - e.t).abs() <= tol
                            })
                            .min_by(|a, b| {
                                (a.start_s - e.t).abs().total_cmp(&(b.start_s - e.t).abs())
                            })
                            .map(|f| f.kind.name().to_string())
                    })
                    .unwrap_or_else(|| "unknown".into());
                let detected_at_s = log
                    .events_about("detected", &vehicle)
                    .map(|d| d.t)
                    .find(|&t| t >= e.t - 1e-9);
                let after = |kind: &'static str| {
                    log.events_about(kind, &vehicle)
                        .map(|d| d.t)
                        .find(|&t| t >= e.t - 1e-9)
                };
                let recovered_at_s = match (after("excluded"), after("accommodated")) {
                    (Some(_), _) => None,
                    (None, Some(t)) => Some(t),
                    (None, None) => {
                        log.recovered_at(&vehicle, e.t, RECOVERY_BAND_M, RECOVERY_HOLD_S)
                    }
                };
                let peak_error_m = log.max_error(
                    &vehicle,
                    e.t - 1e-9,
                    recovered_at_s.unwrap_or(f64::INFINITY),
                );
                FaultReport {
                    vehicle,
                    channel,
                    kind,
                    onset_s: e.t,
                    detected_at_s,
                    recovered_at_s,
                    peak_error_m,
                }
            })
            .collect();
        Self {
            scenario: log.run.scenario.clone(),
            seed: log.run.seed,
            duration_s: log.run.duration_s,
            settle_s: settle,
            ticks: log.ticks_held(),
            ticks_expected: log.run.ticks,
            vehicles,
            min_separation_m: log.min_separation,
            faults,
            messages: log.counts.clone(),
            dropped_messages: log.dropped(),
        }
    }
}

/// The report of the log at `path`, each car named with its law.
pub fn report(path: &Path) -> Result<Report, Error> {
    let mut r = Report::from_digest(&Digest::load(path)?);
    if let Some(laws) = super::log::laws_of(path)? {
        r.name_laws(&laws);
    }
    Ok(r)
}

impl Report {
    /// Give every car the law `laws` says its agent ran.
    pub fn name_laws(&mut self, laws: &crate::laws::Laws) {
        for v in &mut self.vehicles {
            v.law = parse_vehicle(&v.id)
                .and_then(|id| laws.law_of(id))
                .map(str::to_string);
        }
    }
}
