//! The messages the fleet writes as JSON: events, formation re-assignments and `/plot`.

use serde::{Deserialize, Serialize};

use super::nan;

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
