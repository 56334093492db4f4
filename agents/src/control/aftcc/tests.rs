//! AFTCC's surface, equivalent part, adaptation and smoothing against eq. 5.13–5.18, the
//! baseline, the receiver filter and the gains.

use super::*;
use crate::control::channels::Channels;
use crate::control::consensus::{OffsetFrame, computed_torque, slot_state};
use approx::assert_relative_eq;
use plant::bus::{LEADER, Measured};
use rand::RngExt;
use std::path::Path;

/// Chapter 5's team on a line (leader at 0.3 m/s along x): F1 hears the leader, F2 and F3
/// hear F1 (A = [[0,0,0],[1,0,0],[1,0,0]], B = diag(1,0,0)); `extra` appended.
fn scenario(extra: &str) -> Scenario {
    let text = format!(
        r#"
        name = "aftcc-unit"
        duration_s = 10.0
        [vehicle]
        m_c = 2.5
        tau_max = [8.0, 0.1]
        psi_max = 0.8
        [leader.path]
        kind = "line"
        speed = 0.3
        [[followers]]
        id = 1
        offset = [0.0, 0.5]
        [[followers]]
        id = 2
        offset = [0.0, -0.5]
        [[followers]]
        id = 3
        offset = [-0.5, 0.0]
        [graph]
        a = [[0, 0, 0], [1, 0, 0], [1, 0, 0]]
        b = [1, 0, 0]
        [control]
        law = "aftcc"
        {extra}
        "#
    );
    let s = Scenario::parse(&text, Path::new("t.toml")).expect("parses");
    s.validate(Path::new("t.toml")).expect("valid");
    s
}

fn leader() -> Neighbour {
    Neighbour {
        id: LEADER,
        weight: 1.0,
        state: Broadcast::default(),
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0; 2],
    }
}

/// The measurement of a car sitting exactly on its slot at time t.
fn on_slot(s: &Scenario, offset: [f64; 2], t: f64) -> Measured {
    let slot = slot_state(&s.leader.path, offset, OffsetFrame::World, s.vehicle.l, t);
    Measured {
        x: slot.pos.x,
        y: slot.pos.y,
        phi: slot.heading,
        psi: slot.psi,
        v: slot.omega.drive,
        w: slot.omega.steering,
        ..Default::default()
    }
}

/// The surface (5.13) and the law (5.16) are finite, and 0, where the errors are 0 — the
/// point of choosing 1 < η₂ < 2 and η₁ ≥ 1 — and stay finite where only e2 vanishes, where the
/// printed (5.16), which multiplies its whole bracket by |ε₂|^(1−η₂), is infinite.
#[test]
fn surface_and_law_are_finite_at_zero() {
    let g = Gains::default();
    for k in 0..2 {
        let (k1, k2) = (g.k1[k], g.k2[k]);
        assert_eq!(surface(0.0, 0.0, k1, k2, g.eta1, g.eta2), 0.0);
        assert_eq!(equivalent(0.0, 0.0, k1, k2, g.eta1, g.eta2), 0.0);
        assert_eq!(reaching(0.0, 0.0, 0.0, 0.3, &g, k), 0.0);
        for e1 in [-0.4, -1e-9, 0.0, 1e-9, 0.2] {
            for e2 in [-0.5, -1e-300, 0.0, 1e-300, 0.3] {
                let s = surface(e1, e2, k1, k2, g.eta1, g.eta2);
                assert!(s.is_finite());
                assert!(equivalent(e1, e2, k1, k2, g.eta1, g.eta2).is_finite());
                assert!(reaching(e1, e2, s, 0.3, &g, k).is_finite());
            }
        }
    }
    // The printed factor diag(|ε₂|^(1−η₂)) for η₂ = 1.5, at ε₂ = 0:
    assert!(0.0f64.powf(1.0 - g.eta2).is_infinite());
    // A whole step of the law at e = 0: a car exactly on its slot gets the slot's
    // feed-forward torque, B̄⁻¹(M̄ ω̄̇_S + V̄ ω̄ − f), and nothing else.
    let s = scenario("");
    let mut law = Aftcc::new(&s, 1).unwrap();
    let (t, offset) = (2.0, [0.0, 0.5]);
    let meas = on_slot(&s, offset, t);
    let lead = leader();
    let out = law
        .step(&Input {
            t,
            dt: 0.001,
            me: 1,
            offset,
            meas,
            leader: Some(&lead),
            neighbours: &[],
        })
        .unwrap();
    let slot = slot_state(&s.leader.path, offset, OffsetFrame::World, s.vehicle.l, t);
    let want = computed_torque(&s.vehicle, &meas, &slot.omega_dot);
    assert!(out.tau.iter().all(|x| x.is_finite()));
    assert_relative_eq!(out.tau[0], want.drive, epsilon = 1e-9);
    assert_relative_eq!(out.tau[1], want.steering, epsilon = 1e-9);
    for name in ["s_v", "s_w", "e1_v", "e2_v", "switch_v", "eq_v"] {
        let k = DIAGNOSTICS.iter().position(|n| *n == name).unwrap();
        assert!(out.diag[k].abs() < 1e-9, "{name} = {}", out.diag[k]);
    }
}

/// The surface is eq. 5.13 term by term, and u_eq cancels the drift of s: with
/// ė2 = u_eq, ṡ = e2 (1 + K₁η₁|e1|^(η₁−1)) + K₂η₂|e2|^(η₂−1) ė2 = 0 (checked by a finite
/// difference of s along ė1 = e2, ė2 = u_eq).
#[test]
fn equivalent_part_holds_s_constant() {
    let g = Gains::default();
    let (k1, k2, a1, a2) = (g.k1[0], g.k2[0], g.eta1, g.eta2);
    let (e1, e2) = (0.12, -0.07);
    assert_relative_eq!(
        surface(e1, e2, k1, k2, a1, a2),
        e1 + k1 * e1.abs().powf(a1) + k2 * -(e2.abs().powf(a2)),
        epsilon = 1e-15
    );
    let h = 1e-7;
    let u = equivalent(e1, e2, k1, k2, a1, a2);
    let ds =
        (surface(e1 + e2 * h, e2 + u * h, k1, k2, a1, a2) - surface(e1, e2, k1, k2, a1, a2)) / h;
    assert!(ds.abs() < 1e-5, "ṡ = {ds}");
}

/// Eq. 5.17: σ̇ = μ(|s| − κσ) has the fixed point |s|/κ; one step is the exact solution of
/// the ODE with s held; the dead zone moves the fixed point to (|s| − s₀)/κ; κ = 0 integrates.
#[test]
fn adaptive_law_fixed_point_is_s_over_kappa() {
    let (mu, kappa, dt) = (2.5, 0.002, 0.001);
    let s = 0.004;
    let mut sigma = 0.0;
    let mut t = 0.0;
    while t < 5000.0 {
        sigma = adapt(sigma, s, mu, kappa, 0.0, dt);
        t += dt;
    }
    assert_relative_eq!(sigma, s / kappa, max_relative = 1e-9);
    // A fixed point stays put, from either side it is approached monotonically.
    assert_relative_eq!(
        adapt(s / kappa, s, mu, kappa, 0.0, dt),
        s / kappa,
        max_relative = 1e-12
    );
    assert!(adapt(3.0, s, mu, kappa, 0.0, dt) < 3.0 && adapt(1.0, s, mu, kappa, 0.0, dt) > 1.0);
    // Exact over a long step: σ(T) = σ* + (σ₀ − σ*) e^(−μκT).
    let big = 100.0;
    assert_relative_eq!(
        adapt(0.5, s, mu, kappa, 0.0, big),
        2.0 + (0.5 - 2.0) * (-mu * kappa * big).exp(),
        epsilon = 1e-12
    );
    // Dead zone s₀: fixed point (|s| − s₀)/κ, and below s₀ σ only leaks.
    let mut sigma = 0.0;
    for _ in 0..2_000_000 {
        sigma = adapt(sigma, 0.006, mu, 0.02, 0.002, dt);
    }
    assert_relative_eq!(sigma, 0.004 / 0.02, max_relative = 1e-6);
    assert!(adapt(0.2, 0.001, mu, 0.02, 0.002, dt) < 0.2);
    assert_eq!(adapt(0.0, 0.001, mu, 0.02, 0.002, dt), 0.0);
    // κ = 0: a pure integrator of |s|.
    assert_relative_eq!(
        adapt(0.1, 0.01, mu, 0.0, 0.0, 0.5),
        0.1 + mu * 0.01 * 0.5,
        epsilon = 1e-15
    );
}

/// Eq. 5.18: −2σ sign s where σ|s| ≥ χ, −2σ² s/χ inside; the two meet at σ|s| = χ, the term
/// is odd, bounded by 2σ, and 0 without gain.
#[test]
fn smoothing_switches_at_chi() {
    let (sigma, chi) = (0.4, 0.0035);
    let edge = chi / sigma;
    for s in [edge, 1.0001 * edge, 0.01, 3.0] {
        assert_eq!(switching(sigma, s, chi), -2.0 * sigma);
        assert_eq!(switching(sigma, -s, chi), 2.0 * sigma);
    }
    for s in [0.9999 * edge, 0.5 * edge, 1e-6, 0.0] {
        assert_relative_eq!(
            switching(sigma, s, chi),
            -2.0 * sigma * sigma * s / chi,
            epsilon = 1e-15
        );
        assert_relative_eq!(
            switching(sigma, -s, chi),
            2.0 * sigma * sigma * s / chi,
            epsilon = 1e-15
        );
    }
    // Continuous at the switch: just inside and just outside agree to the step.
    let (inside, outside) = (
        switching(sigma, edge * (1.0 - 1e-9), chi),
        switching(sigma, edge * (1.0 + 1e-9), chi),
    );
    assert_relative_eq!(inside, outside, epsilon = 1e-8);
    for k in 0..200 {
        let s = -0.02 + 0.0002 * k as f64;
        assert!(switching(sigma, s, chi).abs() <= 2.0 * sigma + 1e-15);
    }
    assert_eq!(switching(0.0, 0.3, chi), 0.0);
    // The switch sits at χ in σ|s|, whatever σ: the layer narrows as σ grows.
    for sigma in [0.05, 0.3, 2.0] {
        let s = 0.999 * chi / sigma;
        assert!(switching(sigma, s, chi).abs() < 2.0 * sigma);
        assert_eq!(switching(sigma, chi / sigma, chi).abs(), 2.0 * sigma);
    }
}

/// σ adapts under the law and stays put under `control.baseline`, and the projection caps it.
#[test]
fn baseline_gain_is_constant_and_the_adaptive_one_moves() {
    let s = scenario("[control.gains]\nsigma_max = [0.3, 5.0]\n");
    let mut base = s.clone();
    base.control.baseline = true;
    let (t, offset) = (1.0, [0.0, 0.5]);
    let mut meas = on_slot(&s, offset, t);
    meas.x -= 0.2; // 20 cm behind the slot
    let lead = leader();
    let input = Input {
        t,
        dt: 0.001,
        me: 1,
        offset,
        meas,
        leader: Some(&lead),
        neighbours: &[],
    };
    let mut adaptive = Aftcc::new(&s, 1).unwrap();
    let mut constant = Aftcc::new(&base, 1).unwrap();
    assert_eq!(adaptive.sigma(), Channels::zeros());
    assert_eq!(
        constant.sigma(),
        Channels::from(Gains::default().sigma_baseline)
    );
    for _ in 0..2000 {
        adaptive.step(&input).unwrap();
        constant.step(&input).unwrap();
    }
    assert_eq!(
        constant.sigma(),
        Channels::from(Gains::default().sigma_baseline)
    );
    assert_relative_eq!(adaptive.sigma().drive, 0.3, epsilon = 1e-12);
    adaptive.reset();
    assert_eq!(adaptive.sigma(), Channels::zeros());
}

/// Step 1: a neighbour that sits on its slot, heard through a fading channel with δ drawn
/// around δ*: unfiltered it is δ/δ* × its state (eq. 5.8, 11 % noise); filtered its slot
/// error shrinks to a few per cent of that, and is exactly 0 when δ = δ*.
#[test]
fn faded_neighbour_is_low_passed_around_its_slot() {
    let s = scenario("");
    let (offset1, offset2) = ([0.0, 0.5], [0.0, -0.5]);
    let dt = 0.001;
    let run = |tf: f64, spread: f64| {
        let gains = Gains {
            neighbour_filter_s: tf,
            ..Gains::default()
        };
        let mut law = Aftcc::with_gains(2, gains, &s);
        let mut worst: f64 = 0.0;
        let mut rng = plant::keyed::stream(12345, 0x6167_656e_7473_2f66, &[]);
        for k in 0..3000u64 {
            let t = 2.0 + k as f64 * dt;
            let m1 = on_slot(&s, offset1, t - dt);
            let u: f64 = rng.random::<f64>() - 0.5;
            let delta = 0.45 + spread * u;
            let b = Broadcast {
                x: delta * m1.x,
                y: delta * m1.y,
                phi: delta * m1.phi,
                psi: m1.psi,
                v: delta * m1.v,
                w: delta * m1.w,
                vel: [delta * m1.v * m1.phi.cos(), delta * m1.v * m1.phi.sin()],
                health: 1.0,
                ..Default::default()
            };
            let nb = [Neighbour {
                id: 1,
                weight: 1.0,
                state: b,
                delta_mean: 0.45,
                fresh: true,
                offset: offset1,
            }];
            let input = Input {
                t,
                dt,
                me: 2,
                offset: offset2,
                meas: on_slot(&s, offset2, t),
                leader: None,
                neighbours: &nb,
            };
            let heard = law.filtered(&input);
            assert_eq!(heard[0].delta_mean, if tf > 0.0 { 1.0 } else { 0.45 });
            let seen = heard[0].state.unfaded(heard[0].delta_mean);
            if k > 2000 {
                let truth = on_slot(&s, offset1, t - dt);
                worst = worst.max((seen.x - truth.x).hypot(seen.y - truth.y));
            }
        }
        worst
    };
    // δ = δ* exactly: the rebuilt neighbour is its true state.
    assert!(run(0.25, 0.0) < 1e-9);
    // δ uniform in 0.45 ± 0.05 (σ ≈ 0.029, 6.4 % of δ*), the neighbour about 1.5 m from the
    // origin: raw it is up to 0.17 m off (measured), filtered within 8 mm.
    let raw = run(0.0, 0.1);
    let filtered = run(0.25, 0.1);
    assert!(raw > 0.1, "raw {raw}");
    assert!(
        filtered < 0.02 && filtered < raw / 10.0,
        "filtered {filtered}, raw {raw}"
    );
}

/// `[control.gains]` of `aftcc`: unknown keys and singular exponents are refused by name.
#[test]
fn singular_exponents_are_refused() {
    let s = scenario("[control.gains]\neta2 = 2.0\n");
    match crate::control::validate(&s) {
        Err(GainsError::Invalid { key, .. }) => assert_eq!(key, "eta2"),
        other => panic!("{other:?}"),
    }
    let s = scenario("[control.gains]\neta1 = 0.7\n");
    assert!(
        matches!(crate::control::validate(&s), Err(GainsError::Invalid { key, .. }) if key == "eta1")
    );
    let s = scenario("[control.gains]\nxi = 0.0035\n");
    assert!(
        matches!(crate::control::validate(&s), Err(GainsError::UnknownKey { key, .. }) if key == "xi")
    );
    // The printed κ over a short run warns, naming the key; the scenario's setting does not.
    let w = crate::control::validate(&scenario("")).unwrap();
    assert!(w.iter().any(|w| w.starts_with("kappa[0]")), "{w:?}");
    let w = crate::control::validate(&scenario(
        "[control.gains]\nkappa = [0.02, 0.02]\nsigma_max = [0.5, 20.0]\n",
    ))
    .unwrap();
    assert!(!w.iter().any(|w| w.starts_with("kappa")), "{w:?}");
    assert!(crate::control::build(&s, LEADER).is_ok()); // the leader does not run it
    assert!(matches!(
        Aftcc::new(&scenario(""), 9),
        Err(GainsError::NoSuchVehicle { .. })
    ));
}
