//! Formation against its equations, one step at a time, and in closed loop on the plant's own
//! physics and noise ([`crate::control::testkit::run_fleet`]): each car runs as its agent
//! process does and hears the broadcasts of the previous control period, as on the bus.

use super::*;
use crate::control::leader::leader_broadcast;
use crate::control::testkit::run_fleet;
use crate::control::{Input, Neighbour, build};
use approx::assert_relative_eq;
use plant::bus::Measured;
use std::path::Path;

/// The chapter 3 experiment's setting, as a scenario: circle of radius 2.7 m centred on the
/// origin, QCar, noise, 10 % mass mismatch; `extra` is appended (timing, gains, …).
fn scenario(followers: &str, extra: &str) -> Scenario {
    let text = format!(
        r#"
        name = "ch3-stage1"
        duration_s = 40.0
        [vehicle]
        tau_max = [0.25, 0.1]
        psi_max = 0.5
        rolling = 0.02
        [mismatch]
        mass = 1.1
        [noise]
        position_m = 0.002
        angle_rad = 0.002
        speed_mps = 0.005
        steer_rate_radps = 0.02
        [leader.path]
        kind = "circle"
        speed = 1.35
        omega = 0.5
        start = [0.0, -2.7]
        heading0 = 0.0
        {followers}
        {extra}
        "#
    );
    let s = Scenario::parse(&text, Path::new("test.toml")).expect("scenario parses");
    s.validate(Path::new("test.toml"))
        .expect("scenario is valid");
    s
}

/// Two cars side by side, ±0.5 m, a few cm (and a degree) off their slots, at 1.35 m/s.
const SIDE_BY_SIDE: &str = r#"
    [[followers]]
    id = 1
    offset = [0.0, 0.5]
    initial = { x = 0.03, y = -2.18, phi_deg = 1.0, v = 1.35 }
    [[followers]]
    id = 2
    offset = [0.0, -0.5]
    initial = { x = -0.02, y = -3.23, phi_deg = -1.0, v = 1.35 }
"#;

#[derive(Debug)]
struct Outcome {
    /// Per follower: RMS of |p − slot| from `settle` on, m.
    rms: Vec<f64>,
    /// Per follower: max of |p − slot| from `settle` on, m.
    max: Vec<f64>,
    /// Smallest distance between two cars over the whole run, m.
    min_distance: f64,
    /// Fraction of control ticks with a saturated input.
    saturated: f64,
    /// Events the laws emitted.
    events: usize,
    /// |p − slot| of each follower at every whole second, mm.
    profile: Vec<Vec<u32>>,
}

/// Runs `scenario` for `duration` s on the plant (its noise drawn for `seed`), and measures
/// every tick against the exact slots.
fn simulate(s: &Scenario, duration: f64, settle: f64, seed: u64) -> Outcome {
    let mut s = s.clone();
    s.seed = seed;
    s.duration_s = duration;
    let n = s.n_followers();
    let tc = s.timing.control_period_s;
    let per_second = (1.0 / tc).round() as u64;
    let (mut sq, mut cnt, mut max) = (vec![0.0; n], 0usize, vec![0.0f64; n]);
    let mut min_distance = f64::INFINITY;
    let mut profile = Vec::new();
    let (mut sat, mut ticks, mut events) = (0usize, 0usize, 0usize);
    run_fleet(&s, |tick| {
        let vv = evaluate(&s.leader.path, tick.t);
        let whole_second = tick.k % per_second == 0;
        if whole_second {
            profile.push(Vec::new());
        }
        let pos = |id: VehicleId| {
            let c = &tick.truth[id as usize];
            Point2::new(c.x, c.y)
        };
        for (a, f) in s.followers.iter().enumerate() {
            let slot = vv.pos + Rotation2::new(vv.heading) * Vector2::new(f.offset[0], f.offset[1]);
            let err = (pos(f.id) - slot).norm();
            if whole_second {
                profile
                    .last_mut()
                    .expect("pushed")
                    .push((err * 1000.0).round() as u32);
            }
            if tick.t >= settle {
                sq[a] += err * err;
                max[a] = max[a].max(err);
            }
            for g in &s.followers[a + 1..] {
                min_distance = min_distance.min((pos(f.id) - pos(g.id)).norm());
            }
            let out = &tick.outputs[f.id as usize];
            ticks += 1;
            sat += usize::from(Diagnostics::from_wire(&out.diag).saturated != 0.0);
        }
        if tick.t >= settle {
            cnt += 1;
        }
        events += tick.events.len();
    });
    Outcome {
        rms: sq.iter().map(|x| (x / cnt.max(1) as f64).sqrt()).collect(),
        max,
        min_distance,
        saturated: sat as f64 / ticks.max(1) as f64,
        events,
        profile,
    }
}

impl Outcome {
    /// First whole second from which every follower stays within `mm` of its slot.
    fn settled_within(&self, mm: u32) -> Option<usize> {
        (0..self.profile.len())
            .find(|&k| self.profile[k..].iter().all(|e| e.iter().all(|x| *x <= mm)))
    }
}

fn assert_tracks(o: &Outcome, rms_max: f64, min_distance: f64) {
    for (i, rms) in o.rms.iter().enumerate() {
        assert!(
            *rms < rms_max,
            "follower {}: RMS {:.1} mm ≥ {:.1} mm: {o:?}",
            i + 1,
            rms * 1e3,
            rms_max * 1e3
        );
    }
    assert!(
        o.min_distance > min_distance,
        "cars {:.3} m apart: {o:?}",
        o.min_distance
    );
}

/// The brief's case: side by side ±0.5 m on chapter 3's circle, QCar, noise, 10 % mass
/// mismatch, 1 ms control period; RMS from 10 s to 40 s.
#[test]
fn side_by_side_on_the_circle_at_1ms() {
    let s = scenario(SIDE_BY_SIDE, "");
    assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
    for seed in [7, 8, 9] {
        let o = simulate(&s, 40.0, 10.0, seed);
        println!(
            "T_c = 1 ms, seed {seed}: {o:?}, within 1 cm from {:?} s",
            o.settled_within(10)
        );
        assert_tracks(&o, 0.05, 0.3);
        // What the design reaches (about 0.4 mm); the 5 cm bound is the brief's. The
        // transient is the drive's: both cars start 0.25 m/s off their slots' speeds and
        // tau_max / m is only 0.078 m/s².
        assert_tracks(&o, 0.005, 0.3);
        assert!(o.max.iter().all(|m| *m < 0.01), "{o:?}");
        assert!(o.settled_within(10).is_some_and(|k| k <= 11), "{o:?}");
        assert!(o.saturated < 0.3, "{o:?}");
        assert_eq!(o.events, 0);
    }
}

/// Same at a 10 ms control period, torque held over 10 plant steps.
#[test]
fn side_by_side_on_the_circle_at_10ms() {
    let s = scenario(
        SIDE_BY_SIDE,
        "[timing]\ncontrol_period_s = 0.01\nplant_step_s = 0.001\n",
    );
    assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
    for seed in [7, 8, 9] {
        let o = simulate(&s, 40.0, 10.0, seed);
        println!(
            "T_c = 10 ms, seed {seed}: {o:?}, within 1 cm from {:?} s",
            o.settled_within(10)
        );
        assert_tracks(&o, 0.05, 0.3);
        assert_tracks(&o, 0.005, 0.3);
        assert!(o.settled_within(10).is_some_and(|k| k <= 11), "{o:?}");
    }
}

/// The broadcasts are one control period old. Extrapolated over that age (`predict`, the
/// default) they cost nothing; used as received, each delayed quantity — a neighbour's pose,
/// a car leader's pose — drags the formation back by about v·T_c. Here the leader is a
/// `car` (its broadcast, a perfect car on the path, is used instead of the path itself).
#[test]
fn one_period_delay_is_compensated_by_prediction() {
    let at = |tc: f64, predict: bool| {
        let extra =
            format!("[timing]\ncontrol_period_s = {tc}\n[control.gains]\npredict = {predict}\n");
        let mut s = scenario(SIDE_BY_SIDE, &extra);
        s.leader.kind = LeaderKind::Car;
        let o = simulate(&s, 40.0, 15.0, 7);
        println!("car leader, T_c = {tc} s, predict {predict}: {o:?}");
        o
    };
    let worst = |o: &Outcome| o.rms.iter().copied().fold(0.0, f64::max);
    let (on_1, off_1, on_10, off_10) = (
        at(0.001, true),
        at(0.001, false),
        at(0.01, true),
        at(0.01, false),
    );
    assert!(
        worst(&on_1) < 0.002 && worst(&on_10) < 0.002,
        "{on_1:?} {on_10:?}"
    );
    assert!(worst(&off_1) > 0.001 && worst(&off_1) < 0.005, "{off_1:?}");
    assert!(worst(&off_10) > 0.01 && worst(&off_10) < 0.05, "{off_10:?}");
    // With the virtual leader evaluated locally only the neighbour's delay is left.
    let extra = "[timing]\ncontrol_period_s = 0.01\n[control.gains]\npredict = false\n";
    let o = simulate(&scenario(SIDE_BY_SIDE, extra), 40.0, 15.0, 7);
    println!("virtual leader, T_c = 0.01 s, predict false: {o:?}");
    assert!(worst(&o) < worst(&off_10), "{o:?}");
}

/// The bundled chapter 3 scenario meets its own `[expect]` with this law, in this file's
/// harness (its own noise draws, not the plant's).
#[test]
fn bundled_ch3_formation_meets_its_expectations() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/ch3-formation.toml"
    );
    let s = Scenario::load(Path::new(file)).expect("the bundled scenario loads");
    assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
    let o = simulate(&s, s.duration_s, s.expect.settle_s, s.seed);
    println!("scenarios/ch3-formation.toml: {o:?}");
    assert_tracks(
        &o,
        s.expect.max_rms_error_m.unwrap_or(0.05),
        s.expect.min_separation_m.unwrap_or(0.3),
    );
}

/// A non-circular path (an ellipse, Lissajous with equal frequencies): heading rate and slot
/// speeds vary, the φ̈_L term the broadcast cannot carry is dropped.
#[test]
fn side_by_side_on_an_ellipse() {
    let text = r#"
        name = "ellipse"
        duration_s = 60.0
        [mismatch]
        mass = 1.1
        [noise]
        position_m = 0.002
        angle_rad = 0.002
        speed_mps = 0.005
        steer_rate_radps = 0.02
        [leader.path]
        kind = "lissajous"
        amplitude = [3.0, 2.5]
        omega = [-0.2, -0.2]
        [[followers]]
        id = 1
        offset = [0.0, 0.4]
        initial = { x = 0.02, y = 2.12, phi_deg = 180.0, v = 0.55 }
        [[followers]]
        id = 2
        offset = [0.0, -0.4]
        initial = { x = -0.02, y = 2.88, phi_deg = 180.0, v = 0.55 }
    "#;
    let s = Scenario::parse(text, Path::new("ellipse.toml")).unwrap();
    assert_eq!(crate::control::validate(&s).unwrap(), Vec::<String>::new());
    let o = simulate(&s, 60.0, 10.0, 5);
    println!("ellipse: {o:?}");
    assert_tracks(&o, 0.01, 0.3);
}

/// A figure eight too tight for the steering limit is flagged before the run.
#[test]
fn infeasible_slots_are_flagged() {
    let text = r#"
        name = "fig8"
        duration_s = 60.0
        [leader.path]
        kind = "lissajous"
        amplitude = [2.5, 1.2]
        omega = [0.15, 0.3]
        phase = [0.0, -1.5707963267948966]
        [[followers]]
        id = 1
        offset = [0.0, 0.4]
        [[followers]]
        id = 2
        offset = [0.0, -0.4]
    "#;
    let s = Scenario::parse(text, Path::new("fig8.toml")).unwrap();
    let w = crate::control::validate(&s).unwrap();
    assert!(
        w.iter()
            .any(|w| w.contains("followers[1].offset") && w.contains("psi_max")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.contains("followers[2].offset") && w.contains("psi_max")),
        "{w:?}"
    );
}

/// The cars start on each other's side (0.3 m staggered) and must cross: the repulsion keeps
/// them apart (a QCar is 0.21 m wide), then both settle in their slots.
#[test]
fn crossing_cars_do_not_collide() {
    let swap = r#"
        [[followers]]
        id = 1
        offset = [0.0, 0.5]
        initial = { x = 0.15, y = -3.2, v = 1.35 }
        [[followers]]
        id = 2
        offset = [0.0, -0.5]
        initial = { x = -0.15, y = -2.2, v = 1.35 }
    "#;
    let o = simulate(&scenario(swap, ""), 30.0, 15.0, 3);
    println!("crossing: {o:?}");
    assert_tracks(&o, 0.005, 0.3);
    assert!(
        o.events >= 2,
        "entering and leaving the safety radius are events: {o:?}"
    );
}

/// Slots 0.2 m apart, inside the safety radius: the repulsion wins and the cars settle
/// staggered, never closer than 0.3 m.
#[test]
fn overlapping_slots_are_kept_apart() {
    let tight = r#"
        [[followers]]
        id = 1
        offset = [0.0, 0.1]
        initial = { x = 0.0, y = -2.2, v = 1.35 }
        [[followers]]
        id = 2
        offset = [0.0, -0.1]
        initial = { x = 0.0, y = -3.2, v = 1.35 }
    "#;
    let s = scenario(tight, "");
    assert!(
        crate::control::validate(&s)
            .unwrap()
            .iter()
            .any(|w| w.contains("safety_radius"))
    );
    let o = simulate(&s, 40.0, 20.0, 3);
    println!("overlapping slots: {o:?}");
    assert!(o.min_distance > 0.3, "{o:?}");
}

// ---- One step of the law against its equations. ----

fn one_follower() -> (Scenario, Formation) {
    let s = scenario(SIDE_BY_SIDE, "");
    let law = Formation::new(&s, 1).unwrap();
    (s, law)
}

fn input<'a>(
    t: f64,
    offset: [f64; 2],
    meas: Measured,
    leader: Option<&'a Neighbour>,
    nb: &'a [Neighbour],
) -> Input<'a> {
    Input {
        t,
        dt: 0.001,
        me: 1,
        offset,
        meas,
        leader,
        neighbours: nb,
    }
}

/// A car exactly on its slot of the circle, at the slot's speed and steering angle: eq. 3.7
/// gives u = ḣ_s, eq. 3.12 the slot's (v, φ̇), the steering law the slot's ψ, and the velocity
/// loop only the rolling resistance.
#[test]
fn on_its_slot_the_law_holds_the_slot() {
    let (s, mut law) = one_follower();
    let t = 4.0;
    let (omega, r): (f64, f64) = (0.5, 2.2); // slot 0.5 m inside the 2.7 m circle
    let phi = omega * t;
    let (x, y) = (r * phi.sin(), -r * phi.cos());
    let v = omega * r;
    let psi = (s.vehicle.l * omega / v).atan();
    let meas = Measured {
        x,
        y,
        phi,
        psi,
        v,
        w: 0.0,
        ..Default::default()
    };
    // Heard one period late and extrapolated to t: exact to ½ jerk T_c² ≈ 2e-7.
    let lead = Neighbour {
        id: LEADER,
        weight: 1.0,
        state: leader_broadcast(&s.leader.path, t - 0.001),
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0; 2],
    };
    let out = law
        .step(&input(t, [0.0, 0.5], meas, Some(&lead), &[]))
        .unwrap();
    let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
    assert_relative_eq!(out.reference[0], x, epsilon = 1e-6);
    assert_relative_eq!(out.reference[1], y, epsilon = 1e-6);
    assert_relative_eq!(out.reference[2], phi, epsilon = 1e-6);
    assert_relative_eq!(dg("err_along"), 0.0, epsilon = 1e-6);
    assert_relative_eq!(dg("cons_cross"), 0.0, epsilon = 1e-6);
    assert_relative_eq!(dg("v_d"), v, epsilon = 1e-6);
    assert_relative_eq!(dg("phidot_d"), omega, epsilon = 1e-6);
    // ψ_d = atan(L φ̇ v / (v² + ε²)): atan(L φ̇ / v) up to the regularisation.
    let eps = law.gains().speed_eps;
    assert_relative_eq!(
        dg("psi_d"),
        (s.vehicle.l * omega * v / (v * v + eps * eps)).atan(),
        epsilon = 1e-6
    );
    assert_relative_eq!(dg("psi_d"), psi, epsilon = 1e-3);
    // The velocity loop (eq. 3.29 with K_v e): with w = 0, V̄ω̄ = 0, so
    // τ = B̄⁻¹(M̄ (ω̄̇_d − K_v e) + (rolling v, 0)); e is only the regularisation's ψ_d − ψ.
    let k = law.gains().k_v;
    assert!(
        dg("e_v").abs() < 1e-6 && dg("vdot_d").abs() < 1e-9,
        "{} {}",
        dg("e_v"),
        dg("vdot_d")
    );
    let a = Vector2::new(dg("vdot_d") - k[0] * dg("e_v"), -k[1] * dg("e_w"));
    let force = s.vehicle.m_bar(psi) * a + Vector2::new(s.vehicle.rolling * v, 0.0);
    assert_relative_eq!(
        out.tau[0],
        force.x / (1.0 + psi.sin().powi(2)),
        epsilon = 1e-12
    );
    assert_relative_eq!(out.tau[1], force.y, epsilon = 1e-12);
    assert_relative_eq!(
        out.tau[0],
        s.vehicle.rolling * v / (1.0 + psi.sin().powi(2)),
        epsilon = 2e-3
    );
}

/// Eq. 3.6 with (l_x, l_y) = (d, 0): B̄_v (v_d, φ̇_d) reproduces u.
#[test]
fn look_ahead_map_inverts_b_v() {
    let (_, mut law) = one_follower();
    let d = law.gains().look_ahead;
    for (k, phi) in [0.3, -2.0, 1.4, 3.0].into_iter().enumerate() {
        let meas = Measured {
            x: 0.1 * k as f64,
            y: -2.0,
            phi,
            psi: 0.05,
            v: 1.0,
            ..Default::default()
        };
        let out = law.step(&input(1.0, [0.0, 0.5], meas, None, &[])).unwrap();
        let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
        let (v, phidot) = (dg("v_d"), dg("phidot_d"));
        if v <= law.gains().v_min || v >= law.gains().v_max {
            continue; // clamped: the map is not inverted exactly
        }
        let (sn, cs) = phi.sin_cos();
        assert_relative_eq!(cs * v - d * sn * phidot, dg("u_x"), epsilon = 1e-12);
        assert_relative_eq!(sn * v + d * cs * phidot, dg("u_y"), epsilon = 1e-12);
    }
}

/// Eq. 3.7 with the leader as a neighbour: c = b_i p̃_i + a_ij (p̃_i − p̃_j).
#[test]
fn consensus_term_includes_the_leader() {
    let (s, mut law) = one_follower();
    let t = 0.0;
    // The virtual vehicle at (0, −2.7) heading 0, at rest for this test's purpose of geometry.
    let lead_state = Broadcast {
        x: 0.0,
        y: -2.7,
        phi: 0.0,
        v: 1.35,
        vel: [1.35, 0.0],
        ..Default::default()
    };
    let lead = Neighbour {
        id: LEADER,
        weight: 1.0,
        state: lead_state,
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0; 2],
    };
    let gains = Gains {
        predict: false,
        ..law.gains().clone()
    };
    law = Formation::with_gains(
        1,
        gains,
        s.vehicle.clone(),
        s.leader.path.clone(),
        LeaderKind::Car,
    );
    // Me 3 cm ahead of my slot (0, −2.2); my neighbour 5 cm behind its slot (0, −3.2).
    let me = Measured {
        x: 0.03,
        y: -2.2,
        phi: 0.0,
        v: 1.1,
        ..Default::default()
    };
    let nb_state = Broadcast {
        x: -0.05,
        y: -3.2,
        phi: 0.0,
        v: 1.6,
        health: 1.0,
        ..Default::default()
    };
    let nb = [Neighbour {
        id: 2,
        weight: 1.0,
        state: nb_state,
        delta_mean: 1.0,
        fresh: true,
        offset: [0.0, -0.5],
    }];
    let out = law
        .step(&input(t, [0.0, 0.5], me, Some(&lead), &nb))
        .unwrap();
    let dg = |name: &str| out.diag[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
    // p̃_me = 0.03, p̃_nb = −0.05 (along x, the slot heading); c = 0.03 + (0.03 + 0.05).
    assert_relative_eq!(dg("cons_along"), 0.03 + 0.08, epsilon = 1e-12);
    assert_relative_eq!(dg("cons_cross"), 0.0, epsilon = 1e-12);
    assert_eq!(dg("n_consensus"), 2.0);
    // The same neighbour heard over a faded link (δ = δ* = 0.45, so δ/δ* = 1) is the same.
    let mut faded = nb;
    let st = &mut faded[0].state;
    (st.x, st.y, st.phi, st.v) = (0.45 * st.x, 0.45 * st.y, 0.45 * st.phi, 0.45 * st.v);
    faded[0].delta_mean = 0.45;
    let out = law
        .step(&input(t, [0.0, 0.5], me, Some(&lead), &faded))
        .unwrap();
    assert_relative_eq!(out.diag[3], 0.03 + 0.08, epsilon = 1e-12);
    // An excluded neighbour (health 0) leaves the sum.
    let mut gone = nb;
    gone[0].state.health = 0.0;
    let out = law
        .step(&input(t, [0.0, 0.5], me, Some(&lead), &gone))
        .unwrap();
    assert_relative_eq!(out.diag[3], 0.03, epsilon = 1e-12);
    assert_eq!(out.diag[20], 1.0);
}

/// Eq. 3.8–3.11 replaced by FIRAS: K_o ρ (ρ/d − 1)(ρ/d)² away from the other car inside ρ,
/// nothing outside.
#[test]
fn repulsion_is_firas_inside_the_safety_radius() {
    let (_, mut law) = one_follower();
    let g = law.gains().clone();
    let me = Measured {
        x: 0.0,
        y: -2.2,
        phi: 0.0,
        v: 1.1,
        ..Default::default()
    };
    for dist in [0.4, 0.55, 0.7] {
        let other = Broadcast {
            x: 0.0,
            y: -2.2 - dist,
            phi: 0.0,
            v: 0.0,
            health: 1.0,
            ..Default::default()
        };
        let nb = [Neighbour {
            id: 2,
            weight: 0.0,
            state: other,
            delta_mean: 1.0,
            fresh: true,
            offset: [0.0, -0.5],
        }];
        let out = law.step(&input(0.0, [0.0, 0.5], me, None, &nb)).unwrap();
        let q = g.safety_radius / dist;
        let want = if dist < g.safety_radius {
            (g.k_o[1] * g.safety_radius * (q - 1.0) * q * q).min(g.avoid_max)
        } else {
            0.0
        };
        assert_relative_eq!(out.diag[7], 0.0, epsilon = 1e-12);
        assert_relative_eq!(out.diag[8], want, epsilon = 1e-12);
        assert_relative_eq!(out.diag[19], dist, epsilon = 1e-12);
    }
}

/// A car leader runs this law with offset 0, pinned to the path it evaluates itself.
#[test]
fn a_car_leader_tracks_its_path() {
    let mut s = scenario(SIDE_BY_SIDE, "");
    s.leader.kind = LeaderKind::Car;
    let mut law = build(&s, LEADER).unwrap();
    assert_eq!(law.name(), NAME);
    let meas = Measured {
        x: 0.0,
        y: -2.7,
        phi: 0.0,
        v: 1.35,
        ..Default::default()
    };
    let out = law
        .step(&Input {
            t: 0.0,
            dt: 0.001,
            me: LEADER,
            offset: [0.0; 2],
            meas,
            leader: None,
            neighbours: &[],
        })
        .unwrap();
    assert_eq!(out.reference, [0.0, -2.7, 0.0]);
    assert_eq!(out.diag[20], 1.0); // pinned to the path
    assert_eq!(out.slot, -1);
}
