//! DFTFC as a whole: its defaults, and closed loops on the plant's physics.

use super::*;
use crate::control::{self, build};
use approx::assert_relative_eq;
use plant::bus::{Event, MAX_DIAG, Measured};
use std::path::Path;

pub(crate) fn scenario(extra: &str) -> Scenario {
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

/// Every event of the fleet of `s` on the plant's physics, over clean links.
fn run(s: &Scenario) -> Vec<Event> {
    crate::control::testkit::fleet_events(s)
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
        let out = law
            .step(&Input {
                t: 0.0,
                dt: 0.001,
                me,
                offset,
                meas,
                leader: Some(&leader),
                neighbours: &healthy,
            })
            .unwrap();
        assert!(out.assignment.is_none());
        let excluded = nb(0.0);
        let out = law
            .step(&Input {
                t: 0.001,
                dt: 0.001,
                me,
                offset,
                meas,
                leader: Some(&leader),
                neighbours: &excluded,
            })
            .unwrap();
        let a = out.assignment.clone().expect("re-assigned");
        assert_eq!(a.vehicles, vec![1, 2, 4]);
        assert_eq!(a.offsets, s.formation.listed()[0].slots);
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
    let (a, b) = (law.step(&input).unwrap(), stage1.step(&input).unwrap());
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
