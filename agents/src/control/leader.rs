//! The virtual leader (id 0): the thesis' virtual vehicle (ch. 3, "virtual vehicle approach")
//! and virtual leader (ch. 4–5). It has no car: it evaluates its [`Path2`] at each tick and
//! broadcasts the result, which the followers use as the pose of the formation's frame and as
//! velocity / acceleration feed-forward.

use plant::bus::Broadcast;
use plant::scenario::Path2;

use super::{Input, Law, Output};
use crate::error::LawError;
use plant::scenario::path::{PathState, evaluate};

/// [`Law::name`] of the virtual leader.
pub const NAME: &str = "leader";

diagnostics! {
    /// What [`VirtualLeader`] logs each tick ([`Output::diag`], in this order).
    pub struct Diagnostics {
        /// x, m.
        x_ref,
        /// y, m.
        y_ref,
        /// θ = atan2(ẏ, ẋ), rad.
        heading_ref,
        /// |(ẋ, ẏ)|, m/s.
        speed_ref,
        /// θ̇, rad/s.
        heading_rate_ref,
        /// ẍ, m/s².
        ax_ref,
        /// ÿ, m/s².
        ay_ref,
    }
}

/// Names of [`Output::diag`] written by [`VirtualLeader`].
pub const DIAGNOSTICS: &[&str] = Diagnostics::NAMES;

/// What the virtual leader broadcasts at time t: its reference pose (x, y, φ = path heading),
/// v = path speed, vel and acc the path's world velocity and acceleration; health 1, ψ = w = 0,
/// no fault, no slot (−1), team 0 (the leader does not count itself among the followers).
pub fn leader_broadcast(path: &Path2, t: f64) -> Broadcast {
    from_state(&evaluate(path, t))
}

fn from_state(s: &PathState) -> Broadcast {
    Broadcast {
        x: s.pos.x,
        y: s.pos.y,
        phi: s.heading,
        psi: 0.0,
        v: s.speed(),
        w: 0.0,
        vel: [s.vel.x, s.vel.y],
        acc: [s.acc.x, s.acc.y],
        health: 1.0,
        fault_estimate: [0.0; 2],
        slot: -1,
        team: 0,
    }
}

/// The virtual leader's "law": no torque (there is no car), `reference` = the path's pose now.
#[derive(Debug, Clone)]
pub struct VirtualLeader {
    path: Path2,
}

impl VirtualLeader {
    /// A leader on `path`.
    pub fn new(path: Path2) -> Self {
        Self { path }
    }

    /// The broadcast at time t (same as [`leader_broadcast`]).
    pub fn broadcast(&self, t: f64) -> Broadcast {
        leader_broadcast(&self.path, t)
    }
}

impl VirtualLeader {
    /// One tick of the law (it cannot fail: [`Law::step`] is this, `Ok`).
    pub fn step_output(&mut self, input: &Input) -> Output {
        let s = evaluate(&self.path, input.t);
        Output {
            tau: [0.0; 2],
            // Nothing to switch off: a virtual vehicle never fails.
            motors_on: true,
            health: 1.0,
            slot: -1,
            reference: [s.pos.x, s.pos.y, s.heading],
            diag: Diagnostics {
                x_ref: s.pos.x,
                y_ref: s.pos.y,
                heading_ref: s.heading,
                speed_ref: s.speed(),
                heading_rate_ref: s.heading_rate,
                ax_ref: s.acc.x,
                ay_ref: s.acc.y,
            }
            .to_wire(),
            ..Default::default()
        }
    }
}

impl Law for VirtualLeader {
    fn step(&mut self, input: &Input) -> Result<Output, LawError> {
        Ok(self.step_output(input))
    }

    fn reset(&mut self) {}

    fn name(&self) -> &str {
        NAME
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use plant::bus::{LEADER, Measured};

    #[test]
    fn broadcast_is_the_path() {
        let path = Path2::Circle {
            speed: 1.35,
            omega: 0.5,
            start: [0.0, -2.7],
            heading0: 0.0,
        };
        let t = 3.0;
        let b = leader_broadcast(&path, t);
        assert_relative_eq!(b.x, 2.7 * (0.5 * t).sin(), epsilon = 1e-12);
        assert_relative_eq!(b.y, -2.7 * (0.5 * t).cos(), epsilon = 1e-12);
        assert_relative_eq!(b.phi, 0.5 * t, epsilon = 1e-12);
        assert_relative_eq!(b.v, 1.35, epsilon = 1e-12);
        assert_relative_eq!(b.vel[0], 1.35 * (0.5 * t).cos(), epsilon = 1e-12);
        assert_relative_eq!(b.acc[1], 1.35 * 0.5 * (0.5 * t).cos(), epsilon = 1e-12);
        assert_eq!((b.health, b.psi, b.w, b.slot), (1.0, 0.0, 0.0, -1));
    }

    #[test]
    fn leader_law_reports_its_reference() {
        let path = Path2::Line {
            start: [1.0, 2.0],
            heading: 0.5,
            speed: 2.0,
        };
        let mut law = VirtualLeader::new(path.clone());
        let input = Input {
            t: 1.5,
            dt: 0.001,
            me: LEADER,
            offset: [0.0; 2],
            meas: Measured::default(),
            leader: None,
            neighbours: &[],
        };
        let out = law.step(&input).unwrap();
        let b = law.broadcast(1.5);
        assert_eq!(out.reference, [b.x, b.y, b.phi]);
        assert_eq!(out.tau, [0.0; 2]);
        assert_eq!(out.diag[3], 2.0);
        assert_eq!(law.name(), NAME);
    }
}
