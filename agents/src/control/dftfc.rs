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

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Point2, Vector2};
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::{Broadcast, EventKind, LEADER, Level, VehicleId};
use plant::scenario::{Control, FaultKind, LeaderKind, Path2, Pattern};

use super::formation::{self, Formation};
use super::gains::{self, GainKey, Range, Reader};
use super::{Input, Law, LawEvent, Neighbour, Output};
use crate::assignment::{self, Assignment};
use crate::error::GainsError;
use crate::observer::hosm::{self, Hosm, sig_sqrt, sign};
use crate::reference::evaluate;

/// `control.law` name of this law.
pub const NAME: &str = "dftfc";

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
        let mut r = Reader::new(NAME, control);
        let g = Self::read(&mut r);
        let stage1 = formation::Gains::read(&mut r);
        r.finish()?;
        g.check()?;
        stage1.check(NAME)?;
        Ok((g, stage1))
    }

    /// Every key `dftfc` reads, with its default: its own, then Stage 1's.
    pub fn keys() -> Vec<GainKey> {
        let mut r = Reader::defaults(NAME);
        Self::read(&mut r);
        formation::Gains::read(&mut r);
        r.keys().to_vec()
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
        for (k, p) in scenario.formation.iter().enumerate() {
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
    nu: Vector2<f64>,
}

impl SuperTwisting {
    /// Gains α, β, k₃ and the bound ν_max of the integral, per channel.
    pub fn new(alpha: [f64; 2], beta: [f64; 2], k_lin: [f64; 2], limit: [f64; 2]) -> Self {
        Self {
            alpha,
            beta,
            k_lin,
            limit,
            nu: Vector2::zeros(),
        }
    }

    /// ū for the error `e` and feed-forward ω̄̇_d = `omega_dot_d`; then advances ν over one
    /// period `dt` (ν of this step already includes this period's increment).
    pub fn step(&mut self, e: Vector2<f64>, omega_dot_d: Vector2<f64>, dt: f64) -> Vector2<f64> {
        for j in 0..2 {
            self.nu[j] =
                (self.nu[j] + dt * self.beta[j] * sign(e[j])).clamp(-self.limit[j], self.limit[j]);
        }
        Vector2::from_fn(|j, _| {
            omega_dot_d[j] - self.alpha[j] * sig_sqrt(e[j]) - self.k_lin[j] * e[j] - self.nu[j]
        })
    }

    /// ν = β ∫ sign e.
    pub fn integral(&self) -> Vector2<f64> {
        self.nu
    }

    /// ν = 0.
    pub fn reset(&mut self) {
        self.nu = Vector2::zeros();
    }
}

/// Where a car is in Algorithm 3.1.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Diagnosis {
    /// r = 0.
    Healthy,
    /// r = 1 since `at`, not classified yet.
    Detected { at: f64 },
    /// Classified partial at `at`: accommodating.
    Partial { at: f64 },
    /// Severe: motors off, out of the formation, since `at`.
    Excluded { at: f64 },
}

impl Diagnosis {
    fn code(self) -> f64 {
        match self {
            Self::Healthy => 0.0,
            Self::Detected { .. } => 1.0,
            Self::Partial { .. } => 2.0,
            Self::Excluded { .. } => 3.0,
        }
    }
}

/// The DFTFC law of one follower; see the module documentation.
#[derive(Debug, Clone)]
pub struct Dftfc {
    me: VehicleId,
    gains: Gains,
    model: VehicleParams,
    path: Path2,
    patterns: Vec<Pattern>,
    baseline: bool,
    stage1: Formation,
    observer: Hosm,
    /// T_c, s.
    period: f64,
    /// T (fraction of tau_max) of eq. 3.23 at this control period.
    threshold: f64,
    /// The super-twisting loop (eq. 3.30) with its integral.
    sta: SuperTwisting,
    diagnosis: Diagnosis,
    severe_since: Option<f64>,
    clear_since: Option<f64>,
    in_band_since: Option<f64>,
    accommodated: bool,
    /// Δϑ̂ as last estimated (held while the observer holds), N·m.
    fault: Vector2<f64>,
    /// θ, κ = θ̇ and κ̇ of the previous tick: the virtual vehicle's time scale.
    theta: f64,
    kappa: f64,
    kappa_rate: f64,
    /// Every follower's slot offset (leader frame), as last assigned, and at t = 0.
    offsets: BTreeMap<VehicleId, [f64; 2]>,
    initial_offsets: BTreeMap<VehicleId, [f64; 2]>,
    slot: i32,
    /// The last broadcast heard from each neighbour (positions divided by δ*).
    heard: BTreeMap<VehicleId, Broadcast>,
    /// Cars known to be excluded.
    excluded: BTreeSet<VehicleId>,
    /// This car's position and health as it broadcast them at the previous tick.
    own_prev: Option<([f64; 2], f64)>,
    health: f64,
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
            threshold: gains.threshold_at(tc),
            gains,
            model: scenario.vehicle.clone(),
            path: scenario.leader.path.clone(),
            patterns: scenario.formation.clone(),
            baseline,
            stage1,
            observer,
            period: tc,
            sta,
            diagnosis: Diagnosis::Healthy,
            severe_since: None,
            clear_since: None,
            in_band_since: None,
            accommodated: false,
            fault: Vector2::zeros(),
            theta: 0.0,
            kappa: 1.0,
            kappa_rate: 0.0,
            initial_offsets: offsets.clone(),
            offsets,
            slot: me as i32 - 1,
            heard: BTreeMap::new(),
            excluded: BTreeSet::new(),
            own_prev: None,
            health: 1.0,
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
        self.threshold
    }

    /// The observer.
    pub fn observer(&self) -> &Hosm {
        &self.observer
    }

    fn reset_with(&mut self, tc: f64) {
        self.stage1.reset();
        self.observer.reset();
        self.sta.reset();
        self.diagnosis = Diagnosis::Healthy;
        self.severe_since = None;
        self.clear_since = None;
        self.in_band_since = None;
        self.accommodated = false;
        self.fault = Vector2::zeros();
        // θ of "tick −1": the first tick's virtual vehicle is the path at t = 0.
        self.theta = -tc;
        self.kappa = 1.0;
        self.kappa_rate = 0.0;
        self.offsets = self.initial_offsets.clone();
        self.slot = self.me as i32 - 1;
        self.heard.clear();
        self.excluded.clear();
        self.own_prev = None;
        self.health = 1.0;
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

    /// Algorithm 3.1 lines 2–11 on the estimate of this tick; returns true when the fault has
    /// just been classified severe.
    fn diagnose(&mut self, t: f64, fault: Vector2<f64>, events: &mut Vec<LawEvent>) -> bool {
        let tm = self.model.tau_max;
        let frac = [fault.x.abs() / tm[0], fault.y.abs() / tm[1]];
        let worst = usize::from(frac[1] > frac[0]);
        let names = ["drive", "steering"];
        let over = frac[worst] > self.threshold;
        let severe = frac[worst] > self.gains.severe_fraction;
        let pct = |x: f64| 100.0 * x;
        let ev = |kind, level, value: f64, message: String| LawEvent {
            kind,
            level,
            channel: Some(worst),
            value,
            message,
        };
        match self.diagnosis {
            Diagnosis::Healthy => {
                if over {
                    self.diagnosis = Diagnosis::Detected { at: t };
                    self.severe_since = None;
                    self.clear_since = None;
                    events.push(ev(
                        EventKind::Detected,
                        Level::Warning,
                        fault[worst],
                        format!(
                            "residual r = 1: fault estimate {:.3} N·m on the {} ({:.0} % of capacity, threshold {:.0} %)",
                            fault[worst],
                            names[worst],
                            pct(frac[worst]),
                            pct(self.threshold)
                        ),
                    ));
                }
            }
            Diagnosis::Detected { at } | Diagnosis::Partial { at } => {
                if severe {
                    let since = *self.severe_since.get_or_insert(t);
                    if t - since >= self.gains.confirm_s - 1e-9 {
                        self.diagnosis = Diagnosis::Excluded { at: t };
                        events.push(ev(
                            EventKind::Classified,
                            Level::Error,
                            frac[worst],
                            format!(
                                "severe fault: {:.3} N·m on the {} is {:.0} % of capacity (> {:.0} %)",
                                fault[worst],
                                names[worst],
                                pct(frac[worst]),
                                pct(self.gains.severe_fraction)
                            ),
                        ));
                        events.push(ev(
                            EventKind::Excluded,
                            Level::Error,
                            frac[worst],
                            "motors off: leaving the formation, broadcasting health 0".into(),
                        ));
                        return true;
                    }
                } else {
                    self.severe_since = None;
                }
                if matches!(self.diagnosis, Diagnosis::Detected { .. })
                    && t - at >= self.gains.classify_s - 1e-9
                {
                    self.diagnosis = Diagnosis::Partial { at: t };
                    events.push(ev(
                        EventKind::Classified,
                        Level::Warning,
                        frac[worst],
                        format!(
                            "partial fault: {:.3} N·m on the {} is {:.0} % of capacity (≤ {:.0} %): accommodating, \
                             staying in formation",
                            fault[worst],
                            names[worst],
                            pct(frac[worst]),
                            pct(self.gains.severe_fraction)
                        ),
                    ));
                }
                if frac[0].max(frac[1]) < 0.5 * self.threshold {
                    let since = *self.clear_since.get_or_insert(t);
                    if t - since >= self.gains.clear_s - 1e-9 {
                        self.diagnosis = Diagnosis::Healthy;
                        self.accommodated = false;
                        events.push(ev(
                            EventKind::Recovered,
                            Level::Info,
                            fault[worst],
                            "fault estimate back below the threshold: compensation off".into(),
                        ));
                    }
                } else {
                    self.clear_since = None;
                }
            }
            Diagnosis::Excluded { .. } => {}
        }
        false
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
            fault_estimate: [self.fault.x, self.fault.y],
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

impl Law for Dftfc {
    fn step(&mut self, input: &Input) -> Output {
        if self.baseline {
            return self.baseline_step(input);
        }
        if matches!(self.diagnosis, Diagnosis::Excluded { .. }) {
            return self.excluded_output(input, Vec::new());
        }
        let m = input.meas;
        let (t, dt) = (input.t, input.dt);
        let mut events = Vec::new();

        // 1. What the team broadcast at the previous tick.
        for n in input.neighbours {
            if n.fresh {
                self.heard.insert(n.id, n.state.unfaded(n.delta_mean));
            }
        }
        let newly: Vec<VehicleId> = self
            .heard
            .iter()
            .filter(|(id, b)| b.health <= 0.0 && !self.excluded.contains(id))
            .map(|(id, _)| *id)
            .collect();

        // 2. Re-assignment on the data of the previous tick.
        let lead = self.virtual_vehicle();
        let mut solved = None;
        if !newly.is_empty() {
            self.excluded.extend(newly.iter().copied());
            match self.reassign(t, &lead) {
                Some(a) => {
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
                    solved = Some(a);
                }
                None => events.push(LawEvent {
                    kind: EventKind::Warning,
                    level: Level::Warning,
                    channel: None,
                    value: 0.0,
                    message: format!(
                        "vehicle(s) {newly:?} excluded, but not every healthy car's position is known: slots kept"
                    ),
                }),
            }
        }

        // 3. The virtual vehicle's time scale for the next tick.
        self.theta += self.kappa * dt;
        let kappa_used = self.kappa;
        self.update_speed_factor(dt);

        // 4. Stage 1 on the time-scaled virtual vehicle and the assigned slots.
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
        let (out1, stage1) = self.stage1.step_with_diagnostics(&Input {
            offset,
            leader: Some(&leader),
            neighbours: &neighbours,
            ..*input
        });
        events.extend(out1.events.iter().cloned());
        let (v_d, w_d, vdot_d) = (stage1.v_d, stage1.w_d, stage1.vdot_d);
        let err = (stage1.err_along, stage1.err_cross);

        // 5. The observer.
        let est = self.observer.update(Vector2::new(m.v, m.w), m.psi);
        if !est.held {
            self.fault = est.fault;
        }

        // 6. Residual, severity, accommodation.
        if err.0.hypot(err.1) <= self.gains.hold_band_m {
            self.in_band_since.get_or_insert(t);
        } else {
            self.in_band_since = None;
        }
        if !est.held && self.diagnose(t, self.fault, &mut events) {
            self.health = 0.0;
            return self.excluded_output(input, events);
        }
        let residual = matches!(
            self.diagnosis,
            Diagnosis::Detected { .. } | Diagnosis::Partial { .. }
        );
        if let Diagnosis::Partial { .. } = self.diagnosis
            && !self.accommodated
            && self
                .in_band_since
                .is_some_and(|s| t - s >= self.gains.hold_s - 1e-9)
        {
            self.accommodated = true;
            let tm = self.model.tau_max;
            let worst = usize::from(self.fault.y.abs() / tm[1] > self.fault.x.abs() / tm[0]);
            events.push(LawEvent {
                kind: EventKind::Accommodated,
                level: Level::Info,
                channel: Some(worst),
                value: self.fault[worst],
                message: format!(
                    "fault compensated (Γ = {:.3} N·m on the {}): on the slot within {} m for {} s",
                    self.fault[worst],
                    ["drive", "steering"][worst],
                    self.gains.hold_band_m,
                    self.gains.hold_s
                ),
            });
        }
        let gamma = if residual {
            self.fault
        } else {
            Vector2::zeros()
        };
        self.health = match self.diagnosis {
            Diagnosis::Partial { .. } => {
                let tm = self.model.tau_max;
                let h = 1.0 - (self.fault.x.abs() / tm[0]).max(self.fault.y.abs() / tm[1]);
                // Broadcast in steps of `health_step`, moved only when the estimate has moved
                // more than a step from it: the team's time scale must not follow the estimate's
                // noise.
                let q = self.gains.health_step;
                let stepped = ((h / q).round() * q).clamp(q, 1.0 - q);
                if self.health >= 1.0 || (h - self.health).abs() > q {
                    stepped
                } else {
                    self.health
                }
            }
            _ => 1.0,
        };

        // 7. Super-twisting torque (eq. 3.29–3.30), B̄⁻¹ included, with Γ (3.31).
        let psi = m.psi;
        let omega = est.omega;
        let e = omega - Vector2::new(v_d, w_d);
        let m_bar = self.model.m_bar(psi);
        let b = self.model.b_bar(psi);
        let f = Vector2::new(-self.model.rolling * omega.x, 0.0);
        let coriolis = self.model.v_bar(psi, omega.x, omega.y) * omega;
        let u = self.sta.step(e, Vector2::new(vdot_d, 0.0), dt);
        let nu = self.sta.integral();
        let force = m_bar * u + coriolis - f;
        let raw = [force.x / b[(0, 0)], force.y / b[(1, 1)]];
        let tm = self.model.tau_max;
        // What the motor should deliver, within its capacity; then the command that delivers it
        // with the estimated fault, within the capacity too (so that the plant never clips
        // τ_N + Δϑ, which would bias the estimate).
        let tau = [
            (raw[0].clamp(-tm[0], tm[0]) - gamma.x).clamp(-tm[0], tm[0]),
            (raw[1].clamp(-tm[1], tm[1]) - gamma.y).clamp(-tm[1], tm[1]),
        ];
        let saturated =
            f64::from(u8::from(raw[0].abs() > tm[0]) + 2 * u8::from(raw[1].abs() > tm[1]));
        self.observer.hold(tau);
        self.own_prev = Some(([m.x, m.y], self.health));

        let mut out = Output {
            tau,
            motors_on: true,
            health: self.health,
            fault_estimate: [self.fault.x, self.fault.y],
            slot: self.slot,
            reference: out1.reference,
            events,
            assignment: solved,
            ..Default::default()
        };
        let diag = Diagnostics {
            err_along: err.0,
            err_cross: err.1,
            v_d,
            w_d,
            vdot_d,
            v_hat: omega.x,
            w_hat: omega.y,
            e_v: e.x,
            e_w: e.y,
            sta_int_v: nu.x,
            sta_int_w: nu.y,
            tau_drive: raw[0],
            tau_steer: raw[1],
            saturated,
            innov_v: est.innovation.x,
            innov_w: est.innovation.y,
            inj_v: est.injection.x,
            inj_w: est.injection.y,
            residual: f64::from(u8::from(residual)),
            severity: self.diagnosis.code(),
            gamma_drive: gamma.x,
            gamma_steer: gamma.y,
            speed_factor: kappa_used,
            min_distance: stage1.min_distance,
        };
        out.diag = diag.to_wire();
        out
    }

    fn reset(&mut self) {
        self.reset_with(self.period);
    }

    fn name(&self) -> &'static str {
        NAME
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{self, build};
    use crate::runtime::Agent;
    use approx::assert_relative_eq;
    use plant::Sim;
    use plant::bus::{Event, LinkSample, MAX_DIAG, Measured};
    use std::path::Path;

    fn scenario(extra: &str) -> Scenario {
        let text = format!(
            r#"
            name = "dftfc-test"
            duration_s = 25.0
            [noise]
            position_m = 0.002
            angle_rad = 0.002
            speed_mps = 0.005
            steer_rate_radps = 0.02
            [mismatch]
            mass = 1.1
            inertia = 1.1
            [leader.path]
            kind = "circle"
            speed = 1.35
            omega = 0.5
            start = [0.0, -2.7]
            [[followers]]
            id = 1
            offset = [0.0, 0.5]
            initial = {{ x = -0.05, y = -2.15, phi_deg = 2.0, v = 1.1 }}
            [[followers]]
            id = 2
            offset = [0.0, -0.5]
            initial = {{ x = 0.05, y = -3.25, phi_deg = -2.0, v = 1.6 }}
            [control]
            law = "dftfc"
            {extra}
            "#
        );
        let s = Scenario::parse(&text, Path::new("t.toml")).expect("parses");
        s.validate(Path::new("t.toml")).expect("valid");
        s
    }

    /// The plant's physics and the agents' runtime in one loop, over clean links: every event
    /// the laws emit.
    fn run(s: &Scenario) -> Vec<Event> {
        let mut sim = Sim::new(s);
        let mut agents: Vec<Agent> = s
            .vehicle_ids()
            .into_iter()
            .map(|id| Agent::new(s, id).expect("builds"))
            .collect();
        let links = s.links();
        let mut events = Vec::new();
        for k in 0..s.ticks() {
            let meas: Vec<Measured> = sim.measurements();
            let mut sent = Vec::with_capacity(agents.len());
            for (id, a) in agents.iter_mut().enumerate() {
                let (o, ev, _) = a.step(k, meas[id]);
                if sim.simulated(id as u32) {
                    sim.set_command(id as u32, o.tau, o.motors_on != 0);
                }
                events.extend(ev);
                sent.push(o.state);
            }
            let samples: Vec<LinkSample> = links
                .iter()
                .map(|&(from, to)| LinkSample {
                    from,
                    to,
                    valid: 1,
                    delta: 1.0,
                    delta_mean: 1.0,
                    sent: sent[from as usize],
                    received: sent[from as usize],
                    ..Default::default()
                })
                .collect();
            for a in agents.iter_mut() {
                a.hear(k, &samples);
            }
            events.extend(sim.step());
        }
        events
    }

    #[test]
    fn thesis_gains_are_the_defaults() {
        let s = scenario("");
        let (g, stage1) = Gains::from_control(&s.control).unwrap();
        assert_eq!((g.alpha, g.beta), ([3.4, 3.4], [2.6, 2.6]));
        assert_eq!((stage1.k_c, stage1.k_o), ([2.0, 2.0], [0.5, 0.5]));
        assert_eq!(g.severe_fraction, 0.65);
        assert_eq!(build(&s, 1).unwrap().name(), NAME);
        assert_eq!(control::diagnostic_names(NAME).len(), DIAGNOSTICS.len());
        assert!(DIAGNOSTICS.len() <= MAX_DIAG);
        // The one warning the thesis' gains get on this drive: noise saturates it.
        let w = control::validate(&s).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("alpha[0] = 3.4"), "{w:?}");
        let quiet = scenario("[control.gains]\nalpha = [0.5, 3.4]\n");
        assert!(control::validate(&quiet).unwrap().is_empty());
    }

    #[test]
    fn filter_and_threshold_follow_the_control_period() {
        assert_relative_eq!(default_cutoff_hz(1e-3), 1.25);
        assert_relative_eq!(
            default_cutoff_hz(1e-2),
            1.25 / 10f64.cbrt(),
            epsilon = 1e-12
        );
        assert_relative_eq!(default_threshold(1e-3), 0.2);
        assert_relative_eq!(default_threshold(1e-2), 0.25);
        assert_relative_eq!(default_threshold(1e-4), 0.2);
        let s = scenario("[control.gains]\nfilter_hz = 0.8\nthreshold = 0.3\n");
        let law = Dftfc::new(&s, 1).unwrap();
        assert_eq!(law.observer().gains().cutoff_hz, 0.8);
        assert_eq!(law.threshold(), 0.3);
    }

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
            let mut e = Vector2::new(0.5, -0.8);
            let (mut last_out, mut late) = ([0.0_f64; 2], [0.0_f64; 2]);
            for k in 0..100_000 {
                let t = k as f64 * dt;
                // ė = ū − ω̄̇_d + γ(t) with ω̄̇_d = 0: the loop (3.27) with the exact model.
                let u = sta.step(e, Vector2::zeros(), dt);
                e += (u + Vector2::repeat(gamma(t))) * dt;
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

    /// Fault-free cars, noise and model mismatch on, at 1 ms and 10 ms: no alarm, nobody
    /// excluded, no re-assignment.
    #[test]
    fn fault_free_cars_raise_no_alarm() {
        for tc in [0.001, 0.01] {
            let s = scenario(&format!("[timing]\ncontrol_period_s = {tc}\n"));
            let bad: Vec<String> = run(&s)
                .iter()
                .filter(|e| {
                    matches!(
                        e.event_kind(),
                        EventKind::Detected
                            | EventKind::Classified
                            | EventKind::Excluded
                            | EventKind::Reassigned
                    )
                })
                .map(|e| format!("{} at {:.3}: {}", e.event_kind().name(), e.t, e.message()))
                .collect();
            assert!(bad.is_empty(), "T_c = {tc}: {bad:?}");
        }
    }

    /// Every healthy car solves the re-assignment on the same broadcasts and reaches the same
    /// answer; the excluded car is left out and the pattern for the new size is used.
    #[test]
    fn every_healthy_car_reaches_the_same_assignment() {
        let text = r#"
            name = "four"
            duration_s = 1.0
            [leader.path]
            kind = "circle"
            speed = 1.35
            omega = 0.5
            start = [0.0, -2.7]
            [[followers]]
            id = 1
            offset = [0.6, 0.0]
            [[followers]]
            id = 2
            offset = [0.0, 0.6]
            [[followers]]
            id = 3
            offset = [0.0, -0.6]
            [[followers]]
            id = 4
            offset = [-0.6, 0.0]
            [control]
            law = "dftfc"
            [[formation]]
            size = 3
            slots = [[0.5, 0.2], [-0.4, 0.2], [0.05, 1.0]]
        "#;
        let s = Scenario::parse(text, Path::new("four.toml")).unwrap();
        s.validate(Path::new("four.toml")).unwrap();
        let pos = |id: u32| {
            let o = s.follower(id).unwrap().offset;
            Broadcast {
                x: o[0] + 0.01 * id as f64,
                y: -2.7 + o[1],
                v: 1.35,
                vel: [1.35, 0.0],
                health: if id == 3 { 0.0 } else { 1.0 },
                ..Default::default()
            }
        };
        let lead = Broadcast {
            x: 0.0,
            y: -2.7,
            v: 1.35,
            vel: [1.35, 0.0],
            health: 1.0,
            ..Default::default()
        };
        let mut solved = Vec::new();
        for me in [1, 2, 4] {
            let mut law = Dftfc::new(&s, me).unwrap();
            let b = pos(me);
            let meas = Measured {
                vehicle: me,
                motors_on: 1,
                x: b.x,
                y: b.y,
                v: b.v,
                ..Default::default()
            };
            let nb = |health_of_3: f64| -> Vec<Neighbour> {
                [1, 2, 3, 4]
                    .into_iter()
                    .filter(|&j| j != me)
                    .map(|j| {
                        let mut st = pos(j);
                        if j == 3 {
                            st.health = health_of_3;
                        }
                        Neighbour {
                            id: j,
                            weight: 1.0,
                            state: st,
                            delta_mean: 1.0,
                            fresh: true,
                            offset: s.follower(j).unwrap().offset,
                        }
                    })
                    .collect()
            };
            let leader = Neighbour {
                id: LEADER,
                weight: 1.0,
                state: lead,
                delta_mean: 1.0,
                fresh: true,
                offset: [0.0; 2],
            };
            let offset = s.follower(me).unwrap().offset;
            // Tick 0: everyone healthy. Tick 1: vehicle 3 broadcast health 0 at tick 0.
            let healthy = nb(1.0);
            let out = law.step(&Input {
                t: 0.0,
                dt: 0.001,
                me,
                offset,
                meas,
                leader: Some(&leader),
                neighbours: &healthy,
            });
            assert!(out.assignment.is_none());
            let excluded = nb(0.0);
            let out = law.step(&Input {
                t: 0.001,
                dt: 0.001,
                me,
                offset,
                meas,
                leader: Some(&leader),
                neighbours: &excluded,
            });
            let a = out.assignment.clone().expect("re-assigned");
            assert_eq!(a.vehicles, vec![1, 2, 4]);
            assert_eq!(a.offsets, s.formation[0].slots);
            assert_eq!(
                out.slot as usize,
                a.assigned_slot[a.vehicles.iter().position(|v| *v == me).unwrap()]
            );
            assert!(out.events.iter().any(|e| e.kind == EventKind::Reassigned));
            solved.push(a);
        }
        for a in &solved[1..] {
            assert_eq!(
                (
                    &a.vehicles,
                    &a.positions,
                    &a.slots,
                    &a.assigned_slot,
                    a.cost.to_bits()
                ),
                (
                    &solved[0].vehicles,
                    &solved[0].positions,
                    &solved[0].slots,
                    &solved[0].assigned_slot,
                    solved[0].cost.to_bits()
                )
            );
        }
        // The front car takes the front slot, the inner car the inner one, the back car the back.
        assert_eq!(solved[0].assigned_slot, vec![0, 2, 1]);
    }

    #[test]
    fn baseline_is_stage_1_alone() {
        let mut s = scenario("");
        s.control.baseline = true;
        let mut law = Dftfc::new(&s, 1).unwrap();
        let mut stage1 = formation::Formation::new(&s, 1).unwrap();
        let meas = Measured {
            vehicle: 1,
            motors_on: 1,
            x: -0.05,
            y: -2.15,
            v: 1.1,
            ..Default::default()
        };
        let input = Input {
            t: 0.0,
            dt: 0.001,
            me: 1,
            offset: [0.0, 0.5],
            meas,
            leader: None,
            neighbours: &[],
        };
        let (a, b) = (law.step(&input), stage1.step(&input));
        assert_eq!(
            (a.tau, a.reference, a.health),
            (b.tau, b.reference, b.health)
        );
        assert_eq!(
            Diagnostics::from_wire(&a.diag).v_d,
            formation::Diagnostics::from_wire(&b.diag).v_d
        );
        assert!(
            control::validate(&s)
                .unwrap()
                .iter()
                .all(|w| !w.contains("baseline"))
        );
    }
}
