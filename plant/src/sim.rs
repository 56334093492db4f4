//! Every simulated car of a run, advanced one control tick at a time: the plant's physics as
//! pure library code (no I/O), driven by the plant process.
//!
//! One tick k (t_k = k T_c): the caller reads [`Sim::measurements`] (state at t_k, noise added),
//! gives each car its command with [`Sim::set_command`] (or [`Sim::miss_deadline`]), reads
//! [`Sim::truth`] (state at t_k and the torques of the coming step) and calls [`Sim::step`],
//! which integrates [t_k, t_{k+1}) in `substeps` RK4 steps of h = `plant_step_s`. Within the
//! tick the command is held (zero-order hold) but faults, disturbances and saturation are
//! re-evaluated at every substep; afterwards the command resets to zero, so a command applies
//! to one tick only.
//!
//! The plant simulates the truth: parameters with the scenario's mismatch applied
//! (`vehicle.mismatched(mass, inertia)`, the controllers assume `vehicle`), the actuator phases
//! of [`crate::actuator`] and the steering stop; see `docs/plant.md`.

use nalgebra::Vector2;

use crate::actuator;
use crate::bus::{
    Event, EventKind, LEADER, Level, Measured, Role, TruthState, VehicleId, truth_flags,
};
use crate::integrate::{self, CarState};
use crate::measure;
use crate::model::VehicleParams;
use crate::scenario::path::{PathState, evaluate};
use crate::scenario::{Disturbance, Fault, Initial, LeaderKind, Noise, Path2, Scenario};

/// One simulated car.
#[derive(Debug, Clone)]
struct Car {
    params: VehicleParams,
    state: CarState,
    faults: Vec<Fault>,
    disturbances: Vec<Disturbance>,
    /// τ_N of the coming step, N·m.
    cmd: [f64; 2],
    /// Motors switched off for good (severe-fault exclusion, or a non-finite state).
    latched_off: bool,
    /// No command this tick: motors off for this tick only.
    missed: bool,
    /// State went non-finite: no longer integrated.
    frozen: bool,
}

impl Car {
    fn motors_on(&self) -> bool {
        !(self.latched_off || self.missed || self.frozen)
    }

    /// d(t) of eq. 5.2 (m/s², rad/s²): the sum of the car's disturbances that have begun.
    fn disturbance(&self, t: f64) -> Vector2<f64> {
        self.disturbances
            .iter()
            .filter(|d| t >= d.start_s)
            .map(|d| Vector2::new(d.drive.at(t, d.start_s), d.steering.at(t, d.start_s)))
            .sum()
    }

    fn applied(&self, t: f64, gain: f64) -> [f64; 2] {
        actuator::applied_torque(
            self.cmd,
            &self.faults,
            t,
            gain,
            self.params.tau_max,
            self.motors_on(),
        )
    }
}

/// The simulated fleet: followers 1…N and, for a `car` leader, the leader (id 0).
#[derive(Debug, Clone)]
pub struct Sim {
    /// Slot = vehicle id; `None` for an unsimulated (virtual) leader.
    cars: Vec<Option<Car>>,
    tick: u64,
    /// T_c, s.
    period: f64,
    /// h, s.
    h: f64,
    substeps: u32,
    seed: u64,
    noise: Noise,
    /// Actuator gain mismatch (torque delivered per torque commanded).
    gain: f64,
}

impl Sim {
    /// The fleet of a (validated) scenario at t = 0: followers 1…N from their `initial`
    /// (degrees converted to radians, w = 0), plus the leader as id 0 when
    /// `leader.kind = "car"` (from `leader.initial`, or on its path at t = 0 if none is given).
    /// Truth parameters are `vehicle.mismatched(mismatch.mass, mismatch.inertia)`.
    pub fn new(s: &Scenario) -> Sim {
        let params = s.vehicle.mismatched(s.mismatch.mass, s.mismatch.inertia);
        let n = s.n_followers();
        let mut cars: Vec<Option<Car>> = vec![None; n + 1];
        let make = |id: VehicleId, state: CarState| Car {
            params: params.clone(),
            state,
            faults: s
                .faults
                .iter()
                .filter(|f| f.vehicle == id)
                .cloned()
                .collect(),
            disturbances: s
                .disturbances
                .iter()
                .filter(|d| d.vehicle == id)
                .cloned()
                .collect(),
            cmd: [0.0; 2],
            latched_off: false,
            missed: false,
            frozen: false,
        };
        for f in &s.followers {
            if let Some(slot) = cars.get_mut(f.id as usize) {
                *slot = Some(make(f.id, from_initial(&f.initial)));
            }
        }
        if s.leader.kind == LeaderKind::Car {
            let state = match &s.leader.initial {
                Some(i) => from_initial(i),
                None => on_path(&s.leader.path, &params),
            };
            cars[LEADER as usize] = Some(make(LEADER, state));
        }
        Sim {
            cars,
            tick: 0,
            period: s.timing.control_period_s,
            h: s.timing.plant_step_s,
            substeps: s.timing.substeps(),
            seed: s.seed,
            noise: s.noise.clone(),
            gain: s.mismatch.actuator_gain,
        }
    }

    /// k, the current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// t_k = k T_c, s.
    pub fn t(&self) -> f64 {
        self.tick as f64 * self.period
    }

    /// N + 1: slot index = vehicle id; slot 0 is the leader (unsimulated if virtual).
    pub fn n_slots(&self) -> usize {
        self.cars.len()
    }

    /// Whether car `id` is simulated here.
    pub fn simulated(&self, id: u32) -> bool {
        self.car(id).is_some()
    }

    /// τ_N (drive, steering; N·m) for the coming step [t_k, t_{k+1}). `motors_on = false`
    /// switches the car's motors off for good (the agents' exclusion after a severe fault): from
    /// then on it delivers no torque, its faults no longer act, and it brakes. Ignored for an
    /// unsimulated id.
    pub fn set_command(&mut self, id: u32, tau: [f64; 2], motors_on: bool) {
        if let Some(c) = self.car_mut(id) {
            c.cmd = tau;
            if !motors_on {
                c.latched_off = true;
            }
        }
    }

    /// No command arrived for car `id` this tick: its motors are off (τ = 0, braking) for this
    /// one tick, and the truth carries [`truth_flags::DEADLINE_MISSED`].
    pub fn miss_deadline(&mut self, id: u32) {
        if let Some(c) = self.car_mut(id) {
            c.cmd = [0.0; 2];
            c.missed = true;
        }
    }

    /// The ground truth at t_k, one entry per slot: state, τ_N and the τ the actuators deliver
    /// at t_k for the coming step (after faults, gain and saturation), d(t_k), and
    /// [`truth_flags`]. Unsimulated slots are zero except `vehicle`.
    pub fn truth(&self) -> Vec<TruthState> {
        let t = self.t();
        self.cars
            .iter()
            .enumerate()
            .map(|(id, c)| {
                let Some(c) = c else {
                    return TruthState {
                        vehicle: id as u32,
                        ..TruthState::default()
                    };
                };
                let [x, y, phi, psi, v, w] = c.state.to_array();
                let mut flags = truth_flags::SIMULATED;
                if c.motors_on() {
                    flags |= truth_flags::MOTORS_ON;
                }
                if c.missed {
                    flags |= truth_flags::DEADLINE_MISSED;
                }
                let d = c.disturbance(t);
                TruthState {
                    vehicle: id as u32,
                    flags,
                    x,
                    y,
                    phi,
                    psi,
                    v,
                    w,
                    tau_cmd: c.cmd,
                    tau_applied: c.applied(t, self.gain),
                    disturbance: [d[0], d[1]],
                }
            })
            .collect()
    }

    /// What each car's agent measures at t_k: the truth plus white Gaussian noise, the same for
    /// the same (seed, vehicle, tick) ([`measure::sample`]). `motors_on` is 0 once the motors
    /// are off for good (a one-tick deadline miss does not show). Unsimulated slots are zero
    /// except `vehicle`.
    pub fn measurements(&self) -> Vec<Measured> {
        self.cars
            .iter()
            .enumerate()
            .map(|(id, c)| {
                let vehicle = id as u32;
                let Some(c) = c else {
                    return Measured {
                        vehicle,
                        ..Measured::default()
                    };
                };
                let s = c.state.to_array();
                let e = measure::sample(&self.noise, self.seed, vehicle, self.tick);
                Measured {
                    vehicle,
                    motors_on: u32::from(!(c.latched_off || c.frozen)),
                    x: s[0] + e[0],
                    y: s[1] + e[1],
                    phi: s[2] + e[2],
                    psi: s[3] + e[3],
                    v: s[4] + e[4],
                    w: s[5] + e[5],
                }
            })
            .collect()
    }

    /// Integrates [t_k, t_{k+1}) and advances k. Returns the [`Role::Plant`] events of the
    /// step: a [`EventKind::FaultOnset`] / [`EventKind::FaultEnd`] for each scheduled fault that
    /// began / ended in this step (vehicle, channel index, value = the fault's size at onset: ϑ
    /// in N·m or γ; `t` = the scheduled time), and a [`Level::Error`] [`EventKind::Warning`] for
    /// a car whose state went non-finite — that car is frozen at its last finite pose, at rest,
    /// motors off for good. Event `seq` is left 0 for the publisher to number.
    ///
    /// A fault acts from the first substep whose time is at or after its onset (the torque is
    /// sampled at substep starts); its onset event belongs to the step holding that substep,
    /// so the event's tick is the first tick whose truth or motion shows the fault.
    pub fn step(&mut self) -> Vec<Event> {
        let k = self.tick;
        let clock = Clock {
            period: self.period,
            h: self.h,
            substeps: self.substeps,
        };
        let last = clock.at(k, self.substeps - 1);
        let prev = k.checked_sub(1).map(|p| clock.at(p, self.substeps - 1));
        // Whether the first sample at or after time `x` lies in this step.
        let here = |x: f64| prev.is_none_or(|p| p < x) && x <= last;
        let mut events = Vec::new();
        for (id, slot) in self.cars.iter_mut().enumerate() {
            let Some(car) = slot else { continue };
            let vehicle = id as u32;
            for f in &car.faults {
                let ch = f.channel.index() as u32;
                let size = f.signal.at(f.start_s, f.start_s);
                let what = format!(
                    "{} fault on vehicle {vehicle} {}",
                    f.kind.name(),
                    f.channel.name()
                );
                if here(f.start_s) {
                    let note = if car.latched_off {
                        " (motors off: no effect)"
                    } else {
                        ""
                    };
                    let msg = format!("{what}: {size:.4}{note}");
                    events.push(
                        Event::new(
                            k,
                            f.start_s,
                            Role::Plant,
                            EventKind::FaultOnset,
                            Level::Info,
                            &msg,
                        )
                        .vehicle(vehicle)
                        .channel(ch)
                        .value(size),
                    );
                }
                if let Some(e) = f.end_s.filter(|&e| here(e)) {
                    let msg = format!("{what} ended");
                    events.push(
                        Event::new(k, e, Role::Plant, EventKind::FaultEnd, Level::Info, &msg)
                            .vehicle(vehicle)
                            .channel(ch)
                            .value(size),
                    );
                }
            }
            if !car.frozen
                && let Some(at) = advance(car, k, &clock, self.gain)
            {
                let msg = format!(
                    "vehicle {vehicle}: state became non-finite at t = {at:.6} s; car frozen, motors off"
                );
                events.push(
                    Event::new(k, at, Role::Plant, EventKind::Warning, Level::Error, &msg)
                        .vehicle(vehicle),
                );
            }
            car.cmd = [0.0; 2];
            car.missed = false;
        }
        self.tick += 1;
        events
    }

    /// Kinetic energy ½ ω̄ᵀ M̄ ω̄ of car `id` with the truth parameters, J (0 if unsimulated).
    pub fn energy(&self, id: u32) -> f64 {
        self.car(id)
            .map_or(0.0, |c| c.params.energy(c.state.q[3], c.state.omega))
    }

    fn car(&self, id: u32) -> Option<&Car> {
        self.cars.get(id as usize).and_then(Option::as_ref)
    }

    fn car_mut(&mut self, id: u32) -> Option<&mut Car> {
        self.cars.get_mut(id as usize).and_then(Option::as_mut)
    }
}

/// The substep clock: sample j of tick k is at t = k T_c + j h (so sample 0 is exactly
/// t_k = k T_c, and every use of a sample time computes the same number).
struct Clock {
    period: f64,
    h: f64,
    substeps: u32,
}

impl Clock {
    fn at(&self, k: u64, j: u32) -> f64 {
        k as f64 * self.period + f64::from(j) * self.h
    }
}

/// Integrates one car over tick k; returns the time at which its state went non-finite, if it
/// did (the car is then frozen: last finite pose, ω̄ = 0, motors off for good).
fn advance(car: &mut Car, k: u64, clock: &Clock, gain: f64) -> Option<f64> {
    let motors = car.motors_on();
    let h = clock.h;
    for j in 0..clock.substeps {
        let t = clock.at(k, j);
        let tau = Vector2::from(car.applied(t, gain));
        let p = &car.params;
        let force = |t: f64, s: &CarState| {
            let f =
                actuator::resistance(p, &s.omega, motors) + p.m_bar(s.q[3]) * car.disturbance(t);
            f + actuator::stop_reaction(p, s, tau, f)
        };
        let next = integrate::rk4_step(p, &car.state, t, h, tau, force);
        let next = actuator::enforce_steering_limit(p, &next);
        if !next.is_finite() {
            car.state.omega = Vector2::zeros();
            car.frozen = true;
            car.latched_off = true;
            return Some(t);
        }
        car.state = next;
    }
    None
}

fn from_initial(i: &Initial) -> CarState {
    CarState::new(
        i.x,
        i.y,
        i.phi_deg.to_radians(),
        i.psi_deg.to_radians(),
        i.v,
        0.0,
    )
}

/// A car placed on a path at t = 0: its position, heading and speed, and the steering angle of
/// the path's curvature κ (ψ = atan(L κ), within the steering limit).
fn on_path(path: &Path2, p: &VehicleParams) -> CarState {
    let PathState { pos, vel, acc, .. } = evaluate(path, 0.0);
    // Not `PathState::heading`: a car at a standstill starts heading along x, not along `acc`.
    let v = vel.x.hypot(vel.y);
    let phi = if v > 0.0 { vel.y.atan2(vel.x) } else { 0.0 };
    let kappa = if v > 1e-9 {
        (vel.x * acc.y - vel.y * acc.x) / v.powi(3)
    } else {
        0.0
    };
    let psi = (p.l * kappa).atan().clamp(-p.psi_max, p.psi_max);
    CarState::new(pos.x, pos.y, phi, psi, v, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Coriolis;
    use approx::assert_relative_eq;
    use std::path::Path;

    const BASE: &str = r#"
name = "test"
duration_s = 10.0
[leader]
path = { kind = "circle", speed = 1.35, omega = 0.5 }
[[followers]]
id = 1
"#;

    fn scenario(extra: &str) -> Scenario {
        let s = Scenario::parse(&format!("{BASE}{extra}"), Path::new("test.toml")).expect("parse");
        s.validate(Path::new("test.toml")).expect("valid");
        s
    }

    #[test]
    fn layout_and_initial_state() {
        let s = scenario(
            r#"
[[followers]]
id = 2
initial = { x = 1.0, y = -2.0, phi_deg = 90.0, psi_deg = 10.0, v = 0.5 }
"#,
        );
        let sim = Sim::new(&s);
        assert_eq!(sim.n_slots(), 3);
        assert!(!sim.simulated(0) && sim.simulated(1) && sim.simulated(2) && !sim.simulated(3));
        let tr = sim.truth();
        assert_eq!(tr.len(), 3);
        assert_eq!(
            tr[0],
            TruthState {
                vehicle: 0,
                ..TruthState::default()
            }
        );
        assert_eq!(tr[2].flags, truth_flags::SIMULATED | truth_flags::MOTORS_ON);
        assert_relative_eq!(tr[2].phi, std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(tr[2].psi, 10f64.to_radians());
        assert_eq!((tr[2].x, tr[2].y, tr[2].v, tr[2].w), (1.0, -2.0, 0.5, 0.0));
        let m = sim.measurements();
        assert_eq!(m.len(), 3);
        assert_eq!(
            m[0],
            Measured {
                vehicle: 0,
                ..Measured::default()
            }
        );
        assert_eq!(sim.energy(0), 0.0);

        // A car leader, placed on its circle: heading 0, speed 1.35, steering of curvature Ω/V.
        let s = Scenario::parse(
            &BASE.replace("[leader]", "[leader]\nkind = \"car\""),
            Path::new("t.toml"),
        )
        .unwrap();
        let sim = Sim::new(&s);
        assert!(sim.simulated(0));
        let l = sim.truth()[0];
        assert_relative_eq!(l.v, 1.35);
        assert_relative_eq!(l.psi, (0.2 * 0.5 / 1.35_f64).atan());
    }

    #[test]
    fn nonholonomic_constraints_hold() {
        // Noise on the measurements must not touch the truth; steering swings ψ over about
        // ±0.15 rad, off the stops (an impact is a kink that finite differences do not resolve).
        let s = scenario("initial = { v = 1.0, psi_deg = -8.6 }\n[noise]\nposition_m = 0.01\n");
        let mut sim = Sim::new(&s);
        let mut log = Vec::new();
        while sim.t() < 3.0 {
            let t = sim.t();
            log.push(sim.truth()[1]);
            sim.set_command(1, [0.2, 0.001 * (2.0 * t).cos()], true);
            sim.step();
        }
        assert!(
            log.iter().all(|tr| tr.psi.abs() < 0.3),
            "stay off the stops"
        );
        let dt = s.timing.control_period_s;
        let (mut worst_lat, mut worst_yaw, mut max_rate) = (0.0_f64, 0.0_f64, 0.0_f64);
        for w in log.windows(3) {
            let (a, b, c) = (&w[0], &w[1], &w[2]);
            let xd = (c.x - a.x) / (2.0 * dt);
            let yd = (c.y - a.y) / (2.0 * dt);
            let phid = (c.phi - a.phi) / (2.0 * dt);
            worst_lat = worst_lat.max((xd * b.phi.sin() - yd * b.phi.cos()).abs());
            worst_yaw = worst_yaw.max((phid - b.v * b.psi.tan() / 0.2).abs());
            max_rate = max_rate.max(phid.abs());
        }
        eprintln!(
            "constraints: max |ẋ sinφ − ẏ cosφ| = {worst_lat:.2e} m/s, max |φ̇ − v tanψ/L| = {worst_yaw:.2e} rad/s (φ̇ up to {max_rate:.2})"
        );
        assert!(max_rate > 0.3, "the car must actually turn");
        // Central differences are O(dt²) accurate: ~ v φ̇² dt² / 6 ≈ 1e-6.
        assert!(worst_lat < 1e-5, "{worst_lat}");
        assert!(worst_yaw < 1e-4, "{worst_yaw}");
    }

    #[test]
    fn faults_in_truth_and_events() {
        let s = scenario(
            r#"
[[faults]]
vehicle = 1
channel = "drive"
kind = "additive"
start_s = 0.0105
end_s = 0.02
signal = { constant = -0.1 }
[[faults]]
vehicle = 1
channel = "steering"
kind = "multiplicative"
start_s = 0.005
signal = { constant = 0.4 }
[[faults]]
vehicle = 1
channel = "steering"
kind = "severe"
start_s = 0.03
"#,
        );
        let mut sim = Sim::new(&s);
        let mut events = Vec::new();
        let mut at = |sim: &mut Sim, tau: [f64; 2]| {
            sim.set_command(1, tau, true);
            let tr = sim.truth()[1];
            events.extend(sim.step());
            tr
        };
        assert_eq!(at(&mut sim, [0.05, 0.05]).tau_applied, [0.05, 0.05]);
        while sim.tick() < 5 {
            at(&mut sim, [0.0, 0.0]);
        }
        let tr = at(&mut sim, [0.05, 0.05]);
        assert_eq!(tr.tau_cmd, [0.05, 0.05]);
        assert_relative_eq!(tr.tau_applied[1], 0.03, epsilon = 1e-15);
        assert_eq!(tr.tau_applied[0], 0.05);
        while sim.tick() < 11 {
            at(&mut sim, [0.0, 0.0]);
        }
        let tr = at(&mut sim, [0.05, 1.0]);
        assert_relative_eq!(tr.tau_applied[0], -0.05, epsilon = 1e-15);
        assert_eq!(tr.tau_applied[1], 0.1, "0.6 × 1.0 saturated at 0.1");
        let tr = at(&mut sim, [1.0, 0.0]);
        assert_eq!(tr.tau_applied[0], 0.25, "saturated after the bias");
        while sim.tick() < 30 {
            at(&mut sim, [0.0, 0.0]);
        }
        let tr = at(&mut sim, [0.05, 0.05]);
        assert_eq!(tr.tau_applied, [0.05, 0.0], "bias over, steering dead");

        let kinds: Vec<(u64, EventKind, u32, f64)> = events
            .iter()
            .map(|e| (e.tick, e.event_kind(), e.channel, e.value))
            .collect();
        assert_eq!(
            kinds,
            vec![
                (5, EventKind::FaultOnset, 1, 0.4),
                (11, EventKind::FaultOnset, 0, -0.1),
                (20, EventKind::FaultEnd, 0, -0.1),
                (30, EventKind::FaultOnset, 1, 0.0),
            ]
        );
        assert!(
            events
                .iter()
                .all(|e| e.vehicle == 1 && e.role == Role::Plant as u32)
        );
        assert_relative_eq!(events[1].t, 0.0105);

        // Motors off for good: no torque, and the fault no longer acts.
        sim.set_command(1, [0.05, 0.05], false);
        let tr = sim.truth()[1];
        assert_eq!(tr.tau_applied, [0.0, 0.0]);
        assert_eq!(tr.flags & truth_flags::MOTORS_ON, 0);
        sim.step();
        sim.set_command(1, [0.05, 0.05], true);
        assert_eq!(sim.truth()[1].tau_applied, [0.0, 0.0], "latched off");
        assert_eq!(sim.measurements()[1].motors_on, 0);
    }

    #[test]
    fn actuator_gain_mismatch() {
        let s = scenario("[mismatch]\nactuator_gain = 0.8\n");
        let mut sim = Sim::new(&s);
        sim.set_command(1, [0.1, 0.05], true);
        let tr = sim.truth()[1];
        assert_relative_eq!(tr.tau_applied[0], 0.08, epsilon = 1e-15);
        assert_relative_eq!(tr.tau_applied[1], 0.04, epsilon = 1e-15);
    }

    #[test]
    fn deadline_miss_is_one_tick() {
        let s = scenario("");
        let mut sim = Sim::new(&s);
        sim.set_command(1, [0.1, 0.0], true);
        sim.miss_deadline(1);
        let tr = sim.truth()[1];
        assert_eq!(
            tr.flags,
            truth_flags::SIMULATED | truth_flags::DEADLINE_MISSED
        );
        assert_eq!(tr.tau_applied, [0.0, 0.0]);
        assert_eq!(sim.measurements()[1].motors_on, 1);
        sim.step();
        sim.set_command(1, [0.1, 0.0], true);
        let tr = sim.truth()[1];
        assert_eq!(tr.flags, truth_flags::SIMULATED | truth_flags::MOTORS_ON);
        assert_eq!(tr.tau_applied, [0.1, 0.0]);
        // The command lasts one tick.
        sim.step();
        assert_eq!(sim.truth()[1].tau_cmd, [0.0, 0.0]);
    }

    #[test]
    fn motors_off_car_comes_to_rest() {
        let s = scenario("initial = { v = 1.35, psi_deg = 10.0 }\n");
        let mut sim = Sim::new(&s);
        let mut stopped_at = None;
        while sim.t() < 8.0 {
            sim.set_command(1, [0.25, 0.1], false);
            sim.step();
            let tr = sim.truth()[1];
            if stopped_at.is_none() && tr.v.abs() < 0.01 {
                stopped_at = Some(sim.t());
            }
        }
        let tr = sim.truth()[1];
        eprintln!(
            "motors off from 1.35 m/s: v < 0.01 m/s at t = {stopped_at:?} s; v(8 s) = {:.2e}, w(8 s) = {:.2e}",
            tr.v, tr.w
        );
        let at = stopped_at.expect("the car must stop");
        assert!(at < 6.0, "stopped only at {at} s");
        assert!(tr.v.abs() < 1e-3 && tr.w.abs() < 1e-6);
        assert!(sim.energy(1) < 1e-5);
    }

    #[test]
    fn steering_never_exceeds_its_limit() {
        let s = scenario("initial = { v = 1.0 }\n");
        let psi_max = s.vehicle.psi_max;
        let mut sim = Sim::new(&s);
        let mut hit = [false; 2];
        while sim.t() < 4.0 {
            let tau = if sim.t() < 2.0 { 1.0 } else { -1.0 };
            sim.set_command(1, [0.25, tau], true);
            sim.step();
            let tr = sim.truth()[1];
            assert!(tr.psi.abs() <= psi_max, "ψ = {} at t = {}", tr.psi, sim.t());
            assert!(tr.psi.is_finite() && tr.v.is_finite());
            if tr.psi == psi_max {
                hit[0] = true;
            }
            if tr.psi == -psi_max {
                hit[1] = true;
            }
        }
        assert_eq!(
            hit,
            [true, true],
            "max steering torque drives ψ onto both stops"
        );
        // Resting on the stop, the steering rate is held at zero.
        assert_eq!(sim.truth()[1].w, 0.0);
    }

    #[test]
    fn non_finite_state_freezes_the_car() {
        let s = scenario("[[followers]]\nid = 2\ninitial = { v = 1.0 }\n");
        let mut sim = Sim::new(&s);
        sim.set_command(1, [f64::NAN, 0.0], true);
        sim.set_command(2, [0.1, 0.0], true);
        let ev = sim.step();
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0].level, Level::Error as u32);
        assert_eq!(ev[0].vehicle, 1);
        let tr = sim.truth();
        assert!(tr[1].x.is_finite() && tr[1].v == 0.0);
        assert_eq!(tr[1].flags, truth_flags::SIMULATED);
        assert!(tr[2].v > 1.0 - 1e-3, "the other car carries on");
        let before = tr[1];
        sim.set_command(1, [0.1, 0.0], true);
        assert!(sim.step().is_empty());
        assert_eq!(sim.truth()[1].x, before.x);
    }

    #[test]
    fn measurements_repeat_per_seed_vehicle_tick() {
        let noisy = "[noise]\nposition_m = 0.002\nangle_rad = 0.002\nspeed_mps = 0.005\nsteer_rate_radps = 0.02\n";
        let s = scenario(noisy);
        let (a, b) = (Sim::new(&s), Sim::new(&s));
        assert_eq!(a.measurements(), b.measurements());
        assert_eq!(a.measurements(), a.measurements());
        let tr = a.truth()[1];
        let m = a.measurements()[1];
        assert!(m.x != tr.x && (m.x - tr.x).abs() < 0.02);
        let other = Scenario {
            seed: 2,
            ..s.clone()
        };
        assert_ne!(Sim::new(&other).measurements(), a.measurements());
        // Without noise the measurement is the truth.
        let quiet = Sim::new(&scenario(""));
        let (m, tr) = (quiet.measurements()[1], quiet.truth()[1]);
        assert_eq!(
            (m.x, m.y, m.phi, m.psi, m.v, m.w),
            (tr.x, tr.y, tr.phi, tr.psi, tr.v, tr.w)
        );
    }

    #[test]
    fn frictionless_coasting_conserves_energy_in_the_sim() {
        // The whole plant path (actuators, stop, resistance) adds nothing when τ = 0 and the car
        // has no resistance: energy is conserved to RK4 accuracy.
        let mut s = scenario("initial = { v = 1.35, psi_deg = 12.0 }\n");
        s.vehicle = VehicleParams {
            rolling: 0.0,
            coriolis: Coriolis::Passive,
            ..s.vehicle
        };
        let mut sim = Sim::new(&s);
        let e0 = sim.energy(1);
        while sim.t() < 5.0 {
            sim.step();
        }
        assert_relative_eq!(sim.energy(1), e0, max_relative = 1e-8);
    }
}
