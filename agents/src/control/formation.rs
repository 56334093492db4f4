//! `formation`: chapter 3's Stage 1 — consensus around the virtual vehicle with collision
//! avoidance (eq. 3.6–3.12) — over a computed-torque velocity loop on the reduced dynamics
//! (eq. 3.5). No fault tolerance: this is the nominal law, and the fair "fault tolerance off"
//! baseline of chapter 3.
//!
//! One step, in order (every interpretation is argued in `docs/thesis-map.md`):
//!
//! 1. **Virtual vehicle.** A `virtual` leader is a known function of time: the law evaluates
//!    the scenario's path at t itself (the thesis' v^d is known to every vehicle), exact whatever
//!    instant the leader's broadcast was stamped for; hearing the leader only decides the pinning
//!    weight b_i. A `car` leader's broadcast is its state: its pose, velocity and acceleration are
//!    extrapolated over its known age (one control period: the bus delivers the previous tick's
//!    broadcasts) with the broadcast `vel` / `acc`. A car that does not hear the leader still
//!    evaluates the path for the formation's frame, but is not pinned to it (b_i = 0).
//! 2. **Slots.** Car k's slot is p_s = p_L + R(φ_L) l_k, with velocity v_s = ṗ_L + φ̇_L J R l_k
//!    and acceleration a_s = p̈_L − φ̇_L² R l_k (the φ̈_L term is dropped: the broadcast carries no
//!    jerk); its heading φ_s = atan2(v_s).
//! 3. **Controlled point (eq. 3.6).** The look-ahead point h = p + d (cos φ, sin φ), d =
//!    `look_ahead`, so ḣ = B̄_v (v, φ̇) with B̄_v = [[cos φ, −d sin φ], [sin φ, d cos φ]]: eq. 3.6
//!    with (l_x, l_y) = (d, 0). The printed B̄_v uses the formation offset, which is singular
//!    whenever l_x = 0 (a point on the rear axle line, e.g. every side-by-side formation).
//!    Its target is h_s = p_s + d (cos φ_s, sin φ_s), the look-ahead point of a car sitting on
//!    its slot.
//! 4. **Consensus (eq. 3.7).** With p̃_k = h_k − h_{s,k} (each neighbour's from its broadcast —
//!    divided by δ* on a faded link (eq. 4.11), extrapolated over its age — and its offset):
//!    c = b_i p̃_i + Σ_j a_ij (p̃_i − p̃_j). The leader is a neighbour whose p̃ is 0, which places
//!    the formation; the printed law has only the neighbour differences. u = ḣ_s − K_c c, K_c
//!    applied along / across the slot heading, each part capped at `max_correction`, the
//!    along-track part also at √(2 a_b |c| / W), W = b_i + Σ a_ij, so that the drive can brake
//!    the closing speed it is asked for. A neighbour with health 0 (excluded) leaves the sum;
//!    one not heard for `max_age` is ignored.
//! 5. **Collision avoidance (replaces the garbled eq. 3.8–3.11).** Khatib's FIRAS potential
//!    U_ij = ½ η (1/d_ij − 1/ρ)² inside the safety radius ρ, 0 outside, with η = ρ³: the
//!    repulsive velocity K_o ρ (ρ/d_ij − 1)(ρ/d_ij)² along p_i − p_j, summed over every car heard,
//!    capped at `avoid_max`, added to u.
//! 6. **Map to the car (eq. 3.12).** (v_d, φ̇_d) = B̄_v⁻¹ u; ψ_d = atan(L φ̇_d / v_d), regularised
//!    as atan(L φ̇_d v_d / (v_d² + ε²)) and clamped to ±psi_max; w_d = k_ψ (ψ_d − ψ), a fast
//!    steering-angle loop.
//! 7. **Velocity loop.** e = ω̄ − ω̄_d (eq. 3.26), τ = B̄⁻¹(M̄ (ω̄̇_d − K_v e) + V̄ ω̄ − f), with f the
//!    nominal rolling resistance (−rolling·v, 0) and ω̄̇_d = (a_s · t̂_s, 0) from the reference only
//!    (no measured signal is differentiated), saturated to ±tau_max: eq. 3.29 with the
//!    super-twisting terms replaced by the linear K_v e.

use nalgebra::{Point2, Rotation2, Vector2};
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::{Broadcast, EventKind, LEADER, Level, VehicleId};
use plant::scenario::{Control, LeaderKind, Path2};

use super::gains::{self, GainKey, Range, Reader};
use super::{Input, Law, LawEvent, Neighbour, Output};
use crate::error::GainsError;
use crate::reference::{evaluate, heading_of, wrap_angle};

/// `control.law` name of this law.
pub const NAME: &str = "formation";

diagnostics! {
    /// What [`Formation`] logs each tick ([`Output::diag`], in this order).
    pub struct Diagnostics {
        /// Rear axle − slot, along the slot heading, m.
        err_along,
        /// … across (left positive), m.
        err_cross,
        /// φ − φ_s, rad.
        err_heading,
        /// Consensus error c = b_i p̃_i + Σ a_ij (p̃_i − p̃_j), along, m.
        cons_along,
        /// c, across, m.
        cons_cross,
        /// Commanded velocity of the look-ahead point, world x, m/s.
        u_x,
        /// … world y, m/s.
        u_y,
        /// Collision-avoidance part of u, world x, m/s.
        avoid_x,
        /// … world y, m/s.
        avoid_y,
        /// Desired speed, m/s.
        v_d,
        /// Desired yaw rate, rad/s.
        phidot_d,
        /// Desired steering angle, rad.
        psi_d,
        /// Desired steering rate, rad/s.
        w_d,
        /// Feed-forward v̇_d, m/s².
        vdot_d,
        /// v − v_d, m/s.
        e_v,
        /// w − w_d, rad/s.
        e_w,
        /// τ₁ before saturation, N·m.
        tau_drive,
        /// τ₂ before saturation, N·m.
        tau_steer,
        /// 1 drive saturated + 2 steering saturated.
        saturated,
        /// Distance to the nearest car heard, m (−1: none).
        min_distance,
        /// Vehicles in the consensus sum, leader included.
        n_consensus,
        /// Age of the leader broadcast heard, s (−1: not heard).
        leader_age,
    }
}

/// Names of [`Output::diag`] written by [`Formation`], in order.
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// Gains of `formation`, read from `[control.gains]` ([`Gains::read`]); every key is optional.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// K_c of eq. 3.7, (along, across the slot heading), 1/s. Thesis: diag(2, 2).
    pub k_c: [f64; 2],
    /// K_o of eq. 3.10, gain of the repulsive velocity, (world x, y), 1/s. Thesis: diag(0.5, 0.5).
    pub k_o: [f64; 2],
    /// ρ, safety radius: the repulsion acts only between cars closer than this, m (default 0.6:
    /// a QCar is 0.39 × 0.21 m, so contact is below about 0.4 m).
    pub safety_radius: f64,
    /// Cap on the repulsive velocity, m/s (default 1.5: above the consensus correction's
    /// √2 · max_correction, so that near contact the repulsion always wins).
    pub avoid_max: f64,
    /// d, look-ahead distance of the controlled point ahead of the rear axle, m (default 0.2;
    /// B̄_v is singular at 0, its determinant is d).
    pub look_ahead: f64,
    /// Cap on each component (along, across) of the consensus correction K_c c, m/s
    /// (default 0.5).
    pub max_correction: f64,
    /// The along-track correction is capped at √(2 a_b |c| / W), W = b_i + Σ a_ij, with
    /// a_b = accel_fraction · tau_max₁ / m the deceleration it may count on, so that it never asks
    /// for a closing speed the drive cannot brake (default 0.5; QCar: a_b ≈ 0.039 m/s²).
    pub accel_fraction: f64,
    /// Lower bound of v_d, m/s (default 0: the look-ahead point is unstable in reverse).
    pub v_min: f64,
    /// Upper bound of v_d, m/s (default 3.0).
    pub v_max: f64,
    /// ε of ψ_d = atan(L φ̇_d v_d / (v_d² + ε²)), m/s (default 0.05).
    pub speed_eps: f64,
    /// k_ψ of the steering-angle loop w_d = k_ψ (ψ_d − ψ), 1/s (default 20).
    pub k_psi: f64,
    /// K_v of the velocity loop, (v, w), 1/s. Default (4, 40): k_v₁ = 2 k_c₁ damps the
    /// along-track cascade at ζ = 1/√2, k_v₂ = 2 k_ψ the steering cascade likewise; 4 also
    /// keeps 5 mm/s of speed noise to about a quarter of the drive's 0.25 N·m.
    pub k_v: [f64; 2],
    /// Extrapolate every broadcast over its age (one control period when fresh) before use
    /// (default true). Off, a one-period delay costs about v·T_c of along-track error.
    pub predict: bool,
    /// Broadcasts older than this are ignored, s (default 0.5; never below one period).
    pub max_age: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self::read(&mut Reader::defaults(NAME))
    }
}

impl Gains {
    /// Parses and range-checks `control.gains` (unknown keys refused, naming them).
    pub fn from_control(control: &Control) -> Result<Self, GainsError> {
        let mut r = Reader::new(NAME, control);
        let g = Self::read(&mut r);
        r.finish()?;
        g.check(NAME)?;
        Ok(g)
    }

    /// Every key `formation` reads, with its default.
    pub fn keys() -> Vec<GainKey> {
        let mut r = Reader::defaults(NAME);
        Self::read(&mut r);
        r.keys().to_vec()
    }

    /// Reads each key with its default and range (`dftfc` reads them too, as its Stage 1).
    pub fn read(r: &mut Reader) -> Self {
        Self {
            k_c: r.pair("k_c", [2.0, 2.0], Range::positive()),
            k_o: r.pair("k_o", [0.5, 0.5], Range::non_negative()),
            safety_radius: r.number("safety_radius", 0.6, Range::non_negative()),
            avoid_max: r.number("avoid_max", 1.5, Range::non_negative()),
            look_ahead: r.number("look_ahead", 0.2, Range::positive()),
            max_correction: r.number("max_correction", 0.5, Range::positive()),
            accel_fraction: r.number("accel_fraction", 0.5, Range::open_closed(0.0, 1.0)),
            v_min: r.number("v_min", 0.0, Range::finite()),
            v_max: r.number("v_max", 3.0, Range::finite()),
            speed_eps: r.number("speed_eps", 0.05, Range::positive()),
            k_psi: r.number("k_psi", 20.0, Range::positive()),
            k_v: r.pair("k_v", [4.0, 40.0], Range::positive()),
            predict: r.flag("predict", true),
            max_age: r.number("max_age", 0.5, Range::non_negative()),
        }
    }

    /// What a range per key cannot say: v_min < v_max.
    pub(crate) fn check(&self, law: &str) -> Result<(), GainsError> {
        if self.v_min >= self.v_max {
            return Err(gains::invalid(
                law,
                "v_min",
                format!("need v_min < v_max, got {} and {}", self.v_min, self.v_max),
            ));
        }
        Ok(())
    }

    /// Legal but doubtful settings for this scenario, one sentence each, naming the key.
    pub fn warnings(&self, scenario: &Scenario) -> Vec<String> {
        let mut w = Vec::new();
        let tc = scenario.timing.control_period_s;
        let model = &scenario.vehicle;
        if self.look_ahead < 0.05 {
            w.push(format!(
                "look_ahead = {} m: B̄_v⁻¹ (eq. 3.12) scales with 1/d, steering will be nervous",
                self.look_ahead
            ));
        }
        for (k, x) in [("k_v", self.k_v[0].max(self.k_v[1])), ("k_psi", self.k_psi)] {
            if x * tc > 1.0 {
                w.push(format!(
                    "{k}: {k}·T_c = {:.2} > 1 at T_c = {tc} s: the discrete loop rings or diverges",
                    x * tc
                ));
            }
        }
        if self.k_v[0] < self.k_c[0] {
            w.push(format!(
                "k_v[0] = {} below k_c[0] = {}: the along-track cascade is underdamped (ζ = {:.2})",
                self.k_v[0],
                self.k_c[0],
                0.5 * (self.k_v[0] / self.k_c[0]).sqrt()
            ));
        }
        let noise = self.k_v[0] * model.m() * scenario.noise.speed_mps;
        if noise > 0.5 * model.tau_max[0] {
            w.push(format!(
                "k_v[0]: speed noise × k_v × m = {noise:.3} N·m, more than half the drive's {} N·m",
                model.tau_max[0]
            ));
        }
        if self.safety_radius > 0.0 {
            let slots: Vec<[f64; 2]> = scenario.followers.iter().map(|f| f.offset).collect();
            let mut closest = f64::INFINITY;
            for (a, p) in slots.iter().enumerate() {
                for q in &slots[a + 1..] {
                    closest = closest.min((p[0] - q[0]).hypot(p[1] - q[1]));
                }
            }
            if closest <= self.safety_radius {
                w.push(format!(
                    "safety_radius = {} m reaches across the formation (closest slots {closest:.2} m apart): \
                     the repulsion distorts it",
                    self.safety_radius
                ));
            }
        }
        w.extend(feasibility(scenario));
        if self.max_age < tc {
            w.push(format!(
                "max_age = {} s below one control period: raised to {tc} s",
                self.max_age
            ));
        }
        if scenario.control.baseline {
            w.push("control.baseline: `formation` has no fault tolerance to switch off; it is the baseline".into());
        }
        w
    }
}

/// Whether every slot can be held by the nominal car: along the path over the run (sampled
/// every 50 ms, slot motion by central differences of the closed forms), the steering angle
/// atan(L κ) a slot needs against psi_max, the slot's speed (a slot that backs up cannot be held
/// by a car that only drives forward) and its along-track acceleration against the drive's
/// tau_max / m. One warning per slot and kind, at its worst instant.
fn feasibility(scenario: &Scenario) -> Vec<String> {
    let model = &scenario.vehicle;
    let a_max = model.tau_max[0] / model.m();
    let path = &scenario.leader.path;
    let slot_at = |t: f64, l: [f64; 2]| {
        let s = evaluate(path, t);
        s.pos + Rotation2::new(s.heading) * Vector2::new(l[0], l[1])
    };
    let (h, step) = (1e-3, 0.05);
    let n = (scenario.duration_s / step).ceil() as usize;
    let mut out = Vec::new();
    for f in &scenario.followers {
        let (mut psi, mut acc, mut back) = ((0.0, 0.0), (0.0, 0.0), None);
        for k in 0..=n {
            let t = k as f64 * step;
            let (a, b, c) = (
                slot_at(t - h, f.offset),
                slot_at(t, f.offset),
                slot_at(t + h, f.offset),
            );
            let vel = (c - a) / (2.0 * h);
            let ac = (c.coords - b.coords * 2.0 + a.coords) / (h * h);
            let lead = evaluate(path, t);
            if vel.dot(&lead.vel) < 0.0 && back.is_none() {
                back = Some(t);
            }
            let v = vel.norm();
            if v > 1e-3 {
                let kappa = (vel.x * ac.y - vel.y * ac.x) / (v * v * v);
                let need = (model.l * kappa).atan().abs();
                if need > psi.0 {
                    psi = (need, t);
                }
                let along = ac.dot(&vel) / v;
                if along.abs() > acc.0 {
                    acc = (along.abs(), t);
                }
            }
        }
        if psi.0 > model.psi_max {
            out.push(format!(
                "followers[{}].offset: the slot needs a steering angle of {:.2} rad at t = {:.1} s, beyond \
                 vehicle.psi_max = {} rad: the car cannot hold it",
                f.id, psi.0, psi.1, model.psi_max
            ));
        }
        if let Some(t) = back {
            out.push(format!(
                "followers[{}].offset: the slot moves backwards at t = {t:.1} s (turn tighter than the offset): \
                 a car that only drives forward cannot hold it",
                f.id
            ));
        }
        if acc.0 > 0.8 * a_max {
            out.push(format!(
                "followers[{}].offset: the slot accelerates at {:.3} m/s² at t = {:.1} s, more than 80 % of what the \
                 drive can give (tau_max / m = {a_max:.3} m/s²)",
                f.id, acc.0, acc.1
            ));
        }
    }
    out
}

/// The virtual vehicle as this car reconstructs it.
#[derive(Debug, Clone, Copy)]
struct Frame {
    pos: Point2<f64>,
    vel: Vector2<f64>,
    acc: Vector2<f64>,
    phi: f64,
    phi_rate: f64,
}

impl Frame {
    /// From a broadcast, extrapolated by `ahead` seconds: position and velocity to second
    /// order with the broadcast acceleration, heading with its rate, and the acceleration turned
    /// with the heading (exact on a circle; the broadcast carries no jerk).
    fn from_broadcast(b: &Broadcast, ahead: f64) -> Self {
        let vel = Vector2::new(b.vel[0], b.vel[1]);
        let acc = Vector2::new(b.acc[0], b.acc[1]);
        let (_, phi_rate) = heading_of(&vel, &acc);
        Self {
            pos: Point2::new(b.x, b.y) + vel * ahead + acc * (0.5 * ahead * ahead),
            vel: vel + acc * ahead,
            acc: Rotation2::new(phi_rate * ahead) * acc,
            phi: b.phi + phi_rate * ahead,
            phi_rate,
        }
    }

    fn from_path(path: &Path2, t: f64) -> Self {
        let s = evaluate(path, t);
        Self {
            pos: s.pos,
            vel: s.vel,
            acc: s.acc,
            phi: s.heading,
            phi_rate: s.heading_rate,
        }
    }

    /// The slot at `offset` (leader frame) and its look-ahead target.
    fn slot(&self, offset: [f64; 2], d: f64) -> Slot {
        let r = Rotation2::new(self.phi) * Vector2::new(offset[0], offset[1]);
        let jr = Vector2::new(-r.y, r.x);
        let pos = self.pos + r;
        let vel = self.vel + jr * self.phi_rate;
        let acc = self.acc - r * (self.phi_rate * self.phi_rate);
        let (heading, heading_rate) = if vel.norm() > 1e-3 {
            heading_of(&vel, &acc)
        } else {
            (self.phi, self.phi_rate)
        };
        let t = unit(heading);
        Slot {
            pos,
            acc,
            heading,
            h: pos + t * d,
            h_dot: vel + perp(t) * (d * heading_rate),
        }
    }
}

/// A slot of the formation: where a car should be, and where its look-ahead point should be.
#[derive(Debug, Clone, Copy)]
struct Slot {
    pos: Point2<f64>,
    acc: Vector2<f64>,
    heading: f64,
    h: Point2<f64>,
    h_dot: Vector2<f64>,
}

fn unit(a: f64) -> Vector2<f64> {
    let (s, c) = a.sin_cos();
    Vector2::new(c, s)
}

fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Chapter 3 Stage 1 formation control over a computed-torque velocity loop; see the module doc.
#[derive(Debug, Clone)]
pub struct Formation {
    me: VehicleId,
    gains: Gains,
    /// The nominal car the law assumes (`scenario.vehicle`).
    model: VehicleParams,
    /// The virtual vehicle's path: the frame of the formation when the leader is virtual or not
    /// heard.
    path: Path2,
    /// The leader is the path itself (`virtual`) rather than a car whose broadcast is its state.
    virtual_leader: bool,
    /// When each sender's latest broadcast arrived (tick time t at which it was fresh).
    heard: Vec<(VehicleId, f64)>,
    /// A car is inside the safety radius (edge-triggers the events).
    avoiding: bool,
}

impl Formation {
    /// The law of vehicle `me` in `scenario` (a follower, or the leader when it is a car: then it
    /// tracks the path itself, offset 0).
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let gains = Gains::from_control(&scenario.control)?;
        if me != LEADER && scenario.follower(me).is_none() {
            return Err(GainsError::NoSuchVehicle {
                law: NAME.into(),
                vehicle: me,
            });
        }
        Ok(Self::with_gains(
            me,
            gains,
            scenario.vehicle.clone(),
            scenario.leader.path.clone(),
            scenario.leader.kind,
        ))
    }

    /// The law with explicit gains, nominal model, virtual-vehicle path and kind of leader.
    pub fn with_gains(
        me: VehicleId,
        gains: Gains,
        model: VehicleParams,
        path: Path2,
        leader: LeaderKind,
    ) -> Self {
        Self {
            me,
            gains,
            model,
            path,
            virtual_leader: leader == LeaderKind::Virtual,
            heard: Vec::new(),
            avoiding: false,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Age of `n`'s latest broadcast at tick t (s), None if never heard or too old.
    fn age(&mut self, n: &Neighbour, t: f64, dt: f64) -> Option<f64> {
        let slot = self.heard.iter().position(|(id, _)| *id == n.id);
        if n.fresh {
            match slot {
                Some(k) => self.heard[k].1 = t,
                None => self.heard.push((n.id, t)),
            }
        }
        let last = self.heard.iter().find(|(id, _)| *id == n.id)?.1;
        let age = t - last + dt;
        (age <= self.gains.max_age.max(dt) + 1e-9).then_some(age)
    }
}

impl Formation {
    /// One tick of the law, its internals typed as well as on the wire (`Output::diag`): what
    /// `dftfc` reads of its Stage 1, by field.
    pub fn step_with_diagnostics(&mut self, input: &Input) -> (Output, Diagnostics) {
        let m = input.meas;
        let (t, dt) = (input.t, input.dt);
        let d = self.gains.look_ahead;
        let l = self.model.l;
        let predict = self.gains.predict;
        let ahead = |age: f64| if predict { age } else { 0.0 };

        // 1. The virtual vehicle.
        let heard_leader = input
            .leader
            .and_then(|n| self.age(n, t, dt).map(|a| (n, a)));
        let (frame, b_i, leader_age) = match heard_leader {
            // A virtual leader is a known function of time: evaluate it at t, exact whatever
            // instant its broadcast was stamped for.
            Some((n, age)) if self.virtual_leader => {
                (Frame::from_path(&self.path, t), n.weight, age)
            }
            Some((n, age)) => (Frame::from_broadcast(&n.state, ahead(age)), n.weight, age),
            None => (
                Frame::from_path(&self.path, t),
                if self.me == LEADER { 1.0 } else { 0.0 },
                -1.0,
            ),
        };

        // 2–3. My slot, my look-ahead point.
        let slot = frame.slot(input.offset, d);
        let p = Point2::new(m.x, m.y);
        let t_car = unit(m.phi);
        let e_me = (p + t_car * d) - slot.h;

        // 4–5. Consensus and collision avoidance over what I hear.
        let mut cons = e_me * b_i;
        let mut n_cons = u32::from(b_i != 0.0);
        let mut weight = b_i;
        let mut avoid = Vector2::zeros();
        let mut nearest: Option<(f64, VehicleId)> = None;
        let rho = self.gains.safety_radius;
        for n in input.neighbours {
            let Some(age) = self.age(n, t, dt) else {
                continue;
            };
            // p_j* = (δ_ji / δ*) p_j, ω̄_j* = (δ_ji / δ*) ω̄_j (eq. 4.11).
            let s = &n.state.unfaded(n.delta_mean);
            let a = ahead(age);
            let p_j = Point2::new(s.x, s.y) + unit(s.phi) * (s.v * a);
            let phi_j = s.phi + s.v * s.psi.tan() / l * a;
            let rel = p - p_j;
            let dist = rel.norm();
            if nearest.is_none_or(|(x, _)| dist < x) {
                nearest = Some((dist, n.id));
            }
            if dist < rho && dist > 1e-6 {
                let q = rho / dist;
                let mag = rho * (q - 1.0) * q * q;
                let dir = rel / dist;
                avoid += Vector2::new(self.gains.k_o[0] * dir.x, self.gains.k_o[1] * dir.y) * mag;
            }
            // An excluded car (health 0) no longer holds a slot: avoid it, don't agree with it.
            if n.weight != 0.0 && s.health > 0.0 {
                let slot_j = frame.slot(n.offset, d);
                let e_j = (p_j + unit(phi_j) * d) - slot_j.h;
                cons += (e_me - e_j) * n.weight;
                n_cons += 1;
                weight += n.weight;
            }
        }
        if avoid.norm() > self.gains.avoid_max {
            avoid *= self.gains.avoid_max / avoid.norm();
        }

        // Consensus correction in the slot frame, the along-track part brakeable.
        let t_s = unit(slot.heading);
        let n_s = perp(t_s);
        let (c_along, c_cross) = (cons.dot(&t_s), cons.dot(&n_s));
        let a_b = self.gains.accel_fraction * self.model.tau_max[0] / self.model.m();
        let cap = self.gains.max_correction;
        let brakeable = (2.0 * a_b * c_along.abs() / weight.max(1.0)).sqrt();
        let fb_along =
            c_along.signum() * (self.gains.k_c[0] * c_along.abs()).min(brakeable).min(cap);
        let fb_cross = (self.gains.k_c[1] * c_cross).clamp(-cap, cap);
        let u = slot.h_dot - t_s * fb_along - n_s * fb_cross + avoid;

        // 6. (v_d, φ̇_d) = B̄_v⁻¹ u, then the steering angle and its loop.
        let v_d = u.dot(&t_car).clamp(self.gains.v_min, self.gains.v_max);
        let phidot_d = u.dot(&perp(t_car)) / d;
        let eps = self.gains.speed_eps;
        let psi_max = self.model.psi_max;
        let psi_d = (l * phidot_d * v_d / (v_d * v_d + eps * eps))
            .atan()
            .clamp(-psi_max, psi_max);
        let w_d = self.gains.k_psi * (psi_d - m.psi);

        // 7. Computed-torque velocity loop on the nominal model.
        let vdot_d = slot.acc.dot(&t_s);
        let omega = Vector2::new(m.v, m.w);
        let e = omega - Vector2::new(v_d, w_d);
        let accel = Vector2::new(vdot_d - self.gains.k_v[0] * e.x, -self.gains.k_v[1] * e.y);
        let psi = m.psi;
        let f = Vector2::new(-self.model.rolling * m.v, 0.0);
        let force = self.model.m_bar(psi) * accel + self.model.v_bar(psi, m.v, m.w) * omega - f;
        let b = self.model.b_bar(psi);
        let raw = [force.x / b[(0, 0)], force.y / b[(1, 1)]];
        let tm = self.model.tau_max;
        let tau = [raw[0].clamp(-tm[0], tm[0]), raw[1].clamp(-tm[1], tm[1])];
        let saturated = f64::from(u8::from(tau[0] != raw[0]) + 2 * u8::from(tau[1] != raw[1]));

        let mut events = Vec::new();
        // Edge-triggered, with 5 % hysteresis so that noise at the boundary does not chatter.
        let release = if self.avoiding { 1.05 * rho } else { rho };
        let close = nearest.filter(|(x, _)| *x < release);
        match (close, self.avoiding) {
            (Some((x, id)), false) => {
                self.avoiding = true;
                events.push(LawEvent {
                    kind: EventKind::Warning,
                    level: Level::Warning,
                    channel: None,
                    value: x,
                    message: format!("collision avoidance active: vehicle {id} at {x:.2} m (safety radius {rho} m)"),
                });
            }
            (None, true) => {
                self.avoiding = false;
                events.push(LawEvent {
                    kind: EventKind::Warning,
                    level: Level::Info,
                    channel: None,
                    value: nearest.map_or(-1.0, |(x, _)| x),
                    message: "collision avoidance released".into(),
                });
            }
            _ => {}
        }

        let err = p - slot.pos;
        let mut out = Output {
            tau,
            motors_on: true,
            health: 1.0,
            fault_estimate: [0.0; 2],
            slot: if self.me == LEADER {
                -1
            } else {
                self.me as i32 - 1
            },
            reference: [slot.pos.x, slot.pos.y, slot.heading],
            events,
            ..Default::default()
        };
        let diag = Diagnostics {
            err_along: err.dot(&t_s),
            err_cross: err.dot(&n_s),
            err_heading: wrap_angle(m.phi - slot.heading),
            cons_along: c_along,
            cons_cross: c_cross,
            u_x: u.x,
            u_y: u.y,
            avoid_x: avoid.x,
            avoid_y: avoid.y,
            v_d,
            phidot_d,
            psi_d,
            w_d,
            vdot_d,
            e_v: e.x,
            e_w: e.y,
            tau_drive: raw[0],
            tau_steer: raw[1],
            saturated,
            min_distance: nearest.map_or(-1.0, |(x, _)| x),
            n_consensus: f64::from(n_cons),
            leader_age,
        };
        out.diag = diag.to_wire();
        (out, diag)
    }
}

impl Law for Formation {
    fn step(&mut self, input: &Input) -> Output {
        self.step_with_diagnostics(input).0
    }

    fn reset(&mut self) {
        self.heard.clear();
        self.avoiding = false;
    }

    fn name(&self) -> &'static str {
        NAME
    }
}

#[cfg(test)]
mod tests {
    //! Closed loop in-process: the cars are integrated here with a small RK4 on the plant's
    //! model (`model::q_dot`, `VehicleParams::omega_dot`), independent of the plant crate's
    //! integrator. Each car hears the broadcasts of the previous control period, as on the bus.

    use super::*;
    use crate::control::leader::leader_broadcast;
    use crate::control::{Input, Neighbour, build, follower_broadcast};
    use approx::assert_relative_eq;
    use nalgebra::Vector4;
    use plant::bus::Measured;
    use plant::model::q_dot;
    use std::path::Path;

    /// splitmix64 with Box–Muller: deterministic Gaussian noise without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn uniform(&mut self) -> f64 {
            ((self.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn gauss(&mut self, sigma: f64) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            sigma * (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        }
    }

    /// One simulated car: q = (x, y, φ, ψ), ω̄ = (v, w).
    #[derive(Debug, Clone, Copy)]
    struct Car {
        q: Vector4<f64>,
        om: Vector2<f64>,
    }

    fn deriv(
        p: &VehicleParams,
        q: &Vector4<f64>,
        om: &Vector2<f64>,
        tau: Vector2<f64>,
    ) -> (Vector4<f64>, Vector2<f64>) {
        let f = Vector2::new(-p.rolling * om[0], 0.0);
        (q_dot(p, q, om), p.omega_dot(q[3], *om, tau, f))
    }

    /// One RK4 step of length h with τ held, then the steering end stop at ±psi_max.
    fn rk4(p: &VehicleParams, c: &Car, tau: [f64; 2], h: f64) -> Car {
        let tau = Vector2::new(
            tau[0].clamp(-p.tau_max[0], p.tau_max[0]),
            tau[1].clamp(-p.tau_max[1], p.tau_max[1]),
        );
        let (k1q, k1w) = deriv(p, &c.q, &c.om, tau);
        let (k2q, k2w) = deriv(p, &(c.q + k1q * (h / 2.0)), &(c.om + k1w * (h / 2.0)), tau);
        let (k3q, k3w) = deriv(p, &(c.q + k2q * (h / 2.0)), &(c.om + k2w * (h / 2.0)), tau);
        let (k4q, k4w) = deriv(p, &(c.q + k3q * h), &(c.om + k3w * h), tau);
        let mut q = c.q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        let mut om = c.om + (k1w + k2w * 2.0 + k3w * 2.0 + k4w) * (h / 6.0);
        if q[3].abs() > p.psi_max {
            q[3] = q[3].clamp(-p.psi_max, p.psi_max);
            if om[1] * q[3] > 0.0 {
                om[1] = 0.0;
            }
        }
        Car { q, om }
    }

    /// The chapter 3 experiment's setting, as a scenario: circle of radius 2.7 m centred on the
    /// origin, QCar, noise, 10 % mass mismatch; `extra` is appended (timing, gains, …).
    fn scenario(followers: &str, extra: &str) -> Scenario {
        let text = format!(
            r#"
            name = "ch3-stage1"
            duration_s = 40.0
            [vehicle]
            tau_max = [0.25, 0.1]
            psi_max = 0.5
            rolling = 0.02
            [mismatch]
            mass = 1.1
            [noise]
            position_m = 0.002
            angle_rad = 0.002
            speed_mps = 0.005
            steer_rate_radps = 0.02
            [leader.path]
            kind = "circle"
            speed = 1.35
            omega = 0.5
            start = [0.0, -2.7]
            heading0 = 0.0
            {followers}
            {extra}
            "#
        );
        let s = Scenario::parse(&text, Path::new("test.toml")).expect("scenario parses");
        s.validate(Path::new("test.toml"))
            .expect("scenario is valid");
        s
    }

    /// Two cars side by side, ±0.5 m, a few cm (and a degree) off their slots, at 1.35 m/s.
    const SIDE_BY_SIDE: &str = r#"
        [[followers]]
        id = 1
        offset = [0.0, 0.5]
        initial = { x = 0.03, y = -2.18, phi_deg = 1.0, v = 1.35 }
        [[followers]]
        id = 2
        offset = [0.0, -0.5]
        initial = { x = -0.02, y = -3.23, phi_deg = -1.0, v = 1.35 }
    "#;

    #[derive(Debug)]
    struct Outcome {
        /// Per follower: RMS of |p − slot| from `settle` on, m.
        rms: Vec<f64>,
        /// Per follower: max of |p − slot| from `settle` on, m.
        max: Vec<f64>,
        /// Smallest distance between two cars over the whole run, m.
        min_distance: f64,
        /// Fraction of control ticks with a saturated input.
        saturated: f64,
        /// Events the laws emitted.
        events: usize,
        /// |p − slot| of each follower at every whole second, mm.
        profile: Vec<Vec<u32>>,
    }

    /// Runs `scenario` for `duration` s with a 1 ms plant step, the control period and noise of
    /// the scenario, and measures against the exact slots.
    fn simulate(s: &Scenario, duration: f64, settle: f64, seed: u64) -> Outcome {
        let h = s.timing.plant_step_s;
        let every = s.timing.substeps() as u64;
        let tc = s.timing.control_period_s;
        let truth = s.vehicle.mismatched(s.mismatch.mass, s.mismatch.inertia);
        let n = s.followers.len();
        let mut laws: Vec<Box<dyn Law>> = s
            .followers
            .iter()
            .map(|f| build(s, f.id).expect("law"))
            .collect();
        let mut cars: Vec<Car> = s
            .followers
            .iter()
            .map(|f| {
                let i = &f.initial;
                Car {
                    q: Vector4::new(i.x, i.y, i.phi_deg.to_radians(), i.psi_deg.to_radians()),
                    om: Vector2::new(i.v, 0.0),
                }
            })
            .collect();
        let mut rng = Rng(seed);
        // Broadcasts sent at the previous tick: [leader, follower 1, …].
        let mut sent: Option<Vec<Broadcast>> = None;
        let mut tau = vec![[0.0; 2]; n];
        let (mut sq, mut cnt, mut max) = (vec![0.0; n], 0usize, vec![0.0f64; n]);
        let mut min_distance = f64::INFINITY;
        let mut profile = Vec::new();
        let (mut sat, mut ticks, mut events) = (0usize, 0usize, 0usize);
        let steps = (duration / h).round() as u64;
        for k in 0..=steps {
            let t = k as f64 * h;
            // Metrics on the truth, every plant step.
            let vv = evaluate(&s.leader.path, t);
            if k % (1.0 / h).round() as u64 == 0 {
                profile.push(Vec::new());
            }
            for (a, f) in s.followers.iter().enumerate() {
                let slot =
                    vv.pos + Rotation2::new(vv.heading) * Vector2::new(f.offset[0], f.offset[1]);
                let err = (Point2::new(cars[a].q[0], cars[a].q[1]) - slot).norm();
                if k % (1.0 / h).round() as u64 == 0 {
                    profile
                        .last_mut()
                        .expect("pushed")
                        .push((err * 1000.0).round() as u32);
                }
                if t >= settle {
                    sq[a] += err * err;
                    max[a] = max[a].max(err);
                }
                for b in a + 1..n {
                    let dd = (cars[a].q.xy() - cars[b].q.xy()).norm();
                    min_distance = min_distance.min(dd);
                }
            }
            if t >= settle {
                cnt += 1;
            }
            if k == steps {
                break;
            }
            if k % every == 0 {
                let noise = &s.noise;
                let meas: Vec<Measured> = s
                    .followers
                    .iter()
                    .zip(&cars)
                    .map(|(f, c)| Measured {
                        vehicle: f.id,
                        motors_on: 1,
                        x: c.q[0] + rng.gauss(noise.position_m),
                        y: c.q[1] + rng.gauss(noise.position_m),
                        phi: c.q[2] + rng.gauss(noise.angle_rad),
                        psi: c.q[3] + rng.gauss(noise.angle_rad),
                        v: c.om[0] + rng.gauss(noise.speed_mps),
                        w: c.om[1] + rng.gauss(noise.steer_rate_radps),
                    })
                    .collect();
                let heard = sent
                    .clone()
                    .unwrap_or_else(|| vec![Broadcast::default(); n + 1]);
                let fresh = sent.is_some();
                let mut now = vec![leader_broadcast(&s.leader.path, t)];
                for (a, f) in s.followers.iter().enumerate() {
                    let leader = Neighbour {
                        id: LEADER,
                        weight: s.pinning(f.id),
                        state: heard[0],
                        delta_mean: 1.0,
                        fresh,
                        offset: [0.0; 2],
                    };
                    let neighbours: Vec<Neighbour> = s
                        .followers
                        .iter()
                        .filter(|g| s.adjacency(f.id, g.id) != 0.0)
                        .map(|g| Neighbour {
                            id: g.id,
                            weight: s.adjacency(f.id, g.id),
                            state: heard[g.id as usize],
                            delta_mean: 1.0,
                            fresh,
                            offset: g.offset,
                        })
                        .collect();
                    let input = Input {
                        t,
                        dt: tc,
                        me: f.id,
                        offset: f.offset,
                        meas: meas[a],
                        leader: (s.pinning(f.id) != 0.0).then_some(&leader),
                        neighbours: &neighbours,
                    };
                    let out = laws[a].step(&input);
                    assert!(
                        out.tau.iter().all(|x| x.is_finite()),
                        "non-finite torque at t = {t}"
                    );
                    tau[a] = out.tau;
                    ticks += 1;
                    sat += usize::from(out.diag[18] != 0.0);
                    events += out.events.len();
                    now.push(follower_broadcast(&meas[a], &out, s.vehicle.l, n as u32));
                }
                sent = Some(now);
            }
            for (c, tq) in cars.iter_mut().zip(&tau) {
                *c = rk4(&truth, c, *tq, h);
            }
        }
        Outcome {
            rms: sq.iter().map(|x| (x / cnt.max(1) as f64).sqrt()).collect(),
            max,
            min_distance,
            saturated: sat as f64 / ticks.max(1) as f64,
            events,
            profile,
        }
    }

    #[test]
    fn energy_is_conserved_by_the_test_integrator() {
        // Guard on the private RK4: τ = 0 and no rolling resistance keep ½ ω̄ᵀM̄ω̄ constant.
        let p = VehicleParams {
            rolling: 0.0,
            ..VehicleParams::default()
        };
        let mut c = Car {
            q: Vector4::new(0.0, 0.0, 0.0, 0.3),
            om: Vector2::new(1.0, 0.5),
        };
        let e0 = p.energy(c.q[3], c.om);
        for _ in 0..300 {
            c = rk4(&p, &c, [0.0; 2], 0.001);
        }
        assert_relative_eq!(p.energy(c.q[3], c.om), e0, max_relative = 1e-9);
    }

    impl Outcome {
        /// First whole second from which every follower stays within `mm` of its slot.
        fn settled_within(&self, mm: u32) -> Option<usize> {
            (0..self.profile.len())
                .find(|&k| self.profile[k..].iter().all(|e| e.iter().all(|x| *x <= mm)))
        }
    }

    fn assert_tracks(o: &Outcome, rms_max: f64, min_distance: f64) {
        for (i, rms) in o.rms.iter().enumerate() {
            assert!(
                *rms < rms_max,
                "follower {}: RMS {:.1} mm ≥ {:.1} mm: {o:?}",
                i + 1,
                rms * 1e3,
                rms_max * 1e3
            );
        }
        assert!(
            o.min_distance > min_distance,
            "cars {:.3} m apart: {o:?}",
            o.min_distance
        );
    }

    /// The brief's case: side by side ±0.5 m on chapter 3's circle, QCar, noise, 10 % mass
    /// mismatch, 1 ms control period; RMS from 10 s to 40 s.
    #[test]
    fn side_by_side_on_the_circle_at_1ms() {
        let s = scenario(SIDE_BY_SIDE, "");
        assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
        for seed in [7, 8, 9] {
            let o = simulate(&s, 40.0, 10.0, seed);
            println!(
                "T_c = 1 ms, seed {seed}: {o:?}, within 1 cm from {:?} s",
                o.settled_within(10)
            );
            assert_tracks(&o, 0.05, 0.3);
            // What the design reaches (about 0.4 mm); the 5 cm bound is the brief's. The
            // transient is the drive's: both cars start 0.25 m/s off their slots' speeds and
            // tau_max / m is only 0.078 m/s².
            assert_tracks(&o, 0.005, 0.3);
            assert!(o.max.iter().all(|m| *m < 0.01), "{o:?}");
            assert!(o.settled_within(10).is_some_and(|k| k <= 11), "{o:?}");
            assert!(o.saturated < 0.3, "{o:?}");
            assert_eq!(o.events, 0);
        }
    }

    /// Same at a 10 ms control period, torque held over 10 plant steps.
    #[test]
    fn side_by_side_on_the_circle_at_10ms() {
        let s = scenario(
            SIDE_BY_SIDE,
            "[timing]\ncontrol_period_s = 0.01\nplant_step_s = 0.001\n",
        );
        assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
        for seed in [7, 8, 9] {
            let o = simulate(&s, 40.0, 10.0, seed);
            println!(
                "T_c = 10 ms, seed {seed}: {o:?}, within 1 cm from {:?} s",
                o.settled_within(10)
            );
            assert_tracks(&o, 0.05, 0.3);
            assert_tracks(&o, 0.005, 0.3);
            assert!(o.settled_within(10).is_some_and(|k| k <= 11), "{o:?}");
        }
    }

    /// The broadcasts are one control period old. Extrapolated over that age (`predict`, the
    /// default) they cost nothing; used as received, each delayed quantity — a neighbour's pose,
    /// a car leader's pose — drags the formation back by about v·T_c. Here the leader is a
    /// `car` (its broadcast, a perfect car on the path, is used instead of the path itself).
    #[test]
    fn one_period_delay_is_compensated_by_prediction() {
        let at = |tc: f64, predict: bool| {
            let extra = format!(
                "[timing]\ncontrol_period_s = {tc}\n[control.gains]\npredict = {predict}\n"
            );
            let mut s = scenario(SIDE_BY_SIDE, &extra);
            s.leader.kind = LeaderKind::Car;
            let o = simulate(&s, 40.0, 15.0, 7);
            println!("car leader, T_c = {tc} s, predict {predict}: {o:?}");
            o
        };
        let worst = |o: &Outcome| o.rms.iter().copied().fold(0.0, f64::max);
        let (on_1, off_1, on_10, off_10) = (
            at(0.001, true),
            at(0.001, false),
            at(0.01, true),
            at(0.01, false),
        );
        assert!(
            worst(&on_1) < 0.002 && worst(&on_10) < 0.002,
            "{on_1:?} {on_10:?}"
        );
        assert!(worst(&off_1) > 0.001 && worst(&off_1) < 0.005, "{off_1:?}");
        assert!(worst(&off_10) > 0.01 && worst(&off_10) < 0.05, "{off_10:?}");
        // With the virtual leader evaluated locally only the neighbour's delay is left.
        let extra = "[timing]\ncontrol_period_s = 0.01\n[control.gains]\npredict = false\n";
        let o = simulate(&scenario(SIDE_BY_SIDE, extra), 40.0, 15.0, 7);
        println!("virtual leader, T_c = 0.01 s, predict false: {o:?}");
        assert!(worst(&o) < worst(&off_10), "{o:?}");
    }

    /// The bundled chapter 3 scenario meets its own `[expect]` with this law, in this file's
    /// harness (its own noise draws, not the plant's).
    #[test]
    fn bundled_ch3_formation_meets_its_expectations() {
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/ch3-formation.toml"
        );
        let s = Scenario::load(Path::new(file)).expect("the bundled scenario loads");
        assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
        let o = simulate(&s, s.duration_s, s.expect.settle_s, s.seed);
        println!("scenarios/ch3-formation.toml: {o:?}");
        assert_tracks(
            &o,
            s.expect.max_rms_error_m.unwrap_or(0.05),
            s.expect.min_separation_m.unwrap_or(0.3),
        );
    }

    /// A non-circular path (an ellipse, Lissajous with equal frequencies): heading rate and slot
    /// speeds vary, the φ̈_L term the broadcast cannot carry is dropped.
    #[test]
    fn side_by_side_on_an_ellipse() {
        let text = r#"
            name = "ellipse"
            duration_s = 60.0
            [mismatch]
            mass = 1.1
            [noise]
            position_m = 0.002
            angle_rad = 0.002
            speed_mps = 0.005
            steer_rate_radps = 0.02
            [leader.path]
            kind = "lissajous"
            amplitude = [3.0, 2.5]
            omega = [-0.2, -0.2]
            [[followers]]
            id = 1
            offset = [0.0, 0.4]
            initial = { x = 0.02, y = 2.12, phi_deg = 180.0, v = 0.55 }
            [[followers]]
            id = 2
            offset = [0.0, -0.4]
            initial = { x = -0.02, y = 2.88, phi_deg = 180.0, v = 0.55 }
        "#;
        let s = Scenario::parse(text, Path::new("ellipse.toml")).unwrap();
        assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
        let o = simulate(&s, 60.0, 10.0, 5);
        println!("ellipse: {o:?}");
        assert_tracks(&o, 0.01, 0.3);
    }

    /// A figure eight too tight for the steering limit is flagged before the run.
    #[test]
    fn infeasible_slots_are_flagged() {
        let text = r#"
            name = "fig8"
            duration_s = 60.0
            [leader.path]
            kind = "lissajous"
            amplitude = [2.5, 1.2]
            omega = [0.15, 0.3]
            phase = [0.0, -1.5707963267948966]
            [[followers]]
            id = 1
            offset = [0.0, 0.4]
            [[followers]]
            id = 2
            offset = [0.0, -0.4]
        "#;
        let s = Scenario::parse(text, Path::new("fig8.toml")).unwrap();
        let w = crate::control::validate(&s).unwrap();
        assert!(
            w.iter()
                .any(|w| w.contains("followers[1].offset") && w.contains("psi_max")),
            "{w:?}"
        );
        assert!(
            w.iter()
                .any(|w| w.contains("followers[2].offset") && w.contains("psi_max")),
            "{w:?}"
        );
    }

    /// The cars start on each other's side (0.3 m staggered) and must cross: the repulsion keeps
    /// them apart (a QCar is 0.21 m wide), then both settle in their slots.
    #[test]
    fn crossing_cars_do_not_collide() {
        let swap = r#"
            [[followers]]
            id = 1
            offset = [0.0, 0.5]
            initial = { x = 0.15, y = -3.2, v = 1.35 }
            [[followers]]
            id = 2
            offset = [0.0, -0.5]
            initial = { x = -0.15, y = -2.2, v = 1.35 }
        "#;
        let o = simulate(&scenario(swap, ""), 30.0, 15.0, 3);
        println!("crossing: {o:?}");
        assert_tracks(&o, 0.005, 0.3);
        assert!(
            o.events >= 2,
            "entering and leaving the safety radius are events: {o:?}"
        );
    }

    /// Slots 0.2 m apart, inside the safety radius: the repulsion wins and the cars settle
    /// staggered, never closer than 0.3 m.
    #[test]
    fn overlapping_slots_are_kept_apart() {
        let tight = r#"
            [[followers]]
            id = 1
            offset = [0.0, 0.1]
            initial = { x = 0.0, y = -2.2, v = 1.35 }
            [[followers]]
            id = 2
            offset = [0.0, -0.1]
            initial = { x = 0.0, y = -3.2, v = 1.35 }
        "#;
        let s = scenario(tight, "");
        assert!(
            crate::control::validate(&s)
                .unwrap()
                .iter()
                .any(|w| w.contains("safety_radius"))
        );
        let o = simulate(&s, 40.0, 20.0, 3);
        println!("overlapping slots: {o:?}");
        assert!(o.min_distance > 0.3, "{o:?}");
    }

    // ---- One step of the law against its equations. ----

    fn one_follower() -> (Scenario, Formation) {
        let s = scenario(SIDE_BY_SIDE, "");
        let law = Formation::new(&s, 1).unwrap();
        (s, law)
    }

    fn input<'a>(
        t: f64,
        offset: [f64; 2],
        meas: Measured,
        leader: Option<&'a Neighbour>,
        nb: &'a [Neighbour],
    ) -> Input<'a> {
        Input {
            t,
            dt: 0.001,
            me: 1,
            offset,
            meas,
            leader,
            neighbours: nb,
        }
    }

    /// A car exactly on its slot of the circle, at the slot's speed and steering angle: eq. 3.7
    /// gives u = ḣ_s, eq. 3.12 the slot's (v, φ̇), the steering law the slot's ψ, and the velocity
    /// loop only the rolling resistance.
    #[test]
    fn on_its_slot_the_law_holds_the_slot() {
        let (s, mut law) = one_follower();
        let t = 4.0;
        let (omega, r): (f64, f64) = (0.5, 2.2); // slot 0.5 m inside the 2.7 m circle
        let phi = omega * t;
        let (x, y) = (r * phi.sin(), -r * phi.cos());
        let v = omega * r;
        let psi = (s.vehicle.l * omega / v).atan();
        let meas = Measured {
            x,
            y,
            phi,
            psi,
            v,
            w: 0.0,
            ..Default::default()
        };
        // Heard one period late and extrapolated to t: exact to ½ jerk T_c² ≈ 2e-7.
        let lead = Neighbour {
            id: LEADER,
            weight: 1.0,
            state: leader_broadcast(&s.leader.path, t - 0.001),
            delta_mean: 1.0,
            fresh: true,
            offset: [0.0; 2],
        };
        let out = law.step(&input(t, [0.0, 0.5], meas, Some(&lead), &[]));
        let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
        assert_relative_eq!(out.reference[0], x, epsilon = 1e-6);
        assert_relative_eq!(out.reference[1], y, epsilon = 1e-6);
        assert_relative_eq!(out.reference[2], phi, epsilon = 1e-6);
        assert_relative_eq!(dg("err_along"), 0.0, epsilon = 1e-6);
        assert_relative_eq!(dg("cons_cross"), 0.0, epsilon = 1e-6);
        assert_relative_eq!(dg("v_d"), v, epsilon = 1e-6);
        assert_relative_eq!(dg("phidot_d"), omega, epsilon = 1e-6);
        // ψ_d = atan(L φ̇ v / (v² + ε²)): atan(L φ̇ / v) up to the regularisation.
        let eps = law.gains().speed_eps;
        assert_relative_eq!(
            dg("psi_d"),
            (s.vehicle.l * omega * v / (v * v + eps * eps)).atan(),
            epsilon = 1e-6
        );
        assert_relative_eq!(dg("psi_d"), psi, epsilon = 1e-3);
        // The velocity loop (eq. 3.29 with K_v e): with w = 0, V̄ω̄ = 0, so
        // τ = B̄⁻¹(M̄ (ω̄̇_d − K_v e) + (rolling v, 0)); e is only the regularisation's ψ_d − ψ.
        let k = law.gains().k_v;
        assert!(
            dg("e_v").abs() < 1e-6 && dg("vdot_d").abs() < 1e-9,
            "{} {}",
            dg("e_v"),
            dg("vdot_d")
        );
        let a = Vector2::new(dg("vdot_d") - k[0] * dg("e_v"), -k[1] * dg("e_w"));
        let force = s.vehicle.m_bar(psi) * a + Vector2::new(s.vehicle.rolling * v, 0.0);
        assert_relative_eq!(
            out.tau[0],
            force.x / (1.0 + psi.sin().powi(2)),
            epsilon = 1e-12
        );
        assert_relative_eq!(out.tau[1], force.y, epsilon = 1e-12);
        assert_relative_eq!(
            out.tau[0],
            s.vehicle.rolling * v / (1.0 + psi.sin().powi(2)),
            epsilon = 2e-3
        );
    }

    /// Eq. 3.6 with (l_x, l_y) = (d, 0): B̄_v (v_d, φ̇_d) reproduces u.
    #[test]
    fn look_ahead_map_inverts_b_v() {
        let (_, mut law) = one_follower();
        let d = law.gains().look_ahead;
        for (k, phi) in [0.3, -2.0, 1.4, 3.0].into_iter().enumerate() {
            let meas = Measured {
                x: 0.1 * k as f64,
                y: -2.0,
                phi,
                psi: 0.05,
                v: 1.0,
                ..Default::default()
            };
            let out = law.step(&input(1.0, [0.0, 0.5], meas, None, &[]));
            let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
            let (v, phidot) = (dg("v_d"), dg("phidot_d"));
            if v <= law.gains().v_min || v >= law.gains().v_max {
                continue; // clamped: the map is not inverted exactly
            }
            let (sn, cs) = phi.sin_cos();
            assert_relative_eq!(cs * v - d * sn * phidot, dg("u_x"), epsilon = 1e-12);
            assert_relative_eq!(sn * v + d * cs * phidot, dg("u_y"), epsilon = 1e-12);
        }
    }

    /// Eq. 3.7 with the leader as a neighbour: c = b_i p̃_i + a_ij (p̃_i − p̃_j).
    #[test]
    fn consensus_term_includes_the_leader() {
        let (s, mut law) = one_follower();
        let t = 0.0;
        // The virtual vehicle at (0, −2.7) heading 0, at rest for this test's purpose of geometry.
        let lead_state = Broadcast {
            x: 0.0,
            y: -2.7,
            phi: 0.0,
            v: 1.35,
            vel: [1.35, 0.0],
            ..Default::default()
        };
        let lead = Neighbour {
            id: LEADER,
            weight: 1.0,
            state: lead_state,
            delta_mean: 1.0,
            fresh: true,
            offset: [0.0; 2],
        };
        let gains = Gains {
            predict: false,
            ..law.gains().clone()
        };
        law = Formation::with_gains(
            1,
            gains,
            s.vehicle.clone(),
            s.leader.path.clone(),
            LeaderKind::Car,
        );
        // Me 3 cm ahead of my slot (0, −2.2); my neighbour 5 cm behind its slot (0, −3.2).
        let me = Measured {
            x: 0.03,
            y: -2.2,
            phi: 0.0,
            v: 1.1,
            ..Default::default()
        };
        let nb_state = Broadcast {
            x: -0.05,
            y: -3.2,
            phi: 0.0,
            v: 1.6,
            health: 1.0,
            ..Default::default()
        };
        let nb = [Neighbour {
            id: 2,
            weight: 1.0,
            state: nb_state,
            delta_mean: 1.0,
            fresh: true,
            offset: [0.0, -0.5],
        }];
        let out = law.step(&input(t, [0.0, 0.5], me, Some(&lead), &nb));
        let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
        // p̃_me = 0.03, p̃_nb = −0.05 (along x, the slot heading); c = 0.03 + (0.03 + 0.05).
        assert_relative_eq!(dg("cons_along"), 0.03 + 0.08, epsilon = 1e-12);
        assert_relative_eq!(dg("cons_cross"), 0.0, epsilon = 1e-12);
        assert_eq!(dg("n_consensus"), 2.0);
        // The same neighbour heard over a faded link (δ = δ* = 0.45, so δ/δ* = 1) is the same.
        let mut faded = nb;
        let st = &mut faded[0].state;
        (st.x, st.y, st.phi, st.v) = (0.45 * st.x, 0.45 * st.y, 0.45 * st.phi, 0.45 * st.v);
        faded[0].delta_mean = 0.45;
        let out = law.step(&input(t, [0.0, 0.5], me, Some(&lead), &faded));
        assert_relative_eq!(out.diag[3], 0.03 + 0.08, epsilon = 1e-12);
        // An excluded neighbour (health 0) leaves the sum.
        let mut gone = nb;
        gone[0].state.health = 0.0;
        let out = law.step(&input(t, [0.0, 0.5], me, Some(&lead), &gone));
        assert_relative_eq!(out.diag[3], 0.03, epsilon = 1e-12);
        assert_eq!(out.diag[20], 1.0);
    }

    /// Eq. 3.8–3.11 replaced by FIRAS: K_o ρ (ρ/d − 1)(ρ/d)² away from the other car inside ρ,
    /// nothing outside.
    #[test]
    fn repulsion_is_firas_inside_the_safety_radius() {
        let (_, mut law) = one_follower();
        let g = law.gains().clone();
        let me = Measured {
            x: 0.0,
            y: -2.2,
            phi: 0.0,
            v: 1.1,
            ..Default::default()
        };
        for dist in [0.4, 0.55, 0.7] {
            let other = Broadcast {
                x: 0.0,
                y: -2.2 - dist,
                phi: 0.0,
                v: 0.0,
                health: 1.0,
                ..Default::default()
            };
            let nb = [Neighbour {
                id: 2,
                weight: 0.0,
                state: other,
                delta_mean: 1.0,
                fresh: true,
                offset: [0.0, -0.5],
            }];
            let out = law.step(&input(0.0, [0.0, 0.5], me, None, &nb));
            let q = g.safety_radius / dist;
            let want = if dist < g.safety_radius {
                (g.k_o[1] * g.safety_radius * (q - 1.0) * q * q).min(g.avoid_max)
            } else {
                0.0
            };
            assert_relative_eq!(out.diag[7], 0.0, epsilon = 1e-12);
            assert_relative_eq!(out.diag[8], want, epsilon = 1e-12);
            assert_relative_eq!(out.diag[19], dist, epsilon = 1e-12);
        }
    }

    /// A car leader runs this law with offset 0, pinned to the path it evaluates itself.
    #[test]
    fn a_car_leader_tracks_its_path() {
        let mut s = scenario(SIDE_BY_SIDE, "");
        s.leader.kind = LeaderKind::Car;
        let mut law = build(&s, LEADER).unwrap();
        assert_eq!(law.name(), NAME);
        let meas = Measured {
            x: 0.0,
            y: -2.7,
            phi: 0.0,
            v: 1.35,
            ..Default::default()
        };
        let out = law.step(&Input {
            t: 0.0,
            dt: 0.001,
            me: LEADER,
            offset: [0.0; 2],
            meas,
            leader: None,
            neighbours: &[],
        });
        assert_eq!(out.reference, [0.0, -2.7, 0.0]);
        assert_eq!(out.diag[20], 1.0); // pinned to the path
        assert_eq!(out.slot, -1);
    }
}
