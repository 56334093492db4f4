//! What the report needs of a log ([`Digest`]), read in one pass over the file without holding
//! its messages: each car's position error over time, the run's smallest separation, the events
//! and the message counts.
//!
//! [`super::Log`] holds every per-tick message decoded (at 64 cars a 30 s log of
//! 819 MB took 5.1 GiB and 32 s to report), and it reads the whole file into memory first. The
//! digest streams the file ([`mcap::sans_io::LinearReader`], one chunk in memory at a time),
//! decodes only the states and references, and keeps 16 bytes per car and tick: the error series
//! the report's numbers come from. The two give the same report: [`Digest::of`] makes
//! the digest of a loaded log, and the tests compare both on every bundled scenario.
//!
//! The streaming join (a car's state and reference of the same log time, and every car's
//! position of one log time for the separation) relies on the recorder's order: each topic in
//! log-time order, and the states tick by tick. A file out of that order (never written by this
//! recorder) is read again through [`super::Log`], so the digest is exact either way.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use plant::scenario::Scenario;

use super::log::{
    EventRow, Header, Log, Recording, RunInfo, Stamped, each_record, numbers_of, proto_schema,
};
use super::measures::{cars, closest_pair, max, min_of, recovered_at, rms};
use crate::error::Error;
use crate::proto;
use crate::topics::{Layout, ReferenceMsg, StateMsg, Topic};

/// A log digested for the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Digest {
    /// The resolved scenario (metadata `scenario`).
    pub scenario: Scenario,
    /// Metadata `run`.
    pub run: RunInfo,
    /// Metadata `recording`.
    pub recording: Option<Recording>,
    /// Per vehicle name: (t, position error) at every log time with a state and a reference.
    pub errors: BTreeMap<String, Vec<(f64, f64)>>,
    /// Per vehicle with a state topic: its states.
    pub states: BTreeMap<String, u64>,
    /// Smallest distance between two cars at the same log time over the whole run, m.
    pub min_separation: Option<f64>,
    /// In log-time order.
    pub events: Vec<EventRow>,
    /// Messages per topic (every channel of the file, zero included).
    pub counts: BTreeMap<String, u64>,
}

/// What the digest takes from a channel's messages; a car by its place in `Cars`.
enum Wanted {
    State(usize),
    Reference(usize),
    Events,
    Other,
}

/// A channel of the file, as the digest reads it.
struct Channel {
    topic: String,
    wanted: Wanted,
    schema: Option<u16>,
    encoding: String,
    /// Messages read.
    count: u64,
}

/// A car's part of the digest while the file is read.
#[derive(Default)]
struct Car {
    name: String,
    join: Join,
    errors: Vec<(f64, f64)>,
    states: u64,
}

/// One car's states and references not yet paired, each in log-time order: a state and a
/// reference of the same log time pair up whichever comes first, as [`Log::errors`] pairs them.
/// What falls behind the other stream can no longer pair and is dropped, so each holds at most a
/// tick or two, but for a car whose agent has stopped (its states wait for references that do
/// not come: 32 bytes a tick).
#[derive(Default)]
struct Join {
    /// Log time, (t, x, y).
    states: VecDeque<(u64, [f64; 3])>,
    /// Log time, (x, y).
    references: VecDeque<(u64, [f64; 2])>,
    /// Log time of the last state.
    last_state: Option<u64>,
    /// Log time of the last reference.
    last_reference: Option<u64>,
}

impl Join {
    /// A state at log time `ns`: its error if its reference came first.
    fn state(&mut self, ns: u64, s: [f64; 3]) -> Result<Option<(f64, f64)>, OutOfOrder> {
        Self::advance(&mut self.last_state, ns)?;
        while self.references.front().is_some_and(|(l, _)| *l < ns) {
            self.references.pop_front();
        }
        if self.references.front().is_some_and(|(l, _)| *l == ns) {
            let (_, [x, y]) = self.references.pop_front().expect("just seen");
            return Ok(Some((s[0], (s[1] - x).hypot(s[2] - y))));
        }
        self.states.push_back((ns, s));
        Ok(None)
    }

    /// A reference at log time `ns`: the error of its state if that came first.
    fn reference(&mut self, ns: u64, r: [f64; 2]) -> Result<Option<(f64, f64)>, OutOfOrder> {
        Self::advance(&mut self.last_reference, ns)?;
        while self.states.front().is_some_and(|(l, _)| *l < ns) {
            self.states.pop_front();
        }
        if self.states.front().is_some_and(|(l, _)| *l == ns) {
            let (_, [t, x, y]) = self.states.pop_front().expect("just seen");
            return Ok(Some((t, (x - r[0]).hypot(y - r[1]))));
        }
        self.references.push_back((ns, r));
        Ok(None)
    }

    /// Each stream strictly in log-time order, as the recorder writes it.
    fn advance(last: &mut Option<u64>, ns: u64) -> Result<(), OutOfOrder> {
        if last.is_some_and(|l| ns <= l) {
            return Err(OutOfOrder);
        }
        *last = Some(ns);
        Ok(())
    }
}

/// The file's schemas, and what decoding a state or a reference needs of them, made once each.
#[derive(Default)]
struct Schemas {
    by_id: HashMap<u16, mcap::Schema<'static>>,
    numbering: HashMap<u16, HashMap<String, usize>>,
    /// By schema id, and whether it is the state's (else the reference's).
    layouts: HashMap<(u16, bool), Layout>,
}

impl Schemas {
    /// The layout of a state (`is_state`) or reference message on `topic`, whose channel has
    /// schema `id` and `encoding`.
    fn layout(
        &mut self,
        id: Option<u16>,
        encoding: &str,
        topic: &str,
        path: &Path,
        is_state: bool,
    ) -> Result<&Layout, Error> {
        let schema = proto_schema(id.and_then(|id| self.by_id.get(&id)), encoding, topic, path)?;
        let key = (schema.id, is_state);
        if !self.layouts.contains_key(&key) {
            let n = numbers_of(&mut self.numbering, schema, topic, path)?;
            let fields = if is_state {
                &proto::STATE
            } else {
                &proto::REFERENCE
            };
            self.layouts.insert(key, Layout::of(fields, n));
        }
        Ok(&self.layouts[&key])
    }
}

/// Why the digest stopped reading.
enum Stop {
    Failed(Error),
    /// The log is not in the recorder's order: read it through [`Log`] instead.
    OutOfOrder,
}

impl From<Error> for Stop {
    fn from(e: Error) -> Self {
        Self::Failed(e)
    }
}

/// The log is not in the recorder's order (see [`Stop::OutOfOrder`]).
struct OutOfOrder;

impl From<OutOfOrder> for Stop {
    fn from(_: OutOfOrder) -> Self {
        Self::OutOfOrder
    }
}

impl Digest {
    /// Read the log at `path` for the report.
    pub fn load(path: &Path) -> Result<Self, Error> {
        match Self::stream(path) {
            Ok(d) => Ok(d),
            Err(Stop::Failed(e)) => Err(e),
            Err(Stop::OutOfOrder) => Ok(Self::of(&Log::load(path)?)),
        }
    }

    fn stream(path: &Path) -> Result<Self, Stop> {
        let (file, len) = crate::logfile::open(path)?;
        let mut schemas = Schemas::default();
        // Per channel and per car rather than per topic name: no string is looked up or made
        // per message.
        let mut channels: HashMap<u16, Channel> = HashMap::new();
        let mut cars: Vec<Car> = Vec::new();
        let mut car_at: HashMap<String, usize> = HashMap::new();
        let mut metas: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
        let mut events = Vec::new();
        // The cars' positions at the log time being read, for the separation.
        let mut tick: Option<u64> = None;
        let mut here: Vec<[f64; 2]> = Vec::new();
        let mut min_separation: Option<f64> = None;
        each_record::<Stop>(file.take(len), len, false, path, |record| {
            match record {
                Record::Schema { header, data } => {
                    let schema = mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned().into(),
                    };
                    schemas.by_id.insert(header.id, schema);
                }
                Record::Channel(c) => {
                    let mut car = |id: &str| {
                        *car_at.entry(id.to_string()).or_insert_with(|| {
                            cars.push(Car {
                                name: id.to_string(),
                                ..Car::default()
                            });
                            cars.len() - 1
                        })
                    };
                    let wanted = match Topic::parse(&c.topic) {
                        Topic::State(id) => Wanted::State(car(id)),
                        Topic::Reference(id) => Wanted::Reference(car(id)),
                        Topic::EventsStructured => Wanted::Events,
                        _ => Wanted::Other,
                    };
                    // A channel written again (a recovered file may) keeps its count.
                    channels.entry(c.id).or_insert(Channel {
                        topic: c.topic,
                        wanted,
                        schema: (c.schema_id != 0).then_some(c.schema_id),
                        encoding: c.message_encoding,
                        count: 0,
                    });
                }
                Record::Metadata(m) => {
                    metas.entry(m.name).or_insert(m.metadata);
                }
                Record::Message { header, data } => {
                    let Some(Channel {
                        topic,
                        wanted,
                        schema,
                        encoding,
                        count,
                    }) = channels.get_mut(&header.channel_id)
                    else {
                        return Err(Error::format(
                            path,
                            format!("a message on unknown channel {}", header.channel_id),
                        )
                        .into());
                    };
                    *count += 1;
                    let ns = header.log_time;
                    let bad_proto = |e: proto::DecodeError| {
                        Error::format(path, format!("{topic} message {}: {e}", header.sequence))
                    };
                    match wanted {
                        Wanted::State(i) => {
                            let s = StateMsg::decode(
                                &data,
                                schemas.layout(*schema, encoding, topic, path, true)?,
                            )
                            .map_err(bad_proto)?;
                            let car = &mut cars[*i];
                            car.states += 1;
                            // Every car's position at one log time, then the next.
                            match tick {
                                Some(k) if ns < k => return Err(Stop::OutOfOrder),
                                Some(k) if ns > k => {
                                    min_separation = min_of(min_separation, closest_pair(&here));
                                    here.clear();
                                }
                                _ => {}
                            }
                            tick = Some(ns);
                            here.push([s.x, s.y]);
                            if let Some(p) = car.join.state(ns, [s.t, s.x, s.y])? {
                                car.errors.push(p);
                            }
                        }
                        Wanted::Reference(i) => {
                            let r = ReferenceMsg::decode(
                                &data,
                                schemas.layout(*schema, encoding, topic, path, false)?,
                            )
                            .map_err(bad_proto)?;
                            let car = &mut cars[*i];
                            if let Some(p) = car.join.reference(ns, [r.x, r.y])? {
                                car.errors.push(p);
                            }
                        }
                        Wanted::Events => {
                            let data = serde_json::from_slice(&data).map_err(|e| {
                                Error::format(
                                    path,
                                    format!("{topic} message {}: {e}", header.sequence),
                                )
                            })?;
                            events.push(Stamped {
                                log_time_ns: ns,
                                data,
                            });
                        }
                        Wanted::Other => {}
                    }
                }
                _ => {}
            }
            Ok(())
        })?;
        min_separation = min_of(min_separation, closest_pair(&here));
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        for c in channels.into_values() {
            *counts.entry(c.topic).or_insert(0) += c.count;
        }
        let states = cars
            .iter()
            .filter(|c| c.states > 0)
            .map(|c| (c.name.clone(), c.states))
            .collect();
        let errors = cars
            .into_iter()
            .filter(|c| !c.errors.is_empty())
            .map(|c| (c.name, c.errors))
            .collect();
        let Header {
            scenario,
            run,
            recording,
        } = Header::of(&metas, path)?;
        events.sort_by_key(|r| r.log_time_ns);
        Ok(Self {
            scenario,
            run,
            recording,
            errors,
            states,
            min_separation,
            events,
            counts,
        })
    }
}

impl Digest {
    /// What the report needs of a loaded log ([`Digest::load`] reads the same from a file
    /// without loading it).
    pub fn of(log: &Log) -> Self {
        Self {
            scenario: log.scenario.clone(),
            run: log.run.clone(),
            recording: log.recording.clone(),
            errors: log
                .states
                .keys()
                .map(|v| (v.clone(), log.errors(v)))
                .filter(|(_, e)| !e.is_empty())
                .collect(),
            states: log
                .states
                .iter()
                .map(|(v, rows)| (v.clone(), rows.len() as u64))
                .collect(),
            min_separation: log.min_separation(f64::NEG_INFINITY, f64::INFINITY),
            events: log.events.clone(),
            counts: log.counts.clone(),
        }
    }

    /// The simulated cars of the run, by id (leader first): those with a state topic or that
    /// the scenario simulates.
    pub fn cars(&self) -> Vec<String> {
        cars(&self.scenario, self.states.keys())
    }

    fn series(&self, vehicle: &str) -> &[(f64, f64)] {
        self.errors.get(vehicle).map_or(&[], Vec::as_slice)
    }

    /// RMS position error of `vehicle` over t ∈ [t0, t1], m (`None` without samples there).
    pub fn rms_error(&self, vehicle: &str, t0: f64, t1: f64) -> Option<f64> {
        rms(self.series(vehicle), t0, t1)
    }

    /// Largest position error of `vehicle` over t ∈ [t0, t1], m.
    pub fn max_error(&self, vehicle: &str, t0: f64, t1: f64) -> Option<f64> {
        max(self.series(vehicle), t0, t1)
    }

    /// The position error of `vehicle` at the last sample.
    pub fn final_error(&self, vehicle: &str) -> Option<f64> {
        self.series(vehicle).last().map(|(_, e)| *e)
    }

    /// When `vehicle`'s error, from `from` on, first stays below `band` for `hold` seconds.
    pub fn recovered_at(&self, vehicle: &str, from: f64, band: f64, hold: f64) -> Option<f64> {
        recovered_at(self.series(vehicle), from, band, hold)
    }

    /// Events of this kind (`fault_onset`, `detected`, …), in time order.
    pub fn events_of<'a>(
        &'a self,
        kind: &'a str,
    ) -> impl Iterator<Item = &'a crate::topics::EventMsg> + 'a {
        super::measures::events_of(self.events.iter().map(|r| &r.data), kind)
    }

    /// Events of this kind about `vehicle` (see the module documentation of [`super`]).
    pub fn events_about<'a>(
        &'a self,
        kind: &'a str,
        vehicle: &'a str,
    ) -> impl Iterator<Item = &'a crate::topics::EventMsg> + 'a {
        super::measures::events_about(self.events.iter().map(|r| &r.data), kind, vehicle)
    }

    /// Messages the recorder reported dropped (0 if it did not finish the file).
    pub fn dropped(&self) -> u64 {
        self.recording.as_ref().map_or(0, |r| r.dropped)
    }

    /// Ticks the log holds: as the recorder counted them, or, in a file it did not finish (a
    /// recovered log), the ticks of the car with the most states.
    pub fn ticks_held(&self) -> u64 {
        self.recording.as_ref().map_or_else(
            || self.states.values().copied().max().unwrap_or(0),
            |r| r.ticks_written,
        )
    }
}
