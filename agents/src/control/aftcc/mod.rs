//! `aftcc`: chapter 5's adaptive fault-tolerant cooperative control — the adaptive
//! non-singular fast terminal sliding mode (NFTSM) law of Theorems 5–6, eq. 5.13–5.18 — on the
//! consistent dimensions of chapter 4 ([`consensus`]).
//!
//! One step, in order (every interpretation is argued in `docs/thesis-map.md`, "Chapter 5 —
//! AFTCC"; the adaptation study is in `docs/aftcc.md`):
//!
//! 1. **What was heard** (eq. 5.8). On a faded link (δ* < 1) the receiver divides by δ* and is
//!    left with a zero-mean multiplicative noise of relative size σ_δ/δ* (11 % in chapter 5),
//!    white from tick to tick. With `neighbour_filter_s` > 0 the neighbour's error against its
//!    own slot (a slow quantity) is low-passed before it enters the sums; 0 is the thesis as
//!    printed. Clean links (the leader's, δ* = 1) are never filtered.
//! 2. **Consensus errors** (eq. 5.9): e1 = (t̂·E_xy, E_ψ + λ) in (m, rad) and e2 = ė1 in
//!    (m/s, rad/s), from [`consensus::Consensus::errors`], exactly as `ftcc_smc` / `ftcc_itsm`.
//! 3. **Surface** (eq. 5.13), per channel: s = e1 + K₁ sig(e1)^η₁ + K₂ sig(e2)^η₂, with
//!    1 < η₂ < 2 and η₁ > η₂ ([`surface`]).
//! 4. **Adaptive switching gain** (eq. 5.17), per channel: σ̇ = μ (|s| − κσ), integrated exactly
//!    over the control period with s held ([`adapt`]); optionally with a dead zone s₀,
//!    σ̇ = μ (max(|s| − s₀, 0) − κσ), and projected onto [0, σ_max]. Its fixed point is
//!    (|s| − s₀)/κ. The defaults are the print (κ = 0.002, no dead zone, no cap); the chapter 5
//!    scenarios use κ = 0.02 and σ_max = 0.5 m/s² (the study is in `docs/aftcc.md`).
//! 5. **Smoothed switching term** (eq. 5.18): ν = −2σ sign(s) where σ|s| ≥ χ, −2σ² s/χ inside
//!    the boundary layer |s| < χ/σ ([`switching`]; the printed inner branch −2σ s/χ is not
//!    continuous at σ|s| = χ, and not of the outer branch's units).
//! 6. **Control law** (eq. 5.16, one row): the desired ω̄̇ = (v̇, ẇ)
//!    a = ω̄̇_S + (1/W_i) [u_eq + ν − K₃ sig(s)^ν₁ − K₄ sig(s)^ν₂],
//!    u_eq = −(K₂η₂)⁻¹ sig(e2)^(2−η₂) ⊙ (1 + K₁η₁ |e1|^(η₁−1)) ([`reaching`]). The print
//!    multiplies the whole bracket by diag(|ε₂|^(1−η₂))(K₂Λ₂)⁻¹, which is unbounded at ε₂ = 0
//!    for every η₂ > 1; applied to u_eq alone it gives the non-singular sig(e2)^(2−η₂), and the
//!    reaching terms enter ε̇₂ directly, which is the form the proof uses (5.27 keeps
//!    K₂Λ₂ diag(|ε₂|^(η₂−1)) in front of them). (L_m + B)⁻¹ is realized row by row: 1/W_i, the
//!    neighbours' error accelerations left to the switching term; ω̄̇_S is the 1 ⊗ τ_l
//!    feed-forward.
//! 7. A forward-only guard (not in the thesis): v̇ ≥ k_guard (v_min − v), so that the law never
//!    backs the car up (the look-ahead and the fold are unstable in reverse).
//! 8. τ = B̄⁻¹(M̄ a + V̄ ω̄ − f) on the nominal car, saturated to ±tau_max.
//!
//! `control.baseline`: the same law with a **constant** switching gain σ = `sigma_baseline`
//! (no adaptation, so nothing that grows to meet a fault); fading compensation stays.

use crate::control::channels::Channels;
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::{Broadcast, VehicleId};
use plant::scenario::Control;

use super::consensus::{self, Consensus, ConsensusGains, Fold};
use super::gains::{self, GainKey, Range, Reader};
use super::{Input, InternalsPlot, Law, LawSpec, Neighbour, Output};
use crate::error::GainsError;
use crate::error::LawError;
use plant::scenario::path::wrap_angle;

/// `control.law` name of this law.
pub const NAME: &str = "aftcc";

/// `aftcc` in the registry.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "ch. 5: adaptive non-singular fast terminal sliding-mode FTCC under fading, faults and disturbances",
    build: |s, me| Ok(Box::new(Aftcc::new(s, me)?)),
    validate: |s| Ok(Gains::from_control(&s.control)?.warnings(s)),
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[
        InternalsPlot::new(
            "AFTCC sliding surfaces s (eq. 5.13)",
            &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
        ),
        InternalsPlot::new(
            "AFTCC adaptive gains σ (eq. 5.17)",
            &[("diag.sigma_v", "σ drive"), ("diag.sigma_w", "σ steering")],
        ),
    ],
};

diagnostics! {
    /// What [`Aftcc`] logs each tick ([`Output::diag`], in this order). Channel `_v` is the
    /// drive (m, m/s, m/s²), `_w` the steering (rad, rad/s, rad/s²).
    pub struct Diagnostics {
        /// s of eq. 5.13, drive channel, m.
        s_v,
        /// s, steering channel, rad.
        s_w,
        /// σ of eq. 5.17, drive, m/s².
        sigma_v,
        /// σ, steering, rad/s².
        sigma_w,
        /// ν of eq. 5.18, drive, m/s².
        switch_v,
        /// ν, steering, rad/s².
        switch_w,
        /// χ/σ, the boundary layer on |s|, drive, m (−1: σ = 0).
        layer_v,
        /// χ/σ, steering, rad (−1: σ = 0).
        layer_w,
        /// e1, drive, m.
        e1_v,
        /// e1, steering, rad.
        e1_w,
        /// e2 = ė1, drive, m/s.
        e2_v,
        /// e2, steering, rad/s.
        e2_w,
        /// u_eq, drive, m/s².
        eq_v,
        /// u_eq, steering, rad/s².
        eq_w,
        /// v̇_d, m/s².
        a_v,
        /// ẇ_d, rad/s².
        a_w,
        /// τ_N, drive, before saturation, N·m.
        tau_drive,
        /// τ_N, steering, before saturation, N·m.
        tau_steer,
        /// 1 drive + 2 steering.
        saturated,
        /// n̂·E_xy, m.
        lateral,
        /// λ, rad.
        fold,
        /// W_i.
        weight,
        /// E_x of eq. 5.9, m.
        raw_x,
        /// E_y, m.
        raw_y,
    }
}

/// Names of [`Output::diag`] written by [`Aftcc`], in order.
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// Gains of `aftcc`, read from `[control.gains]`; every key is optional. Per-channel pairs are
/// [drive, steering]. The drive channel's defaults are the thesis' printed numbers (section
/// 5.4: K₁ = 5, K₂ = 3, K₃ = K₄ = 0.5, μ = 2.5, κ = 0.002, χ = 0.0035), except `dead_zone`
/// (none printed); the rest is documented where it departs.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// K₁ of eq. 5.13, on sig(e1)^η₁ (default [5, 1]; thesis 5).
    pub k1: [f64; 2],
    /// K₂ of eq. 5.13, on sig(e2)^η₂ (default [3, 0.05]; thesis 3). The steering channel's is
    /// small so that its sliding motion, ė1 = −sig((e1 + K₁ sig(e1)^η₁)/K₂)^(1/η₂), is some ten
    /// times faster than the lateral loop it serves (0.03 s at 10 mrad against ~1 s).
    pub k2: [f64; 2],
    /// K₃ of eq. 5.16, on sig(s)^ν₁ (default [0.5, 20]; thesis 0.5). The steering's scale is
    /// rad/s² against an authority of tau_max₂ / I_w ≈ 67 rad/s².
    pub k3: [f64; 2],
    /// K₄ of eq. 5.16, on sig(s)^ν₂ (default [0.5, 20]; thesis 0.5).
    pub k4: [f64; 2],
    /// η₁ of eq. 5.13, > η₂ (default 2; not printed).
    pub eta1: f64,
    /// η₂ of eq. 5.13, in (1, 2) so that u_eq is non-singular (default 1.5; not printed).
    pub eta2: f64,
    /// ν₁ of eq. 5.16, > 1: fast far from s = 0 (default 5/3; not printed).
    pub nu1: f64,
    /// ν₂ of eq. 5.16, in (0, 1): finite-time near s = 0 (default 3/5; not printed).
    pub nu2: f64,
    /// μ of eq. 5.17, adaptation rate, 1/s² (default [2.5, 2.5]; thesis 2.5).
    pub mu: [f64; 2],
    /// κ of eq. 5.17, leakage, s² (default [0.002, 0.002]; thesis 0.002).
    pub kappa: [f64; 2],
    /// χ of eq. 5.18 (printed as ξ), the boundary layer σ|s| < χ (default [0.0035, 0.0035];
    /// thesis 0.0035).
    pub chi: [f64; 2],
    /// s₀, a dead zone on |s| in the adaptation, m and rad (default [0, 0]: the thesis).
    pub dead_zone: [f64; 2],
    /// σ(0), the adaptive gain at t = 0 (default [0, 0]).
    pub sigma0: [f64; 2],
    /// σ_max, a projection of σ onto [0, σ_max] (default none: the thesis).
    pub sigma_max: Option<[f64; 2]>,
    /// The constant switching gain of `control.baseline` (default [0.1, 0.1]: the bound of the
    /// chapter's disturbance, d̄ = 0.1, what a designer who knows nothing of the fault picks).
    pub sigma_baseline: [f64; 2],
    /// Time constant of the receiver's low-pass on a faded neighbour's slot error, s (default
    /// 0.25: the 11 % white fading noise drops to 4.5 % of it; 0 = off, the thesis as
    /// printed).
    pub neighbour_filter_s: f64,
    /// Lowest speed the law lets the car slow to, m/s (default 0.05).
    pub v_min: f64,
    /// Rate of the forward-only guard v̇ ≥ k_guard (v_min − v), 1/s (default 5).
    pub k_guard: f64,
    /// The fold (k_lat 2 rad per m, k_head 1, λ_max 0.5 rad), the offsets' frame (`world`: the
    /// thesis' constant Δ_iL), fading compensation (eq. 5.8; on), prediction (on), `max_age`
    /// (0.5 s).
    pub consensus: ConsensusGains,
}

impl Default for Gains {
    fn default() -> Self {
        Self::read(&mut Reader::defaults(NAME))
    }
}

impl Gains {
    /// The consensus settings' defaults: chapter 4's with a softer fold (2, 1).
    pub const CONSENSUS: ConsensusGains = ConsensusGains {
        fold: Fold {
            k_lateral: 2.0,
            k_heading: 1.0,
            max: 0.5,
        },
        ..ConsensusGains::CHAPTER_4
    };

    /// Parses and range-checks `control.gains` (unknown keys refused, naming them).
    pub fn from_control(control: &Control) -> Result<Self, GainsError> {
        gains::parse(NAME, control, Self::read)
    }

    /// Every key `aftcc` reads, with its default.
    pub fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read)
    }

    /// Reads each key with its default and range.
    pub fn read(r: &mut Reader) -> Self {
        let positive = Range::positive();
        let non_negative = Range::non_negative();
        Self {
            k1: r.pair("k1", [5.0, 1.0], positive),
            k2: r.pair("k2", [3.0, 0.05], positive),
            k3: r.pair("k3", [0.5, 20.0], non_negative),
            k4: r.pair("k4", [0.5, 20.0], non_negative),
            eta1: r.number(
                "eta1",
                2.0,
                Range::at_least(1.0).because("(|e1|^(η₁−1) is singular at 0 otherwise)"),
            ),
            eta2: r.number(
                "eta2",
                1.5,
                Range::open(1.0, 2.0)
                    .because("for a non-singular NFTSM (sig(e2)^(2−η₂) and |e2|^(η₂−1) finite)"),
            ),
            nu1: r.number("nu1", 5.0 / 3.0, positive),
            nu2: r.number("nu2", 3.0 / 5.0, positive),
            mu: r.pair("mu", [2.5, 2.5], positive),
            kappa: r.pair("kappa", [0.002, 0.002], non_negative),
            chi: r.pair("chi", [0.0035, 0.0035], positive),
            dead_zone: r.pair("dead_zone", [0.0, 0.0], non_negative),
            sigma0: r.pair("sigma0", [0.0, 0.0], non_negative),
            sigma_max: r.optional_pair("sigma_max", positive),
            sigma_baseline: r.pair("sigma_baseline", [0.1, 0.1], non_negative),
            neighbour_filter_s: r.number("neighbour_filter_s", 0.25, non_negative),
            v_min: r.number("v_min", 0.05, Range::finite()),
            k_guard: r.number("k_guard", 5.0, non_negative),
            consensus: ConsensusGains::read(r, &Self::CONSENSUS),
        }
    }

    /// Legal but doubtful settings for this scenario, one sentence each, naming the key.
    pub fn warnings(&self, scenario: &Scenario) -> Vec<String> {
        let mut w = Vec::new();
        if self.eta1 <= self.eta2 {
            w.push(format!(
                "eta1 = {} ≤ eta2 = {}: the NFTSM surface wants η₁ > η₂",
                self.eta1, self.eta2
            ));
        }
        if self.nu1 <= 1.0 || self.nu2 >= 1.0 {
            w.push(format!(
                "nu1 = {}, nu2 = {}: a fast terminal reaching law needs ν₁ > 1 > ν₂",
                self.nu1, self.nu2
            ));
        }
        for k in 0..2 {
            let ch = if k == 0 { "drive" } else { "steering" };
            let rate = self.mu[k] * self.kappa[k];
            if self.kappa[k] == 0.0 {
                w.push(format!(
                    "kappa[{k}] = 0: nothing bounds σ ({ch}); it integrates |s| for ever"
                ));
            } else if !scenario.control.baseline
                && self.sigma_max.is_none()
                && rate * scenario.duration_s < 3.0
            {
                w.push(format!(
                    "kappa[{k}] = {}: σ ({ch}) forgets at μκ = {rate:.3}/s (time constant {:.0} s, the run is {} s) and \
                     nothing caps it: a transient or the noise floor of |s| raises it towards |s|/κ = {:.0}·|s| and \
                     the boundary layer χ/σ shrinks below the noise (docs/aftcc.md)",
                    self.kappa[k],
                    1.0 / rate,
                    scenario.duration_s,
                    1.0 / self.kappa[k]
                ));
            }
        }
        if scenario.fading.iter().any(|f| f.sigma > 0.0) && self.neighbour_filter_s == 0.0 {
            w.push(
                "neighbour_filter_s = 0: faded neighbours enter s with their σ_δ/δ* white noise (11 % of their \
                 distance from the origin in chapter 5)"
                    .into(),
            );
        }
        w.extend(consensus::feasibility(
            scenario,
            self.consensus.offset_frame,
            NAME,
        ));
        w.extend(self.consensus.fading_warning(scenario));
        w
    }
}

/// The NFTSM surface of eq. 5.13 for one channel: s = e1 + k₁ sig(e1)^η₁ + k₂ sig(e2)^η₂.
pub fn surface(e1: f64, e2: f64, k1: f64, k2: f64, eta1: f64, eta2: f64) -> f64 {
    e1 + k1 * consensus::sig(e1, eta1) + k2 * consensus::sig(e2, eta2)
}

/// The equivalent part of eq. 5.16 for one channel: the ė2 that cancels the drift of s,
/// −(k₂η₂)⁻¹ sig(e2)^(2−η₂) (1 + k₁η₁ |e1|^(η₁−1)). Finite everywhere for η₁ ≥ 1, 1 < η₂ < 2.
pub fn equivalent(e1: f64, e2: f64, k1: f64, k2: f64, eta1: f64, eta2: f64) -> f64 {
    let slope = 1.0
        + k1 * eta1
            * if eta1 == 1.0 {
                1.0
            } else {
                e1.abs().powf(eta1 - 1.0)
            };
    -consensus::sig(e2, 2.0 - eta2) * slope / (k2 * eta2)
}

/// The smoothed switching term of eq. 5.18 for one channel: −2σ sign(s) where σ|s| ≥ χ,
/// −2σ² s/χ inside (continuous at σ|s| = χ, |ν| ≤ 2σ); 0 for σ ≤ 0.
pub fn switching(sigma: f64, s: f64, chi: f64) -> f64 {
    if sigma <= 0.0 {
        return 0.0;
    }
    if sigma * s.abs() >= chi {
        -2.0 * sigma * s.signum()
    } else {
        -2.0 * sigma * sigma * s / chi
    }
}

/// The bracket of eq. 5.16 for one channel: u_eq + ν − k₃ sig(s)^ν₁ − k₄ sig(s)^ν₂.
pub fn reaching(e1: f64, e2: f64, s: f64, sigma: f64, g: &Gains, k: usize) -> f64 {
    equivalent(e1, e2, g.k1[k], g.k2[k], g.eta1, g.eta2) + switching(sigma, s, g.chi[k])
        - g.k3[k] * consensus::sig(s, g.nu1)
        - g.k4[k] * consensus::sig(s, g.nu2)
}

/// One control period of the adaptive law of eq. 5.17 with a dead zone s₀:
/// σ̇ = μ (max(|s| − s₀, 0) − κσ), solved exactly over `dt` with s held: σ relaxes towards its
/// fixed point (|s| − s₀)⁺/κ at rate μκ. With κ = 0 it integrates: σ + μ (|s| − s₀)⁺ dt.
pub fn adapt(sigma: f64, s_abs: f64, mu: f64, kappa: f64, dead_zone: f64, dt: f64) -> f64 {
    let drive = (s_abs - dead_zone).max(0.0);
    if kappa <= 0.0 {
        return sigma + mu * drive * dt;
    }
    let fixed = drive / kappa;
    fixed + (sigma - fixed) * (-mu * kappa * dt).exp()
}

/// The receiver-side low-pass on one faded neighbour: its error against its own slot (x, y, φ,
/// v, w, and the world velocity ẋ, ẏ), filtered, and the broadcast rebuilt from it.
#[derive(Debug, Clone)]
struct Heard {
    id: VehicleId,
    err: [f64; 7],
    rebuilt: Broadcast,
}

/// Chapter 5's adaptive NFTSM fault-tolerant cooperative control (eq. 5.13–5.18); see the module
/// docs.
#[derive(Debug, Clone)]
pub struct Aftcc {
    me: VehicleId,
    gains: Gains,
    model: VehicleParams,
    consensus: Consensus,
    baseline: bool,
    /// σ of eq. 5.17, [drive, steering].
    sigma: Channels,
    /// The low-passed faded neighbours.
    heard: Vec<Heard>,
}

impl Aftcc {
    /// The law of follower `me` in `scenario`.
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let gains = Gains::from_control(&scenario.control)?;
        super::require_follower(scenario, me, NAME)?;
        Ok(Self::with_gains(me, gains, scenario))
    }

    /// The law with explicit gains (the rest from `scenario`).
    pub fn with_gains(me: VehicleId, gains: Gains, scenario: &Scenario) -> Self {
        let consensus = Consensus::for_scenario(scenario, &gains.consensus);
        let baseline = scenario.control.baseline;
        let sigma = Channels::from(if baseline {
            gains.sigma_baseline
        } else {
            gains.sigma0
        });
        Self {
            me,
            gains,
            model: scenario.vehicle.clone(),
            consensus,
            baseline,
            sigma,
            heard: Vec::new(),
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// σ, the switching gain now, [drive, steering].
    pub fn sigma(&self) -> Channels {
        self.sigma
    }

    /// Step 1: the neighbours as the consensus should see them. A faded one (δ* < 1) is
    /// replaced by its slot plus its low-passed slot error, already divided by δ* (so its
    /// δ* becomes 1); the others pass unchanged.
    fn filtered(&mut self, input: &Input) -> Vec<Neighbour> {
        let tf = self.gains.neighbour_filter_s;
        let compensate = self.gains.consensus.compensate_fading;
        let mut out = Vec::with_capacity(input.neighbours.len());
        for n in input.neighbours {
            let faded = n.delta_mean < 1.0 && n.delta_mean > 0.0;
            let k = self.heard.iter().position(|h| h.id == n.id);
            if tf <= 0.0 || !faded {
                if let Some(k) = k {
                    self.heard.remove(k);
                }
                out.push(*n);
                continue;
            }
            if !n.fresh {
                match k {
                    Some(k) => out.push(Neighbour {
                        state: self.heard[k].rebuilt,
                        delta_mean: 1.0,
                        ..*n
                    }),
                    None => out.push(*n),
                }
                continue;
            }
            let b = if compensate {
                n.state.unfaded(n.delta_mean)
            } else {
                n.state
            };
            // The broadcast is the sender's state one control period ago.
            let sent = input.t - input.dt;
            let slot = self.consensus.slot(n.offset, sent);
            let raw = [
                b.x - slot.pos.x,
                b.y - slot.pos.y,
                wrap_angle(b.phi - slot.heading),
                b.v - slot.omega.drive,
                b.w - slot.omega.steering,
                b.vel[0] - slot.vel.x,
                b.vel[1] - slot.vel.y,
            ];
            let alpha = 1.0 - (-input.dt / tf).exp();
            let err = match k {
                Some(k) => {
                    let h = &mut self.heard[k];
                    for (f, r) in h.err.iter_mut().zip(raw) {
                        *f += alpha * (r - *f);
                    }
                    h.err
                }
                None => raw,
            };
            let rebuilt = Broadcast {
                x: slot.pos.x + err[0],
                y: slot.pos.y + err[1],
                phi: slot.heading + err[2],
                v: slot.omega.drive + err[3],
                w: slot.omega.steering + err[4],
                vel: [slot.vel.x + err[5], slot.vel.y + err[6]],
                acc: [slot.acc.x, slot.acc.y],
                ..b
            };
            match k {
                Some(k) => self.heard[k].rebuilt = rebuilt,
                None => self.heard.push(Heard {
                    id: n.id,
                    err,
                    rebuilt,
                }),
            }
            out.push(Neighbour {
                state: rebuilt,
                delta_mean: 1.0,
                ..*n
            });
        }
        out
    }
}

impl Aftcc {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        let neighbours = self.filtered(input);
        let heard = Input {
            neighbours: &neighbours,
            ..*input
        };
        let g = &self.gains;
        let e = self.consensus.errors(&heard, g.consensus.compensate_fading);
        let s = Channels::from_fn(|k| surface(e.e1[k], e.e2[k], g.k1[k], g.k2[k], g.eta1, g.eta2));
        let eq =
            Channels::from_fn(|k| equivalent(e.e1[k], e.e2[k], g.k1[k], g.k2[k], g.eta1, g.eta2));
        let nu = Channels::from_fn(|k| switching(self.sigma[k], s[k], g.chi[k]));
        let bracket = Channels::from_fn(|k| reaching(e.e1[k], e.e2[k], s[k], self.sigma[k], g, k));
        let w = if e.weight > 0.0 { e.weight } else { 1.0 };
        let mut a = e.slot.omega_dot + bracket / w;
        a.drive = a.drive.max(g.k_guard * (g.v_min - input.meas.v));
        let raw = consensus::computed_torque(&self.model, &input.meas, &a);
        let (tau, saturated) = consensus::saturate(&raw, self.model.tau_max);
        let layer = Channels::from_fn(|k| {
            if self.sigma[k] > 0.0 {
                g.chi[k] / self.sigma[k]
            } else {
                -1.0
            }
        });
        let sigma_now = self.sigma;
        if !self.baseline {
            for k in 0..2 {
                let next = adapt(
                    self.sigma[k],
                    s[k].abs(),
                    g.mu[k],
                    g.kappa[k],
                    g.dead_zone[k],
                    input.dt,
                );
                self.sigma[k] = g.sigma_max.map_or(next, |m| next.min(m[k]));
            }
        }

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
            s_v: s.drive,
            s_w: s.steering,
            sigma_v: sigma_now.drive,
            sigma_w: sigma_now.steering,
            switch_v: nu.drive,
            switch_w: nu.steering,
            layer_v: layer.drive,
            layer_w: layer.steering,
            e1_v: e.e1.drive,
            e1_w: e.e1.steering,
            e2_v: e.e2.drive,
            e2_w: e.e2.steering,
            eq_v: eq.drive,
            eq_w: eq.steering,
            a_v: a.drive,
            a_w: a.steering,
            tau_drive: raw.drive,
            tau_steer: raw.steering,
            saturated,
            lateral: e.lateral,
            fold: e.fold,
            weight: e.weight,
            raw_x: e.raw.xy.x,
            raw_y: e.raw.xy.y,
        };
        out.diag = diag.to_wire();
        out
    }
}

impl Law for Aftcc {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {
        self.consensus.reset();
        self.heard.clear();
        self.sigma = Channels::from(if self.baseline {
            self.gains.sigma_baseline
        } else {
            self.gains.sigma0
        });
    }

    fn name(&self) -> &str {
        NAME
    }
}

#[cfg(test)]
mod tests;
