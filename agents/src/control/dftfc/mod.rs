//! `dftfc`: chapter 3's distributed fault-tolerant formation control (thesis §3.3–3.4).
//!
//! Stage 1 is the `formation` law ([`super::formation::Formation`], eq. 3.6–3.12), unchanged:
//! this law owns one and hands it the virtual vehicle, its slot offsets and its neighbours'.
//! Stage 2 replaces Stage 1's computed-torque velocity loop. One step, in order (every
//! interpretation is argued in `docs/thesis-map.md`, "Chapter 3 — Stage 2"):
//!
//! 1. **What the team says** (Algorithm 3.1 lines 15–19). From the broadcasts of the previous
//!    tick: who is excluded (health 0) and who accommodates a partial fault (0 < health < 1).
//! 2. **Re-assignment** (eq. 3.49–3.50), when a car was newly excluded: the pattern for the new
//!    team size, placed at the virtual vehicle, solved by [`crate::assignment::solve`] on the
//!    broadcasts of one tick (this car's own included as it broadcast it), so that every healthy
//!    car reaches the same answer. Each car then holds its assigned slot and knows everyone's.
//! 3. **Slowing down for a partial fault** (Fig. 3.5). The formation's virtual vehicle runs on a
//!    time scale θ(t), θ̇ = κ: κ = 1 − `slowdown` (1 − h_min), h_min the smallest partial health
//!    broadcast, rate limited to `slow_rate`. Every car integrates the same κ from the same
//!    broadcasts, so they all slow together; the faulty car keeps torque headroom.
//! 4. **Stage 1**: the formation law on that virtual vehicle, giving ω̄_d = (v_d, w_d) and
//!    ω̄̇_d = (v̇_d, 0).
//! 5. **HOSM observer** (eq. 3.17–3.22, [`crate::observer::hosm`]): ω̂ and Δϑ̂.
//! 6. **Residual and severity** (eq. 3.23, Algorithm 3.1 lines 2–11): r = 1 once |Δϑ̂ⱼ| exceeds
//!    the threshold Tⱼ on a channel (event `detected`). Above `severe_fraction` (65 %) of that
//!    channel's capacity for `confirm_s`: severe (`classified`, `excluded`): motors off, health 0,
//!    slot −1, for good. Otherwise, after `classify_s`: partial (`classified`): accommodate, stay,
//!    broadcast health 1 − |Δϑ̂|/τ_max; `accommodated` once the car has held its slot within
//!    `hold_band_m` for `hold_s`. Below half the threshold for `clear_s`: `recovered`.
//! 7. **Super-twisting torque** (eq. 3.26–3.31, [`SuperTwisting`]): e = ω̂ − ω̄_d,
//!    ū = ω̄̇_d − α sig(e)^½ − k₃ e − β ∫ sign e, τ = B̄⁻¹(M̄ ū + V̄ ω̂ − f) − Γ, Γ = r Δϑ̂: what
//!    the motor should deliver is saturated to ±tau_max, then the command that delivers it with
//!    the estimated fault, τ_N = sat(sat(…) − Γ), so that the plant never clips τ_N + Δϑ.
//!
//! With `control.baseline` the law is its Stage 1 alone — the `formation` law over its nominal
//! computed-torque loop, no observer, no super-twisting, no exclusion — with its diagnostics
//! mapped onto this law's names.
//!
//! The files: `gains.rs`, the gains and Theorem 1's conditions; `super_twisting.rs`, the
//! controller of step 7; `diagnosis.rs`, Algorithm 3.1 (steps 6, and the health of step 1); this
//! file, the law, its [`Law::step`] one named step each.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Point2, Vector2};

use super::channels::Channels;
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::{Broadcast, EventKind, LEADER, Level, Measured, VehicleId};
use plant::scenario::{LeaderKind, Path2};

use super::formation::{self, Formation};
use super::{Input, InternalsPlot, Law, LawEvent, LawSpec, Neighbour, Output};
use crate::assignment::{self, Assignment};
use crate::error::GainsError;
use crate::error::LawError;
use crate::observer::hosm::{self, Estimate, Hosm};
use diagnosis::{Algorithm31, Diagnosis};
use plant::scenario::path::evaluate;

mod diagnosis;
mod gains;
mod super_twisting;
#[cfg(test)]
pub(crate) mod tests;

pub use gains::{Conditions, Gains, default_cutoff_hz, default_threshold, fault_rate_bounds};
pub use super_twisting::SuperTwisting;

/// `control.law` name of this law.
pub const NAME: &str = "dftfc";

/// `dftfc` in the registry.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "ch. 3 Stages 1 + 2: HOSM observer, super-twisting accommodation, severity, exclusion and re-assignment",
    build: |s, me| Ok(Box::new(Dftfc::new(s, me)?)),
    validate: |s| {
        let (gains, stage1) = Gains::from_control(&s.control)?;
        Ok(gains.warnings(&stage1, s))
    },
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[
        InternalsPlot::new(
            "DFTFC health (1 healthy, 0 excluded)",
            &[("health", "health")],
        ),
        InternalsPlot::new("DFTFC residual r (eq. 3.23)", &[("diag.residual", "r")]),
    ],
};

diagnostics! {
    /// What [`Dftfc`] logs each tick ([`Output::diag`], in this order).
    pub struct Diagnostics {
        /// measured rear axle − slot, along the slot heading, m.
        err_along,
        /// … across (left positive), m.
        err_cross,
        /// desired speed (Stage 1), m/s.
        v_d,
        /// desired steering rate (Stage 1), rad/s.
        w_d,
        /// feed-forward v̇_d, m/s².
        vdot_d,
        /// v̂, HOSM estimate, m/s.
        v_hat,
        /// ŵ, rad/s.
        w_hat,
        /// e = v̂ − v_d (eq. 3.26), m/s.
        e_v,
        /// ŵ − w_d, rad/s.
        e_w,
        /// β ∫ sign e_v (eq. 3.30), m/s².
        sta_int_v,
        /// β ∫ sign e_w, rad/s².
        sta_int_w,
        /// τ₁ before saturation, N·m.
        tau_drive,
        /// τ₂ before saturation, N·m.
        tau_steer,
        /// 1 drive saturated + 2 steering saturated.
        saturated,
        /// χ̃ = v − v̂ (eq. 3.18), m/s.
        innov_v,
        /// w − ŵ, rad/s.
        innov_w,
        /// ξ, equivalent injection, unfiltered (eq. 3.20), m/s².
        inj_v,
        /// … rad/s².
        inj_w,
        /// r (eq. 3.23).
        residual,
        /// 0 healthy, 1 detected, 2 partial, 3 excluded (Algorithm 3.1).
        severity,
        /// Γ₁ = r Δϑ̂₁ (eq. 3.31), N·m.
        gamma_drive,
        /// Γ₂, N·m.
        gamma_steer,
        /// κ = θ̇, the formation's time scale.
        speed_factor,
        /// distance to the nearest car heard, m (−1: none).
        min_distance,
    }
}

/// Names of [`Output::diag`] written by [`Dftfc`], in order.
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// The DFTFC law of one follower; see the module documentation.
#[derive(Debug, Clone)]
pub struct Dftfc {
    me: VehicleId,
    gains: Gains,
    model: VehicleParams,
    path: Path2,
    patterns: plant::scenario::Formation,
    baseline: bool,
    stage1: Formation,
    observer: Hosm,
    /// T_c, s.
    period: f64,
    /// The super-twisting loop (eq. 3.30) with its integral.
    sta: SuperTwisting,
    /// Algorithm 3.1: residual, severity, accommodation, health.
    diagnosis: Algorithm31,
    /// Δϑ̂ as last estimated (held while the observer holds), N·m.
    fault: Channels,
    /// θ, κ = θ̇ and κ̇ of the previous tick: the virtual vehicle's time scale.
    theta: f64,
    kappa: f64,
    kappa_rate: f64,
    /// Every follower's slot offset (leader frame), as last assigned, and at t = 0.
    offsets: BTreeMap<VehicleId, [f64; 2]>,
    initial_offsets: BTreeMap<VehicleId, [f64; 2]>,
    slot: i32,
    /// The last broadcast heard from each neighbour (faded fields divided by δ*).
    heard: BTreeMap<VehicleId, Broadcast>,
    /// Cars known to be excluded.
    excluded: BTreeSet<VehicleId>,
    /// This car's position and health as it broadcast them at the previous tick.
    own_prev: Option<([f64; 2], f64)>,
}

/// Step 7's torque and what the log shows of it.
#[derive(Debug, Clone, Copy)]
struct Torque {
    /// τ_N, the command, N·m.
    tau: [f64; 2],
    /// τ before saturation (the motor's wanted output), N·m.
    raw: [f64; 2],
    /// 1 drive + 2 steering beyond tau_max.
    saturated: f64,
    /// e = ω̂ − ω̄_d.
    e: Channels,
    /// ν = β ∫ sign e.
    nu: Channels,
}

impl Dftfc {
    /// The law of follower `me` in `scenario`.
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let (gains, stage1_gains) = Gains::from_control(&scenario.control)?;
        if scenario.follower(me).is_none() {
            return Err(GainsError::NoSuchVehicle {
                law: NAME.into(),
                vehicle: me,
            });
        }
        let tc = scenario.timing.control_period_s;
        let baseline = scenario.control.baseline;
        // Stage 1 takes the (time-scaled) virtual vehicle as a leader broadcast; the baseline is
        // the plain formation law on the path itself.
        let kind = if baseline {
            LeaderKind::Virtual
        } else {
            LeaderKind::Car
        };
        let stage1 = Formation::with_gains(
            me,
            stage1_gains,
            scenario.vehicle.clone(),
            scenario.leader.path.clone(),
            kind,
        );
        let observer = Hosm::new(
            scenario.vehicle.clone(),
            hosm::Gains {
                k1: gains.obs_k1,
                k2: gains.obs_k2,
                k3: gains.obs_k3,
                k4: gains.obs_k4,
                cutoff_hz: gains.cutoff_hz(tc),
                stop_margin: gains.stop_margin,
                coupling_hold: gains.coupling_hold,
                warmup_s: 0.5,
            },
            tc,
        );
        let sta = SuperTwisting::new(
            gains.alpha,
            gains.beta,
            gains.k_lin,
            [
                gains.integral_limit * scenario.vehicle.tau_max[0] / scenario.vehicle.m(),
                gains.integral_limit * scenario.vehicle.tau_max[1] / scenario.vehicle.i_w,
            ],
        );
        let offsets: BTreeMap<VehicleId, [f64; 2]> = scenario
            .followers
            .iter()
            .map(|f| (f.id, f.offset))
            .collect();
        let mut law = Self {
            me,
            diagnosis: Algorithm31::new(&gains, gains.threshold_at(tc), scenario.vehicle.tau_max),
            gains,
            model: scenario.vehicle.clone(),
            path: scenario.leader.path.clone(),
            patterns: scenario.formation.clone(),
            baseline,
            stage1,
            observer,
            period: tc,
            sta,
            fault: Channels::zeros(),
            theta: 0.0,
            kappa: 1.0,
            kappa_rate: 0.0,
            initial_offsets: offsets.clone(),
            offsets,
            slot: me as i32 - 1,
            heard: BTreeMap::new(),
            excluded: BTreeSet::new(),
            own_prev: None,
        };
        law.reset_with(tc);
        Ok(law)
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The residual threshold in use, fraction of tau_max.
    pub fn threshold(&self) -> f64 {
        self.diagnosis.threshold()
    }

    /// The observer.
    pub fn observer(&self) -> &Hosm {
        &self.observer
    }

    fn reset_with(&mut self, tc: f64) {
        self.stage1.reset();
        self.observer.reset();
        self.sta.reset();
        self.diagnosis.reset();
        self.fault = Channels::zeros();
        // θ of "tick −1": the first tick's virtual vehicle is the path at t = 0.
        self.theta = -tc;
        self.kappa = 1.0;
        self.kappa_rate = 0.0;
        self.offsets = self.initial_offsets.clone();
        self.slot = self.me as i32 - 1;
        self.heard.clear();
        self.excluded.clear();
        self.own_prev = None;
    }

    /// The virtual vehicle at θ of the previous tick, moving at κ of the previous tick, as a
    /// leader broadcast (Stage 1 extrapolates it over its one-period age to now).
    fn virtual_vehicle(&self) -> Broadcast {
        let s = evaluate(&self.path, self.theta);
        let (k, kd) = (self.kappa, self.kappa_rate);
        let vel = s.vel * k;
        let acc = s.acc * (k * k) + s.vel * kd;
        Broadcast {
            x: s.pos.x,
            y: s.pos.y,
            phi: s.heading,
            v: s.speed() * k,
            vel: [vel.x, vel.y],
            acc: [acc.x, acc.y],
            health: 1.0,
            slot: -1,
            ..Default::default()
        }
    }

    /// Eq. 3.49–3.50 on the broadcasts of the previous tick, the virtual vehicle `lead` at that
    /// tick. None when a healthy car's position is not known (never heard).
    fn reassign(&mut self, t: f64, lead: &Broadcast) -> Option<Assignment> {
        let team: Vec<VehicleId> = self
            .offsets
            .keys()
            .filter(|id| !self.excluded.contains(id))
            .copied()
            .collect();
        let mut positions = Vec::with_capacity(team.len());
        for id in &team {
            if *id == self.me {
                positions.push(self.own_prev?.0);
            } else {
                let b = self.heard.get(id)?;
                positions.push([b.x, b.y]);
            }
        }
        let current: Vec<[f64; 2]> = team.iter().map(|id| self.offsets[id]).collect();
        let pattern = assignment::pattern(&self.patterns, team.len(), &current);
        let slots = assignment::place(Point2::new(lead.x, lead.y), lead.phi, &pattern);
        let (sigma, cost) = assignment::solve(&positions, &slots).ok()?;
        for (i, id) in team.iter().enumerate() {
            self.offsets.insert(*id, pattern[sigma[i]]);
            if *id == self.me {
                self.slot = sigma[i] as i32;
            }
        }
        Some(Assignment {
            t,
            solver: self.me,
            vehicles: team,
            positions,
            offsets: pattern,
            slots,
            assigned_slot: sigma,
            cost,
        })
    }

    /// κ for the next tick from the partial healths broadcast at the previous one.
    fn update_speed_factor(&mut self, dt: f64) {
        let mut h_min: f64 = 1.0;
        let partial = |h: f64| h > 0.0 && h < 1.0;
        for (id, b) in &self.heard {
            if !self.excluded.contains(id) && partial(b.health) {
                h_min = h_min.min(b.health);
            }
        }
        if let Some((_, h)) = self.own_prev
            && partial(h)
        {
            h_min = h_min.min(h);
        }
        let target =
            (1.0 - self.gains.slowdown * (1.0 - h_min)).clamp(self.gains.min_speed_factor, 1.0);
        let step =
            (target - self.kappa).clamp(-self.gains.slow_rate * dt, self.gains.slow_rate * dt);
        self.kappa += step;
        self.kappa_rate = step / dt;
    }

    /// Step 1: what the team broadcast at the previous tick (faded fields divided by δ*), and
    /// who has newly broadcast health 0.
    fn hear(&mut self, input: &Input) -> Vec<VehicleId> {
        for n in input.neighbours {
            if n.fresh {
                self.heard.insert(n.id, n.state.unfaded(n.delta_mean));
            }
        }
        self.heard
            .iter()
            .filter(|(id, b)| b.health <= 0.0 && !self.excluded.contains(id))
            .map(|(id, _)| *id)
            .collect()
    }

    /// Step 2: re-assignment (eq. 3.49–3.50) when cars `newly` left, on the data of the previous
    /// tick with the virtual vehicle `lead`; its event either way.
    fn reassign_without(
        &mut self,
        t: f64,
        lead: &Broadcast,
        newly: &[VehicleId],
        events: &mut Vec<LawEvent>,
    ) -> Option<Assignment> {
        if newly.is_empty() {
            return None;
        }
        self.excluded.extend(newly.iter().copied());
        let Some(a) = self.reassign(t, lead) else {
            events.push(LawEvent {
                kind: EventKind::Warning,
                level: Level::Warning,
                channel: None,
                value: 0.0,
                message: format!(
                    "vehicle(s) {newly:?} excluded, but not every healthy car's position is known: slots kept"
                ),
            });
            return None;
        };
        let slot = a.assigned_slot[a.vehicles.iter().position(|v| *v == self.me).unwrap_or(0)];
        events.push(LawEvent {
            kind: EventKind::Reassigned,
            level: Level::Info,
            channel: None,
            value: a.cost,
            message: format!(
                "vehicle(s) {newly:?} excluded: {} cars re-form, vehicles {:?} → slots {:?} (cost {:.4} m²); \
                 mine is slot {slot}",
                a.vehicles.len(),
                a.vehicles,
                a.assigned_slot,
                a.cost
            ),
        });
        Some(a)
    }

    /// Step 3: θ advances by κ T_c; κ for the next tick. Returns the κ this tick used.
    fn advance_time_scale(&mut self, dt: f64) -> f64 {
        self.theta += self.kappa * dt;
        let used = self.kappa;
        self.update_speed_factor(dt);
        used
    }

    /// Step 4: Stage 1 on the time-scaled virtual vehicle `lead` and the assigned slots.
    fn stage1(&mut self, input: &Input, lead: Broadcast) -> (Output, formation::Diagnostics) {
        let leader = Neighbour {
            id: LEADER,
            weight: input.leader.map_or(0.0, |l| l.weight),
            state: lead,
            delta_mean: 1.0,
            fresh: true,
            offset: [0.0; 2],
        };
        let neighbours: Vec<Neighbour> = input
            .neighbours
            .iter()
            .map(|n| Neighbour {
                offset: self.offsets.get(&n.id).copied().unwrap_or(n.offset),
                ..*n
            })
            .collect();
        let offset = self.offsets.get(&self.me).copied().unwrap_or(input.offset);
        self.stage1.step_with_diagnostics(&Input {
            offset,
            leader: Some(&leader),
            neighbours: &neighbours,
            ..*input
        })
    }

    /// Step 5: the HOSM observer; Δϑ̂ is kept while it holds.
    fn observe(&mut self, m: &Measured) -> Estimate {
        let est = self.observer.update(Channels::new(m.v, m.w), m.psi);
        if !est.held {
            self.fault = est.fault;
        }
        est
    }

    /// Step 6: residual, severity, accommodation, health. Returns Γ = r Δϑ̂, or None when the
    /// fault has just been classified severe (the car is excluded).
    fn diagnose(
        &mut self,
        t: f64,
        stage1: &formation::Diagnostics,
        est: &Estimate,
        events: &mut Vec<LawEvent>,
    ) -> Option<Channels> {
        let d = &mut self.diagnosis;
        d.track_band(t, stage1.err_along.hypot(stage1.err_cross));
        if !est.held && d.diagnose(t, self.fault, events) {
            return None;
        }
        let residual = d.residual();
        events.extend(d.accommodation(t, self.fault));
        d.update_health(self.fault);
        Some(if residual {
            self.fault
        } else {
            Channels::zeros()
        })
    }

    /// Step 7: the super-twisting torque (eq. 3.29–3.30), B̄⁻¹ included, with Γ (3.31), on the
    /// observer's ω̂ against Stage 1's ω̄_d.
    fn torque(
        &mut self,
        m: &Measured,
        omega: Channels,
        stage1: &formation::Diagnostics,
        gamma: Channels,
        dt: f64,
    ) -> Torque {
        let psi = m.psi;
        let e = omega - Channels::new(stage1.v_d, stage1.w_d);
        let m_bar = self.model.m_bar(psi);
        let b = self.model.b_bar(psi);
        let f = Vector2::new(-self.model.rolling * omega.drive, 0.0);
        let coriolis = self.model.v_bar(psi, omega.drive, omega.steering) * omega.to_vector();
        let u = self.sta.step(e, Channels::new(stage1.vdot_d, 0.0), dt);
        let nu = self.sta.integral();
        let force = m_bar * u.to_vector() + coriolis - f;
        let raw = [force.x / b[(0, 0)], force.y / b[(1, 1)]];
        let tm = self.model.tau_max;
        // What the motor should deliver, within its capacity; then the command that delivers it
        // with the estimated fault, within the capacity too (so that the plant never clips
        // τ_N + Δϑ, which would bias the estimate).
        let tau = [
            (raw[0].clamp(-tm[0], tm[0]) - gamma.drive).clamp(-tm[0], tm[0]),
            (raw[1].clamp(-tm[1], tm[1]) - gamma.steering).clamp(-tm[1], tm[1]),
        ];
        let saturated =
            f64::from(u8::from(raw[0].abs() > tm[0]) + 2 * u8::from(raw[1].abs() > tm[1]));
        Torque {
            tau,
            raw,
            saturated,
            e,
            nu,
        }
    }

    /// What an excluded car sends: motors off, no torque, health 0, no slot; its reference is
    /// where it is.
    fn excluded_output(&self, input: &Input, events: Vec<LawEvent>) -> Output {
        let m = input.meas;
        let diag = Diagnostics {
            severity: Diagnosis::Excluded { at: 0.0 }.code(),
            speed_factor: self.kappa,
            min_distance: -1.0,
            ..Default::default()
        };
        Output {
            tau: [0.0; 2],
            motors_on: false,
            health: 0.0,
            fault_estimate: self.fault.to_array(),
            slot: -1,
            reference: [m.x, m.y, m.phi],
            diag: diag.to_wire(),
            events,
            ..Default::default()
        }
    }

    /// `control.baseline`: Stage 1 alone, its diagnostics renamed.
    fn baseline_step(&mut self, input: &Input) -> Output {
        let (mut out, d) = self.stage1.step_with_diagnostics(input);
        let diag = Diagnostics {
            err_along: d.err_along,
            err_cross: d.err_cross,
            v_d: d.v_d,
            w_d: d.w_d,
            vdot_d: d.vdot_d,
            v_hat: input.meas.v,
            w_hat: input.meas.w,
            e_v: d.e_v,
            e_w: d.e_w,
            tau_drive: d.tau_drive,
            tau_steer: d.tau_steer,
            saturated: d.saturated,
            speed_factor: 1.0,
            min_distance: d.min_distance,
            ..Default::default()
        };
        out.diag = diag.to_wire();
        out
    }
}

impl Dftfc {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        if self.baseline {
            return self.baseline_step(input);
        }
        if self.diagnosis.excluded() {
            return self.excluded_output(input, Vec::new());
        }
        let (m, t) = (input.meas, input.t);
        let mut events = Vec::new();
        // 1–2. What the team said, and a re-assignment if someone left.
        let newly = self.hear(input);
        let lead = self.virtual_vehicle();
        let solved = self.reassign_without(t, &lead, &newly, &mut events);
        // 3–4. The time scale, Stage 1.
        let kappa_used = self.advance_time_scale(input.dt);
        let (out1, stage1) = self.stage1(input, lead);
        events.extend(out1.events.iter().cloned());
        // 5–6. The observer, Algorithm 3.1.
        let est = self.observe(&m);
        let Some(gamma) = self.diagnose(t, &stage1, &est, &mut events) else {
            return self.excluded_output(input, events);
        };
        // 7. The torque.
        let q = self.torque(&m, est.omega, &stage1, gamma, input.dt);
        self.observer.hold(q.tau);
        let health = self.diagnosis.health();
        self.own_prev = Some(([m.x, m.y], health));

        let diag = Diagnostics {
            err_along: stage1.err_along,
            err_cross: stage1.err_cross,
            v_d: stage1.v_d,
            w_d: stage1.w_d,
            vdot_d: stage1.vdot_d,
            v_hat: est.omega.drive,
            w_hat: est.omega.steering,
            e_v: q.e.drive,
            e_w: q.e.steering,
            sta_int_v: q.nu.drive,
            sta_int_w: q.nu.steering,
            tau_drive: q.raw[0],
            tau_steer: q.raw[1],
            saturated: q.saturated,
            innov_v: est.innovation.drive,
            innov_w: est.innovation.steering,
            inj_v: est.injection.drive,
            inj_w: est.injection.steering,
            residual: f64::from(u8::from(self.diagnosis.residual())),
            severity: self.diagnosis.state().code(),
            gamma_drive: gamma.drive,
            gamma_steer: gamma.steering,
            speed_factor: kappa_used,
            min_distance: stage1.min_distance,
        };
        Output {
            tau: q.tau,
            motors_on: true,
            health,
            fault_estimate: self.fault.to_array(),
            slot: self.slot,
            reference: out1.reference,
            diag: diag.to_wire(),
            events,
            assignment: solved,
        }
    }
}

impl Law for Dftfc {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {
        self.reset_with(self.period);
    }

    fn name(&self) -> &str {
        NAME
    }
}
