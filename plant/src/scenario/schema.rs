//! The scenario file's schema: [`Scenario`] and its sections (clocks, car, noise, leader,
//! followers, graph, control, formation patterns, fading, recording), with the questions every
//! process asks of it (who is in the run, who hears whom, when a process crashes).
//!
//! The actuator faults, disturbances and crashes are in [`super::faults`], the pass criteria and
//! campaign draws in [`super::campaign`]; serde reads them all into one [`Scenario`].

use serde::{Deserialize, Serialize};

use super::campaign::{Draw, Expect};
use super::faults::{Crash, CrashProcess, Disturbance, Fault};
use super::formation::Formation;
use super::path::Path2;
use crate::bus::{LEADER, VehicleId};
use crate::model::VehicleParams;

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
    /// Followers that run a law other than the team's (`[[vehicle_law]]`): a mixed team.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicle_law: Vec<VehicleLaw>,
    /// Formation patterns for smaller teams (after exclusions): listed per team size
    /// (`[[formation]]`) or generated for any size (`[formation]`, see [`Formation`]).
    #[serde(default)]
    pub formation: Formation,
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

/// One follower's own law (`[[vehicle_law]]`), in place of `control.law` for that car.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleLaw {
    /// Which follower (1…N).
    pub vehicle: VehicleId,
    /// Its law, named as `control.law` names one: a law of the registry (`dftfc`, …) or a
    /// Python class (`python:PATH:CLASS`).
    pub law: String,
    /// Its gains. None: `[control.gains]` when `law` is the team's law, else the law's defaults
    /// (the team's gains belong to the team's law, and another law would refuse their keys).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<toml::Table>,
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

impl Scenario {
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

    /// The `[control]` follower `id` runs: the team's, or its `[[vehicle_law]]` with that
    /// entry's gains (see [`VehicleLaw::gains`]). `baseline` is the team's either way.
    pub fn control_of(&self, id: VehicleId) -> Control {
        match self.vehicle_law.iter().find(|v| v.vehicle == id) {
            None => self.control.clone(),
            Some(v) => Control {
                law: v.law.clone(),
                gains: match &v.gains {
                    Some(g) => g.clone(),
                    None if v.law == self.control.law => self.control.gains.clone(),
                    None => toml::Table::new(),
                },
                baseline: self.control.baseline,
            },
        }
    }

    /// The scenario as follower `id`'s law sees it: its own `[control]` in place of the team's
    /// ([`Scenario::control_of`]), so that a law reads its gains from `control` alone.
    pub fn for_vehicle(&self, id: VehicleId) -> std::borrow::Cow<'_, Scenario> {
        if self.vehicle_law.iter().any(|v| v.vehicle == id) {
            let mut s = self.clone();
            s.control = self.control_of(id);
            std::borrow::Cow::Owned(s)
        } else {
            std::borrow::Cow::Borrowed(self)
        }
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
}
