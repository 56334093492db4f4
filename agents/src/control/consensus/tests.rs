//! The consensus errors against eq. 4.7 / 4.10–4.11 by hand, their rates, the slots.

use super::*;
use crate::control::channels::Channels;
use approx::assert_relative_eq;
use plant::bus::LEADER;

fn line() -> Path2 {
    Path2::Line {
        start: [1.0, 2.0],
        heading: 0.3,
        speed: 1.2,
    }
}

fn nb(
    id: VehicleId,
    weight: f64,
    state: Broadcast,
    delta_mean: f64,
    offset: [f64; 2],
) -> Neighbour {
    Neighbour {
        id,
        weight,
        state,
        delta_mean,
        fresh: true,
        offset,
    }
}

fn input<'a>(
    meas: Measured,
    offset: [f64; 2],
    leader: Option<&'a Neighbour>,
    nbs: &'a [Neighbour],
) -> Input<'a> {
    Input {
        t: 2.0,
        dt: 0.001,
        me: 1,
        offset,
        meas,
        leader,
        neighbours: nbs,
    }
}

fn consensus(path: Path2) -> Consensus {
    // No prediction: the hand-made cases compare the sums to the formula on the data as heard.
    Consensus::new(path, OffsetFrame::World, 0.2, Fold::default(), 0.5, false)
}

/// Eq. 4.7 on a hand-made case: follower 1 hears the leader and followers 2 and 3 over clean
/// links; e₁ = Σ a_ij (p_i − p_j − Δ_ij) + b_i (p_i − p_L − Δ_iL), p = (x, y, ψ), and e₂ on
/// ω̄, computed here by hand from the numbers.
#[test]
fn consensus_errors_are_eq_4_7() {
    let path = line();
    let mut c = consensus(path.clone());
    let lead = evaluate(&path, 2.0);
    let (l1, l2, l3) = ([0.3, -0.2], [-0.4, 0.1], [0.0, 0.5]);
    let me = Measured {
        x: 4.0,
        y: 2.5,
        phi: 0.2,
        psi: 0.05,
        v: 1.1,
        w: 0.3,
        ..Default::default()
    };
    let b2 = Broadcast {
        x: 3.1,
        y: 2.9,
        phi: 0.4,
        psi: -0.02,
        v: 1.3,
        w: -0.1,
        vel: [1.2, 0.5],
        health: 1.0,
        ..Default::default()
    };
    let b3 = Broadcast {
        x: 3.6,
        y: 3.4,
        phi: 0.3,
        psi: 0.01,
        v: 1.0,
        w: 0.2,
        vel: [0.95, 0.3],
        health: 1.0,
        ..Default::default()
    };
    let leader = nb(LEADER, 1.0, Broadcast::default(), 1.0, [0.0; 2]);
    let nbs = [nb(2, 1.0, b2, 1.0, l2), nb(3, 1.0, b3, 1.0, l3)];
    let e = c.errors(&input(me, l1, Some(&leader), &nbs), true);
    // By hand. The leader's slot on a line: ψ_L = 0, w_L = 0, v_L = 1.2.
    let (pl, psi_l, v_l) = ([lead.pos.x, lead.pos.y], 0.0, 1.2);
    let p1 = [me.x, me.y, me.psi];
    let p2 = [b2.x, b2.y, b2.psi];
    let p3 = [b3.x, b3.y, b3.psi];
    let d = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
    let (d12, d13) = (d(l1, l2), d(l1, l3));
    let e1 = [
        (p1[0] - p2[0] - d12[0]) + (p1[0] - p3[0] - d13[0]) + (p1[0] - pl[0] - l1[0]),
        (p1[1] - p2[1] - d12[1]) + (p1[1] - p3[1] - d13[1]) + (p1[1] - pl[1] - l1[1]),
        (p1[2] - p2[2]) + (p1[2] - p3[2]) + (p1[2] - psi_l),
    ];
    let e2 = [
        (me.v - b2.v) + (me.v - b3.v) + (me.v - v_l),
        (me.w - b2.w) + (me.w - b3.w) + me.w,
    ];
    let got = e.thesis_e1();
    for k in 0..3 {
        assert_relative_eq!(got[k], e1[k], epsilon = 1e-9);
    }
    assert_relative_eq!(e.thesis_e2()[0], e2[0], epsilon = 1e-9);
    assert_relative_eq!(e.thesis_e2()[1], e2[1], epsilon = 1e-9);
    assert_eq!((e.weight, e.pinning, e.terms), (3.0, 1.0, 3));
    // The car channels: Jᵀ e₁ with J = [[cos φ, 0], [sin φ, 0], [0, 1]], plus the fold.
    let (s, co) = me.phi.sin_cos();
    assert_relative_eq!(e.e1[0], co * e1[0] + s * e1[1], epsilon = 1e-9);
    assert_relative_eq!(e.lateral, -s * e1[0] + co * e1[1], epsilon = 1e-9);
    assert_relative_eq!(e.e1[1], e1[2] + e.fold, epsilon = 1e-12);
    let f = Fold::default();
    // The heading term is this car's own heading error against its slot (the line's 0.3 rad),
    // weighted by W_i = 3.
    assert_relative_eq!(e.own.phi, me.phi - 0.3, epsilon = 1e-12);
    let z = f.k_lateral * e.lateral + f.k_heading * 3.0 * (me.phi - 0.3);
    assert_relative_eq!(e.fold, f.max * (z / f.max).tanh(), epsilon = 1e-12);
}

/// Eq. 4.10–4.11: a faded neighbour, p_j* = (δ_ji/δ*) p_j. With δ_ji = δ* the division makes
/// the errors those of a clean link; with δ_ji ≠ δ* they are eq. 4.10 with p_j* exactly; ψ
/// (not faded by the channel) is never divided.
#[test]
fn faded_neighbours_follow_eq_4_10() {
    let path = line();
    let me = Measured {
        x: 4.0,
        y: 2.5,
        phi: 0.2,
        psi: 0.05,
        v: 1.1,
        w: 0.3,
        ..Default::default()
    };
    let sent = Broadcast {
        x: 3.1,
        y: 2.9,
        phi: 0.4,
        psi: -0.02,
        v: 1.3,
        w: -0.1,
        vel: [1.2, 0.5],
        acc: [0.1, 0.2],
        health: 1.0,
        ..Default::default()
    };
    let fade = |d: f64| Broadcast {
        x: d * sent.x,
        y: d * sent.y,
        phi: d * sent.phi,
        v: d * sent.v,
        w: d * sent.w,
        vel: [d * sent.vel[0], d * sent.vel[1]],
        acc: [d * sent.acc[0], d * sent.acc[1]],
        ..sent
    };
    let (l1, l2) = ([0.3, -0.2], [-0.4, 0.1]);
    let run = |b: Broadcast, mean: f64, compensate: bool| {
        let nbs = [nb(2, 1.0, b, mean, l2)];
        consensus(path.clone()).errors(&input(me, l1, None, &nbs), compensate)
    };
    let clean = run(sent, 1.0, true);
    let exact = run(fade(0.45), 0.45, true);
    assert_relative_eq!(exact.thesis_e1(), clean.thesis_e1(), epsilon = 1e-12);
    assert_relative_eq!(exact.thesis_e2(), clean.thesis_e2(), epsilon = 1e-12);
    assert_relative_eq!(exact.e1, clean.e1, epsilon = 1e-12);
    assert_relative_eq!(exact.e2, clean.e2, epsilon = 1e-12);
    // δ_ji = 0.5, δ* = 0.45: p_j* = (0.5/0.45) p_j, ψ_j as sent.
    let r = 0.5 / 0.45;
    let e = run(fade(0.5), 0.45, true);
    let want = Vector3::new(
        me.x - r * sent.x - (l1[0] - l2[0]),
        me.y - r * sent.y - (l1[1] - l2[1]),
        me.psi - sent.psi,
    );
    assert_relative_eq!(e.thesis_e1(), want, epsilon = 1e-12);
    assert_relative_eq!(
        e.thesis_e2(),
        Channels::new(me.v - r * sent.v, me.w - r * sent.w),
        epsilon = 1e-12
    );
    assert_eq!(e.pinning, 0.0);
    // Without compensation: the faded signal as received, δ_ji p_j.
    let raw = run(fade(0.5), 0.45, false);
    assert_relative_eq!(
        raw.raw.xy.x,
        me.x - 0.5 * sent.x - (l1[0] - l2[0]),
        epsilon = 1e-12
    );
    assert_relative_eq!(raw.raw.psi, me.psi - sent.psi, epsilon = 1e-12);
}

/// An excluded neighbour, a stale one and a zero weight leave the sums.
#[test]
fn excluded_and_stale_neighbours_leave_the_sums() {
    let path = line();
    let me = Measured {
        x: 4.0,
        y: 2.5,
        v: 1.0,
        ..Default::default()
    };
    let b = Broadcast {
        x: 3.0,
        y: 2.0,
        v: 1.0,
        health: 1.0,
        ..Default::default()
    };
    let mut c = consensus(path);
    let nbs = [nb(2, 1.0, b, 1.0, [0.0; 2])];
    assert_eq!(c.errors(&input(me, [0.0; 2], None, &nbs), true).terms, 1);
    let gone = [nb(2, 1.0, Broadcast { health: 0.0, ..b }, 1.0, [0.0; 2])];
    assert_eq!(c.errors(&input(me, [0.0; 2], None, &gone), true).terms, 0);
    // Not fresh and last heard at t = 2.0: at t = 2.6 it is older than max_age = 0.5 s.
    let stale = [Neighbour {
        fresh: false,
        ..nbs[0]
    }];
    let late = Input {
        t: 2.6,
        ..input(me, [0.0; 2], None, &stale)
    };
    assert_eq!(c.errors(&late, true).terms, 0);
}

/// e2 is the time derivative of e1 along the motion: two cars driving exactly (a 1 ms step
/// of the kinematics) give e1(t + h) − e1(t) ≈ h e2.
#[test]
fn e2_is_the_rate_of_e1() {
    let path = Path2::Circle {
        speed: 1.0,
        omega: 0.5,
        start: [0.0, -2.0],
        heading0: 0.0,
    };
    let l = 0.2;
    // A car that drives the kinematics exactly (ẋ = v cos φ, ẏ = v sin φ, φ̇ = v tan ψ / L,
    // ψ̇ = w), off its slot 0.3 m left of the circle.
    let h = 1e-5;
    let consistent = |t: f64| {
        let (mut x, mut y, mut phi, mut psi): (f64, f64, f64, f64) = (0.05, -1.6, 0.1, 0.1);
        let (v, w) = (1.05, 0.05);
        let n = (t / 1e-4).round() as usize;
        for _ in 0..n {
            x += v * phi.cos() * 1e-4;
            y += v * phi.sin() * 1e-4;
            phi += v * psi.tan() / l * 1e-4;
            psi += w * 1e-4;
        }
        (x, y, phi, psi, v, w)
    };
    let eval = |t: f64, st: (f64, f64, f64, f64, f64, f64)| {
        let (x, y, phi, psi, v, w) = st;
        let meas = Measured {
            x,
            y,
            phi,
            psi,
            v,
            w,
            ..Default::default()
        };
        let mut c = Consensus::new(
            path.clone(),
            OffsetFrame::Leader,
            l,
            Fold::default(),
            0.5,
            false,
        );
        let leader = nb(LEADER, 1.0, Broadcast::default(), 1.0, [0.0; 2]);
        c.errors(
            &Input {
                t,
                dt: 0.001,
                me: 1,
                offset: [0.0, 0.3],
                meas,
                leader: Some(&leader),
                neighbours: &[],
            },
            true,
        )
    };
    let t0 = 1.0;
    let s0 = consistent(t0);
    // Advance the exact kinematics by h from s0.
    let (x, y, phi, psi, v, w) = s0;
    let s1 = (
        x + v * phi.cos() * h,
        y + v * phi.sin() * h,
        phi + v * psi.tan() / l * h,
        psi + w * h,
        v,
        w,
    );
    let (a, b) = (eval(t0, s0), eval(t0 + h, s1));
    let rate = (b.e1 - a.e1) / h;
    assert_relative_eq!(rate.drive, a.e2.drive, epsilon = 1e-3);
    assert_relative_eq!(rate.steering, a.e2.steering, epsilon = 1e-3);
    assert!(a.e1.norm() > 0.01, "the case is off the slot: {:?}", a.e1);
}

/// A slot's ω̄ and ω̄̇ against a circle's closed form: v = V, ψ = atan(L Ω / V), w = 0.
#[test]
fn slot_of_a_circle() {
    let path = Path2::Circle {
        speed: 1.35,
        omega: 0.5,
        start: [0.0, -2.7],
        heading0: 0.0,
    };
    let s = slot_state(&path, [0.3, -0.2], OffsetFrame::World, 0.2, 3.0);
    assert_relative_eq!(s.omega.drive, 1.35, epsilon = 1e-9);
    assert_relative_eq!(s.psi, (0.2 * 0.5 / 1.35f64).atan(), epsilon = 1e-9);
    assert_relative_eq!(s.omega.steering, 0.0, epsilon = 1e-6);
    assert_relative_eq!(s.omega_dot, Channels::zeros(), epsilon = 1e-4);
    let lead = evaluate(&path, 3.0);
    assert_relative_eq!(s.pos, lead.pos + Vector2::new(0.3, -0.2), epsilon = 1e-12);
    // Leader frame, 0.5 m to the left of a CCW circle of radius 2.7: radius 2.2.
    let s = slot_state(&path, [0.0, 0.5], OffsetFrame::Leader, 0.2, 3.0);
    assert_relative_eq!(s.omega.drive, 0.5 * 2.2, epsilon = 1e-6);
    assert_relative_eq!(s.psi, (0.2 / 2.2f64).atan(), epsilon = 1e-6);
    // The Lissajous of chapter 4: w_S against a finite difference of ψ_S over 2 ms.
    let fig8 = Path2::Lissajous {
        amplitude: [1.0, 1.0],
        omega: [-1.0, 0.5],
        phase: [0.0, 0.0],
        center: [0.0, 0.0],
    };
    let (a, b, c) = (
        slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 1.999),
        slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 2.0),
        slot_state(&fig8, [0.0; 2], OffsetFrame::World, 0.2, 2.001),
    );
    assert_relative_eq!(b.omega.steering, (c.psi - a.psi) / 0.002, epsilon = 1e-4);
    assert_relative_eq!(
        b.omega_dot.steering,
        (c.omega.steering - a.omega.steering) / 0.002,
        epsilon = 1e-2
    );
    assert_relative_eq!(
        b.omega_dot.drive,
        (c.omega.drive - a.omega.drive) / 0.002,
        epsilon = 1e-5
    );
}

#[test]
fn sig_is_a_signed_power() {
    assert_relative_eq!(sig(-8.0, 1.0 / 3.0), -2.0, epsilon = 1e-12);
    assert_relative_eq!(sig(4.0, 0.5), 2.0, epsilon = 1e-12);
    assert_eq!(sig(0.0, 0.5), 0.0);
    assert_eq!(sig(0.0, 0.0), 0.0);
    assert_eq!(sig(-3.0, 0.0), -1.0);
    assert_eq!(sat(0.5, 0.25), 1.0);
    assert_eq!(sat(-0.1, 0.2), -0.5);
}

#[test]
fn unfade_divides_exactly_the_faded_fields() {
    let b = Broadcast {
        x: 0.9,
        y: -0.45,
        phi: 0.18,
        psi: 0.1,
        v: 0.45,
        w: 0.09,
        vel: [0.45, 0.0],
        acc: [0.0, 0.045],
        health: 1.0,
        slot: 1,
        team: 2,
        fault_estimate: [0.1, 0.2],
    };
    let u = b.unfaded(0.45);
    assert_relative_eq!(u.x, 2.0, epsilon = 1e-12);
    assert_relative_eq!(u.y, -1.0, epsilon = 1e-12);
    assert_relative_eq!(u.phi, 0.4, epsilon = 1e-12);
    assert_relative_eq!(u.v, 1.0, epsilon = 1e-12);
    assert_relative_eq!(u.w, 0.2, epsilon = 1e-12);
    assert_relative_eq!(u.vel[0], 1.0, epsilon = 1e-12);
    assert_relative_eq!(u.acc[1], 0.1, epsilon = 1e-12);
    assert_eq!(
        (u.psi, u.health, u.slot, u.team, u.fault_estimate),
        (b.psi, b.health, b.slot, b.team, b.fault_estimate)
    );
    assert_eq!(b.unfaded(1.0), b);
}

#[test]
fn graph_norm_of_two_followers() {
    let text = r#"
        name = "g"
        duration_s = 1.0
        leader.path = { kind = "line", speed = 1.0 }
        [[followers]]
        id = 1
        [[followers]]
        id = 2
        [graph]
        a = [[0, 1], [1, 0]]
        b = [1, 1]
    "#;
    let s = Scenario::parse(text, std::path::Path::new("g.toml")).unwrap();
    let m = laplacian_plus_pinning(&s);
    assert_eq!(m, DMatrix::from_row_slice(2, 2, &[2.0, -1.0, -1.0, 2.0]));
    assert_relative_eq!(graph_norm(&s), 3.0, epsilon = 1e-12);
}

#[test]
fn computed_torque_inverts_the_model() {
    let model = VehicleParams::default();
    let m = Measured {
        psi: 0.4,
        v: 0.8,
        w: -0.3,
        ..Default::default()
    };
    let a = Channels::new(0.3, -2.0);
    let tau = computed_torque(&model, &m, &a);
    let f = Vector2::new(-model.rolling * m.v, 0.0);
    let back = model.omega_dot(m.psi, Vector2::new(m.v, m.w), tau.to_vector(), f);
    assert_relative_eq!(Channels::from_vector(back), a, epsilon = 1e-12);
}
