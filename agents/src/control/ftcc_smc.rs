//! `ftcc_smc`: chapter 4's consensus tracking under fading channels — the sliding mode law of
//! Theorem 2, eq. 4.15–4.16 — on consistent dimensions.
//!
//! One step (the derivation is in `docs/thesis-map.md`, "Chapter 4 — FTCC"):
//!
//! 1. **Consensus errors** (eq. 4.10 with 4.11): [`consensus::Consensus::errors`] sums each
//!    quantity over the leader (b_i) and the neighbours heard (a_ij), the faded fields of every
//!    neighbour divided by the δ* it knows (`compensate_fading`), and projects them into the
//!    car's channels: e1 = (t̂·E_xy, E_ψ + λ) in (m, rad), e2 = ė1 in (m/s, rad/s); the lateral
//!    error is folded into the steering reference by λ.
//! 2. **Surface** (eq. 4.16): s = e2 + C e1, C = diag(c_v, c_w) (the print's scalar c, per
//!    channel: the steering channel must be faster than the lateral dynamics it carries).
//! 3. **Reaching law** (eq. 4.15, one row): the desired acceleration
//!    ω̄̇_d = ω̄̇_S + (1/W_i) [−C e2 − K₁ s − (K₂ + ζ (μ₁|e1| + μ₂|e2|)) ⊙ sat(s/φ)], with ω̄̇_S the
//!    slot's (the leader's, in the world frame: eq. 4.15's b ⊗ M̄⁻¹τ_l after (L_m + B)⁻¹) and
//!    W_i = b_i + Σ a_ij the diagonal of row i of L_m + B: the distributed form of the printed
//!    (L_m + B)⁻¹, which needs every car's s. sign(s) is the boundary-layer sat(s/φ); the
//!    Lipschitz term ζ(μ₁‖ε₁‖ + μ₂‖ε₂‖) is taken channel by channel so that m and rad never add.
//! 4. **Torque**: τ = B̄⁻¹(M̄ ω̄̇_d + V̄ ω̄ − f) on the nominal car (eq. 4.15's M̄ (…), with the B̄⁻¹
//!    and the nominal drift the print leaves to the Lipschitz bound), saturated to ±tau_max.
//!
//! `control.baseline` drops the robust switching terms, K₂ and the Lipschitz term: what is left
//! is a linear consensus law over the same surface, still dividing by δ*.

use crate::control::channels::Channels;
use plant::Scenario;
use plant::VehicleParams;
use plant::bus::VehicleId;
use plant::scenario::Control;

use super::consensus::{self, Consensus, ConsensusGains, sat};
use super::gains::{self, GainKey, Lipschitz, Range, Reader};
use super::{Input, InternalsPlot, Law, LawSpec, Output};
use crate::error::GainsError;
use crate::error::LawError;

/// `control.law` name of this law.
pub const NAME: &str = "ftcc_smc";

/// `ftcc_smc` in the registry.
pub const LAW: LawSpec = LawSpec {
    name: NAME,
    summary: "ch. 4: sliding-mode FTCC under multiplicative fading",
    build: |s, me| Ok(Box::new(FtccSmc::new(s, me)?)),
    validate: |s| Ok(Gains::from_control(&s.control)?.warnings(s)),
    gain_keys: Gains::keys,
    diagnostics: DIAGNOSTICS,
    plots: &[InternalsPlot::new(
        "FTCC sliding surfaces s = e2 + C e1",
        &[("diag.s_v", "s drive"), ("diag.s_w", "s steering")],
    )],
};

diagnostics! {
    /// What [`FtccSmc`] logs each tick ([`Output::diag`], in this order).
    pub struct Diagnostics {
        /// e1, drive channel: t̂·E_xy, m.
        e1_v,
        /// e1, steering channel: E_ψ + λ, rad.
        e1_w,
        /// e2 = ė1, drive channel, m/s.
        e2_v,
        /// e2, steering channel, rad/s.
        e2_w,
        /// s = e2 + C e1, drive, m/s.
        s_v,
        /// s, steering, rad/s.
        s_w,
        /// n̂·E_xy, lateral consensus error, m.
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
        /// E_v, m/s.
        raw_v,
        /// E_w, rad/s.
        raw_w,
        /// v̇_d, m/s².
        a_v,
        /// ẇ_d, rad/s².
        a_w,
        /// τ₁ before saturation, N·m.
        tau_drive,
        /// τ₂ before saturation, N·m.
        tau_steer,
        /// 1 drive + 2 steering.
        saturated,
        /// W_i = b_i + Σ a_ij heard.
        weight,
        /// vehicles in the sums, leader included.
        n_consensus,
        /// ψ_S, the slot's steering angle, rad.
        psi_ref,
        /// v_S, the slot's speed, m/s.
        v_ref,
        /// age of the leader's broadcast, s (−1: not heard).
        leader_age,
    }
}

/// Names of [`Output::diag`] written by [`FtccSmc`], in order.
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// Gains of `ftcc_smc`, read from `[control.gains]` ([`Gains::read`]); every key is optional.
/// The thesis prints no gains for chapter 4; the defaults are the ones
/// `scenarios/ch4-fading.toml` was tuned with.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// c of eq. 4.16 per channel (drive, steering), 1/s (default [1, 12]).
    pub c: [f64; 2],
    /// k₁ of eq. 4.15, linear reaching, 1/s (default [2, 24]).
    pub k1: [f64; 2],
    /// k₂ of eq. 4.15, switching gain, (m/s², rad/s²) (default [0.05, 2]).
    pub k2: [f64; 2],
    /// ζ, μ₁, μ₂ of eq. 4.15 / Assumption 2 and the boundary layer φ of sat(s/φ) replacing
    /// sign(s) (defaults 1, [0.5, 5], [0.5, 5], [0.05, 0.5]).
    pub lipschitz: Lipschitz,
    /// The fold (k_lat 4, k_head 1.4, λ_max 0.5), the offsets' frame (`world`, the thesis'
    /// Δ_iL), fading compensation (on; off only for the sweep's strawman), prediction (on) and
    /// `max_age` (0.5 s).
    pub consensus: ConsensusGains,
}

impl Default for Gains {
    fn default() -> Self {
        Self::read(&mut Reader::defaults(NAME))
    }
}

impl Gains {
    /// The Lipschitz term's defaults.
    pub const LIPSCHITZ: Lipschitz = Lipschitz {
        zeta: 1.0,
        mu1: [0.5, 5.0],
        mu2: [0.5, 5.0],
        boundary: [0.05, 0.5],
    };

    /// Parses and range-checks `control.gains` (unknown keys refused, naming them).
    pub fn from_control(control: &Control) -> Result<Self, GainsError> {
        gains::parse(NAME, control, Self::read)
    }

    /// Every key `ftcc_smc` reads, with its default.
    pub fn keys() -> Vec<GainKey> {
        gains::keys_of(NAME, Self::read)
    }

    /// Reads each key with its default and range.
    pub fn read(r: &mut Reader) -> Self {
        Self {
            c: r.pair("c", [1.0, 12.0], Range::positive()),
            k1: r.pair("k1", [2.0, 24.0], Range::positive()),
            k2: r.pair("k2", [0.05, 2.0], Range::non_negative()),
            lipschitz: Lipschitz::read(r, &Self::LIPSCHITZ),
            consensus: ConsensusGains::read(r, &ConsensusGains::CHAPTER_4),
        }
    }

    /// Legal but doubtful settings for this scenario, one sentence each, naming the key.
    pub fn warnings(&self, scenario: &Scenario) -> Vec<String> {
        let tc = scenario.timing.control_period_s;
        let mut w = Vec::new();
        for (k, x) in [
            ("c", self.c[0].max(self.c[1])),
            ("k1", self.k1[0].max(self.k1[1])),
        ] {
            if x * tc > 0.5 {
                w.push(format!(
                    "{k}: {k}·T_c = {:.2} > 0.5 at T_c = {tc} s: the discrete loop rings",
                    x * tc
                ));
            }
        }
        if self.c[1] < 2.0 * self.lateral_rate(scenario) {
            w.push(format!(
                "c[1] = {}: the steering channel is not twice as fast as the lateral dynamics it carries ({:.1} rad/s)",
                self.c[1],
                self.lateral_rate(scenario)
            ));
        }
        w.extend(consensus::feasibility(
            scenario,
            self.consensus.offset_frame,
            NAME,
        ));
        w.extend(self.consensus.fading_warning(scenario));
        w
    }

    /// ω_n of the fold's lateral dynamics at the path's fastest speed (ψ = 0), rad/s.
    fn lateral_rate(&self, scenario: &Scenario) -> f64 {
        let vmax = (0..=200)
            .map(|k| {
                plant::scenario::path::evaluate(
                    &scenario.leader.path,
                    k as f64 * scenario.duration_s / 200.0,
                )
                .speed()
            })
            .fold(0.0, f64::max);
        vmax * (self.consensus.fold.k_lateral / scenario.vehicle.l).sqrt()
    }
}

/// Chapter 4's sliding mode consensus law under fading (eq. 4.15–4.16); see the module docs.
#[derive(Debug, Clone)]
pub struct FtccSmc {
    me: VehicleId,
    gains: Gains,
    model: VehicleParams,
    consensus: Consensus,
    baseline: bool,
}

impl FtccSmc {
    /// The law of follower `me` in `scenario`.
    pub fn new(scenario: &Scenario, me: VehicleId) -> Result<Self, GainsError> {
        let gains = Gains::from_control(&scenario.control)?;
        super::require_follower(scenario, me, NAME)?;
        Ok(Self::with_gains(me, gains, scenario))
    }

    /// The law with explicit gains (the rest from `scenario`: nominal car, path, leader kind,
    /// `control.baseline`).
    pub fn with_gains(me: VehicleId, gains: Gains, scenario: &Scenario) -> Self {
        let consensus = Consensus::for_scenario(scenario, &gains.consensus);
        Self {
            me,
            gains,
            model: scenario.vehicle.clone(),
            consensus,
            baseline: scenario.control.baseline,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }
}

impl FtccSmc {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        let g = &self.gains;
        let e = self.consensus.errors(input, g.consensus.compensate_fading);
        let c = Channels::new(g.c[0], g.c[1]);
        let s = e.e2 + c.component_mul(&e.e1);
        let w = if e.weight > 0.0 { e.weight } else { 1.0 };
        let mut push = Channels::zeros();
        for k in 0..2 {
            let robust = if self.baseline {
                0.0
            } else {
                g.k2[k] + g.lipschitz.bound(k, e.e1[k], e.e2[k])
            };
            push[k] =
                -c[k] * e.e2[k] - g.k1[k] * s[k] - robust * sat(s[k], g.lipschitz.boundary[k]);
        }
        let a = e.slot.omega_dot + push / w;
        let raw = consensus::computed_torque(&self.model, &input.meas, &a);
        let (tau, saturated) = consensus::saturate(&raw, self.model.tau_max);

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
            lateral: e.lateral,
            heading: e.raw.phi,
            fold: e.fold,
            raw_x: e.raw.xy.x,
            raw_y: e.raw.xy.y,
            raw_psi: e.raw.psi,
            raw_v: e.raw.v,
            raw_w: e.raw.w,
            a_v: a.drive,
            a_w: a.steering,
            tau_drive: raw.drive,
            tau_steer: raw.steering,
            saturated,
            weight: e.weight,
            n_consensus: f64::from(e.terms),
            psi_ref: e.slot.psi,
            v_ref: e.slot.omega.drive,
            leader_age: e.leader_age,
        };
        out.diag = diag.to_wire();
        out
    }
}

impl Law for FtccSmc {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {
        self.consensus.reset();
    }

    fn name(&self) -> &str {
        NAME
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testkit::{ch4_scenario as scenario, diag, run_follower as run};
    use crate::control::{build, validate};

    /// Theorem 2 on the nominal model (no noise, no mismatch, clean links). From 10 cm behind,
    /// 5 cm aside and 5° off its slot the car starts far from the surface (|s_w| ≈ 3.9 rad/s);
    /// the reaching law brings s within 1 % of that in under a second. What keeps s from exactly 0
    /// afterwards are the terms the law leaves to the Lipschitz bound (products of the errors and
    /// the path's rates, largest in the tight turns while the errors are still centimetres) and
    /// the zero-order hold: once the errors are sub-millimetre, |s| stays below 5·10⁻⁴ m/s and
    /// 3·10⁻³ rad/s through the turns. On s = 0, ė1 = e2 = −C e1: over a second of straight path
    /// e1 shrinks by e^(−c); the car ends on its slot.
    #[test]
    fn smc_reaches_s_zero_on_the_nominal_model() {
        let s = scenario(NAME, [-0.1, 0.05, 5.0], "");
        assert!(validate(&s).unwrap().is_empty(), "{:?}", validate(&s));
        let mut law = FtccSmc::new(&s, 1).unwrap();
        let c = law.gains().c;
        let (mut s0, mut at_half, mut late, mut err_end) = (None, [0.0f64; 2], [0.0f64; 2], 0.0);
        let mut e1_at = Vec::new();
        run(&s, &mut law, |t, out, truth| {
            let sv = [diag(out, DIAGNOSTICS, "s_v"), diag(out, DIAGNOSTICS, "s_w")];
            s0.get_or_insert(sv);
            let ms = (t * 1000.0).round() as u64;
            if (750..1100).contains(&ms) {
                for k in 0..2 {
                    at_half[k] = at_half[k].max(sv[k].abs());
                }
            }
            if ms >= 6000 {
                for k in 0..2 {
                    late[k] = late[k].max(sv[k].abs());
                }
            }
            if ms == 6000 || ms == 7000 {
                e1_at.push(diag(out, DIAGNOSTICS, "e1_v"));
            }
            err_end = (truth.x - out.reference[0]).hypot(truth.y - out.reference[1]);
        });
        let s0 = s0.unwrap();
        println!(
            "s(0) = {s0:?}; max |s| over [0.75, 1.1) s = {at_half:?}, after 6 s = {late:?}; e1_v at 6, 7 s = {e1_at:?}; final error {err_end:.2e} m"
        );
        assert!(
            s0[0].abs() > 0.05 && s0[1].abs() > 1.0,
            "the case starts off the surface: {s0:?}"
        );
        assert!(
            at_half[1] < 0.01 * s0[1].abs() && at_half[0] < 0.05 * s0[0].abs(),
            "{at_half:?}"
        );
        assert!(late[0] < 5e-4 && late[1] < 3e-3, "{late:?}");
        assert!(
            (e1_at[1] / e1_at[0] - (-c[0]).exp()).abs() < 0.05,
            "{e1_at:?}, c = {c:?}"
        );
        assert!(err_end < 1e-3, "{err_end}");
    }

    /// The linear baseline reaches the same surface, only more slowly near it (no k₂ term).
    #[test]
    fn smc_baseline_has_no_switching_terms() {
        let s = scenario(NAME, [-0.1, 0.05, 5.0], "baseline = true");
        let mut law = FtccSmc::new(&s, 1).unwrap();
        let mut last = 0.0;
        run(&s, &mut law, |_, out, truth| {
            last = (truth.x - out.reference[0]).hypot(truth.y - out.reference[1])
        });
        assert!(last < 1e-3, "{last}");
    }

    #[test]
    fn gains_are_checked_by_name() {
        let bad = scenario(NAME, [0.0; 3], "[control.gains]\nc = [0.0, 12.0]\n");
        match validate(&bad).unwrap_err() {
            GainsError::Invalid { key, .. } => assert_eq!(key, "c"),
            e => panic!("{e:?}"),
        }
        let typo = scenario(NAME, [0.0; 3], "[control.gains]\nk_lat = 2.0\n");
        assert!(
            matches!(validate(&typo).unwrap_err(), GainsError::UnknownKey { key, .. } if key == "k_lat")
        );
        let frame = scenario(NAME, [0.0; 3], "[control.gains]\noffset_frame = \"body\"\n");
        assert!(
            matches!(validate(&frame).unwrap_err(), GainsError::Invalid { key, .. } if key == "offset_frame")
        );
        assert!(build(&scenario(NAME, [0.0; 3], ""), 2).is_err());
        assert_eq!(
            build(&scenario(NAME, [0.0; 3], ""), 1).unwrap().name(),
            NAME
        );
        assert_eq!(diagnostic_names_len(), DIAGNOSTICS.len());
    }

    fn diagnostic_names_len() -> usize {
        assert!(DIAGNOSTICS.len() <= plant::bus::MAX_DIAG);
        crate::control::diagnostic_names(NAME).len()
    }

    /// The chapter 4 path on the default QCar (±0.5 rad): the tips' 1.03 rad is flagged.
    #[test]
    fn an_infeasible_path_is_flagged() {
        let mut s = scenario(NAME, [0.0; 3], "");
        s.vehicle.psi_max = 0.5;
        let w = validate(&s).unwrap();
        assert!(
            w.iter()
                .any(|w| w.contains("psi_max") && w.contains("1.03")),
            "{w:?}"
        );
        s.vehicle.psi_max = 1.2;
        s.vehicle.tau_max = [0.25, 0.1];
        let w = validate(&s).unwrap();
        assert!(w.iter().any(|w| w.contains("tau_max[0]")), "{w:?}");
    }

    /// The bundled scenario's gains are legal and raise no warning.
    #[test]
    fn bundled_ch4_fading_is_clean() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ch4-fading.toml");
        let s = Scenario::load(std::path::Path::new(file)).expect("loads");
        assert_eq!(s.control.law, NAME);
        assert_eq!(validate(&s).unwrap(), Vec::<String>::new());
        assert_eq!(
            Gains::from_control(&s.control).unwrap(),
            Gains::default(),
            "the defaults are the tuned gains"
        );
    }
}
