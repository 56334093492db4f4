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
