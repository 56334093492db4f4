//! The fleet's own topics: their names, the JSON messages on them and their JSON schemas.
//!
//! Vehicles are named as in the thesis ([`plant::bus::vehicle_name`]): `L` for the leader, `1`…`N`
//! for the followers. Units: m, rad, s, m/s, rad/s, N·m; world frame as in [`plant::scenario`].
//!
//! | topic | message | when |
//! | --- | --- | --- |
//! | `/plant/vehicles/<id>/state` | [`StateMsg`] | every `record.every_ticks` ticks, simulated cars only |
//! | `/agents/<id>/reference` | [`ReferenceMsg`] | same ticks, every agent |
//! | `/agents/<id>/diagnostics` | [`DiagnosticsMsg`] | same ticks, every agent |
//! | `/agents/<id>/error` | [`ErrorMsg`] | same ticks, simulated cars: truth − reference |
//! | `/channel/links/<from>_<to>` | [`LinkMsg`] | same ticks, every link |
//! | `/events` | [`crate::foxglove::Log`] | every event |
//! | `/events/structured` | [`EventMsg`] | every event, beside `/events` |
//! | `/formation/assignment` | [`AssignmentMsg`] | every re-assignment a car solved (eq. 3.50), one per solver |
//! | `/scene` | [`crate::foxglove::SceneUpdate`] | `record.scene_hz` |
//! | `/tf` | [`crate::foxglove::FrameTransforms`] | `record.scene_hz` |
//!
//! Numbers that are not finite are written as JSON `null` and read back as NaN.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::json;

/// Foxglove scene.
pub const SCENE: &str = "/scene";
/// Frame transforms.
pub const TF: &str = "/tf";
/// Events as foxglove.Log.
pub const EVENTS: &str = "/events";
/// Events with their fields.
pub const EVENTS_STRUCTURED: &str = "/events/structured";
/// Formation re-assignments (eq. 3.49–3.50).
pub const ASSIGNMENT: &str = "/formation/assignment";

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
            SCENE => Self::Scene,
            TF => Self::Tf,
            _ => Self::Other,
        }
    }
}

/// Names of the entries of [`plant::bus::AgentOutput::diag`] for a control law (a law's
/// `name()`, see [`crate::writer::law_of`]): the agents crate's own list, empty for a law it
/// does not know.
pub fn diag_names(law: &str) -> &'static [&'static str] {
    agents::control::diagnostic_names(law)
}

/// The keys of a diagnostics message for `law`, one per entry of `diag` (all [`plant::bus::MAX_DIAG`]):
/// the law's names, `d<i>` past their end, `diag_<name>` where a name would clash with a fixed
/// field or an earlier name.
pub fn diag_keys(law: &str) -> Vec<String> {
    let names = diag_names(law);
    let mut keys: Vec<String> = Vec::with_capacity(plant::bus::MAX_DIAG);
    for i in 0..plant::bus::MAX_DIAG {
        let base = names
            .get(i)
            .map_or_else(|| format!("d{i}"), |s| (*s).to_string());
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
    /// Read back from the JSON of a message (fields in any order; the other keys become
    /// `values`, sorted by key whatever the JSON map type keeps).
    pub fn from_json(v: &serde_json::Value) -> Option<Self> {
        let obj = v.as_object()?;
        let num = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
        let pair = |k: &str| -> [f64; 2] {
            let a = obj.get(k).and_then(|x| x.as_array());
            [0, 1].map(|i| a.and_then(|a| a.get(i)).map_or(f64::NAN, num))
        };
        let mut values: Vec<(String, f64)> = obj
            .iter()
            .filter(|(k, _)| !DIAG_FIXED.contains(&k.as_str()))
            .map(|(k, x)| (k.clone(), num(x)))
            .collect();
        values.sort_by(|a, b| a.0.cmp(&b.0));
        Some(Self {
            t: num(obj.get("t")?),
            health: obj.get("health").map_or(f64::NAN, num),
            fault_estimate: pair("fault_estimate"),
            slot: obj.get("slot").and_then(|x| x.as_i64()).unwrap_or(-1) as i32,
            tau: pair("tau"),
            motors_on: obj
                .get("motors_on")
                .and_then(|x| x.as_bool())
                .unwrap_or(true),
            values,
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
    /// Sending agent's vehicle name, if an agent sent it.
    pub source: Option<String>,
    /// The vehicle it concerns.
    pub vehicle: Option<String>,
    /// The actuator input it concerns: `drive` or `steering`.
    pub channel: Option<String>,
    /// A value that goes with it.
    #[serde(deserialize_with = "nan::de")]
    pub value: f64,
    /// The text.
    pub message: String,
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
    pub positions: Vec<[f64; 2]>,
    /// S*, the pattern's slot offsets (x ahead, y left of the virtual vehicle), m.
    pub offsets: Vec<[f64; 2]>,
    /// p_j^v, the slots (x, y), m, world frame.
    pub slots: Vec<[f64; 2]>,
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
            positions: a.positions[..n].to_vec(),
            offsets: a.offsets[..n].to_vec(),
            slots: a.slots[..n].to_vec(),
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

fn pair(desc: &str) -> serde_json::Value {
    json!({"type": "array", "items": {"type": NUM}, "minItems": 2, "maxItems": 2, "description": desc})
}

fn boolean(desc: &str) -> serde_json::Value {
    json!({"type": "boolean", "description": desc})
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

/// Schema names of the fleet's topics.
pub mod schema_name {
    /// [`super::StateMsg`].
    pub const STATE: &str = "fleet.VehicleState";
    /// [`super::ReferenceMsg`].
    pub const REFERENCE: &str = "fleet.Reference";
    /// [`super::ErrorMsg`].
    pub const ERROR: &str = "fleet.TrackingError";
    /// [`super::DiagnosticsMsg`].
    pub const DIAGNOSTICS: &str = "fleet.Diagnostics";
    /// [`super::LinkMsg`].
    pub const LINK: &str = "fleet.Link";
    /// [`super::EventMsg`].
    pub const EVENT: &str = "fleet.Event";
    /// [`super::AssignmentMsg`].
    pub const ASSIGNMENT: &str = "fleet.Assignment";
}

/// JSON schema of [`StateMsg`].
pub fn state_schema() -> String {
    let fields = [
        ("t", num("t_k, simulation time, s")),
        ("x", num("x, rear-axle midpoint, m, world frame")),
        ("y", num("y, m, world frame")),
        ("phi", num("φ, heading, rad, CCW from x")),
        ("psi", num("ψ, steering angle, rad, left positive")),
        ("v", num("v, speed, m/s")),
        ("w", num("w = ψ̇, steering rate, rad/s")),
        ("tau_cmd", pair("τ_N commanded (drive, steering), N·m")),
        (
            "tau_applied",
            pair("τ delivered after faults and saturation (drive, steering), N·m"),
        ),
        (
            "disturbance",
            pair("d, external disturbance on ω̄̇ (eq. 5.2)"),
        ),
        ("alive", boolean("motors on")),
        (
            "deadline_missed",
            boolean("its controller missed this tick's deadline"),
        ),
    ];
    let req: Vec<&str> = fields.iter().map(|f| f.0).collect();
    object(
        schema_name::STATE,
        "A car's true state at t_k, before measurement noise",
        &fields,
        &req,
    )
}

/// JSON schema of [`ReferenceMsg`].
pub fn reference_schema() -> String {
    let fields = [
        ("t", num("t_k, s")),
        ("x", num("x, m, world frame")),
        ("y", num("y, m, world frame")),
        ("heading", num("heading, rad, CCW from x")),
    ];
    object(
        schema_name::REFERENCE,
        "Where the agent's car should be at t_k",
        &fields,
        &["t", "x", "y", "heading"],
    )
}

/// JSON schema of [`ErrorMsg`].
pub fn error_schema() -> String {
    let fields = [
        ("t", num("t_k, s")),
        ("ex", num("x − x_ref, m")),
        ("ey", num("y − y_ref, m")),
        ("distance", num("position error |(ex, ey)|, m")),
    ];
    object(
        schema_name::ERROR,
        "A simulated car's true position minus its agent's reference",
        &fields,
        &["t", "ex", "ey", "distance"],
    )
}

/// JSON schema of [`DiagnosticsMsg`] for an agent whose entries are named `keys`.
pub fn diagnostics_schema(law: &str, keys: &[String]) -> String {
    let mut fields = vec![
        ("t", num("t_k, s")),
        (
            "health",
            num("1 healthy, (0, 1) accommodating a partial fault, 0 excluded"),
        ),
        (
            "fault_estimate",
            pair("estimate of its additive actuator fault (drive, steering), N·m"),
        ),
        (
            "slot",
            json!({"type": "integer", "description": "formation slot held (−1 none)"}),
        ),
        ("tau", pair("τ_N commanded (drive, steering), N·m")),
        ("motors_on", boolean("it keeps its motors on")),
    ];
    let descs: Vec<String> = (0..keys.len())
        .map(|i| format!("diag[{i}] of law `{law}`"))
        .collect();
    for (k, d) in keys.iter().zip(&descs) {
        fields.push((k.as_str(), num(d)));
    }
    object(
        schema_name::DIAGNOSTICS,
        "An agent's internals at t_k",
        &fields,
        &DIAG_FIXED,
    )
}

/// JSON schema of [`LinkMsg`].
pub fn link_schema() -> String {
    let kin = |desc: &str| {
        json!({
            "type": "object",
            "description": desc,
            "properties": {
                "x": {"type": NUM, "description": "x, m"},
                "y": {"type": NUM, "description": "y, m"},
                "phi": {"type": NUM, "description": "φ, rad"},
                "v": {"type": NUM, "description": "v, m/s"},
                "w": {"type": NUM, "description": "w, rad/s"},
            },
            "required": ["x", "y", "phi", "v", "w"],
        })
    };
    let fields = [
        ("t", num("t_k, s")),
        (
            "delta",
            num("δ_ji, the fading factor applied (1 on clean links)"),
        ),
        ("delta_mean", num("δ*, the mean the receiver knows")),
        ("faded", boolean("a fading schedule acted on this link")),
        (
            "valid",
            boolean("the sender's broadcast of this tick reached the channel"),
        ),
        ("sent", kin("what the sender sent")),
        ("received", kin("what the receiver got")),
    ];
    let req: Vec<&str> = fields.iter().map(|f| f.0).collect();
    object(
        schema_name::LINK,
        "One directed vehicle-to-vehicle link at t_k",
        &fields,
        &req,
    )
}

/// JSON schema of [`AssignmentMsg`].
pub fn assignment_schema() -> String {
    let points = |desc: &str| {
        json!({"type": "array", "items": {"type": "array", "items": {"type": NUM}, "minItems": 2, "maxItems": 2},
               "description": desc})
    };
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
    let opt = |desc: &str| json!({"type": ["string", "null"], "description": desc});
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
            opt("the sending agent's vehicle (L, 1, …), null for other senders"),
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
    let req: Vec<&str> = fields.iter().map(|f| f.0).collect();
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
        let keys = diag_keys("formation");
        assert_eq!(keys.len(), plant::bus::MAX_DIAG);
        let set: std::collections::BTreeSet<_> = keys.iter().collect();
        assert_eq!(set.len(), keys.len());
        assert!(keys.iter().all(|k| !DIAG_FIXED.contains(&k.as_str())));
    }

    #[test]
    fn schemas_are_json() {
        for s in [
            state_schema(),
            reference_schema(),
            error_schema(),
            diagnostics_schema("x", &diag_keys("x")),
            link_schema(),
            event_schema(),
            assignment_schema(),
        ] {
            let v: serde_json::Value = serde_json::from_str(&s).unwrap();
            assert!(v["title"].as_str().unwrap().starts_with("fleet."));
        }
    }

    #[test]
    fn non_finite_numbers_come_back_as_nan() {
        let m = ReferenceMsg {
            t: 1.0,
            x: f64::NAN,
            y: f64::INFINITY,
            heading: 0.0,
        };
        let text = serde_json::to_string(&m).unwrap();
        assert_eq!(text, r#"{"t":1.0,"x":null,"y":null,"heading":0.0}"#);
        let back: ReferenceMsg = serde_json::from_str(&text).unwrap();
        assert!(back.x.is_nan() && back.y.is_nan());
    }

    #[test]
    fn diagnostics_keep_field_order() {
        let d = DiagnosticsMsg {
            t: 0.5,
            health: 1.0,
            fault_estimate: [0.0, 0.1],
            slot: 2,
            tau: [1.0, -1.0],
            motors_on: true,
            values: vec![("s".into(), 3.0), ("a".into(), 4.0)],
        };
        let text = serde_json::to_string(&d).unwrap();
        assert_eq!(
            text,
            r#"{"t":0.5,"health":1.0,"fault_estimate":[0.0,0.1],"slot":2,"tau":[1.0,-1.0],"motors_on":true,"s":3.0,"a":4.0}"#
        );
        let back = DiagnosticsMsg::from_json(&serde_json::from_str(&text).unwrap()).unwrap();
        assert_eq!(back.get("s"), Some(3.0));
        assert_eq!(back.slot, 2);
    }
}
