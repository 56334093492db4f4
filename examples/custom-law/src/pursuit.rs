//! `pursuit`: pure pursuit of the car's slot on the virtual leader's path, with a speed loop.
//!
//! Not a thesis law: a short example of a law added through the registry alone. Each tick:
//!
//! 1. **Slot.** The virtual leader's path is a known function of time; the car's slot is
//!    p_s = p_L + R(φ_L) l (l: the car's offset), moving with v_s = ṗ_L + φ̇_L J R l.
//! 2. **Steering.** The goal is where the slot will be `lookahead_s` from now. Pure pursuit
//!    steers the rear axle along the arc through the goal: κ = 2 y_g / |g|² (g: the goal in the
//!    car's frame), ψ_d = atan(L κ), and a steering-angle loop w_d = k_ψ (ψ_d − ψ). On a circle
//!    with the goal on it the arc is the circle itself, so there is no steady-state offset.
//! 3. **Speed.** v_d = |v_s| + k_s (slot ahead of the car, along its heading), within
//!    [0, v_max], and v̇_d = the slot's along-track acceleration.
//! 4. **Torque.** A computed-torque loop on the nominal car (the crate's
//!    `consensus::computed_torque`): (v̇, ẇ) = (v̇_d − k_v₁ (v − v_d), −k_v₂ (w − w_d)), saturated.
//!
//! It ignores what it hears: no consensus, no collision avoidance, no fault tolerance.

use agents::control::channels::Channels;
use agents::control::consensus::{computed_torque, saturate};
use agents::control::gains::{self, GainKey, Range, Reader};
use agents::control::{Input, InternalsPlot, Law, LawSpec, Output};
use agents::{GainsError, LawError};
use plant::bus::VehicleId;
use plant::scenario::Path2;
use plant::scenario::path::{evaluate, wrap_angle};
use plant::{Scenario, VehicleParams};

/// `control.law` name of this law.
pub const NAME: &str = "pursuit";

/// `pursuit` in the registry: what `fleet::main_with` adds.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "example: pure pursuit of the car's slot on the virtual leader's path, speed loop",
    build: |s, me| Ok(Box::new(Pursuit::new(s, me)?)),
    validate: |s| Ok(Gains::from_scenario(s)?.warnings(s)),
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[InternalsPlot::new(
        "Pursuit: car − slot [m]",
        &[("diag.err_along", "along"), ("diag.err_cross", "across")],
    )],
};

/// The names of `Output::diag[0..]`, in the order [`Pursuit::step`] fills them.
pub const DIAGNOSTICS: &[&str] = &[
    "err_along",
    "err_cross",
    "goal_distance",
    "kappa",
    "psi_d",
    "v_d",
    "w_d",
    "tau_drive",
    "tau_steer",
    "saturated",
];

/// The gains, from `[control.gains]`; every key is optional.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// How far ahead in time the goal is taken on the slot's path, s.
    pub lookahead_s: f64,
    /// Speed added per metre the slot is ahead of the car, 1/s.
    pub k_s: f64,
    /// k_ψ of the steering-angle loop, 1/s.
    pub k_psi: f64,
    /// Velocity loop gains (v, w), 1/s.
    pub k_v: [f64; 2],
    /// Upper bound of v_d, m/s.
    pub v_max: f64,
}

impl Gains {
    /// Reads each key once, with its default and its range.
    fn read(r: &mut Reader) -> Self {
        Self {
            lookahead_s: r.number("lookahead_s", 0.5, Range::positive()),
            k_s: r.number("k_s", 1.0, Range::non_negative()),
            k_psi: r.number("k_psi", 20.0, Range::positive()),
            k_v: r.pair("k_v", [4.0, 40.0], Range::positive()),
            v_max: r.number("v_max", 3.0, Range::positive()),
        }
    }

    /// The gains of `scenario.control` (unknown keys and bad values refused, named).
    fn from_scenario(scenario: &Scenario) -> Result<Self, GainsError> {
        gains::parse(NAME, &scenario.control, Self::read)
    }

    /// Every key, with its default (`fleet check`'s listing).
    fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read)
    }

    /// Legal but doubtful settings.
    fn warnings(&self, scenario: &Scenario) -> Vec<String> {
        let tc = scenario.timing.control_period_s;
        let fastest = self.k_psi.max(self.k_v[0]).max(self.k_v[1]);
        let mut w = Vec::new();
        if fastest * tc > 1.0 {
            w.push(format!(
                "k_psi / k_v: {fastest} · T_c = {:.2} > 1 at T_c = {tc} s: the loop rings",
                fastest * tc
            ));
        }
        if scenario.leader.kind != plant::scenario::LeaderKind::Virtual {
            w.push("pursuit follows the leader's path, not the leader car's broadcast".into());
        }
        w
    }
}

/// Where a slot is and how it moves: position, velocity, acceleration (world frame).
struct SlotState {
    pos: [f64; 2],
    vel: [f64; 2],
    acc: [f64; 2],
}

/// The slot at `offset` (leader frame) at time `t`.
fn slot_at(path: &Path2, offset: [f64; 2], t: f64) -> SlotState {
    let s = evaluate(path, t);
    let (sin, cos) = s.heading.sin_cos();
    let r = [
        cos * offset[0] - sin * offset[1],
        sin * offset[0] + cos * offset[1],
    ];
    let w = s.heading_rate;
    SlotState {
        pos: [s.pos.x + r[0], s.pos.y + r[1]],
        vel: [s.vel.x - w * r[1], s.vel.y + w * r[0]],
        acc: [s.acc.x - w * w * r[0], s.acc.y - w * w * r[1]],
    }
}

/// The law of one car.
#[derive(Debug, Clone)]
pub struct Pursuit {
    gains: Gains,
    model: VehicleParams,
    path: Path2,
    slot: i32,
}

impl Pursuit {
    /// The law of follower `me` in `scenario` (its own `[control]`).
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        if scenario.follower(me).is_none() {
            return Err(GainsError::NoSuchVehicle {
                law: NAME.into(),
                vehicle: me,
            });
        }
        Ok(Self {
            gains: Gains::from_scenario(scenario)?,
            model: scenario.vehicle.clone(),
            path: scenario.leader.path.clone(),
            slot: me as i32 - 1,
        })
    }
}

impl Law for Pursuit {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        let (g, m) = (&self.gains, &input.meas);
        let (cos, sin) = (m.phi.cos(), m.phi.sin());

        // 1. The slot now, its heading and speed.
        let slot = slot_at(&self.path, input.offset, input.t);
        let speed = slot.vel[0].hypot(slot.vel[1]);
        let heading = slot.vel[1].atan2(slot.vel[0]);
        let t_s = [heading.cos(), heading.sin()];

        // 2. Pure pursuit of the slot `lookahead_s` ahead.
        let goal = slot_at(&self.path, input.offset, input.t + g.lookahead_s).pos;
        let (dx, dy) = (goal[0] - m.x, goal[1] - m.y);
        let y_goal = -sin * dx + cos * dy;
        let dist2 = (dx * dx + dy * dy).max(1e-6);
        let kappa = 2.0 * y_goal / dist2;
        let psi_max = self.model.psi_max;
        let psi_d = (self.model.l * kappa).atan().clamp(-psi_max, psi_max);
        let w_d = g.k_psi * (psi_d - m.psi);

        // 3. Speed: the slot's, plus what closes the gap along its heading.
        let ahead = (slot.pos[0] - m.x) * t_s[0] + (slot.pos[1] - m.y) * t_s[1];
        let v_d = (speed + g.k_s * ahead).clamp(0.0, g.v_max);
        let vdot_d = slot.acc[0] * t_s[0] + slot.acc[1] * t_s[1];

        // 4. Computed torque on the nominal car.
        let accel = Channels::new(vdot_d - g.k_v[0] * (m.v - v_d), -g.k_v[1] * (m.w - w_d));
        let raw = computed_torque(&self.model, m, &accel);
        let (tau, saturated) = saturate(&raw, self.model.tau_max);

        let values: [f64; DIAGNOSTICS.len()] = [
            -ahead,
            (m.x - slot.pos[0]) * -t_s[1] + (m.y - slot.pos[1]) * t_s[0],
            dist2.sqrt(),
            kappa,
            psi_d,
            v_d,
            w_d,
            raw.drive,
            raw.steering,
            saturated,
        ];
        let mut out = Output {
            tau,
            motors_on: true,
            health: 1.0,
            slot: self.slot,
            reference: [slot.pos[0], slot.pos[1], wrap_angle(heading)],
            ..Default::default()
        };
        out.diag[..values.len()].copy_from_slice(&values);
        Ok(out)
    }

    fn reset(&mut self) {}

    fn name(&self) -> &str {
        NAME
    }
}
