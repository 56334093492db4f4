//! A log loaded once into per-vehicle time series ([`Log`]), with the questions the report asks
//! of it over any time window; and the `scenario` and `laws` metadata read without the messages.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use plant::scenario::Scenario;
use serde::{Deserialize, Serialize};

use super::measures;
use crate::error::Error;
use crate::laws::{Laws, META_LAWS};
use crate::proto;
use crate::topics::{
    AssignmentMsg, DiagnosticsMsg, EventMsg, Layout, LinkMsg, ReferenceMsg, StateMsg, Topic,
};
use crate::writer::{End, Losses, META_RECORDING, META_RUN, META_SCENARIO};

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

/// Every metadata record of a log, by name (the first of each name), read linearly from `src`
/// (`len` bytes) without decompressing a chunk.
fn metadata(
    src: impl Read,
    len: u64,
    path: &Path,
) -> Result<BTreeMap<String, BTreeMap<String, String>>, Error> {
    let mut metas: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    each_record(src, len, true, path, |rec| {
        if let Record::Metadata(m) = rec {
            metas.entry(m.name).or_insert(m.metadata);
        }
        Ok::<_, Error>(())
    })?;
    Ok(metas)
}

/// The metadata records of the log at `path`, streamed from the file.
fn metadata_of(path: &Path) -> Result<BTreeMap<String, BTreeMap<String, String>>, Error> {
    let (file, len) = crate::logfile::open(path)?;
    metadata(file.take(len), len, path)
}

/// Every record of the MCAP stream `src` (`len` bytes) to `f`, in file order: the records inside
/// each chunk one by one, or each chunk whole if `emit_chunks` (then nothing is decompressed).
/// One record (or chunk) is in memory at a time, and none longer than the file. Stops at the
/// first error, `f`'s included.
pub(super) fn each_record<E: From<Error>>(
    mut src: impl Read,
    len: u64,
    emit_chunks: bool,
    path: &Path,
    mut f: impl FnMut(Record<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(emit_chunks)
            .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX)),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(Error::mcap(path))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = src.read(reader.insert(need)).map_err(Error::io(path))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                f(mcap::parse_record(opcode, data).map_err(Error::mcap(path))?)?
            }
        }
    }
    Ok(())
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
    scenario_in(&metadata_of(path)?, path)
}

/// What a log's metadata says: the scenario, the run, and how the recording ended.
pub(super) struct Header {
    pub scenario: Scenario,
    pub run: RunInfo,
    pub recording: Option<Recording>,
}

impl Header {
    /// From a log's metadata records, by name; `path` only names the log in errors.
    pub(super) fn of(
        metas: &BTreeMap<String, BTreeMap<String, String>>,
        path: &Path,
    ) -> Result<Self, Error> {
        let scenario = scenario_in(metas, path)?;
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
                        // Absent from logs written before it was counted.
                        missing_samples: m
                            .contains_key("missing_samples")
                            .then(|| g("missing_samples"))
                            .transpose()?
                            .unwrap_or(0),
                        link_gaps: g("link_gaps")?,
                        incomplete_buckets: g("incomplete_buckets")?,
                        late_samples: g("late_samples")?,
                        out_of_range: g("out_of_range")?,
                    },
                })
            }
        };
        Ok(Self {
            scenario,
            run,
            recording,
        })
    }
}

/// The protobuf schema of a per-tick topic's channel, or an error naming the topic: a log of an
/// older fleet wrote these as JSON.
pub(super) fn proto_schema<'a>(
    schema: Option<&'a mcap::Schema<'a>>,
    message_encoding: &str,
    topic: &str,
    path: &Path,
) -> Result<&'a mcap::Schema<'a>, Error> {
    schema
        .filter(|s| s.encoding == "protobuf" && message_encoding == "protobuf")
        .ok_or_else(|| {
            Error::format(
                path,
                format!(
                    "{topic}: message encoding {message_encoding:?}, expected protobuf (a log of an older fleet?)"
                ),
            )
        })
}

/// The field numbers of `schema`, read once per schema id into `numbering`.
pub(super) fn numbers_of<'n>(
    numbering: &'n mut HashMap<u16, HashMap<String, usize>>,
    schema: &mcap::Schema<'_>,
    topic: &str,
    path: &Path,
) -> Result<&'n HashMap<String, usize>, Error> {
    match numbering.entry(schema.id) {
        std::collections::hash_map::Entry::Occupied(e) => Ok(&*e.into_mut()),
        std::collections::hash_map::Entry::Vacant(e) => {
            let n = proto::field_numbers(&schema.name, &schema.data).map_err(|e| {
                Error::format(path, format!("{topic}: schema {}: {e}", schema.name))
            })?;
            Ok(&*e.insert(n))
        }
    }
}

/// The laws a log's agents ran (its `laws` metadata); `None` for a log written before the
/// recorder stored them.
pub fn laws_of(path: &Path) -> Result<Option<Laws>, Error> {
    let metas = metadata_of(path)?;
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
        let bytes = crate::logfile::read(path)?;
        Self::from_bytes(&bytes, path)
    }

    /// Read a log held in memory; `path` only names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, Error> {
        let Header {
            scenario,
            run,
            recording,
        } = Header::of(&metadata(bytes, bytes.len() as u64, path)?, path)?;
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
                let schema = proto_schema(
                    msg.channel.schema.as_deref(),
                    &msg.channel.message_encoding,
                    topic,
                    path,
                )?;
                Some(numbers_of(&mut numbering, schema, topic, path)?)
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
        measures::cars(&self.scenario, self.states.keys())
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
        measures::rms(&self.errors(vehicle), t0, t1)
    }

    /// Largest position error of `vehicle` over t ∈ [t0, t1], m.
    pub fn max_error(&self, vehicle: &str, t0: f64, t1: f64) -> Option<f64> {
        measures::max(&self.errors(vehicle), t0, t1)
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
        at.values().fold(None, |best, cars| {
            measures::min_of(best, measures::closest_pair(cars))
        })
    }

    /// Events of this kind (`fault_onset`, `detected`, …), in time order.
    pub fn events_of<'a>(&'a self, kind: &'a str) -> impl Iterator<Item = &'a EventMsg> + 'a {
        measures::events_of(self.events.iter().map(|r| &r.data), kind)
    }

    /// Events of this kind about `vehicle` (see the module documentation).
    pub fn events_about<'a>(
        &'a self,
        kind: &'a str,
        vehicle: &'a str,
    ) -> impl Iterator<Item = &'a EventMsg> + 'a {
        measures::events_about(self.events.iter().map(|r| &r.data), kind, vehicle)
    }

    /// When `vehicle`'s error, from `from` on, first stays below `band` for `hold` seconds.
    pub fn recovered_at(&self, vehicle: &str, from: f64, band: f64, hold: f64) -> Option<f64> {
        measures::recovered_at(&self.errors(vehicle), from, band, hold)
    }

    /// Messages the recorder reported dropped (0 if it did not finish the file).
    pub fn dropped(&self) -> u64 {
        self.recording.as_ref().map_or(0, |r| r.dropped)
    }

    /// Ticks the log holds: as the recorder counted them, or, in a file it did not finish (a
    /// recovered log), the ticks of the car with the most states.
    pub fn ticks_held(&self) -> u64 {
        self.recording.as_ref().map_or_else(
            || {
                self.states
                    .values()
                    .map(|v| v.len() as u64)
                    .max()
                    .unwrap_or(0)
            },
            |r| r.ticks_written,
        )
    }
}
