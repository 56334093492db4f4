//! The run report, computed from the MCAP file alone.
//!
//! [`Log::load`] reads a log once into per-vehicle time series; its methods answer questions
//! over arbitrary time windows ([`Log::rms_error`], [`Log::min_separation`], …), and
//! [`Report::from_log`] condenses it into the report `fleet run` prints and saves.
//!
//! Definitions:
//!
//! - **Position error** of a simulated car at log time τ: the distance between its true (x, y)
//!   on `/plant/vehicles/<id>/state` and its agent's (x, y) on `/agents/<id>/reference` at the
//!   same log time (only ticks where both were written count).
//! - **rms_error_m**, **max_error_m**: over t ∈ [`expect.settle_s`, end], the window the report
//!   names (`settle_s` in the JSON, the line above the table); **max_error_whole_run_m**: the
//!   largest over the whole run, the start included; **final_error_m**: the last sample.
//! - **min_separation_m**: the smallest distance between the (x, y) of two simulated cars at
//!   the same log time, over all pairs and the whole run (`null` with fewer than two cars).
//! - **Faults** come from `fault_onset` events (their kind as the plant names it in the event's
//!   message, else from the scenario's fault at that vehicle, channel and time).
//!   **detected_at_s**: the first `detected` event about that vehicle
//!   at or after the onset. **recovered_at_s**, from the agents' events too: `null` when the
//!   vehicle was `excluded` at or after the onset; else the first `accommodated` event about it
//!   at or after the onset (the agent compensates the fault and holds its slot again); and for a
//!   law that reports neither (no fault tolerance, e.g. a `--baseline` run), the first time
//!   t ≥ onset from which the vehicle's error stays below [`RECOVERY_BAND_M`] for
//!   [`RECOVERY_HOLD_S`] (so the onset itself when the error never left the band; `null` when it
//!   never settles back). **peak_error_m**: the largest error from the onset to the recovery (or
//!   the end).
//! - **Exclusion** comes from the first `excluded` event about the vehicle, or the plant's
//!   `process_died` about it (a dead agent's car leaves the formation: it brakes to rest and its
//!   neighbours treat it as excluded), whichever is first.
//! - **dropped_messages** is the recorder's own count (metadata `recording`).
//!
//! An event is "about" a vehicle when its `vehicle` field names it or, if that is empty, when
//! an agent of that vehicle sent it.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use plant::bus::{LEADER, parse_vehicle, vehicle_name};
use plant::scenario::{FaultKind, Scenario};
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::laws::{Laws, META_LAWS};
use crate::proto;
use crate::topics::{
    AssignmentMsg, DiagnosticsMsg, EventMsg, Layout, LinkMsg, ReferenceMsg, StateMsg, Topic,
};
use crate::writer::{End, Losses, META_RECORDING, META_RUN, META_SCENARIO, simulated};

/// A recovered error stays below this, m.
pub const RECOVERY_BAND_M: f64 = 0.02;
/// … for this long, s.
pub const RECOVERY_HOLD_S: f64 = 1.0;

/// A message with its log time.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// Log time (simulation time), ns.
    pub log_time_ns: u64,
    /// The message.
    pub data: T,
}

/// A row of `/plant/vehicles/<id>/state`.
pub type StateRow = Stamped<StateMsg>;
/// A row of `/agents/<id>/reference`.
pub type ReferenceRow = Stamped<ReferenceMsg>;
/// A row of `/agents/<id>/diagnostics`.
pub type DiagnosticsRow = Stamped<DiagnosticsMsg>;
/// A row of `/channel/links/<from>_<to>`.
pub type LinkRow = Stamped<LinkMsg>;
/// A row of `/events/structured`.
pub type EventRow = Stamped<EventMsg>;
/// A row of `/formation/assignment`.
pub type AssignmentRow = Stamped<AssignmentMsg>;

/// The `run` metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Ticks the run has.
    pub ticks: u64,
    /// T_c, s.
    pub control_period_s: f64,
}

/// The `recording` metadata: how the recording ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// How it ended.
    pub end: End,
    /// Ticks the run has.
    pub ticks_expected: u64,
    /// Ticks written.
    pub ticks_written: u64,
    /// Total dropped.
    pub dropped: u64,
    /// By cause.
    pub losses: Losses,
}

/// A log, loaded once.
#[derive(Debug, Clone)]
pub struct Log {
    /// The file.
    pub path: PathBuf,
    /// The resolved scenario (metadata `scenario`).
    pub scenario: Scenario,
    /// Metadata `run`.
    pub run: RunInfo,
    /// Metadata `recording` (absent if the recorder did not finish the file itself).
    pub recording: Option<Recording>,
    /// By vehicle name.
    pub states: BTreeMap<String, Vec<StateRow>>,
    /// By vehicle name.
    pub references: BTreeMap<String, Vec<ReferenceRow>>,
    /// By vehicle name.
    pub diagnostics: BTreeMap<String, Vec<DiagnosticsRow>>,
    /// By link, `<from>_<to>`.
    pub links: BTreeMap<String, Vec<LinkRow>>,
    /// In log-time order.
    pub events: Vec<EventRow>,
    /// Re-assignments, in log-time order (one per solver).
    pub assignments: Vec<AssignmentRow>,
    /// Messages per topic (every channel of the file, zero included).
    pub counts: BTreeMap<String, u64>,
}

fn meta_get<T: std::str::FromStr>(
    m: &BTreeMap<String, String>,
    key: &str,
    path: &Path,
    record: &str,
) -> Result<T, Error> {
    m.get(key)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| Error::format(path, format!("metadata `{record}`: missing or bad `{key}`")))
}

/// Every metadata record of a log, by name (the first of each name), read linearly without
/// decompressing a chunk.
fn metadata(
    bytes: &[u8],
    path: &Path,
) -> Result<BTreeMap<String, BTreeMap<String, String>>, Error> {
    let mut metas: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for rec in mcap::read::LinearReader::new(bytes).map_err(Error::mcap(path))? {
        if let Record::Metadata(m) = rec.map_err(Error::mcap(path))? {
            metas.entry(m.name).or_insert(m.metadata);
        }
    }
    Ok(metas)
}

fn scenario_in(
    metas: &BTreeMap<String, BTreeMap<String, String>>,
    path: &Path,
) -> Result<Scenario, Error> {
    let json = metas
        .get(META_SCENARIO)
        .and_then(|m| m.get("json"))
        .ok_or_else(|| Error::format(path, "no `scenario` metadata: not a fleet log"))?;
    serde_json::from_str(json).map_err(|e| Error::format(path, format!("metadata `scenario`: {e}")))
}

/// The scenario a log was recorded from (its `scenario` metadata), without reading its messages.
pub fn scenario_of(path: &Path) -> Result<Scenario, Error> {
    let bytes = std::fs::read(path).map_err(Error::io(path))?;
    scenario_in(&metadata(&bytes, path)?, path)
}

/// The laws a log's agents ran (its `laws` metadata); `None` for a log written before the
/// recorder stored them.
pub fn laws_of(path: &Path) -> Result<Option<Laws>, Error> {
    let bytes = std::fs::read(path).map_err(Error::io(path))?;
    let metas = metadata(&bytes, path)?;
    let Some(json) = metas.get(META_LAWS).and_then(|m| m.get("json")) else {
        return Ok(None);
    };
    serde_json::from_str(json)
        .map(Some)
        .map_err(|e| Error::format(path, format!("metadata `{META_LAWS}`: {e}")))
}

impl Log {
    /// Read the log at `path`.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let bytes = std::fs::read(path).map_err(Error::io(path))?;
        Self::from_bytes(&bytes, path)
    }

    /// Read a log held in memory; `path` only names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, Error> {
        let metas = metadata(bytes, path)?;
        let scenario = scenario_in(&metas, path)?;
        let run = {
            let m = metas
                .get(META_RUN)
                .ok_or_else(|| Error::format(path, "no `run` metadata"))?;
            RunInfo {
                scenario: m.get("scenario").cloned().unwrap_or_default(),
                seed: meta_get(m, "seed", path, META_RUN)?,
                duration_s: meta_get(m, "duration_s", path, META_RUN)?,
                ticks: meta_get(m, "ticks", path, META_RUN)?,
                control_period_s: meta_get(m, "control_period_s", path, META_RUN)?,
            }
        };
        let recording = match metas.get(META_RECORDING) {
            None => None,
            Some(m) => {
                let g = |k: &str| meta_get::<u64>(m, k, path, META_RECORDING);
                Some(Recording {
                    end: m
                        .get("end")
                        .and_then(|e| End::from_name(e))
                        .ok_or_else(|| {
                            Error::format(path, "metadata `recording`: missing or bad `end`")
                        })?,
                    ticks_expected: g("ticks_expected")?,
                    ticks_written: g("ticks_written")?,
                    dropped: g("dropped")?,
                    losses: Losses {
                        link_gaps: g("link_gaps")?,
                        incomplete_buckets: g("incomplete_buckets")?,
                        late_samples: g("late_samples")?,
                        out_of_range: g("out_of_range")?,
                    },
                })
            }
        };

        let mut log = Self {
            path: path.into(),
            scenario,
            run,
            recording,
            states: BTreeMap::new(),
            references: BTreeMap::new(),
            diagnostics: BTreeMap::new(),
            links: BTreeMap::new(),
            events: Vec::new(),
            assignments: Vec::new(),
            counts: BTreeMap::new(),
        };
        if let Some(summary) = mcap::Summary::read(bytes).map_err(Error::mcap(path))? {
            for c in summary.channels.values() {
                log.counts.entry(c.topic.clone()).or_insert(0);
            }
        }
        // Field numbers of each protobuf schema, read once from the file's own descriptors.
        let mut numbering: HashMap<u16, HashMap<String, usize>> = HashMap::new();
        for msg in mcap::MessageStream::new(bytes).map_err(Error::mcap(path))? {
            let msg = msg.map_err(Error::mcap(path))?;
            let topic = msg.channel.topic.as_str();
            *log.counts.entry(topic.to_string()).or_insert(0) += 1;
            let ns = msg.log_time;
            let bad = |e: serde_json::Error| {
                Error::format(path, format!("{topic} message {}: {e}", msg.sequence))
            };
            let bad_proto = |e: proto::DecodeError| {
                Error::format(path, format!("{topic} message {}: {e}", msg.sequence))
            };
            let kind = Topic::parse(topic);
            let per_tick = matches!(
                kind,
                Topic::State(_) | Topic::Reference(_) | Topic::Diagnostics(_) | Topic::Link(_)
            );
            let numbers = if per_tick {
                let schema = msg
                    .channel
                    .schema
                    .as_ref()
                    .filter(|s| s.encoding == "protobuf" && msg.channel.message_encoding == "protobuf")
                    .ok_or_else(|| {
                        Error::format(
                            path,
                            format!(
                                "{topic}: message encoding {:?}, expected protobuf (a log of an older fleet?)",
                                msg.channel.message_encoding
                            ),
                        )
                    })?;
                match numbering.entry(schema.id) {
                    std::collections::hash_map::Entry::Occupied(e) => Some(&*e.into_mut()),
                    std::collections::hash_map::Entry::Vacant(e) => {
                        let n = proto::field_numbers(&schema.name, &schema.data).map_err(|e| {
                            Error::format(path, format!("{topic}: schema {}: {e}", schema.name))
                        })?;
                        Some(&*e.insert(n))
                    }
                }
            } else {
                None
            };
            match (kind, numbers) {
                (Topic::State(id), Some(n)) => {
                    let data = StateMsg::decode(&msg.data, &Layout::of(&proto::STATE, n))
                        .map_err(bad_proto)?;
                    log.states.entry(id.into()).or_default().push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                (Topic::Reference(id), Some(n)) => {
                    let data = ReferenceMsg::decode(&msg.data, &Layout::of(&proto::REFERENCE, n))
                        .map_err(bad_proto)?;
                    log.references.entry(id.into()).or_default().push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                (Topic::Diagnostics(id), Some(n)) => {
                    let data = DiagnosticsMsg::decode(&msg.data, n).map_err(bad_proto)?;
                    log.diagnostics.entry(id.into()).or_default().push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                (Topic::Link(id), Some(n)) => {
                    let data = LinkMsg::decode(&msg.data, &Layout::of(&proto::LINK, n))
                        .map_err(bad_proto)?;
                    log.links.entry(id.into()).or_default().push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                (Topic::EventsStructured, _) => {
                    let data = serde_json::from_slice(&msg.data).map_err(bad)?;
                    log.events.push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                (Topic::Assignment, _) => {
                    let data = serde_json::from_slice(&msg.data).map_err(bad)?;
                    log.assignments.push(Stamped {
                        log_time_ns: ns,
                        data,
                    });
                }
                _ => {}
            }
        }
        for v in log.states.values_mut() {
            v.sort_by_key(|r| r.log_time_ns);
        }
        for v in log.references.values_mut() {
            v.sort_by_key(|r| r.log_time_ns);
        }
        for v in log.diagnostics.values_mut() {
            v.sort_by_key(|r| r.log_time_ns);
        }
        for v in log.links.values_mut() {
            v.sort_by_key(|r| r.log_time_ns);
        }
        log.events.sort_by_key(|r| r.log_time_ns);
        log.assignments.sort_by_key(|r| r.log_time_ns);
        Ok(log)
    }

    /// The simulated cars of the run, by id (leader first): those with a state topic or that
    /// the scenario simulates.
    pub fn cars(&self) -> Vec<String> {
        let mut ids: Vec<u32> = self
            .scenario
            .vehicle_ids()
            .into_iter()
            .filter(|&id| simulated(&self.scenario, id))
            .collect();
        for name in self.states.keys() {
            if let Some(id) = parse_vehicle(name)
                && !ids.contains(&id)
            {
                ids.push(id);
            }
        }
        ids.sort_unstable();
        ids.into_iter().map(vehicle_name).collect()
    }

    /// The position error of `vehicle` over time: (t, |(x, y) − (x_ref, y_ref)|) at every log
    /// time that has both a state and a reference.
    pub fn errors(&self, vehicle: &str) -> Vec<(f64, f64)> {
        let (Some(states), Some(refs)) = (self.states.get(vehicle), self.references.get(vehicle))
        else {
            return Vec::new();
        };
        let mut out = Vec::with_capacity(states.len());
        let mut j = 0;
        for s in states {
            while j < refs.len() && refs[j].log_time_ns < s.log_time_ns {
                j += 1;
            }
            if j < refs.len() && refs[j].log_time_ns == s.log_time_ns {
                let r = &refs[j].data;
                out.push((s.data.t, (s.data.x - r.x).hypot(s.data.y - r.y)));
            }
        }
        out
    }

    /// RMS position error of `vehicle` over t ∈ [t0, t1], m (`None` without samples there).
    pub fn rms_error(&self, vehicle: &str, t0: f64, t1: f64) -> Option<f64> {
        let (n, sum) = self
            .errors(vehicle)
            .into_iter()
            .filter(|(t, _)| *t >= t0 && *t <= t1)
            .fold((0usize, 0.0), |(n, s), (_, e)| (n + 1, s + e * e));
        (n > 0).then(|| (sum / n as f64).sqrt())
    }

    /// Largest position error of `vehicle` over t ∈ [t0, t1], m.
    pub fn max_error(&self, vehicle: &str, t0: f64, t1: f64) -> Option<f64> {
        self.errors(vehicle)
            .into_iter()
            .filter(|(t, _)| *t >= t0 && *t <= t1)
            .map(|(_, e)| e)
            .reduce(f64::max)
    }

    /// The position error of `vehicle` at the last sample.
    pub fn final_error(&self, vehicle: &str) -> Option<f64> {
        self.errors(vehicle).last().map(|(_, e)| *e)
    }

    /// Smallest distance between two simulated cars at the same log time, over t ∈ [t0, t1], m
    /// (`None` with fewer than two cars).
    pub fn min_separation(&self, t0: f64, t1: f64) -> Option<f64> {
        let mut at: BTreeMap<u64, Vec<[f64; 2]>> = BTreeMap::new();
        for rows in self.states.values() {
            for r in rows.iter().filter(|r| r.data.t >= t0 && r.data.t <= t1) {
                at.entry(r.log_time_ns)
                    .or_default()
                    .push([r.data.x, r.data.y]);
            }
        }
        let mut best: Option<f64> = None;
        for cars in at.values() {
            for (i, a) in cars.iter().enumerate() {
                for b in &cars[i + 1..] {
                    let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                    best = Some(best.map_or(d, |x| x.min(d)));
                }
            }
        }
        best
    }

    /// Events of this kind (`fault_onset`, `detected`, …), in time order.
    pub fn events_of<'a>(&'a self, kind: &'a str) -> impl Iterator<Item = &'a EventMsg> + 'a {
        self.events
            .iter()
            .map(|r| &r.data)
            .filter(move |e| e.kind == kind)
    }

    /// Events of this kind about `vehicle` (see the module documentation).
    pub fn events_about<'a>(
        &'a self,
        kind: &'a str,
        vehicle: &'a str,
    ) -> impl Iterator<Item = &'a EventMsg> + 'a {
        self.events_of(kind)
            .filter(move |e| subject(e) == Some(vehicle))
    }

    /// When `vehicle`'s error, from `from` on, first stays below `band` for `hold` seconds.
    pub fn recovered_at(&self, vehicle: &str, from: f64, band: f64, hold: f64) -> Option<f64> {
        let mut start: Option<f64> = None;
        for (t, e) in self
            .errors(vehicle)
            .into_iter()
            .filter(|(t, _)| *t >= from - 1e-9)
        {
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

    /// Messages the recorder reported dropped (0 if it did not finish the file).
    pub fn dropped(&self) -> u64 {
        self.recording.as_ref().map_or(0, |r| r.dropped)
    }
}

fn subject(e: &EventMsg) -> Option<&str> {
    e.vehicle.as_deref().or(if e.role == "agent" {
        e.source.as_deref()
    } else {
        None
    })
}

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
    /// Ticks recorded (the run's ticks if the recorder did not say).
    pub ticks: u64,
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
            ticks: log
                .recording
                .as_ref()
                .map_or(log.run.ticks, |r| r.ticks_written),
            vehicles,
            min_separation_m: log.min_separation(f64::NEG_INFINITY, f64::INFINITY),
            faults,
            messages: log.counts.clone(),
            dropped_messages: log.dropped(),
        }
    }
}

/// The report of the log at `path`.
pub fn report(path: &Path) -> Result<Report, Error> {
    Ok(Report::from_log(&Log::load(path)?))
}

fn opt(x: Option<f64>, unit: &str, digits: usize) -> String {
    x.map_or_else(|| "—".into(), |v| format!("{v:.digits$}{unit}"))
}

/// A short human-readable table of the report.
pub fn table(r: &Report) -> String {
    let mut out = String::new();
    let total: u64 = r.messages.values().sum();
    let _ = writeln!(
        out,
        "{} (seed {}): {} s, {} ticks, {} messages, {} dropped",
        r.scenario, r.seed, r.duration_s, r.ticks, total, r.dropped_messages
    );
    let _ = writeln!(
        out,
        "position error: rms and max over t ∈ [{} s, end] (expect.settle_s); max all over the whole run",
        r.settle_s
    );
    let _ = writeln!(
        out,
        "{:<8} {:<9} {:>10} {:>10} {:>11} {:>10}  excluded",
        "vehicle", "role", "rms [m]", "max [m]", "max all [m]", "final [m]"
    );
    for v in &r.vehicles {
        let role = match v.role {
            VehicleRole::Leader => "leader",
            VehicleRole::Follower => "follower",
        };
        let excl = v
            .excluded_at_s
            .map_or_else(|| "no".into(), |t| format!("at {t:.3} s"));
        let _ = writeln!(
            out,
            "{:<8} {:<9} {:>10} {:>10} {:>11} {:>10}  {}",
            v.id,
            role,
            opt(v.rms_error_m, "", 4),
            opt(v.max_error_m, "", 4),
            opt(v.max_error_whole_run_m, "", 4),
            opt(v.final_error_m, "", 4),
            excl
        );
    }
    let _ = writeln!(out, "min separation: {}", opt(r.min_separation_m, " m", 3));
    for f in &r.faults {
        let _ = writeln!(
            out,
            "fault: vehicle {} {} {} at {:.3} s: detected {}, recovered {}, peak error {}",
            f.vehicle,
            f.channel,
            f.kind,
            f.onset_s,
            opt(f.detected_at_s, " s", 3),
            opt(f.recovered_at_s, " s", 3),
            opt(f.peak_error_m, " m", 4)
        );
    }
    out
}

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
