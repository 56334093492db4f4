//! The super-twisting velocity loop of eq. 3.30 (Stage 2's controller).

use crate::control::channels::Channels;

use crate::observer::hosm::{sig_sqrt, sign};

/// The super-twisting velocity loop of eq. 3.30 on e = ω̄ − ω̄_d, per channel (v, w):
///
/// ```text
/// ū = ω̄̇_d − α sig(e)^½ − k₃ e − ν,   ν̇ = β sign e,   |ν| ≤ ν_max
/// ```
///
/// With k₃ = 0 it is the thesis' law; k₃ is the linear term of the generalised super-twisting
/// algorithm (Moreno & Osorio 2008). ν is bounded (clamping anti-windup): a drive that noise
/// keeps saturating leaves no room for conditional integration, which would starve ν.
#[derive(Debug, Clone, PartialEq)]
pub struct SuperTwisting {
    alpha: [f64; 2],
    beta: [f64; 2],
    k_lin: [f64; 2],
    limit: [f64; 2],
    nu: Channels,
}

impl SuperTwisting {
    /// Gains α, β, k₃ and the bound ν_max of the integral, per channel.
    pub fn new(alpha: [f64; 2], beta: [f64; 2], k_lin: [f64; 2], limit: [f64; 2]) -> Self {
        Self {
            alpha,
            beta,
            k_lin,
            limit,
            nu: Channels::zeros(),
        }
    }

    /// ū for the error `e` and feed-forward ω̄̇_d = `omega_dot_d`; then advances ν over one
    /// period `dt` (ν of this step already includes this period's increment).
    pub fn step(&mut self, e: Channels, omega_dot_d: Channels, dt: f64) -> Channels {
        for j in 0..2 {
            self.nu[j] =
                (self.nu[j] + dt * self.beta[j] * sign(e[j])).clamp(-self.limit[j], self.limit[j]);
        }
        Channels::from_fn(|j| {
            omega_dot_d[j] - self.alpha[j] * sig_sqrt(e[j]) - self.k_lin[j] * e[j] - self.nu[j]
        })
    }

    /// ν = β ∫ sign e.
    pub fn integral(&self) -> Channels {
        self.nu
    }

    /// ν = 0.
    pub fn reset(&mut self) {
        self.nu = Channels::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::dftfc::Conditions;
    use approx::assert_relative_eq;

    /// The closed loop of eq. 3.34, ė = −α sig(e)^½ + ε, ε̇ = −β sign e + γ̇, with the thesis'
    /// gains and a perturbation |γ̇| ≤ 0.9 inside conditions 3.32–3.33: e reaches 0 in finite
    /// time and stays there (to the sampling's accuracy), which a linear loop never does.
    #[test]
    fn super_twisting_reaches_zero_in_finite_time() {
        let dt = 1e-4;
        let gamma = |t: f64| 0.3 * (3.0 * t).sin(); // |γ̇| ≤ 0.9
        assert!(Conditions::check(3.4, 2.6, 0.9).eq_3_33);
        let tol = 1e-4;
        // From e(0) = (0.5, −0.8): the last instant |e| ≥ tol, and the largest |e| after 4 s.
        let run = |alpha: f64, k_lin: f64| {
            let mut sta = SuperTwisting::new([alpha; 2], [2.6; 2], [k_lin; 2], [10.0; 2]);
            let mut e = Channels::new(0.5, -0.8);
            let (mut last_out, mut late) = ([0.0_f64; 2], [0.0_f64; 2]);
            for k in 0..100_000 {
                let t = k as f64 * dt;
                // ė = ū − ω̄̇_d + γ(t) with ω̄̇_d = 0: the loop (3.27) with the exact model.
                let u = sta.step(e, Channels::zeros(), dt);
                e += (u + Channels::repeat(gamma(t))) * dt;
                for j in 0..2 {
                    if e[j].abs() >= tol {
                        last_out[j] = t;
                    }
                    if t > 4.0 {
                        late[j] = late[j].max(e[j].abs());
                    }
                }
            }
            (last_out, late, sta.integral()[0])
        };
        let (settled, late, nu) = run(3.4, 0.0);
        for j in 0..2 {
            assert!(
                settled[j] < 2.5,
                "channel {j}: |e| ≥ {tol} until {} s",
                settled[j]
            );
            assert!(
                late[j] < 1e-5,
                "channel {j}: |e| up to {} after 4 s",
                late[j]
            );
        }
        // ν has become the perturbation (eq. 3.34 with e ≡ 0: ε = γ).
        assert_relative_eq!(nu, gamma(10.0), epsilon = 2e-3);
        // A linear loop with the same gains (ū = −3.4 e − 2.6 ∫e) never gets there.
        let mut e: f64 = 0.5;
        let mut i = 0.0;
        let mut late_linear: f64 = 0.0;
        for k in 0..100_000 {
            let t = k as f64 * dt;
            i += e * dt;
            e += (-3.4 * e - 2.6 * i + gamma(t)) * dt;
            if t > 4.0 {
                late_linear = late_linear.max(e.abs());
            }
        }
        assert!(late_linear > 0.05, "{late_linear}");
    }
}
