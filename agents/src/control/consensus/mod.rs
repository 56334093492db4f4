//! Consensus tracking errors on consistent dimensions: eq. 4.7 / 4.10 of chapter 4 as sums, and
//! their projection into the car's two input channels, shared by `ftcc_smc`, `ftcc_itsm` (and
//! chapter 5's AFTCC).
//!
//! # What the thesis prints, and why it needs a realization
//!
//! Eq. 4.10 defines, for follower i with neighbours j (weights a_ij) and the leader (b_i),
//!
//! ```text
//! e₁ᵢ* = Σ_j a_ij (p_i − p_j* − Δ_ij) + b_i (p_i − p_L − Δ_iL)      p = (x, y, ψ) ∈ R³
//! e₂ᵢ* = Σ_j a_ij (ω̄_i − ω̄_j*)       + b_i (ω̄_i − ω̄_L)            ω̄ = (v, w)   ∈ R²
//! ```
//!
//! with p_j* = (δ_ji/δ*) p_j and ω̄_j* = (δ_ji/δ*) ω̄_j (eq. 4.11), and then adds them in one
//! surface s = ε₂ + c ε₁ (4.16) or ε₂ + k₁∫… + k₂∫sig(ε₁)^… (4.33): R³ plus R². Eq. 4.9 says
//! ε̇₁ = J ε₂ with J = [[cos φ, 0], [sin φ, 0], [0, 1]] (the kinematics of p = (x, y, ψ):
//! ẋ = v cos φ, ẏ = v sin φ, ψ̇ = w). J's columns are orthonormal, JᵀJ = I₂, so Jᵀε̇₁ = ε₂: the
//! projection **Jᵀ e₁** is the position-level error that ε₂ is the rate of, in the car's two
//! channels, (longitudinal m, steering rad) against (v m/s, w rad/s). That is the realization
//! here ([`ConsensusErrors::e1`], [`ConsensusErrors::e2`]):
//!
//! ```text
//! e1 = ( t̂ᵢ · E_xy ,  E_ψ + λ )                 t̂ᵢ = (cos φᵢ, sin φᵢ), n̂ᵢ = J t̂ᵢ
//! e2 = d/dt e1 = ( t̂ᵢ · E_vel + φ̇ᵢ (n̂ᵢ · E_xy) ,  E_w + λ̇ )
//! λ  = λ_max tanh((k_lat n̂ᵢ·E_xy + k_head W_i x̃_φ,i) / λ_max)      the fold
//! ```
//!
//! where E_• are the sums of eq. 4.10 for each quantity ([`Raw`]). Jᵀ loses the lateral error
//! n̂ᵢ·E_xy (it lies in Jᵀ's null space: a car cannot move sideways); it is **folded into the
//! steering reference** by λ: driving e1's steering component to 0 makes the car's steering
//! deviate from the consensus by −λ, which turns it back onto its slot. Its heading term is the
//! car's own heading error against its own slot (known exactly: the path is), weighted by
//! W_i = b_i + Σ a_ij like the sums: a neighbour's heading is a faded absolute, unwrapped angle
//! whose fading noise is σ/δ* of |φ_j|. For the same reason a neighbour's velocity is its
//! broadcast world velocity (faded linearly, unbiased after 1/δ*), never v*·t̂(φ*), whose mean the
//! heading noise shrinks by e^(−σ_φ²/2). e2 is the exact time
//! derivative of e1 along the kinematics given the data heard, so ė1 = e2 holds by
//! construction and every surface of chapters 4–5 keeps its meaning. At consensus of headings
//! and zero lateral error e2 reduces to the printed e₂ᵢ* = (E_v, E_w).
//!
//! `docs/thesis-map.md` ("Chapter 4 — FTCC") has the derivation and the convergence argument.
//!
//! # Formation, frame and slots
//!
//! Each vehicle k has a slot S_k(t): the leader's path plus its offset l_k, either translated
//! ([`OffsetFrame::World`], the thesis' constant Δ_iL ∈ R² in the world coordinates of p, so
//! Δ_ij = l_i − l_j) or rotated with the path heading ([`OffsetFrame::Leader`], chapter 3's
//! slots). A slot is a car-like reference: position, heading, steering angle ψ_S = atan(L κ_S),
//! ω̄_S = (v_S, w_S) and ω̄̇_S ([`SlotState`], from the closed-form path, no measured signal is
//! differentiated). The sums are over tracking errors x̃_k = state_k − S_k:
//! E = b_i x̃_i + Σ_j a_ij (x̃_i − x̃_j). In the world frame every slot's (φ, ψ, v, w) equals the
//! leader's, and E is eq. 4.10 term by term: E_xy = Σ a_ij (p_i − p_j* − Δ_ij) + b_i (p_i − p_L −
//! Δ_iL), E_ψ, E_v, E_w likewise.
//!
//! A virtual leader is a known function of time (as in chapter 3, `formation`): every follower
//! evaluates the path itself, so x̃_L = 0 exactly; hearing the leader only sets b_i. A car leader
//! is a vehicle like the others: x̃_L comes from its (never faded) broadcast and offset 0.
//!
//! # Fading (eq. 4.11) and what is divided
//!
//! The channel multiplies x, y, φ, v, w, vel and acc of a follower's broadcast by δ_ji and leaves
//! ψ, health and bookkeeping clean (`docs/channel.md`, [`Broadcast::faded`]). With `compensate`
//! the receiver divides exactly those fields by the δ* it knows ([`Broadcast::unfaded`]); it
//! never sees δ_ji. Without it (the sweep's strawman) it uses them as received: a 55 % bias at
//! δ* = 0.45. The faded quantities are absolute world coordinates, so the error they leave grows
//! with the distance from the origin.
//!
//! # Example
//!
//! ```
//! use agents::control::consensus::{Consensus, Fold, OffsetFrame};
//! use agents::control::{Input, Neighbour};
//! use plant::bus::{Broadcast, Measured};
//! use plant::scenario::Path2;
//!
//! let path = Path2::Line { start: [0.0, 0.0], heading: 0.0, speed: 1.0 };
//! let mut c = Consensus::new(path, OffsetFrame::World, 0.2, Fold::default(), 0.5, true);
//! let leader = Neighbour { id: 0, weight: 1.0, state: Broadcast::default(), delta_mean: 1.0, fresh: true, offset: [0.0; 2] };
//! // Car 1 should be 0.5 m left of the leader; it is 0.1 m behind that, at the leader's speed.
//! let meas = Measured { vehicle: 1, motors_on: 1, x: -0.1, y: 0.5, v: 1.0, ..Default::default() };
//! let input = Input { t: 0.0, dt: 0.001, me: 1, offset: [0.0, 0.5], meas, leader: Some(&leader), neighbours: &[] };
//! let e = c.errors(&input, true);
//! assert!((e.e1[0] - (-0.1)).abs() < 1e-9); // longitudinal: 10 cm behind
//! assert!(e.e1[1].abs() < 1e-9 && e.e2.norm() < 1e-9);
//! ```

use nalgebra::{DMatrix, Point2, Rotation2, Vector2, Vector3};
use plant::VehicleParams;
use plant::bus::{Broadcast, Measured, VehicleId};
use plant::scenario::{Path2, Scenario};
use serde::{Deserialize, Serialize};

use super::channels::Channels;
use super::gains::{Range, Reader};
use super::{Input, Neighbour};
use plant::scenario::path::{evaluate, wrap_angle};

/// Step of the central differences that give a slot's w_S and ẇ_S from its closed-form ψ_S, s.
pub const FD_STEP_S: f64 = 1e-3;

/// The consensus settings the chapter 4–5 laws share (`ftcc_smc`, `ftcc_itsm`, `aftcc`): the
/// fold, the frame of the offsets, fading compensation, prediction and freshness. Read once by
/// [`ConsensusGains::read`] with each law's own defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsensusGains {
    /// The fold λ: `k_lateral` (rad of steering per m of lateral error), `k_heading` (rad per
    /// rad) and `fold_max` (its bound, rad).
    pub fold: Fold,
    /// `offset_frame`: frame of the followers' offsets, `world` (the thesis' Δ_iL) or `leader`.
    pub offset_frame: OffsetFrame,
    /// `compensate_fading`: divide the faded fields by δ* (eq. 4.11 / 5.8). False only for the
    /// sweep's strawman.
    pub compensate_fading: bool,
    /// `predict`: extrapolate each broadcast over its age.
    pub predict: bool,
    /// `max_age`: broadcasts older than this are ignored, s (never below one period).
    pub max_age: f64,
}

impl ConsensusGains {
    /// Chapter 4's defaults: the fold (4, 1.4, 0.5), world offsets, compensation and prediction
    /// on, 0.5 s of freshness.
    pub const CHAPTER_4: Self = Self {
        fold: Fold {
            k_lateral: 4.0,
            k_heading: 1.4,
            max: 0.5,
        },
        offset_frame: OffsetFrame::World,
        compensate_fading: true,
        predict: true,
        max_age: 0.5,
    };

    /// The warning for `compensate_fading = false` on a scenario with fading.
    pub fn fading_warning(&self, scenario: &Scenario) -> Option<String> {
        (!self.compensate_fading && !scenario.fading.is_empty()).then(|| {
            "compensate_fading = false: faded positions are used as received, biased by δ*".into()
        })
    }

    /// Reads the seven keys with `defaults`.
    pub fn read(r: &mut Reader, defaults: &Self) -> Self {
        let d = defaults;
        Self {
            fold: Fold {
                k_lateral: r.number("k_lateral", d.fold.k_lateral, Range::positive()),
                k_heading: r.number("k_heading", d.fold.k_heading, Range::positive()),
                max: r.number("fold_max", d.fold.max, Range::positive()),
            },
            offset_frame: r.choice("offset_frame", d.offset_frame),
            compensate_fading: r.flag("compensate_fading", d.compensate_fading),
            predict: r.flag("predict", d.predict),
            max_age: r.number("max_age", d.max_age, Range::non_negative()),
        }
    }
}

/// Where a follower's `offset` lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetFrame {
    /// World frame: the slot is the leader's path translated by the offset (the thesis' constant
    /// Δ_iL of eq. 4.7 / 4.10, in the coordinates of p). Every slot then has the leader's
    /// heading, steering angle and ω̄.
    #[default]
    World,
    /// Leader frame (x ahead, y left), rotating with the path heading: chapter 3's slots.
    Leader,
}

/// Gains of the fold λ that turns the lateral error into a steering reference (dimensionless
/// design; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fold {
    /// k_lat, rad of steering per m of lateral error (default 4).
    pub k_lateral: f64,
    /// k_head, rad of steering per rad of heading error (default 1.4: ζ = 0.78 at ψ = 0 for
    /// L = 0.2 m).
    pub k_heading: f64,
    /// λ_max, the fold's bound, rad (default 0.5).
    pub max: f64,
}

impl Default for Fold {
    fn default() -> Self {
        Self {
            k_lateral: 4.0,
            k_heading: 1.4,
            max: 0.5,
        }
    }
}

impl Fold {
    /// The small-error lateral dynamics it gives a car of wheelbase `l` at speed v and steering
    /// ψ: s² + (v k_head / (L cos²ψ)) s + v² k_lat / (L cos²ψ), so ζ = k_head / (2 cos ψ
    /// √(k_lat L)) whatever the speed. Returns ζ at ψ = 0.
    pub fn damping(&self, l: f64) -> f64 {
        self.k_heading / (2.0 * (self.k_lateral * l).sqrt())
    }
}

/// A slot as a car-like reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotState {
    /// (x, y) of the slot, m, world frame.
    pub pos: Point2<f64>,
    /// Its world velocity (ẋ, ẏ), m/s.
    pub vel: Vector2<f64>,
    /// Its world acceleration (ẍ, ÿ), m/s².
    pub acc: Vector2<f64>,
    /// φ_S = atan2(ẏ, ẋ), rad.
    pub heading: f64,
    /// φ̇_S, rad/s.
    pub heading_rate: f64,
    /// ψ_S = atan(L κ_S), the steering angle a car of wheelbase L needs there, rad.
    pub psi: f64,
    /// ω̄_S = (v_S, w_S) = (|vel|, ψ̇_S), (m/s, rad/s).
    pub omega: Channels,
    /// ω̄̇_S = (v̇_S, ẇ_S), (m/s², rad/s²): the feed-forward, eq. 4.15's b ⊗ M̄⁻¹τ_l after
    /// (L_m + B)⁻¹ (which maps b to 1: every follower gets the leader's acceleration).
    pub omega_dot: Channels,
}

/// (pos, vel, acc) of the slot at `offset` at time t, from the closed-form path.
fn slot_motion(
    path: &Path2,
    offset: [f64; 2],
    frame: OffsetFrame,
    t: f64,
) -> (Point2<f64>, Vector2<f64>, Vector2<f64>) {
    let s = evaluate(path, t);
    let l = Vector2::new(offset[0], offset[1]);
    match frame {
        OffsetFrame::World => (s.pos + l, s.vel, s.acc),
        OffsetFrame::Leader => {
            let h = FD_STEP_S;
            let rate_dot = (evaluate(path, t + h).heading_rate
                - evaluate(path, t - h).heading_rate)
                / (2.0 * h);
            let r = Rotation2::new(s.heading) * l;
            let jr = Vector2::new(-r.y, r.x);
            let w = s.heading_rate;
            (
                s.pos + r,
                s.vel + jr * w,
                s.acc + jr * rate_dot - r * (w * w),
            )
        }
    }
}

/// ψ = atan(L κ) of a motion with velocity `vel` and acceleration `acc` (0 when it stands).
fn steering_of(vel: &Vector2<f64>, acc: &Vector2<f64>, l: f64) -> f64 {
    let v = vel.norm();
    if v < 1e-6 {
        return 0.0;
    }
    (l * (vel.x * acc.y - vel.y * acc.x) / (v * v * v)).atan()
}

/// The slot at `offset` of a car with wheelbase `l` at time t: everything from the closed-form
/// path, w_S and ẇ_S by central differences of ψ_S over ±[`FD_STEP_S`].
pub fn slot_state(path: &Path2, offset: [f64; 2], frame: OffsetFrame, l: f64, t: f64) -> SlotState {
    let h = FD_STEP_S;
    let psi_at = |t: f64| {
        let (_, v, a) = slot_motion(path, offset, frame, t);
        steering_of(&v, &a, l)
    };
    let (pos, vel, acc) = slot_motion(path, offset, frame, t);
    let (before, now, after) = (psi_at(t - h), steering_of(&vel, &acc, l), psi_at(t + h));
    let v = vel.norm();
    let (heading, heading_rate) = plant::scenario::path::heading_of(&vel, &acc);
    SlotState {
        pos,
        vel,
        acc,
        heading,
        heading_rate,
        psi: now,
        omega: Channels::new(v, (after - before) / (2.0 * h)),
        omega_dot: Channels::new(
            if v > 1e-9 { vel.dot(&acc) / v } else { 0.0 },
            (after - 2.0 * now + before) / (h * h),
        ),
    }
}

/// sig(x)^a = |x|^a sign x (the thesis' fractional power of a signed quantity).
pub fn sig(x: f64, a: f64) -> f64 {
    x.abs().powf(a).copysign(x) * f64::from(u8::from(x != 0.0))
}

/// sig applied to each component.
pub fn sig2(v: &Channels, a: f64) -> Channels {
    Channels::new(sig(v.drive, a), sig(v.steering, a))
}

/// sat(x / φ) ∈ [−1, 1], the boundary-layer sign (φ > 0).
pub fn sat(x: f64, phi: f64) -> f64 {
    (x / phi).clamp(-1.0, 1.0)
}

/// One vehicle's tracking error x̃ = state − slot, in the world frame (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tracking {
    /// (x, y) − slot, m.
    pub xy: Vector2<f64>,
    /// wrap(φ − φ_S), rad.
    pub phi: f64,
    /// ψ − ψ_S, rad.
    pub psi: f64,
    /// v − v_S, m/s.
    pub v: f64,
    /// w − w_S, rad/s.
    pub w: f64,
    /// v t̂(φ) − vel_S, m/s, world.
    pub vel: Vector2<f64>,
    /// v tan ψ / L − φ̇_S, rad/s.
    pub phi_dot: f64,
}

impl Tracking {
    fn of(state: &CarState, slot: &SlotState, l: f64) -> Self {
        Self {
            xy: state.pos - slot.pos,
            phi: wrap_angle(state.phi - slot.heading),
            psi: state.psi - slot.psi,
            v: state.v - slot.omega.drive,
            w: state.w - slot.omega.steering,
            vel: state.vel - slot.vel,
            phi_dot: state.v * state.psi.tan() / l - slot.heading_rate,
        }
    }

    fn scaled(&self, k: f64) -> Self {
        Self {
            xy: self.xy * k,
            phi: self.phi * k,
            psi: self.psi * k,
            v: self.v * k,
            w: self.w * k,
            vel: self.vel * k,
            phi_dot: self.phi_dot * k,
        }
    }

    fn minus(&self, o: &Self) -> Self {
        Self {
            xy: self.xy - o.xy,
            phi: self.phi - o.phi,
            psi: self.psi - o.psi,
            v: self.v - o.v,
            w: self.w - o.w,
            vel: self.vel - o.vel,
            phi_dot: self.phi_dot - o.phi_dot,
        }
    }

    fn add(&mut self, o: &Self) {
        self.xy += o.xy;
        self.phi += o.phi;
        self.psi += o.psi;
        self.v += o.v;
        self.w += o.w;
        self.vel += o.vel;
        self.phi_dot += o.phi_dot;
    }
}

/// The sums of eq. 4.10, E = b_i x̃_i + Σ_j a_ij (x̃_i − x̃_j), one per quantity (world frame).
/// In the world offset frame E_xy, E_ψ, E_v, E_w are eq. 4.10 term by term.
pub type Raw = Tracking;

/// A state as used in the sums: own measurement, or a neighbour's broadcast as received
/// (divided by δ* when compensating) and extrapolated over its age.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CarState {
    pos: Point2<f64>,
    vel: Vector2<f64>,
    phi: f64,
    psi: f64,
    v: f64,
    w: f64,
}

impl CarState {
    fn measured(m: &Measured) -> Self {
        let (s, c) = m.phi.sin_cos();
        Self {
            pos: Point2::new(m.x, m.y),
            vel: Vector2::new(c, s) * m.v,
            phi: m.phi,
            psi: m.psi,
            v: m.v,
            w: m.w,
        }
    }

    /// From a broadcast, `ahead` s later: p + vel·a + ½acc·a², φ + (v tan ψ / L)·a, ψ + w·a.
    fn heard(b: &Broadcast, ahead: f64, l: f64) -> Self {
        let vel = Vector2::new(b.vel[0], b.vel[1]);
        let acc = Vector2::new(b.acc[0], b.acc[1]);
        Self {
            pos: Point2::new(b.x, b.y) + vel * ahead + acc * (0.5 * ahead * ahead),
            vel: vel + acc * ahead,
            phi: b.phi + b.v * b.psi.tan() / l * ahead,
            psi: b.psi + b.w * ahead,
            v: b.v,
            w: b.w,
        }
    }
}

/// What [`Consensus::errors`] returns for one tick of one follower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsensusErrors {
    /// e1 = (t̂ᵢ·E_xy m, E_ψ + λ rad): position level, in the car's (drive, steering) channels.
    pub e1: Channels,
    /// e2 = ė1 = (m/s, rad/s): velocity level, same channels.
    pub e2: Channels,
    /// The sums of eq. 4.10.
    pub raw: Raw,
    /// n̂ᵢ·E_xy, the lateral error Jᵀ cannot see, m (left of the car positive).
    pub lateral: f64,
    /// λ, the fold, rad.
    pub fold: f64,
    /// λ̇, rad/s.
    pub fold_rate: f64,
    /// W_i = b_i + Σ a_ij over what was heard: the diagonal of row i of L_m + B.
    pub weight: f64,
    /// b_i as heard (0 when the leader was not heard).
    pub pinning: f64,
    /// Vehicles in the sums (the leader included).
    pub terms: u32,
    /// Age of the leader's broadcast, s (−1: not heard).
    pub leader_age: f64,
    /// This car's own slot now (its reference).
    pub slot: SlotState,
    /// This car's own tracking error x̃_i.
    pub own: Tracking,
}

impl ConsensusErrors {
    /// e₁ᵢ* of eq. 4.10 as printed, p = (x, y, ψ): (E_x, E_y, E_ψ).
    pub fn thesis_e1(&self) -> Vector3<f64> {
        Vector3::new(self.raw.xy.x, self.raw.xy.y, self.raw.psi)
    }

    /// e₂ᵢ* of eq. 4.10 as printed, ω̄ = (v, w): (E_v, E_w).
    pub fn thesis_e2(&self) -> Channels {
        Channels::new(self.raw.v, self.raw.w)
    }
}

/// One follower's view of the consensus: the leader's path, the frame of the offsets, its car's
/// wheelbase and the fold, and when it last heard each sender.
#[derive(Debug, Clone)]
pub struct Consensus {
    path: Path2,
    frame: OffsetFrame,
    wheelbase: f64,
    fold: Fold,
    max_age: f64,
    predict: bool,
    virtual_leader: bool,
    heard: Vec<(VehicleId, f64)>,
}

impl Consensus {
    /// `path`: the leader's; `frame`: of the followers' offsets; `wheelbase`: L of the nominal
    /// car, m; `max_age`: broadcasts older than this are ignored, s (never below one period);
    /// `predict`: extrapolate broadcasts over their age (one control period when fresh).
    /// The leader is virtual; see [`Consensus::with_car_leader`].
    pub fn new(
        path: Path2,
        frame: OffsetFrame,
        wheelbase: f64,
        fold: Fold,
        max_age: f64,
        predict: bool,
    ) -> Self {
        Self {
            path,
            frame,
            wheelbase,
            fold,
            max_age,
            predict,
            virtual_leader: true,
            heard: Vec::new(),
        }
    }

    /// Treat the leader as a car whose broadcast is its state (instead of the known path).
    pub fn with_car_leader(mut self) -> Self {
        self.virtual_leader = false;
        self
    }

    /// The consensus of a law in `scenario`: its leader's path and kind and the nominal
    /// wheelbase, with the law's frame, fold and freshness settings (`gains`).
    pub fn for_scenario(scenario: &Scenario, gains: &ConsensusGains) -> Self {
        let c = Self::new(
            scenario.leader.path.clone(),
            gains.offset_frame,
            scenario.vehicle.l,
            gains.fold,
            gains.max_age,
            gains.predict,
        );
        if scenario.leader.kind == plant::scenario::LeaderKind::Car {
            c.with_car_leader()
        } else {
            c
        }
    }

    /// Forget when each sender was heard.
    pub fn reset(&mut self) {
        self.heard.clear();
    }

    /// The frame of the offsets.
    pub fn frame(&self) -> OffsetFrame {
        self.frame
    }

    /// The slot at `offset` at time t.
    pub fn slot(&self, offset: [f64; 2], t: f64) -> SlotState {
        slot_state(&self.path, offset, self.frame, self.wheelbase, t)
    }

    /// Age of `n`'s latest broadcast at tick t (s), None if never heard or too old.
    fn age(&mut self, n: &Neighbour, t: f64, dt: f64) -> Option<f64> {
        let k = self.heard.iter().position(|(id, _)| *id == n.id);
        if n.fresh {
            match k {
                Some(k) => self.heard[k].1 = t,
                None => self.heard.push((n.id, t)),
            }
        }
        let last = self.heard.iter().find(|(id, _)| *id == n.id)?.1;
        let age = t - last + dt;
        (age <= self.max_age.max(dt) + 1e-9).then_some(age)
    }

    /// The consensus errors of follower `input.me` at tick `input.t` from what it measures and
    /// heard; `compensate`: divide faded fields by δ* (eq. 4.11), or use them as received.
    pub fn errors(&mut self, input: &Input, compensate: bool) -> ConsensusErrors {
        let (t, dt, l) = (input.t, input.dt, self.wheelbase);
        let slot = self.slot(input.offset, t);
        let me = CarState::measured(&input.meas);
        let own = Tracking::of(&me, &slot, l);
        let ahead = |a: f64, predict: bool| if predict { a } else { 0.0 };

        let mut raw = Raw::default();
        let (mut weight, mut pinning, mut terms, mut leader_age) = (0.0, 0.0, 0u32, -1.0);
        if let Some(n) = input.leader
            && let Some(age) = self.age(n, t, dt)
        {
            let x_l = if self.virtual_leader {
                Tracking::default()
            } else {
                let s = CarState::heard(&n.state, ahead(age, self.predict), l);
                Tracking::of(&s, &self.slot([0.0; 2], t), l)
            };
            raw.add(&own.minus(&x_l).scaled(n.weight));
            weight += n.weight;
            pinning = n.weight;
            terms += u32::from(n.weight != 0.0);
            leader_age = age;
        }
        for n in input.neighbours {
            let Some(age) = self.age(n, t, dt) else {
                continue;
            };
            // An excluded car (health 0) holds no slot: it leaves the consensus.
            if n.weight == 0.0 || n.state.health <= 0.0 {
                continue;
            }
            let b = if compensate {
                n.state.unfaded(n.delta_mean)
            } else {
                n.state
            };
            let s = CarState::heard(&b, ahead(age, self.predict), l);
            let x_j = Tracking::of(&s, &self.slot(n.offset, t), l);
            raw.add(&own.minus(&x_j).scaled(n.weight));
            weight += n.weight;
            terms += 1;
        }

        let (sn, cs) = me.phi.sin_cos();
        let (tang, norm) = (Vector2::new(cs, sn), Vector2::new(-sn, cs));
        let phi_dot = me.v * me.psi.tan() / l;
        let along = tang.dot(&raw.xy);
        let lateral = norm.dot(&raw.xy);
        let along_rate = tang.dot(&raw.vel) + phi_dot * lateral;
        let lateral_rate = norm.dot(&raw.vel) - phi_dot * along;
        let f = &self.fold;
        // The heading term uses this car's own heading error (its slot is known exactly), weighted
        // like the sums: a neighbour's heading is a faded absolute angle (see the module docs).
        let z = f.k_lateral * lateral + f.k_heading * weight * own.phi;
        let z_dot = f.k_lateral * lateral_rate + f.k_heading * weight * own.phi_dot;
        let th = (z / f.max).tanh();
        let fold = f.max * th;
        let fold_rate = (1.0 - th * th) * z_dot;
        ConsensusErrors {
            e1: Channels::new(along, raw.psi + fold),
            e2: Channels::new(along_rate, raw.w + fold_rate),
            raw,
            lateral,
            fold,
            fold_rate,
            weight,
            pinning,
            terms,
            leader_age,
            slot,
            own,
        }
    }
}

/// τ = B̄⁻¹(M̄ a + V̄ ω̄ − f): the torque that gives the nominal car the acceleration ω̄̇ = a
/// (eq. 3.5 solved for τ, f = (−rolling·v, 0) the nominal rolling resistance), before
/// saturation. M̄, V̄, B̄ at the measured ψ, v, w.
pub fn computed_torque(model: &VehicleParams, m: &Measured, a: &Channels) -> Channels {
    let omega = Vector2::new(m.v, m.w);
    let f = Vector2::new(-model.rolling * m.v, 0.0);
    let force = model.m_bar(m.psi) * a.to_vector() + model.v_bar(m.psi, m.v, m.w) * omega - f;
    let b = model.b_bar(m.psi);
    Channels::new(force.x / b[(0, 0)], force.y / b[(1, 1)])
}

/// `raw` clamped to ±tau_max, and 1 (drive) + 2 (steering) for the saturated channels.
pub fn saturate(raw: &Channels, tau_max: [f64; 2]) -> ([f64; 2], f64) {
    let tau = [
        raw.drive.clamp(-tau_max[0], tau_max[0]),
        raw.steering.clamp(-tau_max[1], tau_max[1]),
    ];
    let flags = u8::from(tau[0] != raw.drive) + 2 * u8::from(tau[1] != raw.steering);
    (tau, f64::from(flags))
}

/// L_m + B of the scenario's graph (eq. 4.1, 4.8): N × N, follower i is row i − 1.
pub fn laplacian_plus_pinning(s: &Scenario) -> DMatrix<f64> {
    let n = s.n_followers();
    DMatrix::from_fn(n, n, |r, c| {
        let (i, j) = (r as VehicleId + 1, c as VehicleId + 1);
        if r == c {
            s.pinning(i) + (1..=n as VehicleId).map(|k| s.adjacency(i, k)).sum::<f64>()
        } else {
            -s.adjacency(i, j)
        }
    })
}

/// ‖L_m + B‖₂, the largest singular value (eq. 4.21, 4.31).
pub fn graph_norm(s: &Scenario) -> f64 {
    laplacian_plus_pinning(s).singular_values().max()
}

/// Legal but doubtful settings for a chapter 4–5 law in `scenario`, one sentence each: the
/// slots' steering, speed and drive needs against the car (sampled every 50 ms over the run),
/// and a leader nobody hears. `law` names the law in the messages.
pub fn feasibility(scenario: &Scenario, frame: OffsetFrame, law: &str) -> Vec<String> {
    let model = &scenario.vehicle;
    let mut out = Vec::new();
    let n = (scenario.duration_s / 0.05).ceil() as usize;
    for f in &scenario.followers {
        let (mut psi, mut force, mut slow) = ((0.0, 0.0), (0.0, 0.0), None);
        for k in 0..=n {
            let t = k as f64 * 0.05;
            let s = slot_state(&scenario.leader.path, f.offset, frame, model.l, t);
            if s.psi.abs() > psi.0 {
                psi = (s.psi.abs(), t);
            }
            let need = model.m_bar(s.psi)[(0, 0)] * s.omega_dot.drive.abs()
                / model.b_bar(s.psi)[(0, 0)]
                + model.rolling * s.omega.drive;
            if need > force.0 {
                force = (need, t);
            }
            if s.omega.drive < 0.05 && slow.is_none() {
                slow = Some(t);
            }
        }
        if psi.0 > model.psi_max {
            out.push(format!(
                "followers[{}].offset: the slot needs a steering angle of {:.2} rad at t = {:.1} s, beyond \
                 vehicle.psi_max = {} rad ({law})",
                f.id, psi.0, psi.1, model.psi_max
            ));
        }
        if force.0 > 0.8 * model.tau_max[0] {
            out.push(format!(
                "followers[{}].offset: the slot needs {:.2} N of drive at t = {:.1} s, more than 80 % of \
                 vehicle.tau_max[0] = {} ({law})",
                f.id, force.0, force.1, model.tau_max[0]
            ));
        }
        if let Some(t) = slow {
            out.push(format!(
                "followers[{}].offset: the slot slows below 0.05 m/s at t = {t:.1} s: the fold's lateral \
                 correction (rate ∝ v) fades there ({law})",
                f.id
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests;
