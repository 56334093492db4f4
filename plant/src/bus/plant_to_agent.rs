//! What the plant tells each agent: its own car's measured state (noise added), every tick.

use iceoryx2::prelude::ZeroCopySend;

/// One car's measurement at t_k. Slice element of `fleet/plant/measurements`, index = vehicle id
/// (the leader's entry is meaningful only for a `car` leader).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet/plant/Measured/v1")]
#[repr(C)]
pub struct Measured {
    /// Which car.
    pub vehicle: u32,
    /// 1 while the plant simulates this car with its motors on, 0 once they are off.
    pub motors_on: u32,
    /// x, rear-axle midpoint, m, world frame.
    pub x: f64,
    /// y, m, world frame.
    pub y: f64,
    /// φ, heading, rad, CCW from x.
    pub phi: f64,
    /// ψ, steering angle, rad, left positive.
    pub psi: f64,
    /// v, speed of the rear-axle midpoint, m/s.
    pub v: f64,
    /// w = ψ̇, steering rate, rad/s.
    pub w: f64,
}
