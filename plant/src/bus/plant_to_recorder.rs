//! What the plant tells the recorder: the ground truth, before measurement noise.

use iceoryx2::prelude::ZeroCopySend;

/// Bits of [`TruthState::flags`].
pub mod truth_flags {
    /// The car is simulated (a virtual leader is not).
    pub const SIMULATED: u32 = 1;
    /// Its motors are on.
    pub const MOTORS_ON: u32 = 2;
    /// Its controller missed this tick's deadline (motors off for the tick).
    pub const DEADLINE_MISSED: u32 = 4;
}

/// One car's true state at t_k and the torques acting over [t_k, t_{k+1}). Slice element of
/// `fleet/plant/truth`, index = vehicle id.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet/plant/TruthState/v1")]
#[repr(C)]
pub struct TruthState {
    /// Which car.
    pub vehicle: u32,
    /// [`truth_flags`].
    pub flags: u32,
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
    /// w = ψ̇, rad/s.
    pub w: f64,
    /// τ_N, what the controller commanded (drive, steering), N·m.
    pub tau_cmd: [f64; 2],
    /// τ, what the actuators delivered after faults and saturation, N·m.
    pub tau_applied: [f64; 2],
    /// d, the external disturbance on ω̄̇ (eq. 5.2).
    pub disturbance: [f64; 2],
}
