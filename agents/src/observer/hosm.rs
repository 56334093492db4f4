//! The high-order sliding-mode observer of chapter 3 (eq. 3.17–3.18, Davila et al. 2005): a
//! super-twisting observer on a car's own ω̄ = (v, w), from its measured ω̄ and steering angle and
//! the torque it commanded; its equivalent injection, low-pass filtered (replacing 3.21), times
//! M̄ (and B̄⁻¹) is the estimate Δϑ̂ of the additive actuator fault (3.22).
//!
//! **Model.** With the fault τ_f = τ_N + Δϑ (eq. 3.24) the reduced dynamics (3.5, 3.25) read
//! ω̄̇ = a(ψ, ω̄, τ_N) + d, a = M̄⁻¹(B̄ τ_N + f − V̄ ω̄) the nominal car (`scenario.vehicle`, f its
//! rolling resistance −rolling·v), d = M̄⁻¹ B̄ Δϑ + whatever the nominal model misses.
//!
//! **Observer (3.17–3.18 as implemented).** The print writes χ̇₁ = χ₂ = ω̄ and h = χ₂ (3.13),
//! which cannot all hold; what the car measures is ω̄ itself. So the observed state is ω̄ and the
//! second state of (3.17) is the unknown part of its derivative, which the super-twisting
//! correction integrates:
//!
//! ```text
//! ω̂̇ = a(ψ, ω̂, τ_N) + z₁ + ξ,   z₁ = K₁ |χ̃|^½ sign χ̃ + K₃ χ̃,   ξ̇ = z₂ = K₂ sign χ̃ + K₄ χ̃,
//! χ̃ = ω̄ − ω̂
//! ```
//!
//! component by component: with K₃ = K₄ = 0 exactly (3.18); with them, Moreno & Osorio's
//! generalised super-twisting algorithm (2008, the reference of the thesis' own Lyapunov proof).
//! Why the linear terms: in measurement noise the sign and the square root act as distortion
//! (|n|^½ is far larger than n for mm/s noise), whose low-frequency part passes straight into ξ;
//! the linear terms carry the observer near χ̃ = 0, where the noise lives, and the STA terms
//! still dominate far from it. On the sliding set χ̃ = χ̃̇ = 0 the continuous integral ξ equals the
//! equivalent injection z₂,eq = d (3.20; Shtessel et al. 2014, §3.2), i.e. it is the
//! low-frequency content of the switching signal that the print filters. Discretised at the
//! control period T_c: predict with a and ξ, then correct with the new innovation
//! (ω̂ += T_c z₁(χ̃), ξ += T_c z₂(χ̃)).
//!
//! **Filter (replaces 3.21).** F(s) = b_l / (1 − a s⁻¹ − … − a s⁻⁵) is not a low-pass filter:
//! multiplied out it is b_l s⁵ / (s⁵ − a s⁴ − … − a), whose gain tends to b_l at high frequency
//! and vanishes at DC, and with a = 0.24 its denominator has a root in the right half plane. In
//! its place: a second-order Butterworth low-pass on ξ, −3 dB at `cutoff_hz`, bilinear with the
//! cutoff prewarped. Butterworth for its flat passband: the sinusoidal severe fault of chapter 3
//! (2 rad/s) must come through at nearly its full size to cross the 65 % line even when the
//! cutoff is low (at 10 ms it is 0.58 Hz = 3.6 rad/s: 0.96 of the amplitude passes); its 4 %
//! step overshoot is far from that line for the 40 % partial fault.
//!
//! **Estimate (3.22).** Δϑ̂ = B̄(ψ)⁻¹ M̄(ψ) F(ξ): the print's ℓ(t) ∗ M̄ z₂,eq with the B̄⁻¹ the
//! fault's path through B̄ needs (B̄ = diag(1 + sin²ψ, 1)).
//!
//! **When the model cannot be trusted, the observer holds.** While the measured |ψ| is within
//! `stop_margin` of psi_max the stop's reaction (which the model does not have) acts on both
//! channels through M̄'s coupling; while the steering moves fast in a turn, the Coriolis force
//! (V̄ ω̄)₁ = I_b w tanψ v / (L² cos²ψ) it puts on the drive is large (over 1 N in a hard
//! manoeuvre, four times the drive's capacity) and a 10 % error in I_b alone passes for a fault.
//! While either holds (|(V̄ ω̄)₁| above `coupling_hold`), and for `warmup_s` after its first
//! sample (ω̂ starts on one noisy sample), the observer freezes ξ and its filter (ω̂ keeps
//! following the measurement through z₁): the estimate keeps its last value.

use nalgebra::Vector2;

use crate::control::channels::Channels;
use plant::VehicleParams;

/// Gains of the observer (per channel: drive v, steering w).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// K₁ of z₁ = K₁ |χ̃|^½ sign χ̃, ((m/s)^½/s, (rad/s)^½/s).
    pub k1: [f64; 2],
    /// K₂ of z₂ = K₂ sign χ̃, (m/s³, rad/s³): above the rate of change of the perturbation d.
    pub k2: [f64; 2],
    /// K₃ of the linear term K₃ χ̃ of z₁ (generalised super-twisting), 1/s.
    pub k3: [f64; 2],
    /// K₄ of the linear term K₄ χ̃ of z₂, 1/s².
    pub k4: [f64; 2],
    /// f_c, −3 dB cutoff of the Butterworth low-pass on ξ, Hz.
    pub cutoff_hz: f64,
    /// The observer holds while |ψ| ≥ psi_max − stop_margin, rad.
    pub stop_margin: f64,
    /// … and while the steering's Coriolis force on the drive, |(V̄ ω̂)₁|, exceeds this, N
    /// (the model's inertias are uncertain, and this force is where it shows most).
    pub coupling_hold: f64,
    /// … and for this long after the first sample, s: the observer's own start-up transient
    /// (ω̂ starts on one noisy sample).
    pub warmup_s: f64,
}

/// A second-order Butterworth low-pass (Q = 1/√2) on both channels, discretised by the bilinear
/// transform with its cutoff prewarped, so that the discrete filter has unit DC gain and exactly
/// −3 dB at the cutoff.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass2 {
    b: [f64; 3],
    a: [f64; 2],
    /// Direct form II transposed state.
    z: [Vector2<f64>; 2],
    y: Vector2<f64>,
}

impl LowPass2 {
    /// −3 dB cutoff `cutoff_hz` (Hz, below the Nyquist frequency 1 / (2 dt)) at sample period
    /// `dt` (s).
    pub fn new(cutoff_hz: f64, dt: f64) -> Self {
        let k = (std::f64::consts::PI * cutoff_hz * dt).tan();
        let r2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + r2 * k + k * k);
        let b0 = k * k * norm;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - r2 * k + k * k) * norm],
            z: [Vector2::zeros(); 2],
            y: Vector2::zeros(),
        }
    }

    /// Feed one sample; returns the output.
    pub fn step(&mut self, x: Vector2<f64>) -> Vector2<f64> {
        let y = x * self.b[0] + self.z[0];
        self.z[0] = x * self.b[1] - y * self.a[0] + self.z[1];
        self.z[1] = x * self.b[2] - y * self.a[1];
        self.y = y;
        y
    }

    /// The current output.
    pub fn output(&self) -> Vector2<f64> {
        self.y
    }

    /// Back to zero.
    pub fn reset(&mut self) {
        self.z = [Vector2::zeros(); 2];
        self.y = Vector2::zeros();
    }
}

/// What the observer says after a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// ω̂ = (v̂, ŵ), (m/s, rad/s).
    pub omega: Channels,
    /// χ̃ = ω̄ − ω̂ before the correction, (m/s, rad/s).
    pub innovation: Channels,
    /// ξ, the equivalent injection (unfiltered), (m/s², rad/s²).
    pub injection: Channels,
    /// Δϑ̂ = B̄⁻¹ M̄ F(ξ), the additive fault estimate (drive, steering), N·m (the model's units).
    pub fault: Channels,
    /// The observer held this step (steering at its stop, or the first sample).
    pub held: bool,
}

/// The super-twisting observer of one car; see the module documentation.
#[derive(Debug, Clone)]
pub struct Hosm {
    model: VehicleParams,
    gains: Gains,
    dt: f64,
    omega: Vector2<f64>,
    xi: Vector2<f64>,
    filter: LowPass2,
    /// ψ measured at the previous sample (None before the first).
    psi: Option<f64>,
    /// τ_N applied since the previous sample.
    tau: Vector2<f64>,
    /// Samples taken.
    samples: u64,
}

impl Hosm {
    /// The observer of a car with nominal parameters `model`, sampled every `dt` seconds.
    pub fn new(model: VehicleParams, gains: Gains, dt: f64) -> Self {
        Self {
            filter: LowPass2::new(gains.cutoff_hz, dt),
            model,
            gains,
            dt,
            omega: Vector2::zeros(),
            xi: Vector2::zeros(),
            psi: None,
            tau: Vector2::zeros(),
            samples: 0,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Forget everything, as before the first sample.
    pub fn reset(&mut self) {
        self.omega = Vector2::zeros();
        self.xi = Vector2::zeros();
        self.filter.reset();
        self.psi = None;
        self.tau = Vector2::zeros();
        self.samples = 0;
    }

    /// a(ψ, ω̄, τ) = M̄⁻¹(B̄ τ + f − V̄ ω̄) of the nominal car, f = (−rolling·v, 0).
    pub fn nominal_accel(&self, psi: f64, omega: Vector2<f64>, tau: Vector2<f64>) -> Vector2<f64> {
        let f = Vector2::new(-self.model.rolling * omega.x, 0.0);
        self.model.omega_dot(psi, omega, tau, f)
    }

    fn at_stop(&self, psi: f64) -> bool {
        psi.abs() >= self.model.psi_max - self.gains.stop_margin
    }

    /// Take the measurement `y` = (v, w) and steering angle `psi` of this sample; the torque
    /// given to [`Hosm::hold`] at the previous sample acted in between. (Inside, ω̄ is the
    /// model's column vector: M̄, V̄, B̄ act on it.)
    pub fn update(&mut self, y: Channels, psi: f64) -> Estimate {
        let y = y.to_vector();
        self.samples += 1;
        let Some(psi_prev) = self.psi else {
            self.omega = y;
            self.psi = Some(psi);
            return self.estimate(Vector2::zeros(), psi, true);
        };
        self.psi = Some(psi);
        let coupling = (self.model.v_bar(psi, y.x, y.y) * y).x.abs();
        let warming = (self.samples as f64) * self.dt < self.gains.warmup_s;
        let hold = warming
            || self.at_stop(psi_prev)
            || self.at_stop(psi)
            || coupling > self.gains.coupling_hold;
        let dt = self.dt;
        // Predict over the period with the model, the held torque and the injection.
        let a = self.nominal_accel(psi_prev, self.omega, self.tau);
        self.omega += (a + self.xi) * dt;
        // Correct with the innovation (3.18); while holding, ω̂ keeps following the measurement
        // through z₁ but ξ and its filter stand still.
        let e = y - self.omega;
        for j in 0..2 {
            let s = sign(e[j]);
            self.omega[j] +=
                dt * (self.gains.k1[j] * e[j].abs().sqrt() * s + self.gains.k3[j] * e[j]);
            if !hold {
                self.xi[j] += dt * (self.gains.k2[j] * s + self.gains.k4[j] * e[j]);
            }
        }
        if !hold {
            self.filter.step(self.xi);
        }
        self.estimate(e, psi, hold)
    }

    /// The torque τ_N commanded for the coming period (after saturation).
    pub fn hold(&mut self, tau: [f64; 2]) {
        self.tau = Vector2::new(tau[0], tau[1]);
    }

    fn estimate(&self, innovation: Vector2<f64>, psi: f64, held: bool) -> Estimate {
        let d = self.filter.output();
        let md = self.model.m_bar(psi) * d;
        let b = self.model.b_bar(psi);
        Estimate {
            omega: Channels::from_vector(self.omega),
            innovation: Channels::from_vector(innovation),
            injection: Channels::from_vector(self.xi),
            fault: Channels::new(md.x / b[(0, 0)], md.y / b[(1, 1)]),
            held,
        }
    }
}

/// sign as printed after eq. 3.28: 1, 0 or −1.
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// sig(x)^½ = |x|^½ sign x.
pub fn sig_sqrt(x: f64) -> f64 {
    x.abs().sqrt() * sign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector4;
    use plant::integrate::CarState;

    #[test]
    fn low_pass_is_butterworth() {
        let (fc, dt) = (2.0, 1e-3);
        let mut f = LowPass2::new(fc, dt);
        for _ in 0..20_000 {
            f.step(Vector2::new(1.0, -2.0));
        }
        assert_relative_eq!(f.output(), Vector2::new(1.0, -2.0), epsilon = 1e-9);
        // A sinusoid at f_c comes out at 1/√2 (the discretisation costs < 1 % at 1 kHz).
        let mut f = LowPass2::new(fc, dt);
        let w = 2.0 * std::f64::consts::PI * fc;
        let mut peak: f64 = 0.0;
        for k in 0..40_000 {
            let y = f.step(Vector2::new((w * k as f64 * dt).sin(), 0.0));
            if k > 20_000 {
                peak = peak.max(y.x.abs());
            }
        }
        assert_relative_eq!(peak, std::f64::consts::FRAC_1_SQRT_2, max_relative = 0.01);
        // A Butterworth's step overshoot: 4.3 %.
        let mut f = LowPass2::new(fc, dt);
        let mut max: f64 = 0.0;
        for _ in 0..5000 {
            max = max.max(f.step(Vector2::new(1.0, 0.0)).x);
        }
        assert_relative_eq!(max, 1.0432, epsilon = 2e-3);
        // At twice the cutoff: 1/√17 (−12.3 dB).
        let mut f = LowPass2::new(fc, dt);
        let mut peak: f64 = 0.0;
        for k in 0..40_000 {
            let y = f.step(Vector2::new((2.0 * w * k as f64 * dt).sin(), 0.0));
            if k > 20_000 {
                peak = peak.max(y.x.abs());
            }
        }
        assert_relative_eq!(peak, 1.0 / 17f64.sqrt(), max_relative = 0.01);
    }

    /// An injected additive drive fault, integrated by the plant's own RK4 (`plant::integrate`)
    /// on the plant's truth model, is recovered by the observer to within 2 % of its size.
    #[test]
    fn observer_recovers_a_known_injected_fault() {
        let model = VehicleParams::default();
        let dt = 1e-3;
        let gains = Gains {
            k1: [1.5, 15.0],
            k2: [0.5, 50.0],
            k3: [0.0; 2],
            k4: [0.0; 2],
            cutoff_hz: 2.0,
            stop_margin: 0.03,
            coupling_hold: 0.1,
            warmup_s: 0.5,
        };
        let mut obs = Hosm::new(model.clone(), gains, dt);
        let mut s = CarState {
            q: Vector4::new(0.0, 0.0, 0.0, 0.08),
            omega: Vector2::new(1.2, 0.0),
        };
        let fault = -0.1;
        let mut est = Channels::zeros();
        for k in 0..6000 {
            let t = k as f64 * dt;
            let o = obs.update(Channels::from_vector(s.omega), s.q[3]);
            est = o.fault;
            // A torque that keeps the car rolling, with a slow steering wiggle.
            let tau = [0.03 + 0.02 * (0.7 * t).sin(), 0.002 * (1.3 * t).sin()];
            obs.hold(tau);
            let applied = Vector2::new(tau[0] + if t >= 2.0 { fault } else { 0.0 }, tau[1]);
            let p = &model;
            s = plant::integrate::rk4_step(p, &s, t, dt, applied, |_, st: &CarState| {
                Vector2::new(-p.rolling * st.omega[0], 0.0)
            });
            if (1.0..2.0).contains(&t) {
                assert!(
                    o.fault.drive.abs() < 0.005,
                    "false estimate {} at {t}",
                    o.fault.drive
                );
            }
        }
        assert_relative_eq!(est.drive, fault, max_relative = 0.02);
        assert!(est.steering.abs() < 0.002, "{}", est.steering);
    }

    #[test]
    fn sign_and_sig() {
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-3.0), -1.0);
        assert_relative_eq!(sig_sqrt(-4.0), -2.0);
        assert_relative_eq!(sig_sqrt(9.0), 3.0);
    }
}
