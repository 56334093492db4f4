//! The per-tick messages — a car's state, an agent's reference, diagnostics and tracking error,
//! a link — and their protobuf encoding and decoding ([`crate::proto`] holds their field tables).

use serde::{Deserialize, Serialize, Serializer};

use super::nan;
use crate::proto::{self, DecodeError, Decoded, Encoder, KINEMATICS};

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
