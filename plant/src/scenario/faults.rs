//! What a scenario does to its cars and processes: actuator faults (`[[faults]]`) with the
//! [`Signal`] that shapes them, external disturbances (`[[disturbances]]`), and process crashes
//! (`[[crashes]]`).
//!
//! The plant applies faults and disturbances to the torque and the dynamics; a crash is the
//! process SIGKILLing itself at a scheduled tick.

use serde::{Deserialize, Serialize};

use crate::bus::VehicleId;

/// Which actuator input a fault acts on. The thesis' "left"/"right" motors map to these two.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorChannel {
    /// τ₁, the drive torque.
    Drive,
    /// τ₂, the steering torque.
    Steering,
}

impl ActuatorChannel {
    /// Index into τ.
    pub fn index(self) -> usize {
        match self {
            Self::Drive => 0,
            Self::Steering => 1,
        }
    }
    /// Name used in logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Drive => "drive",
            Self::Steering => "steering",
        }
    }
}

/// A scalar signal of time: c + a e^(−λ(t − t₀)) + A sin(ω(t − t₀) + φ), with t₀ the onset when
/// `from_onset` (the default) or 0 otherwise (the thesis writes e^(−0.2t) with absolute t).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Signal {
    /// c.
    pub constant: f64,
    /// a.
    pub exp_amplitude: f64,
    /// λ, 1/s.
    pub exp_rate: f64,
    /// A.
    pub sin_amplitude: f64,
    /// ω, rad/s.
    pub sin_omega: f64,
    /// φ, rad.
    pub sin_phase: f64,
    /// Measure time from the fault's onset (true) or from t = 0 (false).
    pub absolute_time: bool,
}

/// The numeric fields of a [`Signal`] (and of its [`SignalRanges`]), in a fixed order.
pub const SIGNAL_TERMS: [&str; 6] = [
    "constant",
    "exp_amplitude",
    "exp_rate",
    "sin_amplitude",
    "sin_omega",
    "sin_phase",
];

impl Signal {
    /// (field name, value) of every numeric field, in the order of [`SIGNAL_TERMS`].
    pub fn terms(&self) -> [(&'static str, f64); 6] {
        let v = [
            self.constant,
            self.exp_amplitude,
            self.exp_rate,
            self.sin_amplitude,
            self.sin_omega,
            self.sin_phase,
        ];
        std::array::from_fn(|i| (SIGNAL_TERMS[i], v[i]))
    }

    /// The value at time t for a fault starting at `onset`.
    pub fn at(&self, t: f64, onset: f64) -> f64 {
        let tau = if self.absolute_time { t } else { t - onset };
        self.constant
            + self.exp_amplitude * (-self.exp_rate * tau).exp()
            + self.sin_amplitude * (self.sin_omega * tau + self.sin_phase).sin()
    }
}

/// Kind of actuator fault.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// τ = τ_N + ϑ(t) (chapter 3).
    Additive,
    /// τ = (1 − γ(t)) τ_N (chapters 4–5); combine with an additive fault for their mixed case.
    Multiplicative,
    /// The actuator delivers nothing: τ = 0 on that channel.
    Severe,
}

impl FaultKind {
    /// Every kind.
    pub const ALL: [Self; 3] = [Self::Additive, Self::Multiplicative, Self::Severe];

    /// Its name in scenarios, events and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Additive => "additive",
            Self::Multiplicative => "multiplicative",
            Self::Severe => "severe",
        }
    }

    /// The kind called `name` (see [`Self::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// An actuator fault, applied by the plant to the torque the car's motor actually produces.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// The faulty car (1…N).
    pub vehicle: VehicleId,
    /// Which input.
    pub channel: ActuatorChannel,
    /// How it acts.
    pub kind: FaultKind,
    /// Onset, s.
    pub start_s: f64,
    /// End, s (none: to the end of the run).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// ϑ(t) in N·m for additive faults, γ(t) in [0, 1) for multiplicative ones.
    #[serde(default)]
    pub signal: Signal,
}

impl Fault {
    /// Whether the fault acts at time t.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_s && self.end_s.is_none_or(|e| t < e)
    }
}

/// Which process of a run a [`Crash`] kills.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum CrashProcess {
    /// One vehicle's controller (`vehicle` says which).
    Agent,
    /// The channel.
    Channel,
    /// The recorder.
    Recorder,
    /// The plant.
    Plant,
}

impl CrashProcess {
    /// Name as in process command lines and events.
    pub fn name(self) -> &'static str {
        match self {
            Self::Agent => "agent",
            Self::Channel => "channel",
            Self::Recorder => "recorder",
            Self::Plant => "plant",
        }
    }
}

/// A scheduled process crash (`[[crashes]]`).
///
/// ```toml
/// [[crashes]]
/// process = "agent"   # "agent", "channel", "recorder" or "plant"
/// vehicle = 3         # which agent (agents only; 0 is the leader's)
/// start_s = 12.0      # the process dies at the first tick with t_k ≥ start_s
/// ```
///
/// A table of its own rather than a `[[faults]]` kind: an actuator fault acts on a car's input
/// (`channel`, `kind`, `signal`), a crash on a process, and sharing the table would make every
/// key of one meaningless for the other. The process kills itself with SIGKILL — no cleanup, no
/// goodbye — at the first tick k with k T_c ≥ `start_s`, exactly as an external `kill -9` would,
/// so that a scheduled crash tests the same paths as a real one, on a tick the same seed always
/// repeats. The recorder's tick is the next one it would write.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Crash {
    /// The process that dies.
    pub process: CrashProcess,
    /// For `agent`: the vehicle whose controller dies (0 the leader, 1…N a follower).
    #[serde(default)]
    pub vehicle: Option<VehicleId>,
    /// When, s: the first tick with t_k ≥ `start_s`.
    pub start_s: f64,
}

impl Crash {
    /// The tick at which it happens: the first k with k `period` ≥ `start_s`.
    pub fn tick(&self, period: f64) -> u64 {
        // The tolerance keeps 12.0 / 0.001 from rounding up to tick 12 001.
        (self.start_s / period - 1e-9).ceil().max(0.0) as u64
    }

    /// Whether it kills `process` (and, for an agent, the controller of `vehicle`).
    pub fn kills(&self, process: CrashProcess, vehicle: Option<VehicleId>) -> bool {
        self.process == process && (process != CrashProcess::Agent || self.vehicle == vehicle)
    }
}

/// An external disturbance on a car's ω̄̇ (eq. 5.2), in (m/s², rad/s²).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// The car (1…N).
    pub vehicle: VehicleId,
    /// On v̇.
    #[serde(default)]
    pub drive: Signal,
    /// On ẇ.
    #[serde(default)]
    pub steering: Signal,
    /// Onset, s.
    #[serde(default)]
    pub start_s: f64,
}
