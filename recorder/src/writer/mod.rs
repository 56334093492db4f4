//! The MCAP writer: one file per run, chunked, zstd-compressed, with chunk indexes (time ranges)
//! and a summary, readable by Foxglove and by the official MCAP readers.
//!
//! The per-tick topics (state, reference, diagnostics, error, links) carry protobuf (`protobuf`
//! message encoding over a `protobuf` schema holding a `FileDescriptorSet`, see [`crate::proto`]);
//! the rest carry JSON (`json` over `jsonschema`): Foxglove's own schemas for `/scene`, `/tf` and
//! `/events`, the fleet's for events, assignments and `/plot` (see [`crate::topics`]). Log time
//! and publish time are both simulation time in ns, t_k = k T_c for per-tick data and the
//! event's own time for events.
//!
//! This module registers the channels and writes the per-tick topics, the scene and the
//! metadata; `plot` builds and batches the `/plot` samples, `events` writes events and
//! re-assignments, `recording` holds how a recording ended ([`End`], [`Losses`], [`Summary`]).
//!
//! Nothing from the wall clock, the machine or the process enters the file: the same inputs
//! written in the same order give the same bytes (compression runs single-threaded for that
//! reason). Metadata records:
//!
//! - `scenario`: `json` → the resolved scenario, as serde_json writes it;
//! - `run`: `scenario` (name), `seed`, `duration_s`, `ticks`, `control_period_s`;
//! - `laws` ([`crate::laws::META_LAWS`]): `json` → the run's [`crate::laws::Laws`];
//! - `recording` (written by [`LogWriter::finish`]): how the recording ended and what it lost
//!   (`end`, `ticks_expected`, `ticks_written`, `dropped`, `missing_samples`, `link_gaps`,
//!   `incomplete_buckets`, `late_samples`, `out_of_range`).

mod events;
mod plot;
mod recording;

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use plant::bus::{
    AgentOutput, LEADER, LinkSample, TruthState, VehicleId, truth_flags, vehicle_name,
};
use plant::scenario::{LeaderKind, Scenario};
use serde::Serialize;

use crate::error::Error;
use crate::foxglove;
use crate::laws::{Laws, META_LAWS};
use crate::proto;
use crate::scene::SceneBuilder;

pub use recording::{End, Losses, Summary};

use crate::topics::{
    self, DiagnosticsMsg, ErrorMsg, Kinematics, LinkMsg, ReferenceMsg, StateMsg, schema_name,
};

/// Name of the metadata record holding the scenario.
pub const META_SCENARIO: &str = "scenario";
/// Name of the metadata record describing the run.
pub const META_RUN: &str = "run";
/// Name of the metadata record describing how the recording ended.
pub const META_RECORDING: &str = "recording";

/// Uncompressed chunk size per channel of the log, bytes. Each chunk has an index in the summary
/// with one message-index offset per channel in the chunk (10 bytes in the file; a reader such as
/// Foxglove holds them all from the moment it opens the log). Chunks that grow with the channel
/// count keep that at about 10 B per 512 KiB of uncompressed log whatever the team size. While
/// the log is written those indexes wait on disk, not in memory ([`LogWriter::create`]).
const CHUNK_BYTES_PER_CHANNEL: u64 = 512 << 10;
/// Smallest and largest chunk, bytes. The chunk being written costs 16 bytes of message index per
/// message in memory (a 64 MiB chunk of ~150-byte messages: ~7 MiB), and Foxglove decompresses a
/// whole chunk to read any message of it. A killed recorder loses only what zstd and the file
/// buffer held, not the chunk: [`crate::recover`] reads the unfinished chunk's stream.
const CHUNK_MIN: u64 = 4 << 20;
const CHUNK_MAX: u64 = 64 << 20;

/// The chunk size for a log of `channels` channels.
pub fn chunk_size(channels: usize) -> u64 {
    (channels as u64 * CHUNK_BYTES_PER_CHANNEL).clamp(CHUNK_MIN, CHUNK_MAX)
}

/// One tick's data as the recorder collected it. Any part may be missing (empty) when the run
/// ended early or a process died; what is there is written.
#[derive(Debug, Clone, Copy)]
pub struct TickData<'a> {
    /// k.
    pub tick: u64,
    /// t_k, s.
    pub t: f64,
    /// The plant's truth, index = vehicle id (only entries flagged simulated are cars).
    pub truth: &'a [TruthState],
    /// The agents' outputs, in any order.
    pub agents: &'a [AgentOutput],
    /// The channel's links, in the channel's order.
    pub links: &'a [LinkSample],
}

#[derive(Debug, Clone, Copy)]
struct VehicleChannels {
    state: Option<u16>,
    reference: u16,
    diagnostics: u16,
    error: Option<u16>,
}

/// Writes a run's log. Per-tick topics are written every `record.every_ticks` ticks, `/scene` and
/// `/tf` at `record.scene_hz`, events always.
pub struct LogWriter<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    path: PathBuf,
    /// `control.law`: what an agent runs that the run's laws do not name.
    law: String,
    laws: Laws,
    period_ns: u64,
    every: u64,
    scene_every: u64,
    ticks: u64,
    leader_car: bool,
    schema_state: u16,
    schema_reference: u16,
    schema_error: u16,
    schema_link: u16,
    /// Index = vehicle id.
    vehicles: Vec<Option<VehicleChannels>>,
    links: BTreeMap<(VehicleId, VehicleId), u16>,
    /// The links in the scenario's order, which is the channel's: the order a tick's links come
    /// in, so that finding a link's channel is one comparison (`links` when it is not there).
    link_order: Vec<((VehicleId, VehicleId), u16)>,
    events: u16,
    events_structured: u16,
    assignment: u16,
    scene_channel: u16,
    path_channel: u16,
    path_every: u64,
    marks_channel: u16,
    plot_channel: u16,
    plot_every: u64,
    /// Each car's actuator faults, as the scenario schedules them (ground truth for `/plot`).
    faults: BTreeMap<VehicleId, Vec<plant::scenario::Fault>>,
    /// The diagnostic keys `/plot` carries, per law (those a layout plots).
    plot_keys: BTreeMap<String, Vec<(usize, String)>>,
    /// The links `/plot` carries: those a fading schedule acts on.
    plot_links: BTreeSet<(VehicleId, VehicleId)>,
    /// `/plot` samples held back: (header, bytes), and their size.
    plot_batch: Vec<(MessageHeader, Vec<u8>)>,
    plot_batch_bytes: usize,
    /// Whether `/plot` is held back in batches: in a file, yes (`plot.rs`); live, never, or a
    /// viewer's plots would stay empty for the first batch's 20 s.
    plot_batched: bool,
    tf_channel: u16,
    topic_of: BTreeMap<u16, String>,
    /// Schemas whose channels carry protobuf.
    protobuf: BTreeSet<u16>,
    /// One diagnostics schema per law.
    diag_schemas: BTreeMap<String, u16>,
    /// Index = channel id: the next sequence number, and the messages written.
    written: Vec<(u32, u64)>,
    scene: SceneBuilder,
    ticks_written: u64,
    buf: Vec<u8>,
    /// A tick's cars and agents, as indexes into its data, sorted by vehicle id (kept between
    /// ticks: no allocation per tick).
    order_cars: Vec<usize>,
    order_agents: Vec<usize>,
}

/// Vehicle ids past this are refused: the writer's tables are indexed by vehicle id.
const MAX_VEHICLE_ID: VehicleId = u16::MAX as VehicleId;

impl LogWriter<BufWriter<File>> {
    /// Create (truncate) the file at `path` and write the log's header, metadata and channels.
    /// The chunk indexes wait for the summary in an unnamed file beside it
    /// ([`crate::logfile::scratch_beside`]), so that the writer's memory does not grow with the
    /// run.
    pub fn create(path: &Path, scenario: &Scenario, laws: &Laws) -> Result<Self, Error> {
        let file = crate::logfile::open_for_writing(path)?;
        let mut w = Self::new(
            BufWriter::with_capacity(1 << 20, file),
            scenario,
            laws,
            path,
        )?;
        w.mcap
            .spill_chunk_indexes(crate::logfile::scratch_beside(path)?)
            .map_err(Error::mcap(path))?;
        Ok(w)
    }
}

/// Whether vehicle `id` is a car the plant simulates in this scenario.
pub fn simulated(s: &Scenario, id: VehicleId) -> bool {
    if id == LEADER {
        s.leader.kind == LeaderKind::Car
    } else {
        s.follower(id).is_some()
    }
}

/// The simulation time of tick k, ns: k × round(T_c in ns).
pub fn tick_nanos(s: &Scenario, tick: u64) -> u64 {
    tick * period_nanos(s)
}

fn period_nanos(s: &Scenario) -> u64 {
    ((s.timing.control_period_s * 1e9).round() as u64).max(1)
}

/// How many channels a log of this scenario has: four per vehicle at most, one per link, and
/// the fixed topics.
fn channel_count(s: &Scenario) -> usize {
    4 * s.vehicle_ids().len() + s.links().len() + 10
}

/// Ticks between two messages of a topic written at `hz`: round(1 / (hz T_c)), at least 1
/// (`/scene` and `/tf` at `record.scene_hz`, `/plot` at `record.plot_hz`, `/scene/path` at 1 Hz).
pub fn ticks_between(s: &Scenario, hz: f64) -> u64 {
    ((1.0 / (hz * s.timing.control_period_s)).round() as u64).max(1)
}

impl<W: Write + Seek> LogWriter<W> {
    /// Start a log on `w` for `scenario`, whose agents run `laws`; `path` only names the file in
    /// errors.
    pub fn new(w: W, scenario: &Scenario, laws: &Laws, path: &Path) -> Result<Self, Error> {
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // Level 1: the recorder must keep up with 20 000 ticks/s on two cores; higher levels
            // cost more CPU than they save in disk.
            .compression_level(1)
            .library(format!(
                "fleet-recorder/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .chunk_size(Some(chunk_size(channel_count(scenario))))
            // IMPORTANT: message indexes are required. Foxglove and `@mcap/core`'s indexed reader
            // refuse a chunked file without them ("Chunks without message indexes are not
            // currently supported"); the Python reader does not mind, so only the TypeScript
            // check in the tests catches their absence.
            .emit_message_indexes(true)
            // IMPORTANT: multi-threaded zstd output depends on the thread count, i.e. on the
            // machine; single-threaded output depends only on the input.
            .compression_threads(0);
        Self::with_options(w, scenario, laws, path, opts, true)
    }

    /// A log for the live view ([`crate::live`]): the same records, unchunked and uncompressed,
    /// so that each message reaches `w` as it is written, not a chunk later.
    pub fn live(w: W, scenario: &Scenario, laws: &Laws, path: &Path) -> Result<Self, Error> {
        let opts = WriteOptions::new()
            .use_chunks(false)
            .compression(None)
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .emit_chunk_indexes(false)
            .emit_metadata_indexes(false);
        Self::with_options(w, scenario, laws, path, opts, false)
    }

    fn with_options(
        w: W,
        scenario: &Scenario,
        laws: &Laws,
        path: &Path,
        opts: WriteOptions,
        plot_batched: bool,
    ) -> Result<Self, Error> {
        let mut mcap = opts.create(w).map_err(Error::mcap(path))?;
        let m = Error::mcap(path);
        let scenario_json = serde_json::to_string(scenario)
            .map_err(|e| Error::format(path, format!("scenario as JSON: {e}")))?;
        let laws_json = serde_json::to_string(laws)
            .map_err(|e| Error::format(path, format!("laws as JSON: {e}")))?;
        let meta = |name: &str, pairs: &[(&str, String)]| Metadata {
            name: name.into(),
            metadata: pairs
                .iter()
                .map(|(k, v)| ((*k).to_string(), v.clone()))
                .collect(),
        };
        let run = meta(
            META_RUN,
            &[
                ("scenario", scenario.name.clone()),
                ("seed", scenario.seed.to_string()),
                ("duration_s", scenario.duration_s.to_string()),
                ("ticks", scenario.ticks().to_string()),
                (
                    "control_period_s",
                    scenario.timing.control_period_s.to_string(),
                ),
            ],
        );
        let res = (|| {
            mcap.write_metadata(&meta(META_SCENARIO, &[("json", scenario_json)]))?;
            mcap.write_metadata(&run)?;
            mcap.write_metadata(&meta(META_LAWS, &[("json", laws_json)]))?;
            Ok::<_, mcap::McapError>(())
        })();
        res.map_err(m)?;

        let mut w = Self {
            mcap,
            path: path.into(),
            law: scenario.control.law.clone(),
            laws: laws.clone(),
            period_ns: period_nanos(scenario),
            every: scenario.record.every_ticks.max(1),
            scene_every: ticks_between(scenario, scenario.record.scene_hz),
            ticks: scenario.ticks(),
            leader_car: scenario.leader.kind == LeaderKind::Car,
            schema_state: 0,
            schema_reference: 0,
            schema_error: 0,
            schema_link: 0,
            vehicles: Vec::new(),
            links: BTreeMap::new(),
            link_order: Vec::new(),
            events: 0,
            events_structured: 0,
            assignment: 0,
            scene_channel: 0,
            path_channel: 0,
            path_every: ticks_between(scenario, 1.0),
            marks_channel: 0,
            plot_channel: 0,
            plot_every: ticks_between(scenario, scenario.record.plot_hz),
            faults: scenario.faults.iter().fold(BTreeMap::new(), |mut m, f| {
                m.entry(f.vehicle).or_insert_with(Vec::new).push(f.clone());
                m
            }),
            plot_keys: BTreeMap::new(),
            plot_links: crate::layout::faded_links(scenario).into_iter().collect(),
            plot_batch: Vec::new(),
            plot_batch_bytes: 0,
            plot_batched,
            tf_channel: 0,
            topic_of: BTreeMap::new(),
            protobuf: BTreeSet::new(),
            diag_schemas: BTreeMap::new(),
            written: Vec::new(),
            scene: SceneBuilder::new(scenario),
            ticks_written: 0,
            buf: Vec::with_capacity(1 << 16),
            order_cars: Vec::new(),
            order_agents: Vec::new(),
        };
        w.schema_state = w.proto_schema(proto::schema(&proto::STATE))?;
        w.schema_reference = w.proto_schema(proto::schema(&proto::REFERENCE))?;
        w.schema_error = w.proto_schema(proto::schema(&proto::ERROR))?;
        w.schema_link = w.proto_schema(proto::schema(&proto::LINK))?;
        // Channels in a fixed order: per vehicle by id its state (cars), reference,
        // diagnostics and error (cars); the links in the scenario's order; events; assignments; scene.
        let ids = scenario.vehicle_ids();
        for &id in &ids {
            w.vehicle(id, simulated(scenario, id))?;
        }
        for (from, to) in scenario.links() {
            let c = w.link_channel(from, to)?;
            w.link_order.push(((from, to), c));
        }
        let log = w.schema(foxglove::LOG, foxglove::LOG_SCHEMA)?;
        w.events = w.channel(log, topics::EVENTS, BTreeMap::new())?;
        let ev = w.schema(schema_name::EVENT, &topics::event_schema())?;
        w.events_structured = w.channel(ev, topics::EVENTS_STRUCTURED, BTreeMap::new())?;
        let asg = w.schema(schema_name::ASSIGNMENT, &topics::assignment_schema())?;
        w.assignment = w.channel(asg, topics::ASSIGNMENT, BTreeMap::new())?;
        let scene = w.schema(foxglove::SCENE_UPDATE, foxglove::SCENE_UPDATE_SCHEMA)?;
        w.scene_channel = w.channel(scene, topics::SCENE, BTreeMap::new())?;
        w.path_channel = w.channel(scene, topics::SCENE_PATH, BTreeMap::new())?;
        w.marks_channel = w.channel(scene, topics::SCENE_MARKS, BTreeMap::new())?;
        let mut keys: Vec<String> = Vec::new();
        // The leader's law first, then the followers': the order of the keys in `/plot`'s schema.
        let mut run_laws: Vec<String> = vec![w.law_for(LEADER).to_string(), w.law.clone()];
        run_laws.extend(laws.agents.values().cloned());
        run_laws.dedup();
        for law in run_laws {
            if w.plot_keys.contains_key(&law) {
                continue;
            }
            let all = topics::diag_keys(laws.diagnostic_names(&law));
            let plotted: Vec<(usize, String)> = laws
                .plotted_diagnostics(&law)
                .into_iter()
                .filter_map(|k| all.iter().position(|a| a == k).map(|i| (i, k.to_string())))
                .collect();
            for (_, key) in &plotted {
                if !keys.contains(key) {
                    keys.push(key.clone());
                }
            }
            w.plot_keys.insert(law, plotted);
        }
        let plot = w.schema(schema_name::PLOT, &topics::plot_schema(&keys))?;
        w.plot_channel = w.channel(plot, topics::PLOT, BTreeMap::new())?;
        let tf = w.schema(
            foxglove::FRAME_TRANSFORMS,
            foxglove::FRAME_TRANSFORMS_SCHEMA,
        )?;
        w.tf_channel = w.channel(tf, topics::TF, BTreeMap::new())?;
        Ok(w)
    }

    /// The law agent `id` runs: as the run's laws say, else `control.law`.
    fn law_for(&self, id: VehicleId) -> &str {
        self.laws.law_of(id).unwrap_or(&self.law)
    }

    fn schema(&mut self, name: &str, text: &str) -> Result<u16, Error> {
        self.mcap
            .add_schema(name, "jsonschema", text.as_bytes())
            .map_err(Error::mcap(&self.path))
    }

    fn proto_schema(&mut self, (name, data): (String, Vec<u8>)) -> Result<u16, Error> {
        let id = self
            .mcap
            .add_schema(&name, "protobuf", &data)
            .map_err(Error::mcap(&self.path))?;
        self.protobuf.insert(id);
        Ok(id)
    }

    fn channel(
        &mut self,
        schema: u16,
        topic: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<u16, Error> {
        let encoding = if self.protobuf.contains(&schema) {
            "protobuf"
        } else {
            "json"
        };
        let id = self
            .mcap
            .add_channel(schema, topic, encoding, &metadata)
            .map_err(Error::mcap(&self.path))?;
        self.topic_of.insert(id, topic.into());
        self.written_on(id);
        Ok(id)
    }

    /// The entry of `written` for `channel`, made on first use.
    fn written_on(&mut self, channel: u16) -> &mut (u32, u64) {
        let i = usize::from(channel);
        if self.written.len() <= i {
            self.written.resize(i + 1, (0, 0));
        }
        &mut self.written[i]
    }

    /// The channels of vehicle `id`, registering them on first use (a vehicle the scenario did
    /// not announce gets its channels when its first message arrives).
    fn vehicle(&mut self, id: VehicleId, car: bool) -> Result<VehicleChannels, Error> {
        if let Some(Some(v)) = self.vehicles.get(id as usize).copied() {
            if !car || v.state.is_some() {
                return Ok(v);
            }
            let name = vehicle_name(id);
            let state =
                Some(self.channel(self.schema_state, &topics::state(&name), BTreeMap::new())?);
            let error =
                Some(self.channel(self.schema_error, &topics::error(&name), BTreeMap::new())?);
            let v = VehicleChannels { state, error, ..v };
            self.vehicles[id as usize] = Some(v);
            return Ok(v);
        }
        if id > MAX_VEHICLE_ID {
            return Err(Error::format(
                &self.path,
                format!("vehicle id {id}: the log takes ids up to {MAX_VEHICLE_ID}"),
            ));
        }
        let name = vehicle_name(id);
        let law = self.law_for(id).to_string();
        let state = if car {
            Some(self.channel(self.schema_state, &topics::state(&name), BTreeMap::new())?)
        } else {
            None
        };
        let reference = self.channel(
            self.schema_reference,
            &topics::reference(&name),
            BTreeMap::new(),
        )?;
        let keys = topics::diag_keys(self.laws.diagnostic_names(&law));
        let schema = match self.diag_schemas.get(&law) {
            Some(&s) => s,
            None => {
                let s = self.proto_schema(proto::diagnostics_schema(&law, &keys))?;
                self.diag_schemas.insert(law.clone(), s);
                s
            }
        };
        let meta = BTreeMap::from([("law".to_string(), law.clone())]);
        let diagnostics = self.channel(schema, &topics::diagnostics(&name), meta)?;
        let error = if car {
            Some(self.channel(self.schema_error, &topics::error(&name), BTreeMap::new())?)
        } else {
            None
        };
        let v = VehicleChannels {
            state,
            reference,
            diagnostics,
            error,
        };
        if self.vehicles.len() <= id as usize {
            self.vehicles.resize(id as usize + 1, None);
        }
        self.vehicles[id as usize] = Some(v);
        Ok(v)
    }

    fn link_channel(&mut self, from: VehicleId, to: VehicleId) -> Result<u16, Error> {
        if let Some(&c) = self.links.get(&(from, to)) {
            return Ok(c);
        }
        let c = self.channel(
            self.schema_link,
            &topics::link(&vehicle_name(from), &vehicle_name(to)),
            BTreeMap::new(),
        )?;
        self.links.insert((from, to), c);
        Ok(c)
    }

    fn put<T: Serialize>(&mut self, channel: u16, ns: u64, msg: &T) -> Result<(), Error> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)
            .map_err(|e| Error::format(&self.path, format!("encoding a message: {e}")))?;
        self.put_buf(channel, ns)
    }

    /// Write a protobuf message that `encode` appends to the (cleared) buffer.
    fn put_proto(
        &mut self,
        channel: u16,
        ns: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), Error> {
        self.buf.clear();
        encode(&mut self.buf);
        self.put_buf(channel, ns)
    }

    /// The header of the next message on `channel` at `ns`, counted as written.
    fn header(&mut self, channel: u16, ns: u64) -> MessageHeader {
        let entry = self.written_on(channel);
        let header = MessageHeader {
            channel_id: channel,
            sequence: entry.0,
            log_time: ns,
            publish_time: ns,
        };
        entry.0 = entry.0.wrapping_add(1);
        entry.1 += 1;
        header
    }

    /// Write the buffer as one message.
    fn put_buf(&mut self, channel: u16, ns: u64) -> Result<(), Error> {
        let header = self.header(channel, ns);
        self.mcap
            .write_to_known_channel(&header, &self.buf)
            .map_err(Error::mcap(&self.path))
    }

    /// Write one tick: cars' states, then each agent's reference, diagnostics and error (by
    /// vehicle id), then the links, then `/scene` and `/tf` when due. Per-tick topics only on
    /// multiples of `record.every_ticks`.
    pub fn write_tick(&mut self, d: &TickData<'_>) -> Result<(), Error> {
        let ns = d.tick * self.period_ns;
        self.ticks_written += 1;
        if d.tick.is_multiple_of(self.every) {
            let mut cars = std::mem::take(&mut self.order_cars);
            let mut agents = std::mem::take(&mut self.order_agents);
            let r = self.write_per_tick(d, ns, &mut cars, &mut agents);
            (self.order_cars, self.order_agents) = (cars, agents);
            r?;
        }
        if d.tick.is_multiple_of(self.plot_every) && !d.agents.is_empty() {
            self.put_plot(ns, d)?;
        }
        if d.tick.is_multiple_of(self.scene_every)
            && (!d.truth.is_empty() || (!self.leader_car && !d.agents.is_empty()))
        {
            let (scene, tf) = self.scene.update(ns, d.truth, d.agents);
            self.put(self.scene_channel, ns, &scene)?;
            if d.tick.is_multiple_of(self.path_every) {
                let path = self.scene.path_update(ns);
                self.put(self.path_channel, ns, &path)?;
            }
            self.put(self.tf_channel, ns, &tf)?;
        }
        Ok(())
    }

    /// The per-tick topics of one tick; `cars` and `agents` are scratch space for their order.
    fn write_per_tick(
        &mut self,
        d: &TickData<'_>,
        ns: u64,
        cars: &mut Vec<usize>,
        agents: &mut Vec<usize>,
    ) -> Result<(), Error> {
        cars.clear();
        cars.extend((0..d.truth.len()).filter(|&i| d.truth[i].flags & truth_flags::SIMULATED != 0));
        // The plant's truth is indexed by vehicle id, so this sort finds it sorted.
        cars.sort_by_key(|&i| d.truth[i].vehicle);
        for &i in cars.iter() {
            let s = &d.truth[i];
            let ch = self.vehicle(s.vehicle, true)?;
            let msg = StateMsg {
                t: d.t,
                x: s.x,
                y: s.y,
                phi: s.phi,
                psi: s.psi,
                v: s.v,
                w: s.w,
                tau_cmd: s.tau_cmd,
                tau_applied: s.tau_applied,
                disturbance: s.disturbance,
                alive: s.flags & truth_flags::MOTORS_ON != 0,
                deadline_missed: s.flags & truth_flags::DEADLINE_MISSED != 0,
            };
            self.put_proto(ch.state.expect("a car has a state channel"), ns, |b| {
                msg.encode(b)
            })?;
        }
        agents.clear();
        agents.extend(0..d.agents.len());
        agents.sort_by_key(|&i| d.agents[i].vehicle);
        for &i in agents.iter() {
            let a = &d.agents[i];
            let car = car_of(d.truth, cars, a.vehicle);
            let ch = self.vehicle(a.vehicle, car.is_some())?;
            let [x, y, heading] = a.reference;
            let reference = ReferenceMsg {
                t: d.t,
                x,
                y,
                heading,
            };
            self.put_proto(ch.reference, ns, |b| reference.encode(b))?;
            // The schema names every entry of `diag` (diag_keys); only the used ones are sent.
            let n = (a.n_diag as usize).min(a.diag.len());
            self.put_proto(ch.diagnostics, ns, |b| {
                DiagnosticsMsg::encode_parts(
                    b,
                    d.t,
                    a.state.health,
                    a.state.fault_estimate,
                    a.state.slot,
                    a.tau,
                    a.motors_on != 0,
                    &a.diag[..n],
                )
            })?;
            if let (Some(s), Some(ech)) = (car, ch.error) {
                let (ex, ey) = (s.x - x, s.y - y);
                let error = ErrorMsg {
                    t: d.t,
                    ex,
                    ey,
                    distance: ex.hypot(ey),
                };
                self.put_proto(ech, ns, |b| error.encode(b))?;
            }
        }
        for (i, l) in d.links.iter().enumerate() {
            let ch = match self.link_order.get(i) {
                Some(&(key, c)) if key == (l.from, l.to) => c,
                _ => self.link_channel(l.from, l.to)?,
            };
            let msg = LinkMsg {
                t: d.t,
                delta: l.delta,
                delta_mean: l.delta_mean,
                faded: l.faded != 0,
                valid: l.valid != 0,
                sent: Kinematics::from(&l.sent),
                received: Kinematics::from(&l.received),
            };
            self.put_proto(ch, ns, |b| msg.encode(b))?;
        }
        Ok(())
    }

    /// Messages written so far, per topic (every registered topic, zero included).
    pub fn counts(&self) -> BTreeMap<String, u64> {
        self.topic_of
            .iter()
            .map(|(c, topic)| (topic.clone(), self.written[usize::from(*c)].1))
            .collect()
    }

    /// Ticks written so far.
    pub fn ticks_written(&self) -> u64 {
        self.ticks_written
    }

    /// Write the `recording` metadata, the summary and the footer; flush, and hand back the
    /// stream.
    pub fn finish(mut self, losses: Losses, end: End) -> Result<(Summary, W), Error> {
        self.flush_plot()?;
        let summary = Summary {
            messages: self.counts(),
            ticks_expected: self.ticks,
            ticks_written: self.ticks_written,
            dropped: losses.dropped(),
            losses,
            end,
        };
        let pairs = [
            ("end", end.name().to_string()),
            ("ticks_expected", summary.ticks_expected.to_string()),
            ("ticks_written", summary.ticks_written.to_string()),
            ("dropped", summary.dropped.to_string()),
            ("missing_samples", losses.missing_samples.to_string()),
            ("link_gaps", losses.link_gaps.to_string()),
            ("incomplete_buckets", losses.incomplete_buckets.to_string()),
            ("late_samples", losses.late_samples.to_string()),
            ("out_of_range", losses.out_of_range.to_string()),
        ];
        let meta = Metadata {
            name: META_RECORDING.into(),
            metadata: pairs
                .iter()
                .map(|(k, v)| ((*k).to_string(), v.clone()))
                .collect(),
        };
        let path = self.path.clone();
        self.mcap
            .write_metadata(&meta)
            .map_err(Error::mcap(&path))?;
        self.mcap.finish().map_err(Error::mcap(&path))?;
        let mut w = self.mcap.into_inner();
        w.flush().map_err(Error::io(&path))?;
        Ok((summary, w))
    }
}

/// The simulated car `vehicle` among a tick's `cars` (indexes into `truth`): where the plant puts
/// it, at index `vehicle`, else searched for (linear in the team only when that fails).
fn car_of<'a>(
    truth: &'a [TruthState],
    cars: &[usize],
    vehicle: VehicleId,
) -> Option<&'a TruthState> {
    match truth.get(vehicle as usize) {
        Some(s) if s.vehicle == vehicle && s.flags & truth_flags::SIMULATED != 0 => Some(s),
        _ => cars
            .iter()
            .map(|&i| &truth[i])
            .find(|s| s.vehicle == vehicle),
    }
}
