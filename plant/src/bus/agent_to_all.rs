//! What each agent publishes once per tick: its command to the plant, its broadcast to its
//! neighbours (through the channel), and what the recorder logs of its internals.

use iceoryx2::prelude::ZeroCopySend;

/// Capacity of [`AgentOutput::diag`].
pub const MAX_DIAG: usize = 24;

/// What a car tells its neighbours: its own state as it measures it, and its health.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet/agents/Broadcast/v1")]
#[repr(C)]
pub struct Broadcast {
    /// x, m, world frame.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// φ, rad.
    pub phi: f64,
    /// ψ, rad.
    pub psi: f64,
    /// v, m/s.
    pub v: f64,
    /// w, rad/s.
    pub w: f64,
    /// Velocity in the world frame (ẋ, ẏ), m/s (the leader's is its reference velocity).
    pub vel: [f64; 2],
    /// Acceleration in the world frame (ẍ, ÿ), m/s².
    pub acc: [f64; 2],
    /// 1 healthy, 0 < h < 1 accommodating a partial fault, 0 excluded (severe fault or dead).
    pub health: f64,
    /// The car's own estimate of its additive actuator fault (drive, steering), N·m.
    pub fault_estimate: [f64; 2],
    /// Slot of the current formation pattern this car holds (−1: none).
    pub slot: i32,
    /// Size of the team the sender believes in (healthy cars).
    pub team: u32,
}

impl Broadcast {
    /// What a fading link delivers (eq. 4.11): the fields the channel fades — x, y, φ, v, w,
    /// vel and acc — multiplied by δ; ψ, health, the fault estimate, slot and team pass
    /// unchanged (the protected header of the message, `docs/channel.md`).
    pub fn faded(&self, delta: f64) -> Self {
        Self {
            x: delta * self.x,
            y: delta * self.y,
            phi: delta * self.phi,
            v: delta * self.v,
            w: delta * self.w,
            vel: [delta * self.vel[0], delta * self.vel[1]],
            acc: [delta * self.acc[0], delta * self.acc[1]],
            ..*self
        }
    }

    /// The receiver's compensation of eq. 4.11, p_j* = (δ_ji/δ*) p_j: the faded fields
    /// multiplied by k = 1/δ* (the fields [`Broadcast::faded`] touches, nothing else). The
    /// identity for δ* = 1 and for a δ* that is not a finite number > 0 (NaN, ±∞, 0, negative):
    /// a receiver that knows no usable mean uses the broadcast as received.
    pub fn unfaded(&self, delta_mean: f64) -> Self {
        if delta_mean == 1.0 || !(delta_mean.is_finite() && delta_mean > 0.0) {
            return *self;
        }
        self.faded(1.0 / delta_mean)
    }
}

/// One agent's output at tick k (`fleet/agents/output`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("fleet/agents/AgentOutput/v1")]
#[repr(C)]
pub struct AgentOutput {
    /// k.
    pub tick: u64,
    /// t_k, s.
    pub t: f64,
    /// Which car.
    pub vehicle: u32,
    /// 0: switch my motors off (severe fault, Algorithm 3.1).
    pub motors_on: u32,
    /// τ_N (drive, steering), N·m, to be applied over [t_k, t_{k+1}).
    pub tau: [f64; 2],
    /// To the neighbours.
    pub state: Broadcast,
    /// The point this car should be at now (x, y, heading), world frame.
    pub reference: [f64; 3],
    /// How many of `diag` are used; names come from the law (`agents::diagnostic_names`).
    pub n_diag: u32,
    /// The law's internals (fault estimate, residual, sliding variables, gains, …).
    pub diag: [f64; MAX_DIAG],
}

impl Default for AgentOutput {
    fn default() -> Self {
        Self {
            tick: 0,
            t: 0.0,
            vehicle: 0,
            motors_on: 1,
            tau: [0.0; 2],
            state: Broadcast::default(),
            reference: [0.0; 3],
            n_diag: 0,
            diag: [0.0; MAX_DIAG],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent() -> Broadcast {
        Broadcast {
            x: 2.0,
            y: -1.0,
            phi: 0.4,
            psi: 0.1,
            v: 1.0,
            w: 0.2,
            vel: [1.0, 0.5],
            acc: [-0.3, 0.1],
            health: 0.7,
            fault_estimate: [0.1, -0.2],
            slot: 1,
            team: 3,
        }
    }

    #[test]
    fn faded_scales_exactly_the_faded_fields() {
        let (b, d) = (sent(), 0.45);
        let f = b.faded(d);
        assert_eq!(
            [
                f.x, f.y, f.phi, f.v, f.w, f.vel[0], f.vel[1], f.acc[0], f.acc[1]
            ],
            [
                b.x, b.y, b.phi, b.v, b.w, b.vel[0], b.vel[1], b.acc[0], b.acc[1]
            ]
            .map(|x| d * x)
        );
        assert_eq!(
            (f.psi, f.health, f.fault_estimate, f.slot, f.team),
            (b.psi, b.health, b.fault_estimate, b.slot, b.team)
        );
        assert_eq!(b.faded(1.0), b);
    }

    #[test]
    fn unfaded_multiplies_by_the_inverse_mean() {
        let b = sent();
        let f = b.faded(0.45);
        let k = 1.0 / 0.45;
        let u = f.unfaded(0.45);
        assert_eq!(u, f.faded(k));
        assert_eq!(u.x, f.x * k);
        for x in [
            (u.x, b.x),
            (u.y, b.y),
            (u.phi, b.phi),
            (u.v, b.v),
            (u.acc[1], b.acc[1]),
        ] {
            assert!((x.0 - x.1).abs() < 1e-12, "{x:?}");
        }
        assert_eq!((u.psi, u.health, u.slot), (b.psi, b.health, b.slot));
    }

    #[test]
    fn unfaded_is_the_identity_without_a_usable_mean() {
        let b = sent();
        for d in [1.0, 0.0, -0.5, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(b.unfaded(d), b, "δ* = {d}");
        }
    }
}
