//! The car: kinematics (eq. 2.2 / 3.3–3.4) and reduced dynamics (eq. 3.5) of the thesis' bicycle
//! model, with the closed forms of M̄ = SᵀMS, V̄ = Sᵀ(MṠ + VS) and B̄ = SᵀB.
//!
//! State q = (x, y, φ, ψ): rear-axle midpoint, heading, steering angle; ω̄ = (v, w) with v the
//! speed of the rear-axle midpoint and w = ψ̇ the steering rate. q̇ = S(q) ω̄ with
//! S = [[cos φ, 0], [sin φ, 0], [tan ψ / L, 0], [0, 1]].
//!
//! **The printed V of eq. 3.1 has a sign error.** With it and τ = 0 the kinetic energy
//! ½ ω̄ᵀM̄ω̄ grows at 2 I_c v³ tan²ψ / L²: a coasting car in a turn speeds up by itself. The
//! Coriolis matrix derived from M by Christoffel symbols has +I_c φ̇ cos φ, +I_c φ̇ sin φ where the
//! thesis prints minus signs; it makes Ṁ̄ − 2V̄ skew and conserves energy exactly. The plant uses
//! that passive form by default ([`Coriolis::Passive`]); the printed one is kept as
//! [`Coriolis::Printed`] to reproduce the text.

use nalgebra::{Matrix2, Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// Which Coriolis matrix V the dynamics use.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Coriolis {
    /// Derived from M by Christoffel symbols: energy-conserving (default).
    #[default]
    Passive,
    /// As printed in eq. 3.1 (sign error: not passive).
    Printed,
}

/// Physical parameters of one car. Defaults are the thesis' QCar values (chapter 3 experiment)
/// plus the ones it does not give, chosen as documented in `docs/plant.md`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// m_c, body mass, kg (thesis: 2.3; chapter 5: 2.5).
    pub m_c: f64,
    /// m_w, mass of one wheel, kg (thesis: 0.23).
    pub m_w: f64,
    /// L, wheelbase, m (thesis: 0.2).
    pub l: f64,
    /// W, half the track width, m (thesis: 2W = 0.1).
    pub w: f64,
    /// b, centre of mass to rear axle, m. Not given: L/2 = 0.1.
    pub b: f64,
    /// I_bzz, body yaw inertia, kg m² (thesis: 0.015).
    pub i_bzz: f64,
    /// I_wzz, wheel yaw inertia, kg m² (thesis: 0.002).
    pub i_wzz: f64,
    /// I_w, wheel-with-motor inertia acting on the steering coordinate, kg m². Not given: 0.0015
    /// (must stay below I_b for M̄ to be positive definite).
    pub i_w: f64,
    /// Actuator saturation: |τ₁| ≤ `tau_max[0]` (drive), |τ₂| ≤ `tau_max[1]` (steering), N·m.
    /// Chapter 3 calls −0.1 N·m about 40 % of the drive's capacity: 0.25.
    pub tau_max: [f64; 2],
    /// Steering-angle limit |ψ| ≤ psi_max, rad (QCar: about 0.5).
    pub psi_max: f64,
    /// Viscous rolling resistance on v, N per m/s (the thesis' model has none: without it a car
    /// whose motors are off coasts forever).
    pub rolling: f64,
    /// Brake force when the motors are off, N (smoothed Coulomb friction, so the car stops).
    pub brake: f64,
    /// Damping of the steering rate when the motors are off, N·m per rad/s.
    pub steer_damping: f64,
    /// Which V.
    pub coriolis: Coriolis,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            m_c: 2.3,
            m_w: 0.23,
            l: 0.2,
            w: 0.05,
            b: 0.1,
            i_bzz: 0.015,
            i_wzz: 0.002,
            i_w: 0.0015,
            tau_max: [0.25, 0.1],
            psi_max: 0.5,
            rolling: 0.02,
            brake: 1.0,
            steer_damping: 0.05,
            coriolis: Coriolis::Passive,
        }
    }
}

impl VehicleParams {
    /// m = m_c + 4 m_w.
    pub fn m(&self) -> f64 {
        self.m_c + 4.0 * self.m_w
    }
    /// I_c = (L − b) m_c + 2 L m_w.
    pub fn i_c(&self) -> f64 {
        (self.l - self.b) * self.m_c + 2.0 * self.l * self.m_w
    }
    /// I_b = m_c (L − b)² + 4 W² m_w + I_bzz + 4 I_wzz.
    pub fn i_b(&self) -> f64 {
        self.m_c * (self.l - self.b).powi(2)
            + 4.0 * self.w * self.w * self.m_w
            + self.i_bzz
            + 4.0 * self.i_wzz
    }

    /// Checks the physical ranges; returns the offending key and a message.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (k, v) in [
            ("m_c", self.m_c),
            ("m_w", self.m_w),
            ("l", self.l),
            ("w", self.w),
            ("i_bzz", self.i_bzz),
            ("i_wzz", self.i_wzz),
            ("i_w", self.i_w),
            ("tau_max", self.tau_max[0].min(self.tau_max[1])),
            ("psi_max", self.psi_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((k.into(), format!("must be a positive number, got {v}")));
            }
        }
        for (k, v) in [
            ("b", self.b),
            ("rolling", self.rolling),
            ("brake", self.brake),
            ("steer_damping", self.steer_damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((k.into(), format!("must be ≥ 0, got {v}")));
            }
        }
        if self.psi_max >= std::f64::consts::FRAC_PI_2 {
            return Err((
                "psi_max".into(),
                "must be below π/2 (tan ψ diverges)".into(),
            ));
        }
        if self.i_w >= self.i_b() {
            return Err((
                "i_w".into(),
                format!(
                    "must be below I_b = {:.4} kg m² for M̄ to be positive definite",
                    self.i_b()
                ),
            ));
        }
        Ok(())
    }

    /// These parameters with the mismatch factors applied (what the plant simulates when the
    /// controllers assume `self`).
    pub fn mismatched(&self, mass: f64, inertia: f64) -> Self {
        Self {
            m_c: self.m_c * mass,
            i_bzz: self.i_bzz * inertia,
            i_wzz: self.i_wzz * inertia,
            i_w: self.i_w * inertia,
            ..self.clone()
        }
    }

    /// M̄(ψ) = SᵀMS = [[m + I_b tan²ψ / L², I_w tanψ / L], [I_w tanψ / L, I_w]] (eq. 3.5).
    pub fn m_bar(&self, psi: f64) -> Matrix2<f64> {
        let t = psi.tan();
        let l = self.l;
        Matrix2::new(
            self.m() + self.i_b() * t * t / (l * l),
            self.i_w * t / l,
            self.i_w * t / l,
            self.i_w,
        )
    }

    /// V̄(ψ, w) = Sᵀ(MṠ + VS) (eq. 3.5). Passive: V̄₁₁ = I_b w tanψ / (L² cos²ψ); printed:
    /// V̄₁₁ = (I_b w / cos²ψ − 2 I_c v tanψ) tanψ / L²; both V̄₂₁ = I_w w / (L cos²ψ), V̄·₂ = 0.
    pub fn v_bar(&self, psi: f64, v: f64, w: f64) -> Matrix2<f64> {
        let t = psi.tan();
        let c2 = psi.cos().powi(2);
        let l2 = self.l * self.l;
        let v11 = match self.coriolis {
            Coriolis::Passive => self.i_b() * w * t / (l2 * c2),
            Coriolis::Printed => (self.i_b() * w / c2 - 2.0 * self.i_c() * v * t) * t / l2,
        };
        Matrix2::new(v11, 0.0, self.i_w * w / (self.l * c2), 0.0)
    }

    /// B̄(ψ) = SᵀB = diag(1 + sin²ψ, 1) (eq. 3.5).
    pub fn b_bar(&self, psi: f64) -> Matrix2<f64> {
        Matrix2::new(1.0 + psi.sin().powi(2), 0.0, 0.0, 1.0)
    }

    /// Kinetic energy ½ ω̄ᵀ M̄ ω̄, J.
    pub fn energy(&self, psi: f64, omega: Vector2<f64>) -> f64 {
        0.5 * omega.dot(&(self.m_bar(psi) * omega))
    }

    /// ω̄̇ = M̄⁻¹ (B̄ τ + f − V̄ ω̄), with f a generalized force already in ω̄ coordinates
    /// (resistance, braking, disturbance × M̄).
    pub fn omega_dot(
        &self,
        psi: f64,
        omega: Vector2<f64>,
        tau: Vector2<f64>,
        f: Vector2<f64>,
    ) -> Vector2<f64> {
        let m = self.m_bar(psi);
        let rhs = self.b_bar(psi) * tau + f - self.v_bar(psi, omega[0], omega[1]) * omega;
        m.lu().solve(&rhs).unwrap_or_else(Vector2::zeros)
    }
}

/// q̇ = S(q) ω̄ (eq. 3.3–3.4), q = (x, y, φ, ψ).
pub fn q_dot(params: &VehicleParams, q: &Vector4<f64>, omega: &Vector2<f64>) -> Vector4<f64> {
    let (phi, psi) = (q[2], q[3]);
    Vector4::new(
        phi.cos() * omega[0],
        phi.sin() * omega[0],
        psi.tan() / params.l * omega[0],
        omega[1],
    )
}
