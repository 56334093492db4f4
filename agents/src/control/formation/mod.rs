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

use super::channels::Channels;
use super::consensus;
use super::gains::{self, GainKey, Range, Reader};
use super::{Input, InternalsPlot, Law, LawEvent, LawSpec, Neighbour, Output};
use crate::error::GainsError;
use crate::error::LawError;
use plant::scenario::path::{evaluate, heading_of, wrap_angle};

/// `control.law` name of this law.
pub const NAME: &str = "formation";

/// `formation` in the registry.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "ch. 3 Stage 1: consensus around the virtual vehicle, collision avoidance, computed-torque velocity loop (no fault tolerance)",
    build: |s, me| Ok(Box::new(Formation::new(s, me)?)),
    validate: |s| Ok(Gains::from_control(&s.control)?.warnings(s)),
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[InternalsPlot::new(
        "Consensus error c [m]",
        &[("diag.cons_along", "along"), ("diag.cons_cross", "across")],
    )],
};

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
        let g = gains::parse(NAME, control, Self::read)?;
        g.check(NAME)?;
        Ok(g)
    }

    /// Every key `formation` reads, with its default.
    pub fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read)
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
        let e = Channels::new(m.v, m.w) - Channels::new(v_d, w_d);
        let accel = Channels::new(
            vdot_d - self.gains.k_v[0] * e.drive,
            -self.gains.k_v[1] * e.steering,
        );
        let raw = consensus::computed_torque(&self.model, &m, &accel);
        let (tau, saturated) = consensus::saturate(&raw, self.model.tau_max);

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
            e_v: e.drive,
            e_w: e.steering,
            tau_drive: raw.drive,
            tau_steer: raw.steering,
            saturated,
            min_distance: nearest.map_or(-1.0, |(x, _)| x),
            n_consensus: f64::from(n_cons),
            leader_age,
        };
        out.diag = diag.to_wire();
        (out, diag)
    }
}

impl Formation {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        self.step_with_diagnostics(input).0
    }
}

impl Law for Formation {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {
        self.heard.clear();
        self.avoiding = false;
    }

    fn name(&self) -> &str {
        NAME
    }
}

#[cfg(test)]
mod tests;
