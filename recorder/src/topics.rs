//! The fleet's own topics: their names, their messages and how they are encoded.
//!
//! Vehicles are named as in the thesis ([`plant::bus::vehicle_name`]): `L` for the leader, `1`…`N`
//! for the followers. Units: m, rad, s, m/s, rad/s, N·m; world frame as in [`plant::scenario`].
//!
//! | topic | message | encoding | when |
//! | --- | --- | --- | --- |
//! | `/plant/vehicles/<id>/state` | [`StateMsg`] | protobuf `fleet.VehicleState` | every `record.every_ticks` ticks, simulated cars only |
//! | `/agents/<id>/reference` | [`ReferenceMsg`] | protobuf `fleet.Reference` | same ticks, every agent |
//! | `/agents/<id>/diagnostics` | [`DiagnosticsMsg`] | protobuf `fleet.Diagnostics_<law>` | same ticks, every agent |
//! | `/agents/<id>/error` | [`ErrorMsg`] | protobuf `fleet.TrackingError` | same ticks, simulated cars: truth − reference |
//! | `/channel/links/<from>_<to>` | [`LinkMsg`] | protobuf `fleet.Link` | same ticks, every link |
//! | `/events` | [`crate::foxglove::Log`] | JSON `foxglove.Log` | every event |
//! | `/events/structured` | [`EventMsg`] | JSON `fleet.Event` | every event, beside `/events` |
//! | `/formation/assignment` | [`AssignmentMsg`] | JSON `fleet.Assignment` | every re-assignment a car solved (eq. 3.50), one per solver |
//! | `/scene` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | `record.scene_hz` |
//! | `/scene/path` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | every simulated second |
//! | `/scene/marks` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | at each fault onset and exclusion, every mark so far |
//! | `/plot` | [`PlotMsg`] | JSON `fleet.Plot` | `record.plot_hz`: the per-tick topics' plotted fields, decimated |
//! | `/tf` | [`crate::foxglove::FrameTransforms`] | JSON `foxglove.FrameTransforms` | `record.scene_hz` |
//!
//! The per-tick topics are protobuf ([`crate::proto`] says why); their field tables are there.
//! Numbers that are not finite are written as they are in protobuf, and as JSON `null` (read
//! back as NaN) in the JSON topics.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::json;

use crate::proto::{self, DecodeError, Decoded, Encoder, KINEMATICS};

/// Foxglove scene: the cars, their trails and labels.
pub const SCENE: &str = "/scene";
/// Foxglove scene: the leader's reference path, once per simulated second.
pub const SCENE_PATH: &str = "/scene/path";
/// Frame transforms.
pub const TF: &str = "/tf";
/// Events as foxglove.Log.
pub const EVENTS: &str = "/events";
/// Events with their fields.
pub const EVENTS_STRUCTURED: &str = "/events/structured";
/// Formation re-assignments (eq. 3.49–3.50).
pub const ASSIGNMENT: &str = "/formation/assignment";
/// Foxglove scene: a mark where each fault began and each car was excluded.
pub const SCENE_MARKS: &str = "/scene/marks";
/// What a layout plots, every car and link in one message, at `record.plot_hz`.
pub const PLOT: &str = "/plot";

/// `/plant/vehicles/<name>/state`.
pub fn state(name: &str) -> String {
    format!("/plant/vehicles/{name}/state")
}
/// `/agents/<name>/reference`.
pub fn reference(name: &str) -> String {
    format!("/agents/{name}/reference")
}
/// `/agents/<name>/diagnostics`.
pub fn diagnostics(name: &str) -> String {
    format!("/agents/{name}/diagnostics")
}
/// `/agents/<name>/error`.
pub fn error(name: &str) -> String {
    format!("/agents/{name}/error")
}
/// `/channel/links/<from>_<to>`.
pub fn link(from: &str, to: &str) -> String {
    format!("/channel/links/{from}_{to}")
}

/// Which kind of fleet topic a topic name is, with the vehicle or link it names.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Topic<'a> {
    /// `/plant/vehicles/<id>/state`.
    State(&'a str),
    /// `/agents/<id>/reference`.
    Reference(&'a str),
    /// `/agents/<id>/diagnostics`.
    Diagnostics(&'a str),
    /// `/agents/<id>/error`.
    Error(&'a str),
    /// `/channel/links/<from>_<to>`: the `<from>_<to>` part.
    Link(&'a str),
    /// `/events`.
    Events,
    /// `/events/structured`.
    EventsStructured,
    /// `/formation/assignment`.
    Assignment,
    /// `/scene`.
    Scene,
    /// `/tf`.
    Tf,
    /// `/plot`.
    Plot,
    /// Anything else.
    Other,
}

impl<'a> Topic<'a> {
    /// Classify a topic name.
    pub fn parse(topic: &'a str) -> Self {
        if let Some(rest) = topic.strip_prefix("/plant/vehicles/")
            && let Some(id) = rest.strip_suffix("/state")
        {
            return Self::State(id);
        }
        if let Some(rest) = topic.strip_prefix("/agents/") {
            if let Some(id) = rest.strip_suffix("/reference") {
                return Self::Reference(id);
            }
            if let Some(id) = rest.strip_suffix("/diagnostics") {
                return Self::Diagnostics(id);
            }
            if let Some(id) = rest.strip_suffix("/error") {
                return Self::Error(id);
            }
        }
        if let Some(link) = topic.strip_prefix("/channel/links/") {
            return Self::Link(link);
        }
        match topic {
            EVENTS => Self::Events,
            EVENTS_STRUCTURED => Self::EventsStructured,
            ASSIGNMENT => Self::Assignment,
            SCENE | SCENE_PATH | SCENE_MARKS => Self::Scene,
            PLOT => Self::Plot,
            TF => Self::Tf,
            _ => Self::Other,
        }
    }
}

/// The keys of a diagnostics message for a law whose diagnostics are `names`
/// ([`crate::laws::Laws::diagnostic_names`]), one per entry of `diag` (all
/// [`plant::bus::MAX_DIAG`]): the law's names, `d<i>` past their end, `diag_<name>` where a name
/// would clash with a fixed field or an earlier name.
pub fn diag_keys(names: &[String]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::with_capacity(plant::bus::MAX_DIAG);
    for i in 0..plant::bus::MAX_DIAG {
        let base = names.get(i).map_or_else(|| format!("d{i}"), Clone::clone);
        let mut key = base.clone();
        if DIAG_FIXED.contains(&key.as_str()) || keys.contains(&key) {
            key = format!("diag_{base}");
        }
        while keys.contains(&key) {
            key = format!("{key}_{i}");
        }
        keys.push(key);
    }
    keys
}

/// The fixed fields of a diagnostics message.
pub const DIAG_FIXED: [&str; 6] = ["t", "health", "fault_estimate", "slot", "tau", "motors_on"];

mod nan {
    //! f64 fields: non-finite values go out as `null` (serde_json's choice) and come back as NaN.
    use super::*;

    pub fn de<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
    pub fn de2<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        let v = <[Option<f64>; 2]>::deserialize(d)?;
        Ok(v.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// A car's true state at t_k (`/plant/vehicles/<id>/state`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateMsg {
    /// t_k, s.
    #[serde(deserialize_with = "nan::de")]
    pub t: f64,
    /// x, rear-axle midpoint, m.
    #[serde(deserialize_with = "nan::de")]
    pub x: f64,
    /// y, m.
    #[serde(deserialize_with = "nan::de")]
    pub y: f64,
    /// φ, heading, rad, CCW from x.
    #[serde(deserialize_with = "nan::de")]
    pub phi: f64,
    /// ψ, steering angle, rad, left positive.
    #[serde(deserialize_with = "nan::de")]
    pub psi: f64,
    /// v, m/s.
    #[serde(deserialize_with = "nan::de")]
    pub v: f64,
    /// w = ψ̇, rad/s.
    #[serde(deserialize_with = "nan::de")]
    pub w: f64,
    /// τ_N commanded (drive, steering), N·m.
    #[serde(deserialize_with = "nan::de2")]
    pub tau_cmd: [f64; 2],
    /// τ delivered after faults and saturation, N·m.
    #[serde(deserialize_with = "nan::de2")]
    pub tau_applied: [f64; 2],
    /// d, external disturbance on ω̄̇ (eq. 5.2).
    #[serde(deserialize_with = "nan::de2")]
    pub disturbance: [f64; 2],
    /// Motors on.
    pub alive: bool,
    /// Its controller missed this tick's deadline.
    pub deadline_missed: bool,
}

/// Where an agent's car should be at t_k (`/agents/<id>/reference`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceMsg {
    /// t_k, s.
    #[serde(deserialize_with = "nan::de")]
    pub t: f64,
    /// x, m.
    #[serde(deserialize_with = "nan::de")]
    pub x: f64,
    /// y, m.
    #[serde(deserialize_with = "nan::de")]
    pub y: f64,
    /// Heading, rad.
    #[serde(deserialize_with = "nan::de")]
    pub heading: f64,
}

/// Position error of a simulated car: its true (x, y) minus its agent's reference
/// (`/agents/<id>/error`), for plotting. The report recomputes it from state and reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorMsg {
    /// t_k, s.
    #[serde(deserialize_with = "nan::de")]
    pub t: f64,
    /// x − x_ref, m.
    #[serde(deserialize_with = "nan::de")]
    pub ex: f64,
    /// y − y_ref, m.
    #[serde(deserialize_with = "nan::de")]
    pub ey: f64,
    /// |(ex, ey)|, m.
    #[serde(deserialize_with = "nan::de")]
    pub distance: f64,
}

/// An agent's internals at t_k (`/agents/<id>/diagnostics`): fixed fields, then one field per
/// used entry of its `diag` array, named by [`diag_keys`].
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticsMsg {
    /// t_k, s.
    pub t: f64,
    /// 1 healthy, (0, 1) partial fault, 0 excluded.
    pub health: f64,
    /// Its estimate of its additive actuator fault (drive, steering), N·m.
    pub fault_estimate: [f64; 2],
    /// Formation slot (−1 none).
    pub slot: i32,
    /// τ_N it commanded, N·m.
    pub tau: [f64; 2],
    /// It keeps its motors on.
    pub motors_on: bool,
    /// The law's named entries, in order.
    pub values: Vec<(String, f64)>,
}

impl Serialize for DiagnosticsMsg {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(6 + self.values.len()))?;
        m.serialize_entry("t", &self.t)?;
        m.serialize_entry("health", &self.health)?;
        m.serialize_entry("fault_estimate", &self.fault_estimate)?;
        m.serialize_entry("slot", &self.slot)?;
        m.serialize_entry("tau", &self.tau)?;
        m.serialize_entry("motors_on", &self.motors_on)?;
        for (k, v) in &self.values {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl DiagnosticsMsg {
    /// Append the protobuf bytes of a diagnostics message to `buf` without building one: the
    /// fixed head, then `values` as fields 7, 8, … (the recorder's hot path).
    #[allow(clippy::too_many_arguments)]
    pub fn encode_parts(
        buf: &mut Vec<u8>,
        t: f64,
        health: f64,
        fault_estimate: [f64; 2],
        slot: i32,
        tau: [f64; 2],
        motors_on: bool,
        values: &[f64],
    ) {
        let mut e = Encoder::new(buf, &proto::DIAGNOSTICS_HEAD);
        e.double(t)
            .double(health)
            .doubles(&fault_estimate)
            .int32(slot)
            .doubles(&tau)
            .bool(motors_on);
        for v in values {
            e.double(*v);
        }
    }
    /// Append the protobuf bytes of this message to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        let values: Vec<f64> = self.values.iter().map(|(_, v)| *v).collect();
        Self::encode_parts(
            buf,
            self.t,
            self.health,
            self.fault_estimate,
            self.slot,
            self.tau,
            self.motors_on,
            &values,
        );
    }
    /// Read a message whose schema numbers its fields `numbers` (the fixed ones by name, every
    /// other field a named entry, in number order).
    pub fn decode(
        bytes: &[u8],
        numbers: &std::collections::HashMap<String, usize>,
    ) -> Result<Self, DecodeError> {
        let d = Decoded::parse(bytes)?;
        let n = |k: &str| numbers.get(k).copied().unwrap_or(0);
        let mut named: Vec<(&String, usize)> = numbers
            .iter()
            .filter(|(k, _)| !DIAG_FIXED.contains(&k.as_str()))
            .map(|(k, n)| (k, *n))
            .collect();
        named.sort_by_key(|(_, n)| *n);
        Ok(Self {
            t: d.double(n("t")),
            health: d.double(n("health")),
            fault_estimate: d.pair(n("fault_estimate")),
            slot: d.int32(n("slot"), -1),
            tau: d.pair(n("tau")),
            motors_on: d.bool(n("motors_on"), true),
            // Only the entries the agent sent: a law with fewer entries than the schema's
            // leaves the rest out.
            values: named
                .into_iter()
                .filter(|(_, i)| d.has(*i))
                .map(|(k, i)| (k.clone(), d.double(i)))
                .collect(),
        })
    }
    /// The value of a named entry.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.values.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// The part of a broadcast a link log shows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kinematics {
    /// x, m.
    #[serde(deserialize_with = "nan::de")]
    pub x: f64,
    /// y, m.
    #[serde(deserialize_with = "nan::de")]
    pub y: f64,
    /// φ, rad.
    #[serde(deserialize_with = "nan::de")]
    pub phi: f64,
    /// v, m/s.
    #[serde(deserialize_with = "nan::de")]
    pub v: f64,
    /// w, rad/s.
    #[serde(deserialize_with = "nan::de")]
    pub w: f64,
}

impl From<&plant::bus::Broadcast> for Kinematics {
    fn from(b: &plant::bus::Broadcast) -> Self {
        Self {
            x: b.x,
            y: b.y,
            phi: b.phi,
            v: b.v,
            w: b.w,
        }
    }
}

/// One directed link at t_k (`/channel/links/<from>_<to>`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkMsg {
    /// t_k, s.
    #[serde(deserialize_with = "nan::de")]
    pub t: f64,
    /// δ_ji applied (1 on clean links).
    #[serde(deserialize_with = "nan::de")]
    pub delta: f64,
    /// δ*, the mean the receiver knows.
    #[serde(deserialize_with = "nan::de")]
    pub delta_mean: f64,
    /// A fading schedule acted on the link.
    pub faded: bool,
    /// The sender's broadcast of this tick reached the channel.
    pub valid: bool,
    /// What the sender sent.
    pub sent: Kinematics,
    /// What the receiver got.
    pub received: Kinematics,
}

/// Field numbers of a message as its log's own schema gives them, for reading logs written by
/// another build: position `i` of the table → the number to read (0: the log lacks it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout(Vec<usize>);

impl Layout {
    /// This build's numbering of `table`.
    pub fn native(table: &proto::Table) -> Self {
        Self((1..=table.fields.len()).collect())
    }
    /// The numbering of `table` in a schema whose fields are numbered `numbers`.
    pub fn of(table: &proto::Table, numbers: &std::collections::HashMap<String, usize>) -> Self {
        Self(
            table
                .fields
                .iter()
                .map(|f| numbers.get(f.name).copied().unwrap_or(0))
                .collect(),
        )
    }
    fn n(&self, i: usize) -> usize {
        self.0.get(i).copied().unwrap_or(0)
    }
}

impl StateMsg {
    /// Append the protobuf bytes of this message to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        Encoder::new(buf, proto::STATE.fields)
            .double(self.t)
            .double(self.x)
            .double(self.y)
            .double(self.phi)
            .double(self.psi)
            .double(self.v)
            .double(self.w)
            .doubles(&self.tau_cmd)
            .doubles(&self.tau_applied)
            .doubles(&self.disturbance)
            .bool(self.alive)
            .bool(self.deadline_missed);
    }
    /// Read a message numbered by `l`.
    pub fn decode(bytes: &[u8], l: &Layout) -> Result<Self, DecodeError> {
        let d = Decoded::parse(bytes)?;
        Ok(Self {
            t: d.double(l.n(0)),
            x: d.double(l.n(1)),
            y: d.double(l.n(2)),
            phi: d.double(l.n(3)),
            psi: d.double(l.n(4)),
            v: d.double(l.n(5)),
            w: d.double(l.n(6)),
            tau_cmd: d.pair(l.n(7)),
            tau_applied: d.pair(l.n(8)),
            disturbance: d.pair(l.n(9)),
            alive: d.bool(l.n(10), true),
            deadline_missed: d.bool(l.n(11), false),
        })
    }
}

impl ReferenceMsg {
    /// Append the protobuf bytes of this message to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        Encoder::new(buf, proto::REFERENCE.fields)
            .double(self.t)
            .double(self.x)
            .double(self.y)
            .double(self.heading);
    }
    /// Read a message numbered by `l`.
    pub fn decode(bytes: &[u8], l: &Layout) -> Result<Self, DecodeError> {
        let d = Decoded::parse(bytes)?;
        Ok(Self {
            t: d.double(l.n(0)),
            x: d.double(l.n(1)),
            y: d.double(l.n(2)),
            heading: d.double(l.n(3)),
        })
    }
}

impl ErrorMsg {
    /// Append the protobuf bytes of this message to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        Encoder::new(buf, proto::ERROR.fields)
            .double(self.t)
            .double(self.ex)
            .double(self.ey)
            .double(self.distance);
    }
    /// Read a message numbered by `l`.
    pub fn decode(bytes: &[u8], l: &Layout) -> Result<Self, DecodeError> {
        let d = Decoded::parse(bytes)?;
        Ok(Self {
            t: d.double(l.n(0)),
            ex: d.double(l.n(1)),
            ey: d.double(l.n(2)),
            distance: d.double(l.n(3)),
        })
    }
}

impl Kinematics {
    fn encode(&self, e: &mut Encoder<'_>) {
        e.double(self.x)
            .double(self.y)
            .double(self.phi)
            .double(self.v)
            .double(self.w);
    }
    fn decode(d: &Decoded<'_>) -> Self {
        Self {
            x: d.double(1),
            y: d.double(2),
            phi: d.double(3),
            v: d.double(4),
            w: d.double(5),
        }
    }
}

impl LinkMsg {
    /// Append the protobuf bytes of this message to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        Encoder::new(buf, proto::LINK.fields)
            .double(self.t)
            .double(self.delta)
            .double(self.delta_mean)
            .bool(self.faded)
            .bool(self.valid)
            .message(&KINEMATICS, |e| self.sent.encode(e))
            .message(&KINEMATICS, |e| self.received.encode(e));
    }
    /// Read a message numbered by `l` (its nested kinematics numbered as this build's).
    pub fn decode(bytes: &[u8], l: &Layout) -> Result<Self, DecodeError> {
        let d = Decoded::parse(bytes)?;
        Ok(Self {
            t: d.double(l.n(0)),
            delta: d.double(l.n(1)),
            delta_mean: d.double(l.n(2)),
            faded: d.bool(l.n(3), false),
            valid: d.bool(l.n(4), true),
            sent: Kinematics::decode(&d.message(l.n(5))?),
            received: Kinematics::decode(&d.message(l.n(6))?),
        })
    }
}

/// An event with its fields (`/events/structured`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventMsg {
    /// When, s.
    #[serde(deserialize_with = "nan::de")]
    pub t: f64,
    /// Tick k.
    pub tick: u64,
    /// [`plant::bus::EventKind::name`]: `fault_onset`, `detected`, `excluded`, …
    pub kind: String,
    /// Sender's role: `plant`, `agent`, `channel`, `launcher`, `recorder`.
    pub role: String,
    /// Sending agent's vehicle name, if an agent sent it. Absent, not `null`, when there is none:
    /// Foxglove refuses a JSON schema with a type union such as `["string", "null"]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// The vehicle it concerns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<String>,
    /// The actuator input it concerns: `drive` or `steering`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    /// A value that goes with it.
    #[serde(deserialize_with = "nan::de")]
    pub value: f64,
    /// The text.
    pub message: String,
}

/// A point or offset in the plane, m. An object, not a pair: Foxglove refuses arrays of arrays in
/// a JSON schema, and `positions[0].x` is a path it can plot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point2 {
    /// x, m.
    #[serde(deserialize_with = "nan::de")]
    pub x: f64,
    /// y, m.
    #[serde(deserialize_with = "nan::de")]
    pub y: f64,
}

impl From<&[f64; 2]> for Point2 {
    fn from(&[x, y]: &[f64; 2]) -> Self {
        Self { x, y }
    }
}

/// One re-assignment as one car solved it (`/formation/assignment`): the healthy cars, where
/// they were (as broadcast, one control period before `t`), the new pattern's slots placed at the
/// virtual vehicle (eq. 3.49), the slot each car takes and the total cost (eq. 3.50). Every
/// healthy car solves it, so one re-assignment appears once per solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AssignmentMsg {
    /// When it was solved, s.
    pub t: f64,
    /// Tick k.
    pub tick: u64,
    /// The car that solved it.
    pub solver: String,
    /// The healthy cars, by id.
    pub vehicles: Vec<String>,
    /// p_i, their (x, y), m, world frame.
    pub positions: Vec<Point2>,
    /// S*, the pattern's slot offsets (x ahead, y left of the virtual vehicle), m.
    pub offsets: Vec<Point2>,
    /// p_j^v, the slots (x, y), m, world frame.
    pub slots: Vec<Point2>,
    /// The slot index each listed car takes.
    pub assigned_slot: Vec<u32>,
    /// Σ ‖p_i − p_{σ(i)}^v‖², m².
    pub cost: f64,
}

impl From<&plant::bus::Assignment> for AssignmentMsg {
    fn from(a: &plant::bus::Assignment) -> Self {
        let n = (a.n as usize).min(plant::bus::MAX_FOLLOWERS);
        Self {
            t: a.t,
            tick: a.tick,
            solver: plant::bus::vehicle_name(a.solver),
            vehicles: a.vehicles[..n]
                .iter()
                .map(|&v| plant::bus::vehicle_name(v))
                .collect(),
            positions: a.positions[..n].iter().map(Point2::from).collect(),
            offsets: a.offsets[..n].iter().map(Point2::from).collect(),
            slots: a.slots[..n].iter().map(Point2::from).collect(),
            assigned_slot: a.assigned_slot[..n].to_vec(),
            cost: a.cost,
        }
    }
}

const NUM: &str = "number";

fn props(fields: &[(&str, serde_json::Value)]) -> serde_json::Value {
    serde_json::Value::Object(
        fields
            .iter()
            .map(|(k, v)| ((*k).to_string(), v.clone()))
            .collect(),
    )
}

fn num(desc: &str) -> serde_json::Value {
    json!({"type": NUM, "description": desc})
}

fn object(
    title: &str,
    description: &str,
    fields: &[(&str, serde_json::Value)],
    required: &[&str],
) -> String {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": props(fields),
        "required": required,
    })
    .to_string()
}

/// Names of the fleet's JSON schemas. Protobuf schemas are named by their message
/// (`fleet.VehicleState`, …, [`crate::proto::diagnostics_name`]).
pub mod schema_name {
    /// [`super::EventMsg`].
    pub const EVENT: &str = "fleet.Event";
    /// [`super::AssignmentMsg`].
    pub const ASSIGNMENT: &str = "fleet.Assignment";
    /// [`super::PlotMsg`].
    pub const PLOT: &str = "fleet.Plot";
}

/// A value per actuator input, N·m: not a point in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Drive (rear wheels).
    #[serde(deserialize_with = "nan::de")]
    pub drive: f64,
    /// Steering.
    #[serde(deserialize_with = "nan::de")]
    pub steering: f64,
}

impl From<[f64; 2]> for Inputs {
    fn from([drive, steering]: [f64; 2]) -> Self {
        Self { drive, steering }
    }
}

/// One car (or the virtual leader) in a [`PlotMsg`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlotCar {
    /// Vehicle name: `L`, `1`, …
    pub id: String,
    /// Distance from its reference, m (simulated cars only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<f64>,
    /// 1 healthy, (0, 1) partial fault, 0 excluded.
    #[serde(deserialize_with = "nan::de")]
    pub health: f64,
    /// Its estimate of its additive actuator fault, N·m.
    pub fault_estimate: Inputs,
    /// The fault as injected (ground truth beside the estimate): what the scheduled faults do
    /// to the command, τ − τ_N = −γ τ_N + ϑ before gain mismatch and saturation, N·m (simulated
    /// cars with a fault scheduled only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<Inputs>,
    /// The law's internals that its layout plots (`crate::laws::Laws::plotted_diagnostics`; all of
    /// them are in `/agents/<id>/diagnostics`).
    pub diag: std::collections::BTreeMap<String, f64>,
}

/// One link in a [`PlotMsg`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlotLink {
    /// `<from>_<to>`, as in `/channel/links/<from>_<to>`.
    pub link: String,
    /// δ_ji applied (1 on clean links).
    #[serde(deserialize_with = "nan::de")]
    pub delta: f64,
    /// δ*, the mean the receiver knows.
    #[serde(deserialize_with = "nan::de")]
    pub delta_mean: f64,
}

/// What a layout plots, decimated to `record.plot_hz` (`/plot`): a copy of the fields of the
/// per-tick topics that a layout plots (only those: it is held in memory in batches), in one message per sample so that a layout for any team size reads one
/// topic (`/plot.cars[:]{id=="3"}.error`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlotMsg {
    /// t_k, s.
    pub t: f64,
    /// Every agent, by vehicle id.
    pub cars: Vec<PlotCar>,
    /// Every faded link, in the channel's order.
    pub links: Vec<PlotLink>,
}

/// JSON schema of [`PlotMsg`] for a log whose laws have these diagnostic keys.
pub fn plot_schema(diag_keys: &[String]) -> String {
    let inputs = |desc: &str| {
        json!({"type": "object", "description": desc,
               "properties": {"drive": num("drive, N·m"), "steering": num("steering, N·m")},
               "required": ["drive", "steering"]})
    };
    let diag: Vec<(&str, serde_json::Value)> = diag_keys
        .iter()
        .map(|k| (k.as_str(), num("see the law's docs")))
        .collect();
    let car = json!({
        "type": "object",
        "properties": {
            "id": {"type": "string", "description": "vehicle: L, 1, 2, …"},
            "error": num("distance from its reference, m"),
            "health": num("1 healthy, (0, 1) partial fault, 0 excluded"),
            "fault_estimate": inputs("its estimate of its additive actuator fault"),
            "fault": inputs("the fault as injected, tau - tau_N = -gamma tau_N + theta (ground truth)"),
            "diag": {"type": "object", "properties": props(&diag), "description": "the law's internals"},
        },
        "required": ["id", "health", "fault_estimate", "diag"],
    });
    let link = json!({
        "type": "object",
        "properties": {
            "link": {"type": "string", "description": "<from>_<to>"},
            "delta": num("delta_ji applied"),
            "delta_mean": num("delta*, the mean the receiver knows"),
        },
        "required": ["link", "delta", "delta_mean"],
    });
    object(
        schema_name::PLOT,
        "What a layout plots, decimated: every car and link",
        &[
            ("t", num("t_k, s")),
            ("cars", json!({"type": "array", "items": car})),
            ("links", json!({"type": "array", "items": link})),
        ],
        &["t", "cars", "links"],
    )
}

/// JSON schema of [`Point2`].
fn point_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"x": num("x, m"), "y": num("y, m")}, "required": ["x", "y"]})
}

/// JSON schema of [`AssignmentMsg`].
pub fn assignment_schema() -> String {
    let points =
        |desc: &str| json!({"type": "array", "items": point_schema(), "description": desc});
    let fields = [
        ("t", num("when it was solved, s")),
        (
            "tick",
            json!({"type": "integer", "minimum": 0, "description": "tick k"}),
        ),
        (
            "solver",
            json!({"type": "string", "description": "the car that solved it (1, 2, …)"}),
        ),
        (
            "vehicles",
            json!({"type": "array", "items": {"type": "string"}, "description": "the healthy cars, by id"}),
        ),
        (
            "positions",
            points(
                "p_i: each listed car's (x, y) as broadcast one control period before t, m, world frame",
            ),
        ),
        (
            "offsets",
            points("S*: the pattern's slot offsets, x ahead and y left of the virtual vehicle, m"),
        ),
        (
            "slots",
            points("p_j^v: the slots placed at the virtual vehicle (eq. 3.49), m, world frame"),
        ),
        (
            "assigned_slot",
            json!({"type": "array", "items": {"type": "integer", "minimum": 0},
                   "description": "index into slots of each listed car"}),
        ),
        (
            "cost",
            num("Σ ‖p_i − p_σ(i)^v‖² at the optimum (eq. 3.50), m²"),
        ),
    ];
    let req: Vec<&str> = fields.iter().map(|f| f.0).collect();
    object(
        schema_name::ASSIGNMENT,
        "A formation re-assignment as one car solved it",
        &fields,
        &req,
    )
}

/// JSON schema of [`EventMsg`].
pub fn event_schema() -> String {
    // Optional fields are left out of the message when empty (and so out of `required`).
    let opt = |desc: &str| json!({"type": "string", "description": desc});
    let fields = [
        ("t", num("simulation time, s")),
        (
            "tick",
            json!({"type": "integer", "minimum": 0, "description": "tick k"}),
        ),
        (
            "kind",
            json!({"type": "string", "description": "start, end, fault_onset, fault_end, detected, classified, accommodated, excluded, reassigned, deadline_missed, process_died, fading_onset, warning, recovered, unknown"}),
        ),
        (
            "role",
            json!({"type": "string", "description": "sender: launcher, plant, channel, recorder, agent"}),
        ),
        (
            "source",
            opt("the sending agent's vehicle (L, 1, …), absent for other senders"),
        ),
        ("vehicle", opt("the vehicle it concerns")),
        (
            "channel",
            opt("the actuator input it concerns: drive or steering"),
        ),
        (
            "value",
            num("a value that goes with it (fault size, estimate, cost, …)"),
        ),
        (
            "message",
            json!({"type": "string", "description": "the text"}),
        ),
    ];
    let req: Vec<&str> = fields
        .iter()
        .map(|f| f.0)
        .filter(|k| !["source", "vehicle", "channel"].contains(k))
        .collect();
    object(
        schema_name::EVENT,
        "A fleet event with its fields",
        &fields,
        &req,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_round_trip() {
        assert_eq!(Topic::parse(&state("L")), Topic::State("L"));
        assert_eq!(Topic::parse(&reference("2")), Topic::Reference("2"));
        assert_eq!(Topic::parse(&diagnostics("12")), Topic::Diagnostics("12"));
        assert_eq!(Topic::parse(&error("1")), Topic::Error("1"));
        assert_eq!(Topic::parse(&link("L", "3")), Topic::Link("L_3"));
        assert_eq!(Topic::parse("/events"), Topic::Events);
        assert_eq!(Topic::parse("/events/structured"), Topic::EventsStructured);
        assert_eq!(Topic::parse("/formation/assignment"), Topic::Assignment);
        assert_eq!(Topic::parse("/x"), Topic::Other);
    }

    #[test]
    fn diag_keys_are_unique_and_avoid_fixed_fields() {
        let names: Vec<String> = ["health", "s_v", "s_v", "d3"].map(String::from).to_vec();
        let keys = diag_keys(&names);
        assert_eq!(&keys[..4], ["diag_health", "s_v", "diag_s_v", "d3"]);
        assert_eq!(keys.len(), plant::bus::MAX_DIAG);
        let set: std::collections::BTreeSet<_> = keys.iter().collect();
        assert_eq!(set.len(), keys.len());
        assert!(keys.iter().all(|k| !DIAG_FIXED.contains(&k.as_str())));
    }

    #[test]
    fn json_schemas_are_json() {
        for s in [
            event_schema(),
            assignment_schema(),
            plot_schema(&["s".into()]),
        ] {
            let v: serde_json::Value = serde_json::from_str(&s).unwrap();
            assert!(v["title"].as_str().unwrap().starts_with("fleet."));
        }
    }

    #[test]
    fn per_tick_messages_round_trip_through_protobuf() {
        let s = StateMsg {
            t: 1.0,
            x: -0.5,
            y: f64::NAN,
            phi: 3.0,
            psi: -0.1,
            v: 1.2,
            w: f64::INFINITY,
            tau_cmd: [0.1, -0.2],
            tau_applied: [0.0, -0.2],
            disturbance: [0.0, 0.0],
            alive: false,
            deadline_missed: true,
        };
        let mut buf = Vec::new();
        s.encode(&mut buf);
        let back = StateMsg::decode(&buf, &Layout::native(&proto::STATE)).unwrap();
        assert!(back.y.is_nan());
        assert_eq!(
            (back.x, back.w, back.tau_cmd, back.alive),
            (s.x, s.w, s.tau_cmd, false)
        );
        assert!(back.deadline_missed);

        let k = Kinematics {
            x: 1.0,
            y: 2.0,
            phi: 0.5,
            v: 1.1,
            w: 0.0,
        };
        let l = LinkMsg {
            t: 2.0,
            delta: 0.45,
            delta_mean: 0.5,
            faded: true,
            valid: true,
            sent: k,
            received: Kinematics { x: 0.45, ..k },
        };
        buf.clear();
        l.encode(&mut buf);
        assert_eq!(
            LinkMsg::decode(&buf, &Layout::native(&proto::LINK)).unwrap(),
            l
        );
    }

    #[test]
    fn a_log_is_read_by_its_own_numbering() {
        // A schema that numbers `heading` 1 and `t` 4 (a reordered table of another build).
        let numbers = std::collections::HashMap::from([
            ("heading".to_string(), 1),
            ("x".to_string(), 2),
            ("y".to_string(), 3),
            ("t".to_string(), 4),
        ]);
        let mut buf = Vec::new();
        ReferenceMsg {
            t: 9.0,
            x: 1.0,
            y: 2.0,
            heading: 0.25,
        }
        .encode(&mut buf);
        let back = ReferenceMsg::decode(&buf, &Layout::of(&proto::REFERENCE, &numbers)).unwrap();
        assert_eq!((back.t, back.heading), (0.25, 9.0));
    }

    #[test]
    fn diagnostics_keep_their_names_and_order() {
        let d = DiagnosticsMsg {
            t: 0.5,
            health: 1.0,
            fault_estimate: [0.0, 0.1],
            slot: -1,
            tau: [1.0, -1.0],
            motors_on: true,
            values: vec![("s".into(), 3.0), ("a".into(), 4.0)],
        };
        let mut buf = Vec::new();
        d.encode(&mut buf);
        let (name, data) = proto::diagnostics_schema("x", &["s".into(), "a".into()]);
        let numbers = proto::field_numbers(&name, &data).unwrap();
        let back = DiagnosticsMsg::decode(&buf, &numbers).unwrap();
        assert_eq!(back, d);
        assert_eq!(back.get("a"), Some(4.0));
    }
}
