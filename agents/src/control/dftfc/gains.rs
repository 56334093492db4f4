//! DFTFC's gains, and the gain conditions of Theorem 1 (eq. 3.32–3.33, 3.43–3.44) against the
//! fault rates a scenario injects.

use plant::Scenario;
use plant::scenario::{Control, FaultKind};

use super::NAME;
use crate::control::formation;
use crate::control::gains::{self, GainKey, Range, Reader};
use crate::error::GainsError;

/// Gains of `dftfc` proper, read from `[control.gains]` (every key optional). The keys of
/// [`formation::Gains`] are accepted beside them and configure Stage 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// α of eq. 3.30, (v, w) (1/s·(m/s)^½, …). Thesis: diag(3.4, 3.4).
    pub alpha: [f64; 2],
    /// β of eq. 3.30, (m/s³, rad/s³). Thesis: diag(2.6, 2.6).
    pub beta: [f64; 2],
    /// K₁ of the observer's z₁ (eq. 3.18), (v, w). Default (1.06, 33.5): 1.5 √K₂.
    pub obs_k1: [f64; 2],
    /// K₂ of the observer's z₂ (eq. 3.18), (v, w). Default (0.5, 500): above the rate of change
    /// of the perturbation each channel must follow (the 2 rad/s severe fault changes the drive's
    /// by 0.11 m/s³).
    pub obs_k2: [f64; 2],
    /// K₃ of the observer's linear term in z₁ (generalised STA), 1/s. Default (20, 56).
    pub obs_k3: [f64; 2],
    /// K₄ of the observer's linear term in z₂, 1/s². Default (200, 1600): with K₃ a linear
    /// bandwidth of 14 and 40 rad/s (ζ = 0.7), above the filter's.
    pub obs_k4: [f64; 2],
    /// −3 dB cutoff of the observer's low-pass (replaces eq. 3.21), Hz. Default: follows the
    /// control period, [`default_cutoff_hz`].
    pub filter_hz: Option<f64>,
    /// Residual threshold T of eq. 3.23 as a fraction of each channel's tau_max. Default:
    /// follows the control period, [`default_threshold`].
    pub threshold: Option<f64>,
    /// Algorithm 3.1: a fault above this fraction of the channel's capacity is severe
    /// (default 0.65).
    pub severe_fraction: f64,
    /// The estimate must stay above `severe_fraction` this long to classify severe, s
    /// (default 0.05).
    pub confirm_s: f64,
    /// A detected fault not severe after this long is classified partial, s (default 0.3).
    pub classify_s: f64,
    /// Below half the threshold for this long, a fault is over (`recovered`), s (default 1).
    pub clear_s: f64,
    /// How much of a partial fault's lost capacity the formation gives up in speed:
    /// κ = 1 − slowdown (1 − h) (default 0.5; 0 keeps the speed).
    pub slowdown: f64,
    /// Largest |κ̇|, 1/s (default 0.02: at 1.6 m/s, 0.032 m/s², 40 % of the drive).
    pub slow_rate: f64,
    /// Lowest κ (default 0.5).
    pub min_speed_factor: f64,
    /// A partial car broadcasts its health 1 − |Δϑ̂|/τ_max in steps of this (default 0.05),
    /// changed only when the estimate has moved by more than a step.
    pub health_step: f64,
    /// The observer holds while |ψ| ≥ psi_max − stop_margin, rad (default 0.03).
    pub stop_margin: f64,
    /// … and while the steering's Coriolis force on the drive exceeds this, N (default 0.1).
    pub coupling_hold: f64,
    /// `accommodated`: the car holds its slot within this, m (default 0.02) …
    pub hold_band_m: f64,
    /// … for this long, s (default 1).
    pub hold_s: f64,
    /// |β ∫ sign e| is bounded by this many times the channel's authority, tau_max₁ / m on the
    /// drive and tau_max₂ / I_w on the steering (default 2).
    pub integral_limit: f64,
    /// k₃ of the generalised super-twisting algorithm (Moreno & Osorio 2008, the reference of
    /// the thesis' proof): ū gets − k₃ e beside α sig(e)^½, (1/s, 1/s). Default (4, 40),
    /// Stage 1's K_v: the thesis' α, β then act on top of the nominal loop's bandwidth.
    pub k_lin: [f64; 2],
}

impl Default for Gains {
    fn default() -> Self {
        Self::read(&mut Reader::defaults(NAME))
    }
}

/// Default −3 dB cutoff of the observer's low-pass at control period `tc` (s), Hz:
/// 1.25 Hz · (T_c / 1 ms)^(−1/3). The noise of the estimate grows like √(T_c) f_c^(3/2) (white
/// speed noise sampled every T_c, differentiated and filtered), so this scaling keeps its noise
/// floor the same at every control period, at the cost of a slower estimate (0.58 Hz at 10 ms).
pub fn default_cutoff_hz(tc: f64) -> f64 {
    1.25 * (tc / 1e-3).powf(-1.0 / 3.0)
}

/// Default residual threshold at control period `tc` (s), fraction of tau_max: 0.2 at 1 ms,
/// rising to 0.25 at 10 ms and beyond (the filter's cutoff keeps the noise floor level, what
/// remains is the model mismatch during the drive's saturated transients).
pub fn default_threshold(tc: f64) -> f64 {
    (0.2 + 0.05 * ((tc / 1e-3).log10()).clamp(0.0, 1.0)).min(0.25)
}

impl Gains {
    /// Parses `control.gains`: keys of [`formation::Gains`] configure Stage 1, the rest this law;
    /// an unknown key is refused naming both sets.
    pub fn from_control(control: &Control) -> Result<(Self, formation::Gains), GainsError> {
        let (g, stage1) = gains::parse(NAME, control, Self::read_with_stage1)?;
        g.check()?;
        stage1.check(NAME)?;
        Ok((g, stage1))
    }

    /// Every key `dftfc` reads, with its default: its own, then Stage 1's.
    pub fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read_with_stage1)
    }

    /// This law's keys, then Stage 1's.
    fn read_with_stage1(r: &mut Reader) -> (Self, formation::Gains) {
        (Self::read(r), formation::Gains::read(r))
    }

    /// Reads this law's own keys with their defaults and ranges.
    pub fn read(r: &mut Reader) -> Self {
        Self {
            alpha: r.pair("alpha", [3.4, 3.4], Range::positive()),
            beta: r.pair("beta", [2.6, 2.6], Range::positive()),
            obs_k1: r.pair("obs_k1", [1.06, 33.5], Range::positive()),
            obs_k2: r.pair("obs_k2", [0.5, 500.0], Range::positive()),
            obs_k3: r.pair("obs_k3", [20.0, 56.0], Range::non_negative()),
            obs_k4: r.pair("obs_k4", [200.0, 1600.0], Range::non_negative()),
            filter_hz: r.optional_number("filter_hz", Range::positive()),
            threshold: r.optional_number("threshold", Range::positive()),
            severe_fraction: r.number("severe_fraction", 0.65, Range::positive()),
            confirm_s: r.number("confirm_s", 0.05, Range::non_negative()),
            classify_s: r.number("classify_s", 0.3, Range::non_negative()),
            clear_s: r.number("clear_s", 1.0, Range::non_negative()),
            slowdown: r.number("slowdown", 0.5, Range::closed(0.0, 1.0)),
            slow_rate: r.number("slow_rate", 0.02, Range::positive()),
            min_speed_factor: r.number("min_speed_factor", 0.5, Range::open_closed(0.0, 1.0)),
            health_step: r.number("health_step", 0.05, Range::positive()),
            stop_margin: r.number("stop_margin", 0.03, Range::non_negative()),
            coupling_hold: r.number("coupling_hold", 0.1, Range::non_negative()),
            hold_band_m: r.number("hold_band_m", 0.02, Range::positive()),
            hold_s: r.number("hold_s", 1.0, Range::non_negative()),
            integral_limit: r.number("integral_limit", 2.0, Range::positive()),
            k_lin: r.pair("k_lin", [4.0, 40.0], Range::non_negative()),
        }
    }

    /// What a range per key cannot say: the threshold lies below `severe_fraction`.
    fn check(&self) -> Result<(), GainsError> {
        if let Some(t) = self.threshold
            && t >= self.severe_fraction
        {
            return Err(gains::invalid(
                NAME,
                "threshold",
                format!(
                    "must lie below severe_fraction = {}, got {t}",
                    self.severe_fraction
                ),
            ));
        }
        Ok(())
    }

    /// The cutoff in use at control period `tc`, Hz.
    pub fn cutoff_hz(&self, tc: f64) -> f64 {
        self.filter_hz.unwrap_or_else(|| default_cutoff_hz(tc))
    }

    /// The threshold in use at control period `tc`, fraction of tau_max.
    pub fn threshold_at(&self, tc: f64) -> f64 {
        self.threshold.unwrap_or_else(|| default_threshold(tc))
    }

    /// Legal but doubtful settings for `scenario` (Stage 1's own warnings included), one
    /// sentence each, naming the key: the gain conditions of Theorem 1 (eq. 3.32–3.33 and
    /// 3.43–3.44) against the fault rates the scenario injects, and what re-assignment needs.
    pub fn warnings(&self, stage1: &formation::Gains, scenario: &Scenario) -> Vec<String> {
        let mut plain = scenario.clone();
        plain.control.baseline = false;
        let mut w = stage1.warnings(&plain);
        let model = &scenario.vehicle;
        let bound = fault_rate_bounds(scenario);
        for (j, name) in ["v (drive)", "w (steering)"].iter().enumerate() {
            let c = Conditions::check(self.alpha[j], self.beta[j], bound[j]);
            if !c.eq_3_32 {
                w.push(format!(
                    "alpha[{j}] = {}: eq. 3.32 needs α > 2√|γ̇| = {:.3} on {name} for the faults of this scenario \
                     (|γ̇| ≤ {:.4})",
                    self.alpha[j],
                    2.0 * bound[j].sqrt(),
                    bound[j]
                ));
            } else if !c.eq_3_33 {
                w.push(format!(
                    "beta[{j}] = {}: eq. 3.33 needs β > (K²+1)|γ̇|/(2K) = {:.3} on {name} (K = {:.2}, |γ̇| ≤ {:.4})",
                    self.beta[j], c.beta_min_3_33, c.k, bound[j]
                ));
            }
            if !c.eq_3_43_44 {
                w.push(format!(
                    "alpha[{j}], beta[{j}]: no b̄ satisfies eq. 3.43–3.44 on {name} (β must exceed {:.3})",
                    c.beta_min_3_44
                ));
            }
        }
        let tc = scenario.timing.control_period_s;
        if self.cutoff_hz(tc) * tc > 0.05 {
            w.push(format!(
                "filter_hz = {:.2}: above 5 % of the control rate 1/T_c, the discrete filter no longer \
                 matches its design",
                self.cutoff_hz(tc)
            ));
        }
        let alpha_noise = self.alpha[0] * scenario.noise.speed_mps.sqrt() * model.m();
        if alpha_noise > model.tau_max[0] {
            w.push(format!(
                "alpha[0] = {}: α √σ_v m = {alpha_noise:.2} N·m for the speed noise alone, more than the drive's {} N·m: \
                 the drive command will sit at its limits most of the time (the plant averages it)",
                self.alpha[0], model.tau_max[0]
            ));
        }
        let n = scenario.n_followers();
        let complete = scenario.followers.iter().all(|f| {
            scenario
                .followers
                .iter()
                .all(|g| g.id == f.id || scenario.adjacency(f.id, g.id) != 0.0)
        });
        if n > 1 && !complete {
            w.push(
                "graph: re-assignment (eq. 3.50) needs every follower to hear every other, or the cars \
                 may solve it on different data"
                    .into(),
            );
        }
        if !scenario.fading.is_empty() {
            w.push(
                "fading: faded positions differ from receiver to receiver, so the cars may re-assign \
                 differently (chapter 3 assumes clean links, Assumption 1)"
                    .into(),
            );
        }
        for (k, p) in scenario.formation.listed().iter().enumerate() {
            if p.size > n {
                w.push(format!(
                    "formation[{k}]: a pattern for {} cars in a team of {n}: never used",
                    p.size
                ));
            }
            for (a, s) in p.slots.iter().enumerate() {
                for t in &p.slots[a + 1..] {
                    let d = (s[0] - t[0]).hypot(s[1] - t[1]);
                    if d <= stage1.safety_radius {
                        w.push(format!(
                            "formation[{k}].slots: two slots {d:.2} m apart, inside safety_radius = {} m",
                            stage1.safety_radius
                        ));
                    }
                }
            }
        }
        w
    }
}

/// The bound |γ̇| of Theorem 1 per channel (v, w) for the faults `scenario` injects, in the
/// units of ω̄̈: |d/dt (M̄⁻¹ B̄ ϑ)| at ψ = 0, i.e. |ϑ̇|_max / m on the drive and |ϑ̇|_max / I_w on
/// the steering, taken before the observer compensates anything (Γ = 0, the worst case).
/// Additive ϑ = c + a e^(−λτ) + A sin(ωτ + φ) gives |ϑ̇| ≤ |a| λ + |A| ω; multiplicative γ(t)
/// gives |γ̇| tau_max. A constant fault's onset is a jump, not a rate: Theorem 1 restarts from the
/// state it leaves. Severe faults end in exclusion and are not counted.
pub fn fault_rate_bounds(scenario: &Scenario) -> [f64; 2] {
    let model = &scenario.vehicle;
    let inertia = [model.m(), model.i_w];
    let mut out = [0.0_f64; 2];
    for f in &scenario.faults {
        let s = &f.signal;
        let rate =
            s.exp_amplitude.abs() * s.exp_rate.abs() + s.sin_amplitude.abs() * s.sin_omega.abs();
        let j = f.channel.index();
        let torque_rate = match f.kind {
            FaultKind::Additive => rate,
            FaultKind::Multiplicative => rate * model.tau_max[j],
            FaultKind::Severe => 0.0,
        };
        out[j] = out[j].max(torque_rate / inertia[j]);
    }
    out
}

/// Theorem 1's gain conditions for one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// Eq. 3.32: α > 2 √|γ̇|.
    pub eq_3_32: bool,
    /// Eq. 3.33: β > (K² + 1)|γ̇| / (2K) with b̄ = √|γ̇|, K = α/√|γ̇| − 2 (so α − 2b̄ = K √|γ̇|).
    pub eq_3_33: bool,
    /// K of eq. 3.33 (∞ when |γ̇| = 0).
    pub k: f64,
    /// The right-hand side of eq. 3.33.
    pub beta_min_3_33: f64,
    /// Eq. 3.43–3.44 for some b̄ > 0: α > 2b̄ and β > ½ b̄(α − 2b̄) + γ̇² / (2b̄(α − 2b̄)).
    pub eq_3_43_44: bool,
    /// The smallest β for which some b̄ satisfies 3.43–3.44.
    pub beta_min_3_44: f64,
}

impl Conditions {
    /// Checks α, β against the perturbation-rate bound `gamma_dot` ≥ 0.
    pub fn check(alpha: f64, beta: f64, gamma_dot: f64) -> Self {
        let l = gamma_dot.abs();
        let root = l.sqrt();
        let eq_3_32 = alpha > 2.0 * root;
        let (k, beta_min_3_33) = if l == 0.0 {
            (f64::INFINITY, 0.0)
        } else {
            let k = alpha / root - 2.0;
            (
                k,
                if k > 0.0 {
                    (k * k + 1.0) * l / (2.0 * k)
                } else {
                    f64::INFINITY
                },
            )
        };
        // 3.44 over x = b̄(α − 2b̄) ∈ (0, α²/8]: ½x + γ̇²/(2x) is smallest at x = |γ̇| when it is
        // reachable, else at x = α²/8.
        let x_max = alpha * alpha / 8.0;
        let beta_min_3_44 = if alpha <= 0.0 {
            f64::INFINITY
        } else if l == 0.0 {
            0.0
        } else if l <= x_max {
            l
        } else {
            0.5 * x_max + l * l / (2.0 * x_max)
        };
        Self {
            eq_3_32,
            eq_3_33: eq_3_32 && beta > beta_min_3_33,
            k,
            beta_min_3_33,
            eq_3_43_44: beta > beta_min_3_44,
            beta_min_3_44,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control;
    use crate::control::dftfc::tests::scenario;
    use approx::assert_relative_eq;

    #[test]
    fn gains_of_both_stages_parse_and_unknown_keys_are_named() {
        let s = scenario("[control.gains]\nk_c = [1.0, 1.5]\nalpha = [3.0, 3.0]\n");
        let (g, stage1) = Gains::from_control(&s.control).unwrap();
        assert_eq!((g.alpha, stage1.k_c), ([3.0, 3.0], [1.0, 1.5]));
        let s = scenario("[control.gains]\nalpah = [3.0, 3.0]\n");
        match Gains::from_control(&s.control).unwrap_err() {
            GainsError::UnknownKey { key, known, .. } => {
                assert_eq!(key, "alpah");
                assert!(known.contains(&"alpha") && known.contains(&"k_c"));
            }
            e => panic!("{e:?}"),
        }
        let s = scenario("[control.gains]\nlook_ahead = -1.0\n");
        assert!(matches!(
            Gains::from_control(&s.control),
            Err(GainsError::Invalid { key, .. }) if key == "look_ahead"
        ));
        let s = scenario("[control.gains]\nthreshold = 0.7\n");
        assert!(matches!(
            Gains::from_control(&s.control),
            Err(GainsError::Invalid { key, .. }) if key == "threshold"
        ));
    }

    /// Theorem 1's conditions: eq. 3.32–3.33 with b̄ = √|γ̇|, and 3.43–3.44 for the best b̄.
    #[test]
    fn gain_conditions_of_theorem_1() {
        // A constant fault (|γ̇| = 0): any positive gains.
        let c = Conditions::check(3.4, 2.6, 0.0);
        assert!(c.eq_3_32 && c.eq_3_33 && c.eq_3_43_44);
        // Chapter 3's severe fault: 0.18 sin 2t on a 3.22 kg car, |γ̇| ≤ 0.112 m/s³.
        let l = 0.18 * 2.0 / 3.22;
        let c = Conditions::check(3.4, 2.6, l);
        assert!(c.eq_3_32 && c.eq_3_33 && c.eq_3_43_44, "{c:?}");
        let k = 3.4 / l.sqrt() - 2.0;
        assert_relative_eq!(c.k, k, epsilon = 1e-12);
        assert_relative_eq!(
            c.beta_min_3_33,
            (k * k + 1.0) * l / (2.0 * k),
            epsilon = 1e-12
        );
        // 3.44 at b̄ = √|γ̇| is 3.33, so the best b̄ needs no more.
        assert!(c.beta_min_3_44 <= c.beta_min_3_33 + 1e-12);
        // α too small for the rate: 3.32 fails (and 3.33 with it).
        let c = Conditions::check(0.5, 2.6, l);
        assert!(!c.eq_3_32 && !c.eq_3_33);
        // β too small: 3.33 and 3.44 fail.
        let c = Conditions::check(3.4, 0.05, l);
        assert!(c.eq_3_32 && !c.eq_3_33 && !c.eq_3_43_44, "{c:?}");
        // 3.43–3.44 checked by brute force over b̄ against the closed form.
        for (a, b, l) in [
            (3.4, 2.6, 0.112),
            (1.0, 0.3, 0.2),
            (0.6, 0.5, 0.3),
            (2.0, 0.12, 0.1),
        ] {
            let c = Conditions::check(a, b, l);
            let holds = (1..2000).map(|i| i as f64 * a / 4000.0).any(|bb: f64| {
                let x = bb * (a - 2.0 * bb);
                a > 2.0 * bb && b > 0.5 * x + l * l / (2.0 * x)
            });
            assert_eq!(c.eq_3_43_44, holds, "α {a} β {b} |γ̇| {l}: {c:?}");
        }
    }

    #[test]
    fn a_scenario_that_violates_the_conditions_is_warned_about() {
        // A fast sinusoidal drive fault: |ϑ̇| = 0.2 × 100 = 20 N·m/s, |γ̇| = 6.2 m/s³ > (α/2)².
        let s = scenario(
            "[[faults]]\nvehicle = 1\nchannel = \"drive\"\nkind = \"additive\"\nstart_s = 5.0\n\
             signal = { sin_amplitude = 0.2, sin_omega = 100.0 }\n",
        );
        let bounds = fault_rate_bounds(&s);
        assert_relative_eq!(bounds[0], 20.0 / s.vehicle.m(), epsilon = 1e-12);
        assert_eq!(bounds[1], 0.0);
        let w = control::validate(&s).unwrap();
        assert!(
            w.iter()
                .any(|w| w.contains("alpha[0]") && w.contains("3.32")),
            "{w:?}"
        );
        // The thesis' own experiment does not.
        let s = scenario(
            "[[faults]]\nvehicle = 2\nchannel = \"drive\"\nkind = \"additive\"\nstart_s = 12.0\n\
             signal = { sin_amplitude = -0.18, sin_omega = 2.0 }\n",
        );
        assert!(
            control::validate(&s)
                .unwrap()
                .iter()
                .all(|w| !w.contains("eq. 3."))
        );
    }
}
