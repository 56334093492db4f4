//! Fixed-step classical Runge–Kutta (RK4) on one car's full state.
//!
//! The state is (q, ω̄) with q = (x, y, φ, ψ) and ω̄ = (v, w) (thesis eq. 3.3–3.4); its
//! derivative is q̇ = S(q) ω̄ ([`model::q_dot`]) and ω̄̇ = M̄⁻¹ (B̄ τ + f − V̄ ω̄)
//! ([`VehicleParams::omega_dot`], eq. 3.5 with the generalized forces f the thesis leaves out).
//!
//! Why fixed-step RK4: the plant is the one clock of a lock-step run, so every run of a
//! scenario must integrate on the same grid (reproducible to the bit, independent of machine
//! load), and at the default h = 1 ms RK4's local error (O(h⁵)) is far below measurement noise.
//! The torque τ is held constant over a step (zero-order hold, as a digital motor driver
//! does); the generalized force f is a callback of (t, state) so that state-dependent
//! resistance and time-varying disturbances are evaluated at every RK4 stage.
//!
//! Non-smooth physics (the steering stop, see [`crate::actuator`]) is applied by the caller
//! between steps, not here.

use nalgebra::{Vector2, Vector4};

use crate::model::{self, VehicleParams};

/// One car's full mechanical state: pose q = (x, y, φ, ψ) (m, m, rad, rad) and velocities
/// ω̄ = (v, w) (m/s, rad/s). Also used for its time derivative (q̇, ω̄̇).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CarState {
    /// q = (x, y, φ, ψ): rear-axle midpoint (m, world frame), heading φ (rad, CCW from x,
    /// not wrapped), steering angle ψ (rad, left positive).
    pub q: Vector4<f64>,
    /// ω̄ = (v, w): speed of the rear-axle midpoint (m/s) and steering rate w = ψ̇ (rad/s).
    pub omega: Vector2<f64>,
}

impl CarState {
    /// A state from its six components, in the units of [`CarState`].
    pub fn new(x: f64, y: f64, phi: f64, psi: f64, v: f64, w: f64) -> Self {
        Self {
            q: Vector4::new(x, y, phi, psi),
            omega: Vector2::new(v, w),
        }
    }

    /// The six components (x, y, φ, ψ, v, w).
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.q[0],
            self.q[1],
            self.q[2],
            self.q[3],
            self.omega[0],
            self.omega[1],
        ]
    }

    /// Whether every component is finite (the plant freezes a car whose state is not).
    pub fn is_finite(&self) -> bool {
        self.q
            .iter()
            .chain(self.omega.iter())
            .all(|v| v.is_finite())
    }

    /// self + a·k, componentwise (an RK4 stage).
    pub fn add_scaled(&self, k: &CarState, a: f64) -> CarState {
        CarState {
            q: self.q + k.q * a,
            omega: self.omega + k.omega * a,
        }
    }
}

/// The state derivative (q̇, ω̄̇) for torque τ (drive, steering; N·m as the thesis writes it)
/// and generalized force f in ω̄ coordinates (N on v, N·m on w): eq. 3.3 and 3.5.
pub fn derivative(
    params: &VehicleParams,
    s: &CarState,
    tau: Vector2<f64>,
    f: Vector2<f64>,
) -> CarState {
    CarState {
        q: model::q_dot(params, &s.q, &s.omega),
        omega: params.omega_dot(s.q[3], s.omega, tau, f),
    }
}

/// One classical RK4 step of length `h` (s) from state `s` at time `t` (s), with τ held
/// constant over the step and the generalized force `force(t, state)` evaluated at each stage.
pub fn rk4_step<F>(
    params: &VehicleParams,
    s: &CarState,
    t: f64,
    h: f64,
    tau: Vector2<f64>,
    force: F,
) -> CarState
where
    F: Fn(f64, &CarState) -> Vector2<f64>,
{
    let d = |t: f64, x: &CarState| derivative(params, x, tau, force(t, x));
    let k1 = d(t, s);
    let k2 = d(t + 0.5 * h, &s.add_scaled(&k1, 0.5 * h));
    let k3 = d(t + 0.5 * h, &s.add_scaled(&k2, 0.5 * h));
    let k4 = d(t + h, &s.add_scaled(&k3, h));
    CarState {
        q: s.q + (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * (h / 6.0),
        omega: s.omega + (k1.omega + (k2.omega + k3.omega) * 2.0 + k4.omega) * (h / 6.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Coriolis;
    use approx::assert_relative_eq;

    fn frictionless(coriolis: Coriolis) -> VehicleParams {
        VehicleParams {
            rolling: 0.0,
            brake: 0.0,
            steer_damping: 0.0,
            coriolis,
            ..VehicleParams::default()
        }
    }

    /// Coasts for `duration` s at step h with τ = 0, f = 0; returns (E(0), E(end), end state).
    fn coast(p: &VehicleParams, s0: CarState, h: f64, duration: f64) -> (f64, f64, CarState) {
        let n = (duration / h).round() as usize;
        let mut s = s0;
        for k in 0..n {
            s = rk4_step(p, &s, k as f64 * h, h, Vector2::zeros(), |_, _| {
                Vector2::zeros()
            });
        }
        (p.energy(s0.q[3], s0.omega), p.energy(s.q[3], s.omega), s)
    }

    #[test]
    fn passive_model_conserves_energy_printed_does_not() {
        // A coasting car in a turn whose steering also moves: the case where the printed V of
        // eq. 3.1 pumps energy in (2 I_c v³ tan²ψ / L²).
        let s0 = CarState::new(0.0, 0.0, 0.3, 0.3, 1.35, 1.0);
        let p = frictionless(Coriolis::Passive);
        let (e0, e1, end) = coast(&p, s0, 1e-3, 10.0);
        let drift = (e1 - e0).abs() / e0;
        eprintln!(
            "passive: E0 = {e0:.9} J, E(10 s) = {e1:.9} J, relative drift {drift:.3e}, ψ(10 s) = {:.4}",
            end.q[3]
        );
        assert!(end.is_finite());
        assert!(end.q[3] != s0.q[3], "the steering angle must have moved");
        assert!(drift < 1e-6, "passive energy drift {drift:e}");

        let p = frictionless(Coriolis::Printed);
        let (e0, e1, _) = coast(&p, s0, 1e-3, 10.0);
        eprintln!(
            "printed: E0 = {e0:.6} J, E(10 s) = {e1:.6} J, ratio {:.4}",
            e1 / e0
        );
        assert!(
            e1 > 1.05 * e0,
            "the printed V must pump energy in: {e0} -> {e1}"
        );
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Smooth forcing only (viscous rolling, a smooth disturbance), constant τ.
        let p = VehicleParams::default();
        let s0 = CarState::new(0.2, -0.1, 0.4, -0.2, 0.5, 0.0);
        let tau = Vector2::new(0.2, 0.001);
        let force = |t: f64, s: &CarState| {
            Vector2::new(-p.rolling * s.omega[0] + 0.05 * (3.0 * t).sin(), 0.0)
        };
        let run = |h: f64| {
            let n = (1.0 / h).round() as usize;
            let mut s = s0;
            for k in 0..n {
                s = rk4_step(&p, &s, k as f64 * h, h, tau, force);
            }
            s
        };
        let reference = run(1e-4);
        let err = |h: f64| {
            let s = run(h);
            (s.q - reference.q).norm() + (s.omega - reference.omega).norm()
        };
        let (e1, e2) = (err(0.02), err(0.01));
        let ratio = e1 / e2;
        eprintln!("RK4: err(h = 0.02) = {e1:.3e}, err(h = 0.01) = {e2:.3e}, ratio {ratio:.2}");
        assert!((10.0..22.0).contains(&ratio), "order ratio {ratio}");
        // Sanity: the steering and the heading moved, so tan ψ and the coupling were exercised.
        eprintln!("reference end state: {:?}", reference.to_array());
        assert!((reference.q[3] - s0.q[3]).abs() > 0.1 && (reference.q[2] - s0.q[2]).abs() > 0.1);
        assert_relative_eq!(run(1e-4).q[0], reference.q[0]);
    }
}
