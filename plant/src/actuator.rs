//! The actuators as they really are: what torque a car's motors deliver for a commanded τ_N,
//! what resists the motion, and the mechanical steering stop.
//!
//! **Phase order** (applied to the commanded τ_N, channel by channel, every plant substep):
//!
//! 1. *Motors off* — a car whose motors are off (excluded after a severe fault, or its
//!    controller missed the tick's deadline) delivers τ = 0 and none of its faults acts:
//!    switching a motor off removes its fault with it.
//! 2. *Faults* (physical truth, never inside a controller), on one channel:
//!    - severe / complete: the channel delivers 0 whatever else acts on it;
//!    - multiplicative (eq. 4.28, 5.12): τ ← (1 − γ(t)) τ, γ clamped to [0, 1]; several
//!      multiplicative faults compose as the product of their (1 − γₖ);
//!    - additive (eq. 3.24, 4.28, 5.12): τ ← τ + ϑ(t); several add up.
//!
//!    Multiplicative faults are applied first, then additive ones, which is the thesis'
//!    τ = (I − γ(t)) τ_N + ϑ(t).
//! 3. *Actuator gain mismatch*: τ ← g τ with g = `mismatch.actuator_gain` (torque delivered
//!    per torque commanded, 1 = exact).
//! 4. *Saturation*: |τⱼ| ≤ `tau_max[j]` — a motor cannot deliver more than its capacity, fault
//!    or not (a bias fault beyond capacity is clipped there).
//!
//! Channel 0 is τ₁, the drive; channel 1 is τ₂, the steering (the thesis' "left" motor of
//! chapters 3 and 5 is taken as the drive; see `docs/plant.md`).
//!
//! **Resistance** (the thesis' model has none; without it a car whose motors are off coasts
//! forever), as generalized forces in ω̄ coordinates: viscous rolling −`rolling`·v on v always;
//! with the motors off also a smoothed Coulomb brake −`brake`·tanh(v / 0.02 m/s) on v and a
//! steering damper −`steer_damping`·w on w.
//!
//! **Steering stop**: ψ ∈ [−psi_max, psi_max] is a mechanical stop, a unilateral constraint on
//! the steering coordinate. While the steering rests on the stop and the dynamics would push it
//! further out, the stop's reaction torque ([`stop_reaction`]) cancels the outward steering
//! acceleration; after each integration step [`enforce_steering_limit`] clamps ψ and, if the
//! steering still moves outward, stops it with an inelastic impulse on the steering coordinate
//! (which, through the coupling term of M̄, also nudges v — as a real stop would).

use nalgebra::Vector2;

use crate::integrate::CarState;
use crate::model::VehicleParams;
use crate::scenario::{Fault, FaultKind};

/// Speed scale of the smoothed Coulomb brake, m/s: tanh(v / BRAKE_SPEED_SCALE) reaches 76 % of
/// the full brake force at 2 cm/s, so the car stops without the chattering of a sign function.
pub const BRAKE_SPEED_SCALE: f64 = 0.02;

/// Phase 2: the torque after the faults of `faults` that act at time `t` (s), for commanded
/// `tau_n` (N·m). Faults of every vehicle may be passed; only their channel, kind, schedule and
/// signal are read (the caller selects the car's faults).
pub fn with_faults<'a>(
    tau_n: [f64; 2],
    faults: impl IntoIterator<Item = &'a Fault>,
    t: f64,
) -> [f64; 2] {
    let mut keep = [1.0_f64; 2];
    let mut bias = [0.0_f64; 2];
    let mut dead = [false; 2];
    for f in faults.into_iter().filter(|f| f.active(t)) {
        let j = f.channel.index();
        match f.kind {
            FaultKind::Severe => dead[j] = true,
            FaultKind::Multiplicative => keep[j] *= 1.0 - f.signal.at(t, f.start_s).clamp(0.0, 1.0),
            FaultKind::Additive => bias[j] += f.signal.at(t, f.start_s),
        }
    }
    std::array::from_fn(|j| {
        if dead[j] {
            0.0
        } else {
            keep[j] * tau_n[j] + bias[j]
        }
    })
}

/// Phases 1–4: the torque the motors deliver at time `t` (s) for commanded `tau_n` (N·m), with
/// the car's `faults`, actuator gain factor `gain`, capacity `tau_max` (N·m) and motor state.
pub fn applied_torque<'a>(
    tau_n: [f64; 2],
    faults: impl IntoIterator<Item = &'a Fault>,
    t: f64,
    gain: f64,
    tau_max: [f64; 2],
    motors_on: bool,
) -> [f64; 2] {
    if !motors_on {
        return [0.0; 2];
    }
    let faulty = with_faults(tau_n, faults, t);
    std::array::from_fn(|j| (gain * faulty[j]).clamp(-tau_max[j], tau_max[j]))
}

/// Resistance as a generalized force on ω̄ = (v, w) (N, N·m): −rolling·v always; with the
/// motors off also −brake·tanh(v / [`BRAKE_SPEED_SCALE`]) on v and −steer_damping·w on w.
pub fn resistance(params: &VehicleParams, omega: &Vector2<f64>, motors_on: bool) -> Vector2<f64> {
    let (v, w) = (omega[0], omega[1]);
    let mut f = Vector2::new(-params.rolling * v, 0.0);
    if !motors_on {
        f[0] -= params.brake * (v / BRAKE_SPEED_SCALE).tanh();
        f[1] -= params.steer_damping * w;
    }
    f
}

/// Reaction of the steering stop, a generalized force (0, λ) on ω̄ (λ in N·m), given the torque
/// `tau` and the other generalized forces `f` acting on state `s`. Nonzero only while ψ is at
/// (or beyond) ±psi_max, the steering is not already moving back inward, and the free dynamics
/// would accelerate it outward; λ then makes ẇ = 0 (a stop pushes, never pulls).
pub fn stop_reaction(
    params: &VehicleParams,
    s: &CarState,
    tau: Vector2<f64>,
    f: Vector2<f64>,
) -> Vector2<f64> {
    let psi = s.q[3];
    if psi.abs() < params.psi_max {
        return Vector2::zeros();
    }
    let out = psi.signum();
    if out * s.omega[1] < 0.0 {
        return Vector2::zeros();
    }
    let free = params.omega_dot(psi, s.omega, tau, f);
    if out * free[1] <= 0.0 {
        return Vector2::zeros();
    }
    match params.m_bar(psi).try_inverse() {
        // ω̄̇ = free + M̄⁻¹ (0, λ): choose λ so that its second component vanishes.
        Some(minv) if minv[(1, 1)] > 0.0 => Vector2::new(0.0, -free[1] / minv[(1, 1)]),
        _ => Vector2::zeros(),
    }
}

/// The steering stop after an integration step: ψ clamped to [−psi_max, psi_max] and, if the
/// steering still moves outward there, an inelastic impulse J on the steering coordinate that
/// brings w to 0: Δω̄ = M̄⁻¹ (0, J), J = −w / (M̄⁻¹)₂₂.
pub fn enforce_steering_limit(params: &VehicleParams, s: &CarState) -> CarState {
    let psi = s.q[3];
    if psi.abs() < params.psi_max || !psi.is_finite() {
        return *s;
    }
    let mut out = *s;
    let side = psi.signum();
    out.q[3] = side * params.psi_max;
    if side * out.omega[1] > 0.0 {
        if let Some(minv) = params
            .m_bar(out.q[3])
            .try_inverse()
            .filter(|m| m[(1, 1)] > 0.0)
        {
            let j = -out.omega[1] / minv[(1, 1)];
            out.omega[0] += minv[(0, 1)] * j;
        }
        out.omega[1] = 0.0;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{ActuatorChannel, Signal};
    use approx::assert_relative_eq;

    fn fault(
        channel: ActuatorChannel,
        kind: FaultKind,
        start_s: f64,
        end_s: Option<f64>,
        constant: f64,
    ) -> Fault {
        Fault {
            vehicle: 1,
            channel,
            kind,
            start_s,
            end_s,
            signal: Signal {
                constant,
                ..Signal::default()
            },
        }
    }

    const CAP: [f64; 2] = [0.25, 0.1];

    #[test]
    fn each_fault_kind_acts_as_specified() {
        use ActuatorChannel::*;
        let add = [fault(Drive, FaultKind::Additive, 1.0, Some(2.0), -0.1)];
        assert_eq!(
            applied_torque([0.05, 0.02], &add, 0.5, 1.0, CAP, true),
            [0.05, 0.02]
        );
        let a = applied_torque([0.05, 0.02], &add, 1.0, 1.0, CAP, true);
        assert_relative_eq!(a[0], -0.05, epsilon = 1e-15);
        assert_eq!(a[1], 0.02);
        assert_eq!(
            applied_torque([0.05, 0.02], &add, 2.0, 1.0, CAP, true),
            [0.05, 0.02],
            "ended at end_s"
        );

        let mul = [fault(Steering, FaultKind::Multiplicative, 0.0, None, 0.4)];
        let a = applied_torque([0.1, 0.05], &mul, 3.0, 1.0, CAP, true);
        assert_eq!(a[0], 0.1);
        assert_relative_eq!(a[1], 0.03, epsilon = 1e-15);
        // γ is clamped to [0, 1]: a γ of 1.5 kills the channel, it does not reverse it.
        let over = [fault(Drive, FaultKind::Multiplicative, 0.0, None, 1.5)];
        assert_eq!(
            applied_torque([0.1, 0.05], &over, 3.0, 1.0, CAP, true)[0],
            0.0
        );

        // Mixed (eq. 4.28 / 5.12): (1 − γ) τ_N + ϑ, multiplicative first.
        let mixed = [
            fault(Drive, FaultKind::Additive, 0.0, None, 0.02),
            fault(Drive, FaultKind::Multiplicative, 0.0, None, 0.4),
        ];
        assert_relative_eq!(
            applied_torque([0.1, 0.0], &mixed, 1.0, 1.0, CAP, true)[0],
            0.08,
            epsilon = 1e-15
        );

        // Severe: nothing on that channel, bias included.
        let severe = [
            fault(Drive, FaultKind::Severe, 0.0, None, 0.0),
            fault(Drive, FaultKind::Additive, 0.0, None, 0.1),
        ];
        assert_eq!(
            applied_torque([0.2, 0.05], &severe, 1.0, 1.0, CAP, true),
            [0.0, 0.05]
        );

        // Motors off: zero, and the fault no longer acts.
        assert_eq!(
            applied_torque([0.2, 0.05], &add, 1.5, 1.0, CAP, false),
            [0.0, 0.0]
        );
    }

    #[test]
    fn gain_then_saturation() {
        assert_eq!(
            applied_torque([1.0, -0.5], &[], 0.0, 1.0, CAP, true),
            [0.25, -0.1]
        );
        assert_relative_eq!(
            applied_torque([0.1, 0.0], &[], 0.0, 0.8, CAP, true)[0],
            0.08,
            epsilon = 1e-15
        );
        // Saturation comes after the gain and after the faults: a bias beyond capacity is clipped.
        let bias = [fault(
            ActuatorChannel::Drive,
            FaultKind::Additive,
            0.0,
            None,
            -0.5,
        )];
        assert_eq!(
            applied_torque([0.1, 0.0], &bias, 1.0, 1.0, CAP, true)[0],
            -0.25
        );
        assert_eq!(
            applied_torque([0.3, 0.0], &[], 0.0, 0.5, CAP, true)[0],
            0.15
        );
    }

    #[test]
    fn resistance_and_stop() {
        let p = VehicleParams::default();
        let on = resistance(&p, &Vector2::new(1.0, 2.0), true);
        assert_eq!(on, Vector2::new(-p.rolling, 0.0));
        let off = resistance(&p, &Vector2::new(1.0, 2.0), false);
        assert_relative_eq!(off[0], -p.rolling - p.brake * (50.0_f64).tanh());
        assert_relative_eq!(off[1], -2.0 * p.steer_damping);

        // On the stop, pushed outward: the reaction cancels ẇ.
        let s = CarState::new(0.0, 0.0, 0.0, p.psi_max, 1.0, 0.0);
        let tau = Vector2::new(0.0, 0.1);
        let r = stop_reaction(&p, &s, tau, Vector2::zeros());
        assert!(r[1] < 0.0);
        assert_relative_eq!(p.omega_dot(s.q[3], s.omega, tau, r)[1], 0.0, epsilon = 1e-9);
        // Pulled inward: the stop does nothing.
        assert_eq!(
            stop_reaction(&p, &s, -tau, Vector2::zeros()),
            Vector2::zeros()
        );

        // Beyond the stop moving outward: clamped and stopped.
        let s = CarState::new(0.0, 0.0, 0.0, -p.psi_max - 0.01, 1.0, -0.3);
        let e = enforce_steering_limit(&p, &s);
        assert_eq!(e.q[3], -p.psi_max);
        assert_eq!(e.omega[1], 0.0);
        assert!(
            p.energy(e.q[3], e.omega) <= p.energy(-p.psi_max, s.omega),
            "an inelastic stop dissipates"
        );
    }
}
