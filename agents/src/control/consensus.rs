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

use super::gains::ConsensusGains;
use super::{Input, Neighbour};
use crate::reference::{evaluate, wrap_angle};

/// Step of the central differences that give a slot's w_S and ẇ_S from its closed-form ψ_S, s.
pub const FD_STEP_S: f64 = 1e-3;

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
    pub omega: Vector2<f64>,
    /// ω̄̇_S = (v̇_S, ẇ_S), (m/s², rad/s²): the feed-forward, eq. 4.15's b ⊗ M̄⁻¹τ_l after
    /// (L_m + B)⁻¹ (which maps b to 1: every follower gets the leader's acceleration).
    pub omega_dot: Vector2<f64>,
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
    let (heading, heading_rate) = crate::reference::heading_of(&vel, &acc);
    SlotState {
        pos,
        vel,
        acc,
        heading,
        heading_rate,
        psi: now,
        omega: Vector2::new(v, (after - before) / (2.0 * h)),
        omega_dot: Vector2::new(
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
pub fn sig2(v: &Vector2<f64>, a: f64) -> Vector2<f64> {
    Vector2::new(sig(v.x, a), sig(v.y, a))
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
            v: state.v - slot.omega.x,
            w: state.w - slot.omega.y,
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
    pub e1: Vector2<f64>,
    /// e2 = ė1 = (m/s, rad/s): velocity level, same channels.
    pub e2: Vector2<f64>,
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
    pub fn thesis_e2(&self) -> Vector2<f64> {
        Vector2::new(self.raw.v, self.raw.w)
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
            e1: Vector2::new(along, raw.psi + fold),
            e2: Vector2::new(along_rate, raw.w + fold_rate),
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
pub fn computed_torque(model: &VehicleParams, m: &Measured, a: &Vector2<f64>) -> Vector2<f64> {
    let omega = Vector2::new(m.v, m.w);
    let f = Vector2::new(-model.rolling * m.v, 0.0);
    let force = model.m_bar(m.psi) * a + model.v_bar(m.psi, m.v, m.w) * omega - f;
    let b = model.b_bar(m.psi);
    Vector2::new(force.x / b[(0, 0)], force.y / b[(1, 1)])
}

/// `raw` clamped to ±tau_max, and 1 (drive) + 2 (steering) for the saturated channels.
pub fn saturate(raw: &Vector2<f64>, tau_max: [f64; 2]) -> ([f64; 2], f64) {
    let tau = [
        raw.x.clamp(-tau_max[0], tau_max[0]),
        raw.y.clamp(-tau_max[1], tau_max[1]),
    ];
    let flags = u8::from(tau[0] != raw.x) + 2 * u8::from(tau[1] != raw.y);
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
            let need = model.m_bar(s.psi)[(0, 0)] * s.omega_dot.x.abs()
                / model.b_bar(s.psi)[(0, 0)]
                + model.rolling * s.omega.x;
            if need > force.0 {
                force = (need, t);
            }
            if s.omega.x < 0.05 && slow.is_none() {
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
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use plant::bus::LEADER;

    fn line() -> Path2 {
        Path2::Line {
            start: [1.0, 2.0],
            heading: 0.3,
            speed: 1.2,
        }
    }

    fn nb(
        id: VehicleId,
        weight: f64,
        state: Broadcast,
        delta_mean: f64,
        offset: [f64; 2],
    ) -> Neighbour {
        Neighbour {
            id,
            weight,
            state,
            delta_mean,
            fresh: true,
            offset,
        }
    }

    fn input<'a>(
        meas: Measured,
        offset: [f64; 2],
        leader: Option<&'a Neighbour>,
        nbs: &'a [Neighbour],
    ) -> Input<'a> {
        Input {
            t: 2.0,
            dt: 0.001,
            me: 1,
            offset,
            meas,
            leader,
            neighbours: nbs,
        }
    }

    fn consensus(path: Path2) -> Consensus {
        // No prediction: the hand-made cases compare the sums to the formula on the data as heard.
        Consensus::new(path, OffsetFrame::World, 0.2, Fold::default(), 0.5, false)
    }

    /// Eq. 4.7 on a hand-made case: follower 1 hears the leader and followers 2 and 3 over clean
    /// links; e₁ = Σ a_ij (p_i − p_j − Δ_ij) + b_i (p_i − p_L − Δ_iL), p = (x, y, ψ), and e₂ on
    /// ω̄, computed here by hand from the numbers.
    #[test]
    fn consensus_errors_are_eq_4_7() {
        let path = line();
        let mut c = consensus(path.clone());
        let lead = evaluate(&path, 2.0);
        let (l1, l2, l3) = ([0.3, -0.2], [-0.4, 0.1], [0.0, 0.5]);
        let me = Measured {
            x: 4.0,
            y: 2.5,
            phi: 0.2,
            psi: 0.05,
            v: 1.1,
            w: 0.3,
            ..Default::default()
        };
        let b2 = Broadcast {
            x: 3.1,
            y: 2.9,
            phi: 0.4,
            psi: -0.02,
            v: 1.3,
            w: -0.1,
            vel: [1.2, 0.5],
            health: 1.0,
            ..Default::default()
        };
        let b3 = Broadcast {
            x: 3.6,
            y: 3.4,
            phi: 0.3,
            psi: 0.01,
            v: 1.0,
            w: 0.2,
            vel: [0.95, 0.3],
            health: 1.0,
            ..Default::default()
        };
        let leader = nb(LEADER, 1.0, Broadcast::default(), 1.0, [0.0; 2]);
        let nbs = [nb(2, 1.0, b2, 1.0, l2), nb(3, 1.0, b3, 1.0, l3)];
        let e = c.errors(&input(me, l1, Some(&leader), &nbs), true);
        // By hand. The leader's slot on a line: ψ_L = 0, w_L = 0, v_L = 1.2.
        let (pl, psi_l, v_l) = ([lead.pos.x, lead.pos.y], 0.0, 1.2);
        let p1 = [me.x, me.y, me.psi];
        let p2 = [b2.x, b2.y, b2.psi];
        let p3 = [b3.x, b3.y, b3.psi];
        let d = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
        let (d12, d13) = (d(l1, l2), d(l1, l3));
        let e1 = [
            (p1[0] - p2[0] - d12[0]) + (p1[0] - p3[0] - d13[0]) + (p1[0] - pl[0] - l1[0]),
            (p1[1] - p2[1] - d12[1]) + (p1[1] - p3[1] - d13[1]) + (p1[1] - pl[1] - l1[1]),
            (p1[2] - p2[2]) + (p1[2] - p3[2]) + (p1[2] - psi_l),
        ];
        let e2 = [
            (me.v - b2.v) + (me.v - b3.v) + (me.v - v_l),
            (me.w - b2.w) + (me.w - b3.w) + me.w,
        ];
        let got = e.thesis_e1();
        for k in 0..3 {
            assert_relative_eq!(got[k], e1[k], epsilon = 1e-9);
        }
        assert_relative_eq!(e.thesis_e2()[0], e2[0], epsilon = 1e-9);
        assert_relative_eq!(e.thesis_e2()[1], e2[1], epsilon = 1e-9);
        assert_eq!((e.weight, e.pinning, e.terms), (3.0, 1.0, 3));
        // The car channels: Jᵀ e₁ with J = [[cos φ, 0], [sin φ, 0], [0, 1]], plus the fold.
        let (s, co) = me.phi.sin_cos();
        assert_relative_eq!(e.e1[0], co * e1[0] + s * e1[1], epsilon = 1e-9);
        assert_relative_eq!(e.lateral, -s * e1[0] + co * e1[1], epsilon = 1e-9);
        assert_relative_eq!(e.e1[1], e1[2] + e.fold, epsilon = 1e-12);
        let f = Fold::default();
        // The heading term is this car's own heading error against its slot (the line's 0.3 rad),
        // weighted by W_i = 3.
        assert_relative_eq!(e.own.phi, me.phi - 0.3, epsilon = 1e-12);
        let z = f.k_lateral * e.lateral + f.k_heading * 3.0 * (me.phi - 0.3);
        assert_relative_eq!(e.fold, f.max * (z / f.max).tanh(), epsilon = 1e-12);
    }

    /// Eq. 4.10–4.11: a faded neighbour, p_j* = (δ_ji/δ*) p_j. With δ_ji = δ* the division makes
    /// the errors those of a clean link; with δ_ji ≠ δ* they are eq. 4.10 with p_j* exactly; ψ
    /// (not faded by the channel) is never divided.
    #[test]
    fn faded_neighbours_follow_eq_4_10() {
        let path = line();
        let me = Measured {
            x: 4.0,
            y: 2.5,
            phi: 0.2,
            psi: 0.05,
            v: 1.1,
            w: 0.3,
            ..Default::default()
        };
        let sent = Broadcast {
            x: 3.1,
            y: 2.9,
            phi: 0.4,
            psi: -0.02,
            v: 1.3,
            w: -0.1,
            vel: [1.2, 0.5],
            acc: [0.1, 0.2],
            health: 1.0,
            ..Default::default()
        };
        let fade = |d: f64| Broadcast {
            x: d * sent.x,
            y: d * sent.y,
            phi: d * sent.phi,
            v: d * sent.v,
            w: d * sent.w,
            vel: [d * sent.vel[0], d * sent.vel[1]],
            acc: [d * sent.acc[0], d * sent.acc[1]],
            ..sent
        };
        let (l1, l2) = ([0.3, -0.2], [-0.4, 0.1]);
        let run = |b: Broadcast, mean: f64, compensate: bool| {
            let nbs = [nb(2, 1.0, b, mean, l2)];
            consensus(path.clone()).errors(&input(me, l1, None, &nbs), compensate)
        };
        let clean = run(sent, 1.0, true);
        let exact = run(fade(0.45), 0.45, true);
        assert_relative_eq!(exact.thesis_e1(), clean.thesis_e1(), epsilon = 1e-12);
        assert_relative_eq!(exact.thesis_e2(), clean.thesis_e2(), epsilon = 1e-12);
        assert_relative_eq!(exact.e1, clean.e1, epsilon = 1e-12);
        assert_relative_eq!(exact.e2, clean.e2, epsilon = 1e-12);
        // δ_ji = 0.5, δ* = 0.45: p_j* = (0.5/0.45) p_j, ψ_j as sent.
        let r = 0.5 / 0.45;
        let e = run(fade(0.5), 0.45, true);
        let want = Vector3::new(
            me.x - r * sent.x - (l1[0] - l2[0]),
            me.y - r * sent.y - (l1[1] - l2[1]),
            me.psi - sent.psi,
        );
        assert_relative_eq!(e.thesis_e1(), want, epsilon = 1e-12);
        assert_relative_eq!(
            e.thesis_e2(),
            Vector2::new(me.v - r * sent.v, me.w - r * sent.w),
            epsilon = 1e-12
        );
        assert_eq!(e.pinning, 0.0);
        // Without compensation: the faded signal as received, δ_ji p_j.
        let raw = run(fade(0.5), 0.45, false);
        assert_relative_eq!(
            raw.raw.xy.x,
            me.x - 0.5 * sent.x - (l1[0] - l2[0]),
            epsilon = 1e-12
        );
        assert_relative_eq!(raw.raw.psi, me.psi - sent.psi, epsilon = 1e-12);
    }

    /// An excluded neighbour, a stale one and a zero weight leave the sums.
    #[test]
    fn excluded_and_stale_neighbours_leave_the_sums() {
        let path = line();
        let me = Measured {
            x: 4.0,
            y: 2.5,
            v: 1.0,
            ..Default::default()
        };
        let b = Broadcast {
            x: 3.0,
            y: 2.0,
            v: 1.0,
            health: 1.0,
            ..Default::default()
        };
        let mut c = consensus(path);
        let nbs = [nb(2, 1.0, b, 1.0, [0.0; 2])];
        assert_eq!(c.errors(&input(me, [0.0; 2], None, &nbs), true).terms, 1);
        let gone = [nb(2, 1.0, Broadcast { health: 0.0, ..b }, 1.0, [0.0; 2])];
        assert_eq!(c.errors(&input(me, [0.0; 2], None, &gone), true).terms, 0);
        // Not fresh and last heard at t = 2.0: at t = 2.6 it is older than max_age = 0.5 s.
        let stale = [Neighbour {
            fresh: false,
            ..nbs[0]
        }];
        let late = Input {
            t: 2.6,
            ..input(me, [0.0; 2], None, &stale)
        };
        assert_eq!(c.errors(&late, true).terms, 0);
    }

    /// e2 is the time derivative of e1 along the motion: two cars driving exactly (a 1 ms step
    /// of the kinematics) give e1(t + h) − e1(t) ≈ h e2.
    #[test]
    fn e2_is_the_rate_of_e1() {
        let path = Path2::Circle {
            speed: 1.0,
            omega: 0.5,
            start: [0.0, -2.0],
            heading0: 0.0,
        };
        let l = 0.2;
        // A car that drives the kinematics exactly (ẋ = v cos φ, ẏ = v sin φ, φ̇ = v tan ψ / L,
        // ψ̇ = w), off its slot 0.3 m left of the circle.
        let h = 1e-5;
        let consistent = |t: f64| {
            let (mut x, mut y, mut phi, mut psi): (f64, f64, f64, f64) = (0.05, -1.6, 0.1, 0.1);
            let (v, w) = (1.05, 0.05);
            let n = (t / 1e-4).round() as usize;
            for _ in 0..n {
                x += v * phi.cos() * 1e-4;
                y += v * phi.sin() * 1e-4;
                phi += v * psi.tan() / l * 1e-4;
                psi += w * 1e-4;
            }
            (x, y, phi, psi, v, w)
        };
        let eval = |t: f64, st: (f64, f64, f64, f64, f64, f64)| {
            let (x, y, phi, psi, v, w) = st;
            let meas = Measured {
                x,
                y,
                phi,
                psi,
                v,
                w,
                ..Default::default()
            };
            let mut c = Consensus::new(
                path.clone(),
                OffsetFrame::Leader,
                l,
                Fold::default(),
                0.5,
                false,
            );
            let leader = nb(LEADER, 1.0, Broadcast::default(), 1.0, [0.0; 2]);
            c.errors(
                &Input {
                    t,
                    dt: 0.001,
                    me: 1,
                    offset: [0.0, 0.3],
                    meas,
                    leader: Some(&leader),
                    neighbours: &[],
                },
                true,
            )
        };
        let t0 = 1.0;
        let s0 = consistent(t0);
        // Advance the exact kinematics by h from s0.
        let (x, y, phi, psi, v, w) = s0;
        let s1 = (
            x + v * phi.cos() * h,
            y + v * phi.sin() * h,
            phi + v * psi.tan() / l * h,
            psi + w * h,
            v,
            w,
        );
        let (a, b) = (eval(t0, s0), eval(t0 + h, s1));
        let rate = (b.e1 - a.e1) / h;
        assert_relative_eq!(rate.x, a.e2.x, epsilon = 1e-3);
        assert_relative_eq!(rate.y, a.e2.y, epsilon = 1e-3);
        assert!(a.e1.norm() > 0.01, "the case is off the slot: {:?}", a.e1);
    }

    /// A slot's ω̄ and ω̄̇ against a circle's closed form: v = V, ψ = atan(L Ω / V), w = 0.
    #[test]
    fn slot_of_a_circle() {
        let path = Path2::Circle {
            speed: 1.35,
            omega: 0.5,
            start: [0.0, -2.7],
            heading0: 0.0,
        };
        let s = slot_state(&path, [0.3, -0.2], OffsetFrame::World, 0.2, 3.0);
        assert_relative_eq!(s.omega.x, 1.35, epsilon = 1e-9);
        assert_relative_eq!(s.psi, (0.2 * 0.5 / 1.35f64).atan(), epsilon = 1e-9);
        assert_relative_eq!(s.omega.y, 0.0, epsilon = 1e-6);
        assert_relative_eq!(s.omega_dot, Vector2::zeros(), epsilon = 1e-4);
        let lead = evaluate(&path, 3.0);
        assert_relative_eq!(s.pos, lead.pos + Vector2::new(0.3, -0.2), epsilon = 1e-12);
        // Leader frame, 0.5 m to the left of a CCW circle of radius 2.7: radius 2.2.
        let s = slot_state(&path, [0.0, 0.5], OffsetFrame::Leader, 0.2, 3.0);
        assert_relative_eq!(s.omega.x, 0.5 * 2.2, epsilon = 1e-6);
        assert_relative_eq!(s.psi, (0.2 / 2.2f64).atan(), epsilon = 1e-6);
        // The Lissajous of chapter 4: w_S against a finite difference of ψ_S over 2 ms.
        let fig8 = Path2::Lissajous {
            amplitude: [1.0, 1.0],
            omega: [-1.0, 0.5],
            phase: [0.0, 0.0],
            center: [0.0, 0.0],
        };
        let (a, b, c) = (
            slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 1.999),
            slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 2.0),
            slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 2.001),
        );
        assert_relative_eq!(b.omega.y, (c.psi - a.psi) / 0.002, epsilon = 1e-4);
        assert_relative_eq!(
            b.omega_dot.y,
            (c.omega.y - a.omega.y) / 0.002,
            epsilon = 1e-2
        );
        assert_relative_eq!(
            b.omega_dot.x,
            (c.omega.x - a.omega.x) / 0.002,
            epsilon = 1e-5
        );
    }

    #[test]
    fn sig_is_a_signed_power() {
        assert_relative_eq!(sig(-8.0, 1.0 / 3.0), -2.0, epsilon = 1e-12);
        assert_relative_eq!(sig(4.0, 0.5), 2.0, epsilon = 1e-12);
        assert_eq!(sig(0.0, 0.5), 0.0);
        assert_eq!(sig(0.0, 0.0), 0.0);
        assert_eq!(sig(-3.0, 0.0), -1.0);
        assert_eq!(sat(0.5, 0.25), 1.0);
        assert_eq!(sat(-0.1, 0.2), -0.5);
    }

    #[test]
    fn unfade_divides_exactly_the_faded_fields() {
        let b = Broadcast {
            x: 0.9,
            y: -0.45,
            phi: 0.18,
            psi: 0.1,
            v: 0.45,
            w: 0.09,
            vel: [0.45, 0.0],
            acc: [0.0, 0.045],
            health: 1.0,
            slot: 1,
            team: 2,
            fault_estimate: [0.1, 0.2],
        };
        let u = b.unfaded(0.45);
        assert_relative_eq!(u.x, 2.0, epsilon = 1e-12);
        assert_relative_eq!(u.y, -1.0, epsilon = 1e-12);
        assert_relative_eq!(u.phi, 0.4, epsilon = 1e-12);
        assert_relative_eq!(u.v, 1.0, epsilon = 1e-12);
        assert_relative_eq!(u.w, 0.2, epsilon = 1e-12);
        assert_relative_eq!(u.vel[0], 1.0, epsilon = 1e-12);
        assert_relative_eq!(u.acc[1], 0.1, epsilon = 1e-12);
        assert_eq!(
            (u.psi, u.health, u.slot, u.team, u.fault_estimate),
            (b.psi, b.health, b.slot, b.team, b.fault_estimate)
        );
        assert_eq!(b.unfaded(1.0), b);
    }

    #[test]
    fn graph_norm_of_two_followers() {
        let text = r#"
            name = "g"
            duration_s = 1.0
            leader.path = { kind = "line", speed = 1.0 }
            [[followers]]
            id = 1
            [[followers]]
            id = 2
            [graph]
            a = [[0, 1], [1, 0]]
            b = [1, 1]
        "#;
        let s = Scenario::parse(text, std::path::Path::new("g.toml")).unwrap();
        let m = laplacian_plus_pinning(&s);
        assert_eq!(m, DMatrix::from_row_slice(2, 2, &[2.0, -1.0, -1.0, 2.0]));
        assert_relative_eq!(graph_norm(&s), 3.0, epsilon = 1e-12);
    }

    #[test]
    fn computed_torque_inverts_the_model() {
        let model = VehicleParams::default();
        let m = Measured {
            psi: 0.4,
            v: 0.8,
            w: -0.3,
            ..Default::default()
        };
        let a = Vector2::new(0.3, -2.0);
        let tau = computed_torque(&model, &m, &a);
        let f = Vector2::new(-model.rolling * m.v, 0.0);
        let back = model.omega_dot(m.psi, Vector2::new(m.v, m.w), tau, f);
        assert_relative_eq!(back, a, epsilon = 1e-12);
    }
}
