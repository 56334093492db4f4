//! The socket twins' wire format: every value an `f64`, little-endian, field by field, in the
//! order the structs declare them (the one-hub twin, [`super::sockets`], and the twin with the
//! fleet's processes, [`super::split`], speak it alike).

use std::io::{Read, Write};

use plant::bus::{AgentOutput, Broadcast, LinkSample, MAX_DIAG, Measured, TruthState, VehicleId};

/// The tick that ends a run.
pub(super) const END: u64 = u64::MAX;

pub(super) fn put(w: &mut impl Write, xs: &[f64]) -> std::io::Result<()> {
    for x in xs {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

pub(super) fn get<const N: usize>(r: &mut impl Read) -> std::io::Result<[f64; N]> {
    let mut b = [0u8; 8];
    let mut out = [0.0; N];
    for x in out.iter_mut() {
        r.read_exact(&mut b)?;
        *x = f64::from_le_bytes(b);
    }
    Ok(out)
}

pub(super) const BROADCAST: usize = 15;

pub(super) fn broadcast_to(b: &Broadcast) -> [f64; BROADCAST] {
    [
        b.x,
        b.y,
        b.phi,
        b.psi,
        b.v,
        b.w,
        b.vel[0],
        b.vel[1],
        b.acc[0],
        b.acc[1],
        b.health,
        b.fault_estimate[0],
        b.fault_estimate[1],
        b.slot as f64,
        b.team as f64,
    ]
}

pub(super) fn broadcast_from(x: &[f64]) -> Broadcast {
    Broadcast {
        x: x[0],
        y: x[1],
        phi: x[2],
        psi: x[3],
        v: x[4],
        w: x[5],
        vel: [x[6], x[7]],
        acc: [x[8], x[9]],
        health: x[10],
        fault_estimate: [x[11], x[12]],
        slot: x[13] as i32,
        team: x[14] as u32,
    }
}

/// A link on the wire: from, to, faded, valid, δ, δ*, what was sent and what is received.
pub(super) const LINK: usize = 6 + 2 * BROADCAST;

pub(super) fn link_to(l: &LinkSample) -> [f64; LINK] {
    let mut a = [0.0; LINK];
    a[..6].copy_from_slice(&[
        l.from as f64,
        l.to as f64,
        l.faded as f64,
        l.valid as f64,
        l.delta,
        l.delta_mean,
    ]);
    a[6..6 + BROADCAST].copy_from_slice(&broadcast_to(&l.sent));
    a[6 + BROADCAST..].copy_from_slice(&broadcast_to(&l.received));
    a
}

pub(super) fn link_from(a: &[f64; LINK]) -> LinkSample {
    LinkSample {
        from: a[0] as u32,
        to: a[1] as u32,
        faded: a[2] as u32,
        valid: a[3] as u32,
        delta: a[4],
        delta_mean: a[5],
        sent: broadcast_from(&a[6..6 + BROADCAST]),
        received: broadcast_from(&a[6 + BROADCAST..]),
    }
}

/// A measurement on the wire: vehicle, motors on, x, y, φ, ψ, v, w.
pub(super) const MEASURED: usize = 8;

pub(super) fn measured_to(m: &Measured) -> [f64; MEASURED] {
    [
        m.vehicle as f64,
        m.motors_on as f64,
        m.x,
        m.y,
        m.phi,
        m.psi,
        m.v,
        m.w,
    ]
}

pub(super) fn measured_from(m: &[f64; MEASURED]) -> Measured {
    Measured {
        vehicle: m[0] as u32,
        motors_on: m[1] as u32,
        x: m[2],
        y: m[3],
        phi: m[4],
        psi: m[5],
        v: m[6],
        w: m[7],
    }
}

/// An agent's answer on the wire: τ (2), motors on, the broadcast, the reference (3), the number
/// of diagnostics used and all of `diag`.
pub(super) const ANSWER: usize = 3 + BROADCAST + 3 + 1 + MAX_DIAG;

pub(super) fn answer_to(o: &AgentOutput) -> [f64; ANSWER] {
    let mut a = [0.0; ANSWER];
    a[..3].copy_from_slice(&[o.tau[0], o.tau[1], o.motors_on as f64]);
    a[3..3 + BROADCAST].copy_from_slice(&broadcast_to(&o.state));
    let r = 3 + BROADCAST;
    a[r..r + 3].copy_from_slice(&o.reference);
    a[r + 3] = o.n_diag as f64;
    a[r + 4..].copy_from_slice(&o.diag);
    a
}

pub(super) fn answer_from(a: &[f64; ANSWER], tick: u64, t: f64, vehicle: VehicleId) -> AgentOutput {
    let r = 3 + BROADCAST;
    let mut diag = [0.0; MAX_DIAG];
    diag.copy_from_slice(&a[r + 4..]);
    AgentOutput {
        tick,
        t,
        vehicle,
        motors_on: a[2] as u32,
        tau: [a[0], a[1]],
        state: broadcast_from(&a[3..3 + BROADCAST]),
        reference: [a[r], a[r + 1], a[r + 2]],
        n_diag: a[r + 3] as u32,
        diag,
    }
}

/// The plant's truth of one car on the wire, in [`TruthState`]'s order.
pub(super) const TRUTH: usize = 14;

pub(super) fn truth_to(s: &TruthState) -> [f64; TRUTH] {
    [
        s.vehicle as f64,
        s.flags as f64,
        s.x,
        s.y,
        s.phi,
        s.psi,
        s.v,
        s.w,
        s.tau_cmd[0],
        s.tau_cmd[1],
        s.tau_applied[0],
        s.tau_applied[1],
        s.disturbance[0],
        s.disturbance[1],
    ]
}

pub(super) fn truth_from(x: &[f64; TRUTH]) -> TruthState {
    TruthState {
        vehicle: x[0] as u32,
        flags: x[1] as u32,
        x: x[2],
        y: x[3],
        phi: x[4],
        psi: x[5],
        v: x[6],
        w: x[7],
        tau_cmd: [x[8], x[9]],
        tau_applied: [x[10], x[11]],
        disturbance: [x[12], x[13]],
    }
}

/// A tick's links grouped by receiver (index = vehicle id, `n` of them), in the tick's order:
/// what each agent is sent. Grouped once a tick, as the fleet's agents read theirs by place;
/// filtering the tick's links for each agent would cost links × agents.
pub fn by_receiver(links: &[LinkSample], n: usize) -> Vec<Vec<&LinkSample>> {
    let mut out: Vec<Vec<&LinkSample>> = vec![Vec::new(); n];
    for l in links {
        if let Some(v) = out.get_mut(l.to as usize) {
            v.push(l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_answer_carries_every_field_the_recorder_writes() {
        let mut o = AgentOutput {
            motors_on: 0,
            tau: [1.5, -2.5],
            reference: [3.0, 4.0, 0.5],
            n_diag: 3,
            ..AgentOutput::default()
        };
        o.state.x = 7.0;
        o.state.slot = 2;
        o.diag[0] = 0.25;
        o.diag[MAX_DIAG - 1] = -9.0;
        let back = answer_from(&answer_to(&o), 12, 0.012, 4);
        assert_eq!(back.tau, o.tau);
        assert_eq!(back.motors_on, 0);
        assert_eq!(back.reference, o.reference);
        assert_eq!(back.n_diag, 3);
        assert_eq!(back.diag, o.diag);
        assert_eq!((back.state.x, back.state.slot), (7.0, 2));
        assert_eq!((back.tick, back.vehicle), (12, 4));
    }

    #[test]
    fn truth_and_links_cross_the_wire_whole() {
        let t = TruthState {
            vehicle: 3,
            flags: 1,
            x: 1.0,
            w: -2.0,
            tau_applied: [0.5, -0.25],
            disturbance: [0.0, 7.0],
            ..TruthState::default()
        };
        assert_eq!(truth_from(&truth_to(&t)), t);
        let mut l = LinkSample {
            from: 2,
            to: 5,
            faded: 1,
            valid: 1,
            delta: 0.93,
            delta_mean: 0.95,
            ..LinkSample::default()
        };
        l.sent.x = 4.0;
        l.received.x = 3.72;
        l.received.team = 9;
        let back = link_from(&link_to(&l));
        assert_eq!((back.from, back.to, back.faded, back.valid), (2, 5, 1, 1));
        assert_eq!((back.delta, back.delta_mean), (0.93, 0.95));
        assert_eq!(
            (back.sent.x, back.received.x, back.received.team),
            (4.0, 3.72, 9)
        );
    }
}
