//! `ftcc_itsm`: chapter 4's fault-tolerant consensus tracking under fading channels and
//! multiplicative + additive actuator faults — the integral terminal sliding mode law of
//! Theorems 3–4, eq. 4.31–4.33 — on consistent dimensions.
//!
//! One step (the derivation is in `docs/thesis-map.md`, "Chapter 4 — FTCC"):
//!
//! 1. **Consensus errors** (eq. 4.10 with 4.11): e1 = (t̂·E_xy, E_ψ + λ) in (m, rad) and
//!    e2 = ė1 in (m/s, rad/s) from [`consensus::Consensus::errors`], as in `ftcc_smc`.
//! 2. **Surface** (eq. 4.33): s = e2 + ∫₀ᵗ (k₁ ⊙ sig(e2)^(n₁/m₁) + k₂ ⊙ sig(e1)^(n₂/m₂)) dτ, the
//!    integral kept in a named field and advanced by T_c each tick (rectangle rule), started at
//!    0 as printed. sig(x)^a = |x|^a sign x. The exponents are ratios of positive odd integers
//!    as printed, but **below 1** (n < m): the print's n > m makes the surface weaker than
//!    linear near 0, which is neither terminal nor finite-time (Theorem 4's own claim); with
//!    n₂/m₂ = (n₁/m₁)/(2 − n₁/m₁) the sliding dynamics ë = −k₁sig(ė)^a₁ − k₂sig(e)^a₂ are
//!    finite-time stable (Bhat & Bernstein 2005).
//! 3. **Reaching law** (eq. 4.31, one row): the desired acceleration
//!    ω̄̇_d = ω̄̇_S − (1/W_i) [k₁sig(e2)^a₁ + k₂sig(e1)^a₂ + k₃sig(s)^a₃ + k₄sig(s)^a₄ +
//!    ζ(μ₁|e1| + μ₂|e2|) ⊙ sat(s/φ)], a₃ = n₃/m₃ < 1 < a₄ = p₃/q₃ (fixed-time reaching,
//!    Lemma 2 / eq. 4.32), W_i and the per-channel Lipschitz term as in `ftcc_smc`.
//! 4. **Fault terms**: the bound term of eq. 4.31 in torque space,
//!    τ_ϑ = −(‖L_m + B‖₂ √N / W_i) ϑ̄ ⊙ sat(z/φ_z), z = B̄ M̄⁻¹ s (the direction in which an
//!    additive torque ϑ moves s; |ϑ_k| ≤ ϑ̄_k by Assumption 3), and the 1/(1 − γ_max) scaling
//!    of eq. 4.31 on the whole command: τ_N = (τ_eq + τ_ϑ)/(1 − γ_max), τ_eq = B̄⁻¹(M̄ ω̄̇_d + V̄ω̄
//!    − f). The plant delivers (1 − γ)τ_N + ϑ with (1 − γ)/(1 − γ_max) ≥ 1: the bound term then
//!    dominates ϑ, and the equivalent part is delivered at least in full.
//! 5. Saturation to ±tau_max.
//!
//! `control.baseline` is the same law without its fault terms: no 1/(1 − γ_max), no τ_ϑ (the
//! Lipschitz term, which is not about faults, stays; so does the division by δ*).

use crate::control::channels::Channels;
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::VehicleId;
use plant::scenario::{Control, FaultKind};

use super::consensus::{self, Consensus, ConsensusGains, sat, sig2};
use super::gains::{self, GainKey, Lipschitz, Range, Reader};
use super::{Input, InternalsPlot, Law, LawSpec, Output};
use crate::error::GainsError;
use crate::error::LawError;

/// `control.law` name of this law.
pub const NAME: &str = "ftcc_itsm";

/// `ftcc_itsm` in the registry.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "ch. 4: integral terminal sliding-mode FTCC under fading and actuator faults",
    build: |s, me| Ok(Box::new(FtccItsm::new(s, me)?)),
    validate: |s| Ok(Gains::from_control(&s.control)?.warnings(s)),
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[InternalsPlot::new(
        "FTCC integral terminal sliding surfaces s (eq. 4.33)",
        &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
    )],
};

diagnostics! {
    /// What [`FtccItsm`] logs each tick ([`Output::diag`], in this order).
    pub struct Diagnostics {
        /// e1, drive channel, m.
        e1_v,
        /// e1, steering channel, rad.
        e1_w,
        /// e2 = ė1, drive channel, m/s.
        e2_v,
        /// e2, steering channel, rad/s.
        e2_w,
        /// s of eq. 4.33, drive, m/s.
        s_v,
        /// s, steering, rad/s.
        s_w,
        /// the integral of eq. 4.33, drive, m/s.
        int_v,
        /// … steering, rad/s.
        int_w,
        /// n̂·E_xy, m.
        lateral,
        /// E_φ, heading sum over faded headings, logged only (not used), rad.
        heading,
        /// λ, rad.
        fold,
        /// E_x of eq. 4.10, m.
        raw_x,
        /// E_y, m.
        raw_y,
        /// E_ψ, rad.
        raw_psi,
        /// v̇_d, m/s².
        a_v,
        /// ẇ_d, rad/s².
        a_w,
        /// τ_ϑ, the bound term, drive, N·m (before 1/(1 − γ_max)).
        theta_drive,
        /// … steering, N·m.
        theta_steer,
        /// τ_N, drive, before saturation, N·m.
        tau_drive,
        /// τ_N, steering, before saturation, N·m.
        tau_steer,
        /// 1 drive + 2 steering.
        saturated,
        /// W_i.
        weight,
        /// ψ_S, rad.
        psi_ref,
        /// v_S, m/s.
        v_ref,
    }
}

/// Names of [`Output::diag`] written by [`FtccItsm`], in order.
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// Gains of `ftcc_itsm`, read from `[control.gains]`; every key is optional. The thesis prints
/// none; the defaults are the ones `scenarios/ch4-fading-faults.toml` was tuned with.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// k₁ of eq. 4.33, on sig(e2)^(n₁/m₁), per channel (default [3, 20]).
    pub k1: [f64; 2],
    /// k₂ of eq. 4.33, on sig(e1)^(n₂/m₂), per channel (default [3, 100]).
    pub k2: [f64; 2],
    /// k₃ of eq. 4.31, on sig(s)^(n₃/m₃) (default [4, 30]).
    pub k3: [f64; 2],
    /// k₄ of eq. 4.31, on sig(s)^(p₃/q₃) (default [1, 1]).
    pub k4: [f64; 2],
    /// [n₁, m₁], positive odd integers (default [7, 9]).
    pub a1: [u32; 2],
    /// [n₂, m₂] (default [7, 11] = a₁/(2 − a₁)).
    pub a2: [u32; 2],
    /// [n₃, m₃], below 1 (default [5, 7]).
    pub a3: [u32; 2],
    /// [p₃, q₃], above 1 (default [9, 7]).
    pub a4: [u32; 2],
    /// γ_max of eq. 4.28, the known bound of the multiplicative faults, in [0, 1) (default 0.45).
    pub gamma_max: f64,
    /// ϑ̄ of Assumption 3, the known bound of the additive faults per channel, N·m
    /// (default [0.1, 0.1]).
    pub theta_bar: [f64; 2],
    /// ζ, μ₁, μ₂ and the boundary layer φ of sat(s/φ) (defaults 1, [0.5, 5], [0.5, 5],
    /// [0.02, 0.2]).
    pub lipschitz: Lipschitz,
    /// The fold (4, 1.4, 0.5), the offsets' frame (`world`), fading compensation (on),
    /// prediction (on), `max_age` (0.5 s).
    pub consensus: ConsensusGains,
}

impl Default for Gains {
    fn default() -> Self {
        Self::read(&mut Reader::defaults(NAME))
    }
}

fn ratio(p: [u32; 2]) -> f64 {
    f64::from(p[0]) / f64::from(p[1])
}

impl Gains {
    /// The Lipschitz term's defaults.
    pub const LIPSCHITZ: Lipschitz = Lipschitz {
        zeta: 1.0,
        mu1: [0.5, 5.0],
        mu2: [0.5, 5.0],
        boundary: [0.02, 0.2],
    };

    /// Parses and range-checks `control.gains` (unknown keys refused, naming them).
    pub fn from_control(control: &Control) -> Result<Self, GainsError> {
        let g = gains::parse(NAME, control, Self::read)?;
        g.check()?;
        Ok(g)
    }

    /// Every key `ftcc_itsm` reads, with its default.
    pub fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read)
    }

    /// Reads each key with its default and range.
    pub fn read(r: &mut Reader) -> Self {
        Self {
            k1: r.pair("k1", [3.0, 20.0], Range::positive()),
            k2: r.pair("k2", [3.0, 100.0], Range::positive()),
            k3: r.pair("k3", [4.0, 30.0], Range::positive()),
            k4: r.pair("k4", [1.0, 1.0], Range::positive()),
            a1: r.ratio("a1", [7, 9]),
            a2: r.ratio("a2", [7, 11]),
            a3: r.ratio("a3", [5, 7]),
            a4: r.ratio("a4", [9, 7]),
            gamma_max: r.number(
                "gamma_max",
                0.45,
                Range::half_open(0.0, 1.0).because("(γ_max, eq. 4.28)"),
            ),
            theta_bar: r.pair("theta_bar", [0.1, 0.1], Range::non_negative()),
            lipschitz: Lipschitz::read(r, &Self::LIPSCHITZ),
            consensus: ConsensusGains::read(r, &ConsensusGains::CHAPTER_4),
        }
    }

    /// What a range per key cannot say: the exponents.
    fn check(&self) -> Result<(), GainsError> {
        let bad = |key: &str, message: String| gains::invalid(NAME, key, message);
        for (k, p) in [
            ("a1", self.a1),
            ("a2", self.a2),
            ("a3", self.a3),
            ("a4", self.a4),
        ] {
            if p.iter().any(|&x| x == 0 || x % 2 == 0) {
                return Err(bad(
                    k,
                    format!("[numerator, denominator] must be positive odd integers, got {p:?}"),
                ));
            }
        }
        if ratio(self.a3) >= 1.0 {
            return Err(bad(
                "a3",
                format!(
                    "n₃/m₃ must be below 1 (finite-time reaching), got {:?}",
                    self.a3
                ),
            ));
        }
        if ratio(self.a4) <= 1.0 {
            return Err(bad(
                "a4",
                format!(
                    "p₃/q₃ must be above 1 (fast reaching far from s = 0), got {:?}",
                    self.a4
                ),
            ));
        }
        Ok(())
    }

    /// The fixed-time bound of eq. 4.32 per channel, T < (1/k₃) m₃/(m₃ − n₃) + (1/k₄) q₃/(p₃ −
    /// q₃), s, for ṡ = −k₃ sig(s)^a₃ − k₄ sig(s)^a₄ (undisturbed).
    pub fn reaching_time_bound(&self) -> [f64; 2] {
        let (a3, a4) = (ratio(self.a3), ratio(self.a4));
        std::array::from_fn(|k| 1.0 / (self.k3[k] * (1.0 - a3)) + 1.0 / (self.k4[k] * (a4 - 1.0)))
    }

    /// Legal but doubtful settings for this scenario, one sentence each, naming the key.
    pub fn warnings(&self, scenario: &Scenario) -> Vec<String> {
        let mut w = Vec::new();
        let tc = scenario.timing.control_period_s;
        let k_max = self.k3[0].max(self.k3[1]).max(self.k1[0]).max(self.k1[1]);
        if k_max * tc > 0.5 {
            w.push(format!(
                "k1/k3: gain·T_c = {:.2} > 0.5 at T_c = {tc} s: the discrete loop rings",
                k_max * tc
            ));
        }
        for (k, p) in [("a1", self.a1), ("a2", self.a2)] {
            if ratio(p) >= 1.0 {
                w.push(format!(
                    "{k} = {p:?}: an exponent ≥ 1 (as printed, n > m) makes the sliding dynamics weaker than linear \
                     near 0: neither terminal nor finite-time"
                ));
            }
        }
        let (a1, a2) = (ratio(self.a1), ratio(self.a2));
        if a1 < 1.0 && (a2 - a1 / (2.0 - a1)).abs() > 0.02 {
            w.push(format!(
                "a2 = {:?}: finite-time sliding needs n₂/m₂ = a₁/(2 − a₁) = {:.3} (Bhat & Bernstein), got {a2:.3}",
                self.a2,
                a1 / (2.0 - a1)
            ));
        }
        w.extend(fault_bounds(scenario, self.gamma_max, self.theta_bar));
        w.extend(consensus::feasibility(
            scenario,
            self.consensus.offset_frame,
            NAME,
        ));
        w.extend(self.consensus.fading_warning(scenario));
        w
    }
}

/// Whether the scenario's faults respect Assumption 3 and eq. 4.28 as the law assumes them:
/// every multiplicative γ(t) ≤ γ_max, every additive |ϑ(t)| ≤ ϑ̄ on its channel (sampled every
/// 10 ms over the fault's span; per vehicle and channel, faults of a kind add up as the plant
/// composes them).
fn fault_bounds(scenario: &Scenario, gamma_max: f64, theta_bar: [f64; 2]) -> Vec<String> {
    let mut out = Vec::new();
    let n = (scenario.duration_s / 0.01).ceil() as usize;
    for f in &scenario.followers {
        for (ch, bar) in theta_bar.iter().enumerate() {
            let (mut gamma, mut theta) = ((0.0f64, 0.0), (0.0f64, 0.0));
            for k in 0..=n {
                let t = k as f64 * 0.01;
                let mut keep = 1.0;
                let mut bias = 0.0;
                for x in scenario
                    .faults
                    .iter()
                    .filter(|x| x.vehicle == f.id && x.channel.index() == ch && x.active(t))
                {
                    match x.kind {
                        FaultKind::Multiplicative => {
                            keep *= 1.0 - x.signal.at(t, x.start_s).clamp(0.0, 1.0)
                        }
                        FaultKind::Additive => bias += x.signal.at(t, x.start_s),
                        FaultKind::Severe => keep = 0.0,
                    }
                }
                if 1.0 - keep > gamma.0 {
                    gamma = (1.0 - keep, t);
                }
                if bias.abs() > theta.0 {
                    theta = (bias.abs(), t);
                }
            }
            let name = if ch == 0 { "drive" } else { "steering" };
            if gamma.0 > gamma_max + 1e-12 {
                out.push(format!(
                    "gamma_max = {gamma_max}: vehicle {}'s {name} loses γ = {:.3} at t = {:.1} s, beyond the bound \
                     the law assumes (eq. 4.28)",
                    f.id, gamma.0, gamma.1
                ));
            }
            if theta.0 > bar + 1e-12 {
                out.push(format!(
                    "theta_bar[{ch}] = {}: vehicle {}'s {name} gets |ϑ| = {:.3} N·m at t = {:.1} s, beyond the bound \
                     the law assumes (Assumption 3)",
                    bar, f.id, theta.0, theta.1
                ));
            }
        }
    }
    out
}

/// Chapter 4's integral terminal sliding mode FTCC (eq. 4.31–4.33); see the module docs.
#[derive(Debug, Clone)]
pub struct FtccItsm {
    me: VehicleId,
    gains: Gains,
    model: VehicleParams,
    consensus: Consensus,
    baseline: bool,
    /// ‖L_m + B‖₂ √N of eq. 4.31 (the graph is known to every vehicle, as the thesis assumes).
    graph_bound: f64,
    /// ∫₀ᵗ (k₁ sig(e2)^a₁ + k₂ sig(e1)^a₂) dτ of eq. 4.33, per channel.
    integral: Channels,
}

impl FtccItsm {
    /// The law of follower `me` in `scenario`.
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let gains = Gains::from_control(&scenario.control)?;
        super::require_follower(scenario, me, NAME)?;
        Ok(Self::with_gains(me, gains, scenario))
    }

    /// The law with explicit gains (the rest from `scenario`).
    pub fn with_gains(me: VehicleId, gains: Gains, scenario: &Scenario) -> Self {
        let consensus = Consensus::for_scenario(scenario, &gains.consensus);
        Self {
            me,
            gains,
            model: scenario.vehicle.clone(),
            consensus,
            baseline: scenario.control.baseline,
            graph_bound: consensus::graph_norm(scenario) * (scenario.n_followers() as f64).sqrt(),
            integral: Channels::zeros(),
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The integral of eq. 4.33 so far.
    pub fn integral(&self) -> Channels {
        self.integral
    }
}

impl FtccItsm {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        let g = &self.gains;
        let e = self.consensus.errors(input, g.consensus.compensate_fading);
        let (k1, k2, k3, k4) = (
            Channels::from(g.k1),
            Channels::from(g.k2),
            Channels::from(g.k3),
            Channels::from(g.k4),
        );
        let surface_rate = k1.component_mul(&sig2(&e.e2, ratio(g.a1)))
            + k2.component_mul(&sig2(&e.e1, ratio(g.a2)));
        let s = e.e2 + self.integral;
        let w = if e.weight > 0.0 { e.weight } else { 1.0 };
        let mut bracket = surface_rate
            + k3.component_mul(&sig2(&s, ratio(g.a3)))
            + k4.component_mul(&sig2(&s, ratio(g.a4)));
        for k in 0..2 {
            let lipschitz = g.lipschitz.bound(k, e.e1[k], e.e2[k]);
            bracket[k] += lipschitz * sat(s[k], g.lipschitz.boundary[k]);
        }
        let a = e.slot.omega_dot - bracket / w;
        let tau_eq = consensus::computed_torque(&self.model, &input.meas, &a);

        // The fault terms: the bound term in the direction z = B̄ M̄⁻¹ s, and 1/(1 − γ_max).
        let (theta, scale) = if self.baseline {
            (Channels::zeros(), 1.0)
        } else {
            let psi = input.meas.psi;
            let map = self.model.b_bar(psi)
                * self
                    .model
                    .m_bar(psi)
                    .try_inverse()
                    .unwrap_or_else(nalgebra::Matrix2::identity);
            let z = Channels::from_vector(map * s.to_vector());
            let kappa = self.graph_bound / w;
            let theta = Channels::new(
                -kappa * g.theta_bar[0] * sat(z.drive, map[(0, 0)].abs() * g.lipschitz.boundary[0]),
                -kappa
                    * g.theta_bar[1]
                    * sat(z.steering, map[(1, 1)].abs() * g.lipschitz.boundary[1]),
            );
            (theta, 1.0 / (1.0 - g.gamma_max))
        };
        let raw = (tau_eq + theta) * scale;
        let (tau, saturated) = consensus::saturate(&raw, self.model.tau_max);
        self.integral += surface_rate * input.dt;

        let mut out = Output {
            tau,
            motors_on: true,
            health: 1.0,
            fault_estimate: [0.0; 2],
            slot: self.me as i32 - 1,
            reference: [e.slot.pos.x, e.slot.pos.y, e.slot.heading],
            ..Default::default()
        };
        let diag = Diagnostics {
            e1_v: e.e1.drive,
            e1_w: e.e1.steering,
            e2_v: e.e2.drive,
            e2_w: e.e2.steering,
            s_v: s.drive,
            s_w: s.steering,
            int_v: self.integral.drive,
            int_w: self.integral.steering,
            lateral: e.lateral,
            heading: e.raw.phi,
            fold: e.fold,
            raw_x: e.raw.xy.x,
            raw_y: e.raw.xy.y,
            raw_psi: e.raw.psi,
            a_v: a.drive,
            a_w: a.steering,
            theta_drive: theta.drive,
            theta_steer: theta.steering,
            tau_drive: raw.drive,
            tau_steer: raw.steering,
            saturated,
            weight: e.weight,
            psi_ref: e.slot.psi,
            v_ref: e.slot.omega.drive,
        };
        out.diag = diag.to_wire();
        out
    }
}

impl Law for FtccItsm {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {
        self.consensus.reset();
        self.integral = Channels::zeros();
    }

    fn name(&self) -> &str {
        NAME
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testkit::{ch4_scenario as scenario, diag, run_follower as run};
    use crate::control::validate;
    use approx::assert_relative_eq;

    /// Eq. 4.32 with the default exponents: 1/(k₃(1 − 5/7)) + 1/(k₄(9/7 − 1)).
    #[test]
    fn reaching_time_bound_is_eq_4_32() {
        let g = Gains::default();
        let b = g.reaching_time_bound();
        assert_relative_eq!(b[0], 7.0 / (2.0 * 4.0) + 7.0 / 2.0, epsilon = 1e-12);
        assert_relative_eq!(b[1], 7.0 / (2.0 * 30.0) + 7.0 / 2.0, epsilon = 1e-12);
    }

    /// Theorem 3 on the nominal model with no fault and the fault terms off (γ_max = 0, ϑ̄ = 0,
    /// so τ_N = τ_eq): s starts at e2(0) (the integral starts at 0, as printed) and is within
    /// 1 % of that well inside eq. 4.32's bound; the errors then vanish on the surface
    /// (Theorem 4), and the car ends on its slot.
    #[test]
    fn itsm_reaches_the_surface_within_the_bound_of_eq_4_32() {
        let s = scenario(
            NAME,
            [-0.1, 0.05, 5.0],
            "[control.gains]\ngamma_max = 0.0\ntheta_bar = [0.0, 0.0]\n",
        );
        assert!(validate(&s).unwrap().is_empty(), "{:?}", validate(&s));
        let mut law = FtccItsm::new(&s, 1).unwrap();
        let bound = law.gains().reaching_time_bound();
        let (mut s0, mut reached, mut err_end, mut late) = (None, [None; 2], 0.0, [0.0f64; 2]);
        run(&s, &mut law, |t, out, truth| {
            let sv = [diag(out, DIAGNOSTICS, "s_v"), diag(out, DIAGNOSTICS, "s_w")];
            let first = *s0.get_or_insert(sv);
            for k in 0..2 {
                if reached[k].is_none() && sv[k].abs() < 0.01 * first[k].abs() {
                    reached[k] = Some(t);
                }
                if t >= 6.0 {
                    late[k] = late[k].max(sv[k].abs());
                }
            }
            err_end = (truth.x - out.reference[0]).hypot(truth.y - out.reference[1]);
        });
        println!(
            "s(0) = {s0:?}, within 1 % at {reached:?} s (bound {bound:?}), max |s| after 6 s {late:?}, final error {err_end:.2e} m"
        );
        for k in 0..2 {
            assert!(
                reached[k].is_some_and(|t| t < bound[k]),
                "channel {k}: {reached:?} vs {bound:?}"
            );
        }
        assert!(late[0] < 1e-4 && late[1] < 1e-3, "{late:?}");
        assert!(err_end < 1e-3, "{err_end}");
    }

    /// Theorem 3 under the chapter 4 faults (γ = 0.35/0.4 + 0.1 e^(−0.2t), ϑ = 0.1 sin t on both
    /// channels from 4 s, where γ ≤ 0.445 < γ_max) on the nominal model: with its fault terms the law keeps the car within
    /// a few millimetres; without them (`baseline`) the error is several times larger.
    #[test]
    fn itsm_fault_terms_accommodate_the_faults() {
        let faults = r#"
            [[faults]]
            vehicle = 1
            channel = "drive"
            kind = "multiplicative"
            start_s = 4.0
            signal = { constant = 0.35, exp_amplitude = 0.1, exp_rate = 0.2, absolute_time = true }
            [[faults]]
            vehicle = 1
            channel = "steering"
            kind = "multiplicative"
            start_s = 4.0
            signal = { constant = 0.4, exp_amplitude = 0.1, exp_rate = 0.2, absolute_time = true }
            [[faults]]
            vehicle = 1
            channel = "drive"
            kind = "additive"
            start_s = 4.0
            signal = { sin_amplitude = 0.1, sin_omega = 1.0, absolute_time = true }
            [[faults]]
            vehicle = 1
            channel = "steering"
            kind = "additive"
            start_s = 4.0
            signal = { sin_amplitude = 0.1, sin_omega = 1.0, absolute_time = true }
        "#;
        let rms_after = |baseline: bool| {
            let mut s = scenario(NAME, [0.0, 0.0, 0.0], faults);
            s.control.baseline = baseline;
            assert!(
                validate(&s)
                    .unwrap()
                    .iter()
                    .all(|w| !w.contains("gamma_max") && !w.contains("theta_bar"))
            );
            let mut law = FtccItsm::new(&s, 1).unwrap();
            let (mut sq, mut n) = (0.0, 0);
            run(&s, &mut law, |t, out, truth| {
                if t >= 4.0 {
                    sq +=
                        (truth.x - out.reference[0]).powi(2) + (truth.y - out.reference[1]).powi(2);
                    n += 1;
                }
            });
            (sq / n as f64).sqrt()
        };
        let (with, without) = (rms_after(false), rms_after(true));
        println!(
            "RMS after the faults: {:.2} mm with the fault terms, {:.2} mm without",
            with * 1e3,
            without * 1e3
        );
        assert!(with < 0.005, "{with}");
        assert!(with < 0.5 * without, "{with} vs {without}");
    }

    #[test]
    fn gains_are_checked_by_name() {
        let with = |g: &str| scenario(NAME, [0.0; 3], &format!("[control.gains]\n{g}\n"));
        let key_of = |g: &str| match validate(&with(g)).unwrap_err() {
            GainsError::Invalid { key, .. } | GainsError::UnknownKey { key, .. } => key,
            e => panic!("{e:?}"),
        };
        assert_eq!(key_of("a1 = [6, 9]"), "a1");
        assert_eq!(key_of("a3 = [9, 7]"), "a3");
        assert_eq!(key_of("a4 = [5, 7]"), "a4");
        assert_eq!(key_of("gamma_max = 1.0"), "gamma_max");
        assert_eq!(key_of("theta_bar = [-0.1, 0.1]"), "theta_bar");
        assert_eq!(key_of("k3 = [0.0, 1.0]"), "k3");
        assert_eq!(key_of("c = [1.0, 1.0]"), "c");
        // As printed (n₁ > m₁) is legal, and warned about.
        let w = validate(&with("a1 = [9, 7]\na2 = [11, 7]")).unwrap();
        assert!(
            w.iter()
                .any(|w| w.starts_with("a1") && w.contains("terminal")),
            "{w:?}"
        );
        let w = validate(&with("a2 = [5, 7]")).unwrap();
        assert!(
            w.iter().any(|w| w.starts_with("a2") && w.contains("Bhat")),
            "{w:?}"
        );
    }

    /// Assumption 3 and eq. 4.28 are checked against the scenario's faults.
    #[test]
    fn faults_beyond_the_bounds_are_flagged() {
        let extra = r#"
            [control.gains]
            gamma_max = 0.3
            theta_bar = [0.1, 0.05]
            [[faults]]
            vehicle = 1
            channel = "drive"
            kind = "multiplicative"
            start_s = 1.0
            signal = { constant = 0.4 }
            [[faults]]
            vehicle = 1
            channel = "steering"
            kind = "additive"
            start_s = 1.0
            signal = { sin_amplitude = 0.1, sin_omega = 1.0 }
        "#;
        let w = validate(&scenario(NAME, [0.0; 3], extra)).unwrap();
        assert!(
            w.iter()
                .any(|w| w.starts_with("gamma_max") && w.contains("drive") && w.contains("0.400")),
            "{w:?}"
        );
        assert!(
            w.iter()
                .any(|w| w.starts_with("theta_bar[1]") && w.contains("steering")),
            "{w:?}"
        );
        assert!(!w.iter().any(|w| w.starts_with("theta_bar[0]")), "{w:?}");
    }

    /// The bundled scenario's gains are legal, raise no warning, and are the defaults.
    #[test]
    fn bundled_ch4_fading_faults_is_clean() {
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/ch4-fading-faults.toml"
        );
        let s = Scenario::load(std::path::Path::new(file)).expect("loads");
        assert_eq!(s.control.law, NAME);
        assert_eq!(validate(&s).unwrap(), Vec::<String>::new());
        assert_eq!(
            Gains::from_control(&s.control).unwrap(),
            Gains::default(),
            "the defaults are the tuned gains"
        );
        assert_eq!(
            crate::control::diagnostic_names(NAME).len(),
            DIAGNOSTICS.len()
        );
        assert!(DIAGNOSTICS.len() <= plant::bus::MAX_DIAG);
    }
}
