//! The control laws, behind one interface.
//!
//! Once per control tick the agent process hands its law an [`Input`] — the time, its car's
//! measured state, and what it heard from the leader and from its neighbours during the previous
//! tick — and gets back an [`Output`]: the torque for the plant, what to broadcast about itself
//! (health, fault estimate, slot), the point it should be at, its internals for the log, and any
//! events. Laws are plain state machines: no I/O, no clock, no iceoryx2; time comes in `Input::t`.
//!
//! | law (`control.law`) | file            | thesis                                               |
//! |---------------------|-----------------|------------------------------------------------------|
//! | `formation`         | [`formation`]   | ch. 3 Stage 1 (eq. 3.6–3.12) over a computed-torque velocity loop |
//! | `dftfc`             | [`dftfc`]       | ch. 3 Stages 1 + 2: HOSM observer, super-twisting, severity, re-assignment (eq. 3.17–3.50) |
//! | `ftcc_smc`          | [`ftcc_smc`]    | ch. 4 SMC under fading (eq. 4.10–4.16) on consistent dimensions ([`consensus`]) |
//! | `ftcc_itsm`         | [`ftcc_itsm`]   | ch. 4 ITSM FTCC under fading and faults (eq. 4.28–4.33) on consistent dimensions |
//! | `aftcc`             | [`aftcc`]       | ch. 5 adaptive NFTSM FTCC under fading, faults and disturbances (eq. 5.13–5.18) on the same dimensions |
//! | (leader, id 0)      | [`leader`]      | the virtual vehicle of ch. 3 / the virtual leader of ch. 4–5 |
//!
//! [`build`] picks the law for a vehicle, [`validate`] checks `[control.gains]` before any
//! process exists (unknown keys are refused, naming them; every law reads its gains through the
//! one toolkit of [`gains`], which also lists them: [`gain_keys`]), and [`diagnostic_names`]
//! names the `diag` entries a law writes, for the recorder.
//!
//! A per-channel quantity — a torque (τ₁, τ₂), ω̄ = (v, w), a sliding surface — is a
//! [`channels::Channels`] (`[drive, steering]`), never a `nalgebra::Vector2`, which the laws keep
//! for world vectors (x, y); the two meet only at the model's matrices, explicitly.
//!
//! Every law assumes the nominal car `scenario.vehicle`; the plant simulates the mismatched one.

use std::f64::consts::FRAC_PI_2;

use plant::Scenario;
use plant::bus::{Broadcast, EventKind, LEADER, Level, MAX_DIAG, Measured, VehicleId};
use plant::scenario::{Control, LeaderKind};

use crate::assignment::Assignment;
use crate::error::{GainsError, LawError};

#[macro_use]
mod diag;

pub mod aftcc;
pub mod channels;
pub mod consensus;
pub mod dftfc;
pub mod formation;
pub mod ftcc_itsm;
pub mod ftcc_smc;
pub mod gains;
pub mod leader;
pub mod registry;
#[cfg(test)]
pub(crate) mod testkit;

pub use registry::{InternalsPlot, LawSpec};

/// The registry's laws, the thesis': one entry per law, each defined in its own file. Adding a
/// law is a file (with its `LawSpec`), its `mod` line above and its entry here; a binary built on
/// the `fleet` crate adds its own without touching this list ([`registry::register`]).
pub const LAWS: &[&LawSpec] = &[
    &formation::LAW,
    &dftfc::LAW,
    &ftcc_smc::LAW,
    &ftcc_itsm::LAW,
    &aftcc::LAW,
];

/// One vehicle this car hears: the leader, or a follower neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Who sent it.
    pub id: VehicleId,
    /// a_ij for a follower neighbour, b_i for the leader (eq. 4.1); 0 or 1 in the scenarios.
    pub weight: f64,
    /// Its broadcast as received (already faded on follower links, eq. 4.11). Sent one control
    /// period before the tick it is used in.
    pub state: Broadcast,
    /// δ*, the mean fading gain the receiver knows for this link (1 on clean links).
    pub delta_mean: f64,
    /// A new broadcast arrived for this tick (false: `state` is the last one heard).
    pub fresh: bool,
    /// (l_x, l_y), that vehicle's formation offset in the leader frame, m (leader: [0, 0]).
    pub offset: [f64; 2],
}

/// What a law sees at tick k.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    /// t_k, simulation time, s.
    pub t: f64,
    /// T_c, the control period, s: `tau` is held over [t_k, t_k + T_c).
    pub dt: f64,
    /// This car.
    pub me: VehicleId,
    /// (l_x, l_y), this car's formation offset in the leader frame (x ahead, y left), m.
    pub offset: [f64; 2],
    /// This car's measured state at t_k (noise added by the plant).
    pub meas: Measured,
    /// The leader's broadcast, if this car hears the leader (b_i = 1).
    pub leader: Option<&'a Neighbour>,
    /// The followers this car hears (a_ij = 1).
    pub neighbours: &'a [Neighbour],
}

/// What a law returns at tick k.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Output {
    /// τ_N = (τ₁ drive, τ₂ steering), N·m (the model's units), already within `tau_max`.
    pub tau: [f64; 2],
    /// False: switch this car's motors off (severe fault, Algorithm 3.1).
    pub motors_on: bool,
    /// 1 healthy, 0 < h < 1 accommodating a partial fault, 0 excluded.
    pub health: f64,
    /// Δϑ̂, this car's estimate of its additive actuator fault (drive, steering), N·m.
    pub fault_estimate: [f64; 2],
    /// Slot of the current formation pattern this car holds (−1: none).
    pub slot: i32,
    /// (x, y, heading) this car should have now, world frame, m and rad.
    pub reference: [f64; 3],
    /// The law's internals; entry k is named `diagnostic_names(law)[k]`, the rest stay 0.
    pub diag: [f64; MAX_DIAG],
    /// Events of this tick.
    pub events: Vec<LawEvent>,
    /// A re-assignment this car solved this tick (eq. 3.50), for `/formation/assignment`.
    pub assignment: Option<Assignment>,
}

/// Something a law wants logged (detection, exclusion, a warning, …).
#[derive(Debug, Clone, PartialEq)]
pub struct LawEvent {
    /// What happened.
    pub kind: EventKind,
    /// How much it matters.
    pub level: Level,
    /// The actuator input it concerns (0 drive, 1 steering), if any.
    pub channel: Option<usize>,
    /// A number that goes with it (a fault estimate, a distance, …).
    pub value: f64,
    /// One line for humans.
    pub message: String,
}

/// A control law of one vehicle.
pub trait Law: Send {
    /// One control tick: from what the car measures and hears, the command and the broadcast
    /// fields. Takes `&mut self` because laws keep state between ticks (integrals, observers,
    /// what was last heard).
    ///
    /// An error is a law that cannot go on (a Python law that raised): the agent switches its
    /// car's motors off from this tick and the others exclude it (`crate::runtime`).
    fn step(&mut self, input: &Input) -> Result<Output, LawError>;
    /// Forget all state, as at t = 0.
    fn reset(&mut self);
    /// The law's name, as in `control.law` (the leader's is `"leader"`).
    fn name(&self) -> &str;
    /// The names of `Output::diag[0..n]`; the registry's for a law it has.
    fn diagnostic_names(&self) -> Vec<String> {
        diagnostic_names(self.name())
            .iter()
            .map(|n| n.to_string())
            .collect()
    }
}

/// The law vehicle `me` runs in `scenario`: the virtual leader for id 0 (or, for a `car` leader,
/// the `formation` law with a zero offset tracking the path itself), its own `[control]` for a
/// follower ([`Scenario::control_of`]) from the registry. A Python law is refused
/// ([`GainsError::Python`]): its own process builds it.
pub fn build(scenario: &Scenario, me: VehicleId) -> Result<Box<dyn Law>, GainsError> {
    if me == LEADER {
        return match scenario.leader.kind {
            LeaderKind::Virtual => Ok(Box::new(leader::VirtualLeader::new(
                scenario.leader.path.clone(),
            ))),
            LeaderKind::Car => Ok(Box::new(formation::Formation::new(scenario, me)?)),
        };
    }
    let mine = scenario.for_vehicle(me);
    let law = mine.control.law.as_str();
    if registry::python_law(law).is_some() {
        return Err(GainsError::Python { law: law.into() });
    }
    let spec = registry::find(law).ok_or_else(|| unknown_law(law))?;
    (spec.build)(&mine, me)
}

/// Names of `Output::diag[0..n]` for the law called `law` (a `Law::name()`); empty for a law
/// the registry does not have. The recorder uses them as JSON field names.
pub fn diagnostic_names(law: &str) -> &'static [&'static str] {
    if law == leader::NAME {
        return leader::DIAGNOSTICS;
    }
    registry::find(law).map_or(&[], |l| l.diagnostics)
}

/// Every key of `[control.gains]` the law called `law` reads, with its default, in the order it
/// reads them (for `dftfc`: its own, then Stage 1's); empty for a law the registry lacks.
pub fn gain_keys(law: &str) -> Vec<gains::GainKey> {
    registry::find(law).map_or_else(Vec::new, |l| (l.gain_keys)())
}

/// Checks the `[control]` of every follower of `scenario` before anything runs — the team's, and
/// each `[[vehicle_law]]`'s: the law exists, its gains parse with no unknown key and lie in
/// range. Returns warnings about gains that are legal but doubtful (a loop too fast for the
/// control period, avoidance active inside the formation, …). Python laws are left to their
/// interpreter (the launcher asks it); only their name is checked here.
pub fn validate(scenario: &Scenario) -> Result<Vec<String>, GainsError> {
    let mut warnings: Vec<String> = Vec::new();
    let mut seen: Vec<Control> = Vec::new();
    for f in &scenario.followers {
        let control = scenario.control_of(f.id);
        if seen.contains(&control) {
            continue;
        }
        seen.push(control.clone());
        let law = control.law.as_str();
        if registry::python_law(law).is_some() {
            continue;
        }
        let spec = registry::find(law).ok_or_else(|| unknown_law(law))?;
        let own = scenario.vehicle_law.iter().any(|v| v.vehicle == f.id);
        for w in (spec.validate)(&scenario.for_vehicle(f.id))? {
            let w = if own {
                format!("vehicle {} ({law}): {w}", f.id)
            } else {
                w
            };
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
    }
    Ok(warnings)
}

/// What a follower broadcasts about itself at tick k: its measured state, world velocity
/// v (cos φ, sin φ) and centripetal acceleration (v² tan ψ / L)(−sin φ, cos φ) (the tangential
/// part is not measured and is left out), and the health, fault estimate and slot of its law.
/// `team` is the team size it believes in.
pub fn follower_broadcast(meas: &Measured, out: &Output, wheelbase: f64, team: u32) -> Broadcast {
    let (s, c) = meas.phi.sin_cos();
    let psi = meas.psi.clamp(-FRAC_PI_2 + 1e-3, FRAC_PI_2 - 1e-3);
    let a_n = meas.v * meas.v * psi.tan() / wheelbase;
    Broadcast {
        x: meas.x,
        y: meas.y,
        phi: meas.phi,
        psi: meas.psi,
        v: meas.v,
        w: meas.w,
        vel: [meas.v * c, meas.v * s],
        acc: [-a_n * s, a_n * c],
        health: out.health,
        fault_estimate: out.fault_estimate,
        slot: out.slot,
        team,
    }
}

/// Refuses to build follower law `law` for a vehicle that is not a follower of `scenario`.
pub(crate) fn require_follower(
    scenario: &Scenario,
    me: VehicleId,
    law: &str,
) -> Result<(), GainsError> {
    if me == LEADER || scenario.follower(me).is_none() {
        return Err(GainsError::NoSuchVehicle {
            law: law.into(),
            vehicle: me,
        });
    }
    Ok(())
}

fn unknown_law(law: &str) -> GainsError {
    GainsError::UnknownLaw {
        law: law.into(),
        known: registry::names(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const BASE: &str = r#"
        name = "t"
        duration_s = 1.0
        [leader.path]
        kind = "circle"
        speed = 1.35
        omega = 0.5
        start = [0.0, -2.7]
        [[followers]]
        id = 1
        offset = [0.0, 0.5]
        [[followers]]
        id = 2
        offset = [0.0, -0.5]
    "#;

    fn scenario(extra: &str) -> Scenario {
        let text = format!("{BASE}\n{extra}");
        let s = Scenario::parse(&text, Path::new("t.toml")).expect("parses");
        s.validate(Path::new("t.toml")).expect("valid");
        s
    }

    #[test]
    fn unknown_gain_is_refused_by_name() {
        let s = scenario(
            "[control]\nlaw = \"formation\"\n[control.gains]\nk_c = [2.0, 2.0]\nkc_typo = 3.0\n",
        );
        let err = validate(&s).unwrap_err();
        match &err {
            GainsError::UnknownKey { law, key, known } => {
                assert_eq!(law, "formation");
                assert_eq!(key, "kc_typo");
                assert!(known.contains(&"k_c") && known.contains(&"look_ahead"));
            }
            e => panic!("wrong error {e:?}"),
        }
        let text = err.to_string();
        assert!(
            text.contains("control.gains.kc_typo") && text.contains("k_c"),
            "{text}"
        );
        assert!(build(&s, 1).is_err());
    }

    #[test]
    fn gain_of_the_wrong_type_is_named() {
        let s = scenario("[control.gains]\nlook_ahead = \"far\"\n");
        match validate(&s).unwrap_err() {
            GainsError::Invalid { key, .. } => assert_eq!(key, "look_ahead"),
            e => panic!("wrong error {e:?}"),
        }
        let s = scenario("[control.gains]\nk_v = [4.0]\n");
        match validate(&s).unwrap_err() {
            GainsError::Invalid { key, .. } => assert_eq!(key, "k_v"),
            e => panic!("wrong error {e:?}"),
        }
    }

    #[test]
    fn gain_out_of_range_is_named() {
        let s = scenario("[control.gains]\nlook_ahead = -0.1\n");
        match validate(&s).unwrap_err() {
            GainsError::Invalid { key, message, .. } => {
                assert_eq!(key, "look_ahead");
                assert!(message.contains("positive"), "{message}");
            }
            e => panic!("wrong error {e:?}"),
        }
    }

    #[test]
    fn unknown_law_lists_the_known_ones() {
        let s = scenario("[control]\nlaw = \"dftfc_v9\"\n");
        let err = validate(&s).unwrap_err();
        assert_eq!(
            err,
            GainsError::UnknownLaw {
                law: "dftfc_v9".into(),
                known: registry::names()
            }
        );
        let text = err.to_string();
        assert!(
            text.contains("dftfc_v9") && text.contains("formation"),
            "{text}"
        );
        assert!(matches!(build(&s, 1), Err(GainsError::UnknownLaw { .. })));
        // The leader does not run `control.law`.
        assert_eq!(build(&s, LEADER).unwrap().name(), "leader");
    }

    #[test]
    fn defaults_build_and_name_their_diagnostics() {
        let s = scenario("");
        assert!(validate(&s).unwrap().is_empty(), "{:?}", validate(&s));
        let law = build(&s, 2).unwrap();
        assert_eq!(law.name(), "formation");
        assert!(diagnostic_names("formation").len() <= MAX_DIAG);
        assert!(diagnostic_names("leader").len() <= MAX_DIAG);
        assert!(diagnostic_names("nope").is_empty());
        assert!(matches!(
            build(&s, 7),
            Err(GainsError::NoSuchVehicle { vehicle: 7, .. })
        ));
    }

    #[test]
    fn doubtful_gains_warn() {
        let s = scenario(
            "[timing]\ncontrol_period_s = 0.05\nplant_step_s = 0.001\n[control]\nbaseline = true\n[control.gains]\nsafety_radius = 1.5\n",
        );
        let w = validate(&s).unwrap();
        assert!(w.iter().any(|w| w.contains("safety_radius")), "{w:?}");
        assert!(w.iter().any(|w| w.contains("k_v")), "{w:?}");
        assert!(w.iter().any(|w| w.contains("baseline")), "{w:?}");
    }

    #[test]
    fn follower_broadcast_carries_the_measurement() {
        let meas = Measured {
            x: 1.0,
            y: 2.0,
            phi: 0.5,
            psi: 0.1,
            v: 1.2,
            w: 0.01,
            ..Default::default()
        };
        let out = Output {
            health: 1.0,
            slot: 1,
            ..Default::default()
        };
        let b = follower_broadcast(&meas, &out, 0.2, 2);
        assert_eq!(
            (b.x, b.y, b.phi, b.psi, b.v, b.w, b.slot, b.team),
            (1.0, 2.0, 0.5, 0.1, 1.2, 0.01, 1, 2)
        );
        approx::assert_relative_eq!(b.vel[0], 1.2 * 0.5f64.cos());
        // Centripetal acceleration is perpendicular to the velocity, of size v φ̇.
        approx::assert_relative_eq!(
            b.vel[0] * b.acc[0] + b.vel[1] * b.acc[1],
            0.0,
            epsilon = 1e-12
        );
        approx::assert_relative_eq!(
            b.acc[0].hypot(b.acc[1]),
            1.2 * 1.2 * 0.1f64.tan() / 0.2,
            epsilon = 1e-12
        );
    }

    /// The names and their order are the log's schemas (`/agents/*/diagnostics`): pinned as
    /// they were before the diagnostics became typed.
    #[test]
    fn diagnostic_names_are_pinned() {
        let pinned: &[(&str, &[&str])] = &[
            (
                "formation",
                &[
                    "err_along",
                    "err_cross",
                    "err_heading",
                    "cons_along",
                    "cons_cross",
                    "u_x",
                    "u_y",
                    "avoid_x",
                    "avoid_y",
                    "v_d",
                    "phidot_d",
                    "psi_d",
                    "w_d",
                    "vdot_d",
                    "e_v",
                    "e_w",
                    "tau_drive",
                    "tau_steer",
                    "saturated",
                    "min_distance",
                    "n_consensus",
                    "leader_age",
                ],
            ),
            (
                "dftfc",
                &[
                    "err_along",
                    "err_cross",
                    "v_d",
                    "w_d",
                    "vdot_d",
                    "v_hat",
                    "w_hat",
                    "e_v",
                    "e_w",
                    "sta_int_v",
                    "sta_int_w",
                    "tau_drive",
                    "tau_steer",
                    "saturated",
                    "innov_v",
                    "innov_w",
                    "inj_v",
                    "inj_w",
                    "residual",
                    "severity",
                    "gamma_drive",
                    "gamma_steer",
                    "speed_factor",
                    "min_distance",
                ],
            ),
            (
                "ftcc_smc",
                &[
                    "e1_v",
                    "e1_w",
                    "e2_v",
                    "e2_w",
                    "s_v",
                    "s_w",
                    "lateral",
                    "heading",
                    "fold",
                    "raw_x",
                    "raw_y",
                    "raw_psi",
                    "raw_v",
                    "raw_w",
                    "a_v",
                    "a_w",
                    "tau_drive",
                    "tau_steer",
                    "saturated",
                    "weight",
                    "n_consensus",
                    "psi_ref",
                    "v_ref",
                    "leader_age",
                ],
            ),
            (
                "ftcc_itsm",
                &[
                    "e1_v",
                    "e1_w",
                    "e2_v",
                    "e2_w",
                    "s_v",
                    "s_w",
                    "int_v",
                    "int_w",
                    "lateral",
                    "heading",
                    "fold",
                    "raw_x",
                    "raw_y",
                    "raw_psi",
                    "a_v",
                    "a_w",
                    "theta_drive",
                    "theta_steer",
                    "tau_drive",
                    "tau_steer",
                    "saturated",
                    "weight",
                    "psi_ref",
                    "v_ref",
                ],
            ),
            (
                "aftcc",
                &[
                    "s_v",
                    "s_w",
                    "sigma_v",
                    "sigma_w",
                    "switch_v",
                    "switch_w",
                    "layer_v",
                    "layer_w",
                    "e1_v",
                    "e1_w",
                    "e2_v",
                    "e2_w",
                    "eq_v",
                    "eq_w",
                    "a_v",
                    "a_w",
                    "tau_drive",
                    "tau_steer",
                    "saturated",
                    "lateral",
                    "fold",
                    "weight",
                    "raw_x",
                    "raw_y",
                ],
            ),
            (
                "leader",
                &[
                    "x_ref",
                    "y_ref",
                    "heading_ref",
                    "speed_ref",
                    "heading_rate_ref",
                    "ax_ref",
                    "ay_ref",
                ],
            ),
        ];
        for (law, names) in pinned {
            assert_eq!(diagnostic_names(law), *names, "{law}");
        }
    }
}
