//! The scenario: everything a run is made of, read from TOML and validated before any process or
//! shared memory exists.
//!
//! Every process of a run reads the same resolved scenario (the launcher writes it, overrides
//! applied, as JSON beside the run), so the plant, the channel, the agents and the recorder can
//! never disagree about the fleet.
//!
//! Frames and units: the world frame has its origin at the arena's centre, x east, y north,
//! angles counter-clockwise from x. Lengths in metres, angles in radians unless a key says `_deg`,
//! times in seconds, torques in N·m. The origin matters: the thesis fades absolute coordinates
//! (eq. 4.11), so a fleet far from the origin sees larger faded errors.
//!
//! Faults come in two tables: `[[faults]]` break a car's actuator (the plant applies them to the
//! torque), `[[crashes]]` kill a process of the run (`process = "agent"` with a `vehicle`,
//! `"channel"`, `"recorder"` or `"plant"`, and `start_s`; see [`Crash`]). A crash is the process
//! SIGKILLing itself at the first tick with t_k ≥ `start_s`, so it is an external kill on a
//! reproducible tick; README.md ("When a process dies") says what the rest of the fleet does.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bus::{LEADER, MAX_FOLLOWERS, VehicleId};
use crate::model::VehicleParams;

pub mod path;

pub use path::Path2;

/// A scenario as written in a TOML file (see `scenarios/*.toml`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in reports and in the log's metadata.
    pub name: String,
    /// One line on what the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Which thesis chapter's experiment this reproduces (informational).
    #[serde(default)]
    pub chapter: Option<u32>,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of every random draw of the run (noise, fading, campaign draws).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Clocks and deadlines.
    #[serde(default)]
    pub timing: Timing,
    /// The car as the plant simulates it (the truth).
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// Multiplicative mismatch between the plant's parameters and the ones the controllers assume.
    #[serde(default)]
    pub mismatch: Mismatch,
    /// Measurement noise added by the plant to what the agents see.
    #[serde(default)]
    pub noise: Noise,
    /// The leader (virtual vehicle) and the path it follows.
    pub leader: Leader,
    /// The followers, numbered 1…N as in the thesis.
    pub followers: Vec<Follower>,
    /// Who hears whom.
    #[serde(default)]
    pub graph: Option<Graph>,
    /// The control law every follower runs, with its gains.
    #[serde(default)]
    pub control: Control,
    /// Formation patterns for smaller teams (after exclusions), keyed by team size.
    #[serde(default)]
    pub formation: Vec<Pattern>,
    /// Actuator faults and disturbances, as the plant applies them.
    #[serde(default)]
    pub faults: Vec<Fault>,
    /// Process crashes (`[[crashes]]`): an agent, the channel, the recorder or the plant dies as
    /// if SIGKILLed at a scheduled time.
    #[serde(default)]
    pub crashes: Vec<Crash>,
    /// External disturbances d_i (eq. 5.2), added to ω̄̇ by the plant.
    #[serde(default)]
    pub disturbances: Vec<Disturbance>,
    /// Fading on follower links (eq. 4.11).
    #[serde(default)]
    pub fading: Vec<Fading>,
    /// What the recorder writes.
    #[serde(default)]
    pub record: Record,
    /// Pass criteria of this scenario, used by tests and campaigns.
    #[serde(default)]
    pub expect: Expect,
    /// Random draws of fault parameters for campaigns, resolved into `faults` when the scenario
    /// is loaded ([`Scenario::resolve_draws`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub draws: Vec<Draw>,
}

fn default_seed() -> u64 {
    1
}

/// Clocks of a run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Timing {
    /// Plant integration step h, s (default 0.001). RK4 substeps per control period.
    pub plant_step_s: f64,
    /// Control period T_c, s (default 0.001): one tick of the lock-step bus.
    pub control_period_s: f64,
    /// Wall-clock time the plant waits for a controller's command before that car's motors go
    /// off for the tick, ms (default 2000). Generous, so that a loaded machine never changes a
    /// run's outcome; `--realtime` tightens it to ten control periods (at least 10 ms).
    pub deadline_ms: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            plant_step_s: 0.001,
            control_period_s: 0.001,
            deadline_ms: 2000.0,
        }
    }
}

impl Timing {
    /// Plant substeps per control tick.
    pub fn substeps(&self) -> u32 {
        (self.control_period_s / self.plant_step_s).round().max(1.0) as u32
    }
}

/// The controllers' view of the car differs from the truth by these factors (1 = exact).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Mismatch {
    /// Factor on the body mass m_c the plant uses relative to the nominal one.
    pub mass: f64,
    /// Factor on every inertia (I_bzz, I_wzz, I_w).
    pub inertia: f64,
    /// Factor on the actuator gain (torque delivered per torque commanded).
    pub actuator_gain: f64,
}

impl Default for Mismatch {
    fn default() -> Self {
        Self {
            mass: 1.0,
            inertia: 1.0,
            actuator_gain: 1.0,
        }
    }
}

/// Standard deviations of the white Gaussian measurement noise.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// On x and y, m.
    pub position_m: f64,
    /// On φ and ψ, rad.
    pub angle_rad: f64,
    /// On v, m/s.
    pub speed_mps: f64,
    /// On w = ψ̇, rad/s.
    pub steer_rate_radps: f64,
}

/// A pose and speed.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// φ, heading, deg, CCW from x.
    pub phi_deg: f64,
    /// ψ, steering angle, deg.
    pub psi_deg: f64,
    /// v, m/s.
    pub v: f64,
}

/// The leader.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Leader {
    /// `virtual`: a reference the leader agent computes (the thesis' virtual vehicle);
    /// `car`: a simulated car in the plant that tracks that reference.
    #[serde(default)]
    pub kind: LeaderKind,
    /// The path.
    pub path: Path2,
    /// Initial pose of a `car` leader (ignored for a virtual one, which starts on its path).
    #[serde(default)]
    pub initial: Option<Initial>,
}

/// See [`Leader::kind`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum LeaderKind {
    /// A reference only.
    #[default]
    Virtual,
    /// A simulated car.
    Car,
}

/// One follower.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Follower {
    /// 1…N; the list must hold each of 1…N once.
    pub id: VehicleId,
    /// (l_x, l_y): the car's place in the formation, in the leader's frame (x ahead, y left), m.
    #[serde(default)]
    pub offset: [f64; 2],
    /// Initial pose and speed.
    #[serde(default)]
    pub initial: Initial,
}

/// The communication graph of eq. 4.1: `a[i-1][j-1] = 1` when follower i hears follower j;
/// `b[i-1] = 1` when follower i hears the leader. Without it every follower hears the leader and
/// every other follower.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Graph {
    /// Follower adjacency A (N×N, zero diagonal).
    pub a: Vec<Vec<f64>>,
    /// Leader pinning, the diagonal of B (N).
    pub b: Vec<f64>,
}

/// The control law and its gains.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Which law the followers run (`formation` = chapter 3's Stage 1 over a computed-torque
    /// velocity loop; `dftfc`, `ftcc_smc`, `ftcc_itsm`, `aftcc` as the chapters add them).
    #[serde(default = "default_law")]
    pub law: String,
    /// Gains of that law; the agents crate validates them (unknown keys are refused).
    #[serde(default)]
    pub gains: toml::Table,
    /// Run the chapter's nominal law, fault tolerance and fading compensation off.
    #[serde(default)]
    pub baseline: bool,
}

fn default_law() -> String {
    "formation".into()
}

impl Default for Control {
    fn default() -> Self {
        Self {
            law: default_law(),
            gains: toml::Table::new(),
            baseline: false,
        }
    }
}

/// A formation pattern for a team of `size` cars (eq. 3.49): offsets in the leader's frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pattern {
    /// Team size this pattern is for.
    pub size: usize,
    /// One offset per slot, m.
    pub slots: Vec<[f64; 2]>,
}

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

/// Fading on follower links: δ ~ N(δ*, σ²) kept in (0, 1] (eq. 4.11).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fading {
    /// Sender (a follower id); links from the leader are never faded.
    pub from: VehicleId,
    /// Receiver (a follower id); none: every follower that hears `from`.
    #[serde(default)]
    pub to: Option<VehicleId>,
    /// δ*, the mean the receivers know.
    pub mean: f64,
    /// σ, the spread.
    #[serde(default)]
    pub sigma: f64,
    /// Onset, s.
    #[serde(default)]
    pub start_s: f64,
    /// End, s.
    #[serde(default)]
    pub end_s: Option<f64>,
}

impl Fading {
    /// Whether this fading acts on the link `from → to` at time t.
    pub fn applies(&self, from: VehicleId, to: VehicleId, t: f64) -> bool {
        self.from == from
            && self.to.is_none_or(|x| x == to)
            && t >= self.start_s
            && self.end_s.is_none_or(|e| t < e)
    }
}

/// What the recorder writes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Record {
    /// Write the per-tick topics every this many ticks (1 = every tick).
    pub every_ticks: u64,
    /// Rate of the 3D scene (`/scene`, `/tf`), Hz.
    pub scene_hz: f64,
    /// Trail length in the scene, s.
    pub trail_s: f64,
    /// Rate of `/plot`, the decimated copy of what a layout plots, Hz: Foxglove loads a plot of
    /// a few thousand points per series at once, of 1 kHz topics only slowly.
    pub plot_hz: f64,
}

impl Default for Record {
    fn default() -> Self {
        Self {
            every_ticks: 1,
            scene_hz: 20.0,
            trail_s: 10.0,
            plot_hz: 50.0,
        }
    }
}

/// What a run of this scenario must show to pass (checked by tests, `fleet run` and `fleet
/// batch` with `recorder::report::check`). Every criterion is optional; a scenario without any
/// states nothing and is neither passed nor failed.
///
/// "Followers in the formation" are the followers not excluded: an excluded car has left the
/// formation on purpose (chapter 3's severe faults), so its error to its old slot measures
/// nothing, and whether it should have been excluded is `excluded`'s question.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Expect {
    /// The RMS and max error are measured from this time on, s.
    pub settle_s: f64,
    /// Every follower in the formation: RMS position error after `settle_s` at most this, m.
    pub max_rms_error_m: Option<f64>,
    /// Cars never closer than this, m.
    pub min_separation_m: Option<f64>,
    /// Every follower in the formation: position error at the end of the run at most this, m.
    pub max_final_error_m: Option<f64>,
    /// Exactly these followers are excluded (`[]`: nobody), or `"faulty"`: exactly the followers
    /// with a fault whose onset falls within the run (for drawn vehicles).
    pub excluded: Option<Excluded>,
    /// At most this many followers are excluded.
    pub max_exclusions: Option<usize>,
    /// Every fault whose onset falls within the run is detected (a `detected` event about its
    /// vehicle) within this time of its onset, s.
    pub max_detection_s: Option<f64>,
    /// Every excluded follower is excluded within this time of its first fault's onset, s.
    pub max_exclusion_s: Option<f64>,
}

impl Expect {
    /// Whether the scenario states any pass criterion.
    pub fn has_criteria(&self) -> bool {
        self.max_rms_error_m.is_some()
            || self.min_separation_m.is_some()
            || self.max_final_error_m.is_some()
            || self.excluded.is_some()
            || self.max_exclusions.is_some()
            || self.max_detection_s.is_some()
            || self.max_exclusion_s.is_some()
    }
}

/// See [`Expect::excluded`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Excluded {
    /// Exactly these follower ids.
    These(Vec<VehicleId>),
    /// Exactly the faulty followers (`"faulty"`).
    Faulty(FaultyTag),
}

/// The one word `"faulty"` of [`Excluded::Faulty`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FaultyTag {
    /// `"faulty"`.
    Faulty,
}

/// A random draw of fault parameters, for campaigns (`[[draws]]`, see docs/campaigns.md).
///
/// Each drawn quantity is a pure function of (scenario seed, draw index, quantity): a uniform
/// from its own stream ([`crate::keyed`], with its own domain tag), so adding one range to a draw never changes what
/// another quantity draws, and the same seed always resolves to the same fault list. The draw
/// *sets* the fields of the faults it names (it never adds to them), so resolving twice gives
/// the same scenario.
///
/// ```toml
/// [[draws]]
/// faults = [0, 1]                        # indices into [[faults]], 0-based; all get the same values
/// start_s = [10.0, 20.0]                 # onset uniform in [10, 20] s
/// vehicle = [1, 2]                       # one of these followers, equally likely
/// channel = ["drive", "steering"]        # one of these inputs
/// signal = { constant = [-0.12, -0.08] } # any field of the fault's signal, uniform in [a, b]
/// ```
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    /// The `[[faults]]` entries (0-based) this draw sets; they share every drawn value, so a
    /// fault made of several entries (chapter 4's multiplicative + additive) moves as one.
    pub faults: Vec<usize>,
    /// Onset `start_s` uniform in [a, b], s.
    #[serde(default)]
    pub start_s: Option<[f64; 2]>,
    /// `vehicle`: one of these followers.
    #[serde(default)]
    pub vehicle: Option<Vec<VehicleId>>,
    /// `channel`: one of these inputs.
    #[serde(default)]
    pub channel: Option<Vec<ActuatorChannel>>,
    /// Fields of `signal`, each uniform in its [a, b].
    #[serde(default)]
    pub signal: SignalRanges,
}

/// [a, b] ranges for the fields of a [`Signal`] (see there for their meaning and units).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SignalRanges {
    /// c.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub constant: Option<[f64; 2]>,
    /// a.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exp_amplitude: Option<[f64; 2]>,
    /// λ, 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exp_rate: Option<[f64; 2]>,
    /// A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_amplitude: Option<[f64; 2]>,
    /// ω, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_omega: Option<[f64; 2]>,
    /// φ, rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sin_phase: Option<[f64; 2]>,
}

impl SignalRanges {
    /// (field name, range) of every field, drawn or not, in a fixed order.
    pub fn fields(&self) -> [(&'static str, Option<[f64; 2]>); 6] {
        let r = [
            self.constant,
            self.exp_amplitude,
            self.exp_rate,
            self.sin_amplitude,
            self.sin_omega,
            self.sin_phase,
        ];
        std::array::from_fn(|i| (SIGNAL_TERMS[i], r[i]))
    }
}

/// Domain tag of the draw streams ("plant/drw"), separating them from noise and fading.
const DRAW_DOMAIN: u64 = 0x706c_616e_742f_6472;

/// A uniform in [0, 1) for (seed, draw, quantity): its own generator, 53 random bits.
fn draw_unit(seed: u64, draw: usize, quantity: u64) -> f64 {
    use rand::Rng;
    let mut rng = crate::keyed::stream(seed, DRAW_DOMAIN, &[draw as u64, quantity]);
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A scenario that failed to load or validate. Each variant names the file and what is wrong.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Broken TOML, a wrong type, a missing or unknown key.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's words, naming the key.
        message: String,
    },
    /// Well-formed but impossible: a bad graph, a duplicate id, a negative duration, …
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The offending key, dotted.
        key: String,
        /// What is wrong.
        message: String,
    },
}

impl Scenario {
    /// Read, parse and validate a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.into(),
            source,
        })?;
        let mut scenario = Self::parse(&text, path)?;
        scenario.resolve_draws(path)?;
        scenario.validate(path)?;
        Ok(scenario)
    }

    /// Parse TOML text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        toml::from_str::<Scenario>(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ScenarioError::Parse {
                path: path.into(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })
    }

    /// Number of followers N.
    pub fn n_followers(&self) -> usize {
        self.followers.len()
    }

    /// Every vehicle id of the run, leader first.
    pub fn vehicle_ids(&self) -> Vec<VehicleId> {
        std::iter::once(LEADER)
            .chain(self.followers.iter().map(|f| f.id))
            .collect()
    }

    /// The follower with this id.
    pub fn follower(&self, id: VehicleId) -> Option<&Follower> {
        self.followers.iter().find(|f| f.id == id)
    }

    /// Total ticks of the run.
    pub fn ticks(&self) -> u64 {
        (self.duration_s / self.timing.control_period_s).round() as u64
    }

    /// The tick at which `process` (for an agent: the controller of `vehicle`) is scheduled to
    /// crash, if it is (`[[crashes]]`; the earliest if several name it).
    pub fn crash_tick(&self, process: CrashProcess, vehicle: Option<VehicleId>) -> Option<u64> {
        self.crashes
            .iter()
            .filter(|c| c.kills(process, vehicle))
            .map(|c| c.tick(self.timing.control_period_s))
            .min()
    }

    /// `[[crashes]]`: a known process, an existing vehicle for agents and none for the others,
    /// a time within the run, each process at most once.
    fn validate_crashes(&self, path: &Path) -> Result<(), ScenarioError> {
        let bad = |key: String, message: String| ScenarioError::Invalid {
            path: path.into(),
            key,
            message,
        };
        let ids = self.vehicle_ids();
        let mut seen: Vec<(CrashProcess, Option<VehicleId>, usize)> = Vec::new();
        for (k, c) in self.crashes.iter().enumerate() {
            match (c.process, c.vehicle) {
                (CrashProcess::Agent, None) => {
                    return Err(bad(
                        format!("crashes[{k}].vehicle"),
                        "an agent crash needs the vehicle whose controller dies (0 the leader, 1…N a follower)".into(),
                    ));
                }
                (CrashProcess::Agent, Some(v)) if !ids.contains(&v) => {
                    return Err(bad(
                        format!("crashes[{k}].vehicle"),
                        format!(
                            "no vehicle {v}: the run has the leader (0) and followers 1…{}",
                            self.n_followers()
                        ),
                    ));
                }
                (p, Some(_)) if p != CrashProcess::Agent => {
                    return Err(bad(
                        format!("crashes[{k}].vehicle"),
                        format!(
                            "only an agent crash names a vehicle, not a {} crash",
                            p.name()
                        ),
                    ));
                }
                _ => {}
            }
            if !(c.start_s.is_finite() && c.start_s >= 0.0 && c.start_s < self.duration_s)
                || c.tick(self.timing.control_period_s) >= self.ticks()
            {
                return Err(bad(
                    format!("crashes[{k}].start_s"),
                    format!(
                        "must lie within the run, 0 ≤ start_s < duration_s = {} s, got {}",
                        self.duration_s, c.start_s
                    ),
                ));
            }
            if let Some(&(_, _, j)) = seen
                .iter()
                .find(|(p, v, _)| *p == c.process && *v == c.vehicle)
            {
                return Err(bad(
                    format!("crashes[{k}]"),
                    format!("crashes[{j}] already kills this process: a process dies once"),
                ));
            }
            seen.push((c.process, c.vehicle, k));
        }
        Ok(())
    }

    /// A_ij (follower i hears follower j), with the all-to-all default.
    pub fn adjacency(&self, i: VehicleId, j: VehicleId) -> f64 {
        if i == j || i == LEADER || j == LEADER {
            return 0.0;
        }
        match &self.graph {
            Some(g) => g.a[i as usize - 1][j as usize - 1],
            None => 1.0,
        }
    }

    /// b_i (follower i hears the leader), with the all-hear-the-leader default.
    pub fn pinning(&self, i: VehicleId) -> f64 {
        match &self.graph {
            Some(g) => g.b[i as usize - 1],
            None => 1.0,
        }
    }

    /// Every directed link `(from, to)` of the run: the leader's links first, then follower links,
    /// in a fixed order. The channel carries exactly these.
    pub fn links(&self) -> Vec<(VehicleId, VehicleId)> {
        let ids: Vec<VehicleId> = self.followers.iter().map(|f| f.id).collect();
        let mut out = Vec::new();
        for &i in &ids {
            if self.pinning(i) != 0.0 {
                out.push((LEADER, i));
            }
        }
        for &i in &ids {
            for &j in &ids {
                if self.adjacency(i, j) != 0.0 {
                    out.push((j, i));
                }
            }
        }
        out
    }

    /// Check everything serde cannot: ranges, ids, the graph's spanning tree.
    pub fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let bad = |key: &str, message: String| ScenarioError::Invalid {
            path: path.into(),
            key: key.into(),
            message,
        };
        let finite_pos = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, format!("must be a positive number, got {v}")))
            }
        };
        finite_pos("duration_s", self.duration_s)?;
        finite_pos("timing.plant_step_s", self.timing.plant_step_s)?;
        finite_pos("timing.control_period_s", self.timing.control_period_s)?;
        finite_pos("timing.deadline_ms", self.timing.deadline_ms)?;
        let ratio = self.timing.control_period_s / self.timing.plant_step_s;
        if ratio < 0.999 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(bad(
                "timing.control_period_s",
                format!(
                    "must be a whole multiple of timing.plant_step_s ({} s), got {} s",
                    self.timing.plant_step_s, self.timing.control_period_s
                ),
            ));
        }
        if self.ticks() > 100_000_000 {
            return Err(bad(
                "duration_s",
                "more than 10⁸ ticks: shorten the run or lengthen the period".into(),
            ));
        }
        self.vehicle
            .validate()
            .map_err(|(k, m)| bad(&format!("vehicle.{k}"), m))?;
        for (k, v) in [
            ("mismatch.mass", self.mismatch.mass),
            ("mismatch.inertia", self.mismatch.inertia),
            ("mismatch.actuator_gain", self.mismatch.actuator_gain),
        ] {
            finite_pos(k, v)?;
        }
        for (k, v) in [
            ("noise.position_m", self.noise.position_m),
            ("noise.angle_rad", self.noise.angle_rad),
            ("noise.speed_mps", self.noise.speed_mps),
            ("noise.steer_rate_radps", self.noise.steer_rate_radps),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(k, format!("must be ≥ 0, got {v}")));
            }
        }
        let n = self.followers.len();
        if n == 0 {
            return Err(bad("followers", "at least one follower is needed".into()));
        }
        if n > MAX_FOLLOWERS {
            return Err(bad(
                "followers",
                format!("at most {MAX_FOLLOWERS} followers, got {n}"),
            ));
        }
        let ids: BTreeSet<VehicleId> = self.followers.iter().map(|f| f.id).collect();
        let want: BTreeSet<VehicleId> = (1..=n as VehicleId).collect();
        if ids != want {
            return Err(bad(
                "followers.id",
                format!(
                    "followers must be numbered 1…{n}, each once; got {:?}",
                    self.followers.iter().map(|f| f.id).collect::<Vec<_>>()
                ),
            ));
        }
        for f in &self.followers {
            let i = &f.initial;
            for (k, v) in [
                ("x", i.x),
                ("y", i.y),
                ("phi_deg", i.phi_deg),
                ("psi_deg", i.psi_deg),
                ("v", i.v),
            ] {
                if !v.is_finite() {
                    return Err(bad(
                        &format!("followers[{}].initial.{k}", f.id),
                        format!("must be finite, got {v}"),
                    ));
                }
            }
            if i.psi_deg.to_radians().abs() > self.vehicle.psi_max {
                return Err(bad(
                    &format!("followers[{}].initial.psi_deg", f.id),
                    format!(
                        "beyond the steering limit ±{:.1}°",
                        self.vehicle.psi_max.to_degrees()
                    ),
                ));
            }
        }
        if let Some(g) = &self.graph {
            if g.a.len() != n || g.a.iter().any(|r| r.len() != n) {
                return Err(bad(
                    "graph.a",
                    format!("must be {n}×{n} (one row and column per follower)"),
                ));
            }
            if g.b.len() != n {
                return Err(bad(
                    "graph.b",
                    format!("must have {n} entries (one per follower)"),
                ));
            }
            for (i, row) in g.a.iter().enumerate() {
                if row[i] != 0.0 {
                    return Err(bad(
                        "graph.a",
                        format!("diagonal entry a[{i}][{i}] must be 0"),
                    ));
                }
                if row.iter().any(|&x| !(x == 0.0 || x == 1.0)) {
                    return Err(bad("graph.a", "entries must be 0 or 1".into()));
                }
            }
            if g.b.iter().any(|&x| !(x == 0.0 || x == 1.0)) {
                return Err(bad("graph.b", "entries must be 0 or 1".into()));
            }
            // Lemma 1: L_m + B is non-singular iff every follower is reached from the leader.
            let mut reached = vec![false; n];
            let mut frontier: Vec<usize> = (0..n).filter(|&i| g.b[i] != 0.0).collect();
            for &i in &frontier {
                reached[i] = true;
            }
            while let Some(j) = frontier.pop() {
                for (i, r) in reached.iter_mut().enumerate() {
                    if g.a[i][j] != 0.0 && !*r {
                        *r = true;
                        frontier.push(i);
                    }
                }
            }
            let lost: Vec<usize> = (0..n).filter(|&i| !reached[i]).map(|i| i + 1).collect();
            if !lost.is_empty() {
                return Err(bad(
                    "graph",
                    format!(
                        "no directed spanning tree rooted at the leader: followers {lost:?} never hear it, directly or through others (L_m + B is singular, Lemma 1)"
                    ),
                ));
            }
        }
        for (k, f) in self.faults.iter().enumerate() {
            if !ids.contains(&f.vehicle) {
                return Err(bad(
                    &format!("faults[{k}].vehicle"),
                    format!("no follower {}", f.vehicle),
                ));
            }
            if !(f.start_s.is_finite() && f.start_s >= 0.0)
                || f.end_s
                    .is_some_and(|e| e.partial_cmp(&f.start_s) != Some(std::cmp::Ordering::Greater))
            {
                return Err(bad(
                    &format!("faults[{k}].start_s"),
                    "onset must be ≥ 0 and before end_s".into(),
                ));
            }
        }
        self.validate_crashes(path)?;
        for (k, d) in self.disturbances.iter().enumerate() {
            if !ids.contains(&d.vehicle) {
                return Err(bad(
                    &format!("disturbances[{k}].vehicle"),
                    format!("no follower {}", d.vehicle),
                ));
            }
        }
        for (k, f) in self.fading.iter().enumerate() {
            if f.from == LEADER || !ids.contains(&f.from) {
                return Err(bad(
                    &format!("fading[{k}].from"),
                    format!("must be a follower (1…{n}); leader links are never faded"),
                ));
            }
            if let Some(to) = f.to {
                if !ids.contains(&to) {
                    return Err(bad(&format!("fading[{k}].to"), format!("no follower {to}")));
                }
                if self.adjacency(to, f.from) == 0.0 {
                    return Err(bad(
                        &format!("fading[{k}]"),
                        format!(
                            "follower {to} does not hear follower {} in the graph",
                            f.from
                        ),
                    ));
                }
            }
            if !(f.mean > 0.0 && f.mean <= 1.0) {
                return Err(bad(
                    &format!("fading[{k}].mean"),
                    format!("δ* must lie in (0, 1], got {}", f.mean),
                ));
            }
            if !(f.sigma.is_finite() && f.sigma >= 0.0) {
                return Err(bad(
                    &format!("fading[{k}].sigma"),
                    format!("σ must be ≥ 0, got {}", f.sigma),
                ));
            }
        }
        for (k, p) in self.formation.iter().enumerate() {
            if p.slots.len() != p.size || p.size == 0 {
                return Err(bad(
                    &format!("formation[{k}].slots"),
                    format!(
                        "a pattern for {} cars needs {} slots, got {}",
                        p.size,
                        p.size,
                        p.slots.len()
                    ),
                ));
            }
        }
        if self.record.every_ticks == 0 {
            return Err(bad("record.every_ticks", "must be ≥ 1".into()));
        }
        finite_pos("record.scene_hz", self.record.scene_hz)?;
        finite_pos("record.plot_hz", self.record.plot_hz)?;
        // NaN passes every `<` and `>` above (and `f64::min` drops it), then poisons every state
        // it touches without a word; an infinity does the same a step later. So every number
        // the run computes with is finite (`control.gains` are the agents crate's to check).
        for (key, v) in self.unchecked_numbers() {
            if !v.is_finite() {
                return Err(bad(&key, format!("must be a finite number, got {v}")));
            }
        }
        self.check_expect(path)?;
        self.check_draws(path)?;
        Ok(())
    }

    /// The numbers no range check of [`Self::validate`] covers, with their dotted keys.
    fn unchecked_numbers(&self) -> Vec<(String, f64)> {
        fn signal(key: String, s: &Signal) -> impl Iterator<Item = (String, f64)> {
            s.terms()
                .into_iter()
                .map(move |(k, v)| (format!("{key}.{k}"), v))
        }
        let mut out: Vec<(String, f64)> = Vec::new();
        let put = |out: &mut Vec<(String, f64)>, key: &str, xs: &[f64]| {
            out.extend(xs.iter().map(|&x| (key.to_string(), x)))
        };
        put(&mut out, "vehicle.tau_max", &self.vehicle.tau_max);
        match &self.leader.path {
            Path2::Circle {
                speed,
                omega,
                start,
                heading0,
            } => {
                put(&mut out, "leader.path.speed", &[*speed]);
                put(&mut out, "leader.path.omega", &[*omega]);
                put(&mut out, "leader.path.start", start);
                put(&mut out, "leader.path.heading0", &[*heading0]);
            }
            Path2::Lissajous {
                amplitude,
                omega,
                phase,
                center,
            } => {
                put(&mut out, "leader.path.amplitude", amplitude);
                put(&mut out, "leader.path.omega", omega);
                put(&mut out, "leader.path.phase", phase);
                put(&mut out, "leader.path.center", center);
            }
            Path2::Line {
                start,
                heading,
                speed,
            } => {
                put(&mut out, "leader.path.start", start);
                put(&mut out, "leader.path.heading", &[*heading]);
                put(&mut out, "leader.path.speed", &[*speed]);
            }
        }
        if let Some(i) = &self.leader.initial {
            put(
                &mut out,
                "leader.initial",
                &[i.x, i.y, i.phi_deg, i.psi_deg, i.v],
            );
        }
        for f in &self.followers {
            put(&mut out, &format!("followers[{}].offset", f.id), &f.offset);
        }
        for (k, p) in self.formation.iter().enumerate() {
            put(
                &mut out,
                &format!("formation[{k}].slots"),
                p.slots.as_flattened(),
            );
        }
        for (k, f) in self.faults.iter().enumerate() {
            put(&mut out, &format!("faults[{k}].end_s"), f.end_s.as_slice());
            out.extend(signal(format!("faults[{k}].signal"), &f.signal));
        }
        for (k, d) in self.disturbances.iter().enumerate() {
            out.push((format!("disturbances[{k}].start_s"), d.start_s));
            out.extend(signal(format!("disturbances[{k}].drive"), &d.drive));
            out.extend(signal(format!("disturbances[{k}].steering"), &d.steering));
        }
        for (k, f) in self.fading.iter().enumerate() {
            out.push((format!("fading[{k}].start_s"), f.start_s));
            if let Some(e) = f.end_s {
                out.push((format!("fading[{k}].end_s"), e));
            }
        }
        out.push(("record.trail_s".into(), self.record.trail_s));
        out.push(("expect.settle_s".into(), self.expect.settle_s));
        for (k, v) in [
            ("expect.max_rms_error_m", self.expect.max_rms_error_m),
            ("expect.min_separation_m", self.expect.min_separation_m),
        ] {
            out.extend(v.map(|v| (k.to_string(), v)));
        }
        out
    }
}

impl Scenario {
    /// Resolve `[[draws]]` for this scenario's seed: set the drawn fields of the faults they
    /// name (see [`Draw`]). Call it after any change to the seed and before [`Self::validate`];
    /// the ranges are checked first, naming the key. Idempotent.
    pub fn resolve_draws(&mut self, path: &Path) -> Result<(), ScenarioError> {
        self.check_draws(path)?;
        let seed = self.seed;
        for (i, d) in self.draws.clone().iter().enumerate() {
            let uniform = |q: u64, [a, b]: [f64; 2]| a + (b - a) * draw_unit(seed, i, q);
            let pick = |q: u64, n: usize| ((draw_unit(seed, i, q) * n as f64) as usize).min(n - 1);
            let vehicle = d.vehicle.as_ref().map(|v| v[pick(0, v.len())]);
            let channel = d.channel.as_ref().map(|c| c[pick(1, c.len())]);
            let start = d.start_s.map(|r| uniform(2, r));
            let signal: Vec<(usize, f64)> = d
                .signal
                .fields()
                .iter()
                .enumerate()
                .filter_map(|(k, (_, r))| r.map(|r| (k, uniform(3 + k as u64, r))))
                .collect();
            for &k in &d.faults {
                let f = &mut self.faults[k];
                if let Some(v) = vehicle {
                    f.vehicle = v;
                }
                if let Some(c) = channel {
                    f.channel = c;
                }
                if let Some(t) = start {
                    f.start_s = t;
                }
                for &(field, x) in &signal {
                    let s = &mut f.signal;
                    *[
                        &mut s.constant,
                        &mut s.exp_amplitude,
                        &mut s.exp_rate,
                        &mut s.sin_amplitude,
                        &mut s.sin_omega,
                        &mut s.sin_phase,
                    ][field] = x;
                }
            }
        }
        Ok(())
    }

    /// The `[expect]` bounds: finite and ≥ 0 (a NaN bound would fail, or pass, every run
    /// without a word), excluded ids that are followers. Part of [`Self::validate`].
    fn check_expect(&self, path: &Path) -> Result<(), ScenarioError> {
        let e = &self.expect;
        for (k, v) in [
            ("expect.settle_s", Some(e.settle_s)),
            ("expect.max_rms_error_m", e.max_rms_error_m),
            ("expect.min_separation_m", e.min_separation_m),
            ("expect.max_final_error_m", e.max_final_error_m),
            ("expect.max_detection_s", e.max_detection_s),
            ("expect.max_exclusion_s", e.max_exclusion_s),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(ScenarioError::Invalid {
                    path: path.into(),
                    key: k.into(),
                    message: format!("must be a finite number ≥ 0, got {v}"),
                });
            }
        }
        if let Some(Excluded::These(ids)) = &e.excluded
            && let Some(x) = ids.iter().find(|&&x| self.follower(x).is_none())
        {
            return Err(ScenarioError::Invalid {
                path: path.into(),
                key: "expect.excluded".into(),
                message: format!("no follower {x}"),
            });
        }
        Ok(())
    }

    /// Ranges, lists and indices of `[[draws]]`.
    fn check_draws(&self, path: &Path) -> Result<(), ScenarioError> {
        let bad = |key: String, message: String| ScenarioError::Invalid {
            path: path.into(),
            key,
            message,
        };
        let range = |key: String, [a, b]: [f64; 2]| {
            if a.is_finite() && b.is_finite() && a <= b {
                Ok(())
            } else {
                Err(bad(
                    key,
                    format!("must be a range [a, b] of finite numbers with a ≤ b, got [{a}, {b}]"),
                ))
            }
        };
        let mut owner: Vec<Option<usize>> = vec![None; self.faults.len()];
        for (i, d) in self.draws.iter().enumerate() {
            let key = |k: &str| format!("draws[{i}].{k}");
            if d.faults.is_empty() {
                return Err(bad(key("faults"), "names no fault".into()));
            }
            for &k in &d.faults {
                if k >= self.faults.len() {
                    return Err(bad(
                        key("faults"),
                        format!(
                            "no fault {k}: the scenario has {} [[faults]] (indices are 0-based)",
                            self.faults.len()
                        ),
                    ));
                }
                if let Some(j) = owner[k].replace(i) {
                    return Err(bad(
                        key("faults"),
                        format!("faults[{k}] is already drawn by draws[{j}]: one draw per fault"),
                    ));
                }
            }
            if let Some(r) = d.start_s {
                range(key("start_s"), r)?;
                if r[0] < 0.0 {
                    return Err(bad(
                        key("start_s"),
                        format!("onsets must be ≥ 0, got {}", r[0]),
                    ));
                }
                for &k in &d.faults {
                    if let Some(e) = self.faults[k].end_s.filter(|&e| e <= r[1]) {
                        return Err(bad(
                            key("start_s"),
                            format!(
                                "faults[{k}] ends at {e} s, not after every onset up to {} s",
                                r[1]
                            ),
                        ));
                    }
                }
            }
            if let Some(v) = &d.vehicle {
                if v.is_empty() {
                    return Err(bad(
                        key("vehicle"),
                        "an empty list: name at least one follower".into(),
                    ));
                }
                if let Some(x) = v.iter().find(|&&x| self.follower(x).is_none()) {
                    return Err(bad(key("vehicle"), format!("no follower {x}")));
                }
            }
            if d.channel.as_ref().is_some_and(|c| c.is_empty()) {
                return Err(bad(
                    key("channel"),
                    "an empty list: name at least one channel".into(),
                ));
            }
            for (name, r) in d.signal.fields() {
                let Some(r) = r else { continue };
                range(key(&format!("signal.{name}")), r)?;
                for &k in &d.faults {
                    let kind = self.faults[k].kind;
                    if kind == FaultKind::Severe {
                        return Err(bad(
                            key(&format!("signal.{name}")),
                            format!("faults[{k}] is severe: it has no signal to draw"),
                        ));
                    }
                    if kind == FaultKind::Multiplicative
                        && name == "constant"
                        && !(r[0] >= 0.0 && r[1] < 1.0)
                    {
                        return Err(bad(
                            key("signal.constant"),
                            format!(
                                "faults[{k}] is multiplicative: γ must lie in [0, 1), got [{}, {}]",
                                r[0], r[1]
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}
