//! A reference path, [`Path2`], and its evaluation at time t in closed form.
//!
//! Every path is a function of time only, so position, world velocity and world acceleration
//! come from the formulas below, never from differencing. The heading is the direction of travel
//! θ = atan2(ẏ, ẋ) and its rate θ̇ = (ẋÿ − ẏẍ) / (ẋ² + ẏ²).
//!
//! - Circle (chapter 3 experiment): ẋ = V cos(Ωt + θ₀), ẏ = V sin(Ωt + θ₀), (x, y)(0) = `start`,
//!   so x = x₀ + V t cos(θ₀ + Ωt/2) sinc(Ωt/2), y = y₀ + V t sin(θ₀ + Ωt/2) sinc(Ωt/2)
//!   (the half-angle form of (sin(Ωt + θ₀) − sin θ₀)/Ω, exact and well conditioned as Ω → 0,
//!   where it becomes a line). Radius |V/Ω|, centre (x₀ − (V/Ω) sin θ₀, y₀ + (V/Ω) cos θ₀).
//! - Lissajous (chapter 4's path is a_x = a_y = r, ω_x = −2, ω_y = 1):
//!   x = c_x + a_x sin(ω_x t + p_x), y = c_y + a_y cos(ω_y t + p_y).
//! - Line: (x, y) = start + s t (cos h, sin h).
//!
//! World frame: x east, y north, angles counter-clockwise from x (see [`crate::scenario`]).
//! One evaluator for the whole product: the agents' references, the plant's start pose of a
//! car leader and the recorder's drawn path all call [`evaluate`].

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A reference path, as a function of time.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Path2 {
    /// ẋ = V cos(Ωt + θ0), ẏ = V sin(Ωt + θ0): a circle of radius V/Ω, starting at `start`.
    Circle {
        /// V, m/s.
        speed: f64,
        /// Ω, rad/s.
        omega: f64,
        /// Where the path is at t = 0, m.
        #[serde(default)]
        start: [f64; 2],
        /// θ0, rad: direction of travel at t = 0.
        #[serde(default)]
        heading0: f64,
    },
    /// x = c_x + a_x sin(ω_x t + p_x), y = c_y + a_y cos(ω_y t + p_y): Lissajous curves, which
    /// include the thesis' chapter 4 path (a_x = a_y = r, ω_x = −2, ω_y = 1) and figure eights.
    Lissajous {
        /// (a_x, a_y), m.
        amplitude: [f64; 2],
        /// (ω_x, ω_y), rad/s.
        omega: [f64; 2],
        /// (p_x, p_y), rad.
        #[serde(default)]
        phase: [f64; 2],
        /// (c_x, c_y), m.
        #[serde(default)]
        center: [f64; 2],
    },
    /// A straight line at constant speed.
    Line {
        /// Where the path is at t = 0, m.
        #[serde(default)]
        start: [f64; 2],
        /// Direction, rad.
        #[serde(default)]
        heading: f64,
        /// Speed, m/s.
        speed: f64,
    },
}

/// A path evaluated at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathState {
    /// (x, y), m, world frame.
    pub pos: Point2<f64>,
    /// (ẋ, ẏ), m/s, world frame.
    pub vel: Vector2<f64>,
    /// (ẍ, ÿ), m/s², world frame.
    pub acc: Vector2<f64>,
    /// θ = atan2(ẏ, ẋ), direction of travel, rad, CCW from x, in [−π, π]. Where the path stops
    /// for an instant (a Lissajous cusp) it is the direction it leaves in, atan2(ÿ, ẍ).
    pub heading: f64,
    /// θ̇ = (ẋÿ − ẏẍ) / (ẋ² + ẏ²), rad/s, CCW positive (0 where the path stands still).
    pub heading_rate: f64,
}

impl PathState {
    /// |(ẋ, ẏ)|, m/s.
    pub fn speed(&self) -> f64 {
        self.vel.norm()
    }
}

/// Evaluates `path` at time `t` (s).
pub fn evaluate(path: &Path2, t: f64) -> PathState {
    match *path {
        Path2::Circle {
            speed,
            omega,
            start,
            heading0,
        } => {
            let half = 0.5 * omega * t;
            let mid = heading0 + half;
            let chord = speed * t * sinc(half);
            let th = heading0 + omega * t;
            let (s, c) = th.sin_cos();
            PathState {
                pos: Point2::new(start[0] + chord * mid.cos(), start[1] + chord * mid.sin()),
                vel: Vector2::new(speed * c, speed * s),
                acc: Vector2::new(-speed * omega * s, speed * omega * c),
                heading: wrap_angle(if speed < 0.0 { th + PI } else { th }),
                heading_rate: if speed == 0.0 { 0.0 } else { omega },
            }
        }
        Path2::Lissajous {
            amplitude: a,
            omega: w,
            phase: p,
            center: c,
        } => {
            let (sx, cx) = (w[0] * t + p[0]).sin_cos();
            let (sy, cy) = (w[1] * t + p[1]).sin_cos();
            let vel = Vector2::new(a[0] * w[0] * cx, -a[1] * w[1] * sy);
            let acc = Vector2::new(-a[0] * w[0] * w[0] * sx, -a[1] * w[1] * w[1] * cy);
            let (heading, heading_rate) = heading_of(&vel, &acc);
            PathState {
                pos: Point2::new(c[0] + a[0] * sx, c[1] + a[1] * cy),
                vel,
                acc,
                heading,
                heading_rate,
            }
        }
        Path2::Line {
            start,
            heading,
            speed,
        } => {
            let (s, c) = heading.sin_cos();
            PathState {
                pos: Point2::new(start[0] + speed * t * c, start[1] + speed * t * s),
                vel: Vector2::new(speed * c, speed * s),
                acc: Vector2::zeros(),
                heading: wrap_angle(if speed < 0.0 { heading + PI } else { heading }),
                heading_rate: 0.0,
            }
        }
    }
}

/// θ = atan2(ẏ, ẋ) and θ̇ = (ẋÿ − ẏẍ)/(ẋ² + ẏ²) of a motion with velocity `vel` and
/// acceleration `acc`. At a standstill: the direction of `acc` (where it goes next) and rate 0.
pub fn heading_of(vel: &Vector2<f64>, acc: &Vector2<f64>) -> (f64, f64) {
    let v2 = vel.norm_squared();
    if v2 > 1e-18 {
        (vel.y.atan2(vel.x), (vel.x * acc.y - vel.y * acc.x) / v2)
    } else {
        (acc.y.atan2(acc.x), 0.0)
    }
}

/// `a` wrapped into [−π, π], rad.
pub fn wrap_angle(a: f64) -> f64 {
    a - 2.0 * PI * (a / (2.0 * PI)).round()
}

/// sin z / z, 1 at 0.
fn sinc(z: f64) -> f64 {
    if z.abs() < 1e-4 {
        1.0 - z * z / 6.0
    } else {
        z.sin() / z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn paths() -> Vec<Path2> {
        vec![
            // Chapter 3's experiment, centred on the origin.
            Path2::Circle {
                speed: 1.35,
                omega: 0.5,
                start: [0.0, -2.7],
                heading0: 0.0,
            },
            Path2::Circle {
                speed: 0.8,
                omega: -0.3,
                start: [1.0, 2.0],
                heading0: 2.0,
            },
            Path2::Circle {
                speed: -0.5,
                omega: 0.2,
                start: [0.0, 0.0],
                heading0: 0.3,
            },
            // Chapter 4's path (r = 1.5) and a figure eight.
            Path2::Lissajous {
                amplitude: [1.5, 1.5],
                omega: [-2.0, 1.0],
                phase: [0.0, 0.0],
                center: [0.0, 0.0],
            },
            Path2::Lissajous {
                amplitude: [2.0, 1.0],
                omega: [0.2, 0.4],
                phase: [0.1, -0.4],
                center: [0.5, -0.5],
            },
            Path2::Line {
                start: [1.0, -1.0],
                heading: 0.7,
                speed: 1.2,
            },
        ]
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences() {
        let h = 1e-5;
        for path in paths() {
            for k in 0..40 {
                let t = 0.37 * k as f64;
                let (a, m, b) = (
                    evaluate(&path, t - h),
                    evaluate(&path, t),
                    evaluate(&path, t + h),
                );
                let vel = (b.pos - a.pos) / (2.0 * h);
                let acc = (b.vel - a.vel) / (2.0 * h);
                assert_relative_eq!(vel, m.vel, epsilon = 1e-7);
                assert_relative_eq!(acc, m.acc, epsilon = 1e-7);
                if m.speed() > 1e-3 {
                    let rate = wrap_angle(b.heading - a.heading) / (2.0 * h);
                    assert_relative_eq!(rate, m.heading_rate, epsilon = 1e-5);
                    assert_relative_eq!(
                        wrap_angle(m.heading - m.vel.y.atan2(m.vel.x)),
                        0.0,
                        epsilon = 1e-12
                    );
                }
            }
        }
    }

    #[test]
    fn chapter3_circle_is_centred_on_the_origin_with_radius_2_7() {
        let path = Path2::Circle {
            speed: 1.35,
            omega: 0.5,
            start: [0.0, -2.7],
            heading0: 0.0,
        };
        for k in 0..100 {
            let t = 0.2 * k as f64;
            let s = evaluate(&path, t);
            assert_relative_eq!(s.pos.coords.norm(), 2.7, epsilon = 1e-12);
            assert_relative_eq!(s.pos.x, 2.7 * (0.5 * t).sin(), epsilon = 1e-12);
            assert_relative_eq!(s.pos.y, -2.7 * (0.5 * t).cos(), epsilon = 1e-12);
            assert_relative_eq!(s.speed(), 1.35, epsilon = 1e-12);
            assert_relative_eq!(s.heading_rate, 0.5);
            // Centripetal: acceleration points at the centre, |a| = V Ω.
            assert_relative_eq!(s.acc, -s.pos.coords * (0.5 * 0.5), epsilon = 1e-12);
        }
    }

    #[test]
    fn circle_without_turn_rate_is_the_line() {
        let c = Path2::Circle {
            speed: 1.1,
            omega: 0.0,
            start: [0.5, 0.25],
            heading0: -0.4,
        };
        let l = Path2::Line {
            start: [0.5, 0.25],
            heading: -0.4,
            speed: 1.1,
        };
        for t in [0.0, 0.3, 7.0, 120.0] {
            let (a, b) = (evaluate(&c, t), evaluate(&l, t));
            assert_relative_eq!(a.pos, b.pos, epsilon = 1e-12);
            assert_relative_eq!(a.vel, b.vel, epsilon = 1e-12);
            assert_relative_eq!(a.heading, b.heading, epsilon = 1e-12);
        }
        // Tiny Ω: the half-angle form stays accurate (the naive one loses digits).
        let tiny = Path2::Circle {
            speed: 1.1,
            omega: 1e-9,
            start: [0.5, 0.25],
            heading0: -0.4,
        };
        assert_relative_eq!(
            evaluate(&tiny, 10.0).pos,
            evaluate(&l, 10.0).pos,
            epsilon = 1e-7
        );
    }

    #[test]
    fn lissajous_closed_form() {
        let path = Path2::Lissajous {
            amplitude: [1.5, 0.5],
            omega: [-2.0, 1.0],
            phase: [0.3, 0.1],
            center: [1.0, 2.0],
        };
        let t = 1.234;
        let s = evaluate(&path, t);
        assert_relative_eq!(s.pos.x, 1.0 + 1.5 * (-2.0 * t + 0.3).sin(), epsilon = 1e-14);
        assert_relative_eq!(s.pos.y, 2.0 + 0.5 * (t + 0.1).cos(), epsilon = 1e-14);
    }

    #[test]
    fn standstill_heading_follows_acceleration() {
        // x = sin(t) turns back at t = π/2: velocity 0, acceleration −x̂.
        let path = Path2::Lissajous {
            amplitude: [1.0, 0.0],
            omega: [1.0, 1.0],
            phase: [0.0, 0.0],
            center: [0.0, 0.0],
        };
        let s = evaluate(&path, PI / 2.0);
        assert_relative_eq!(s.heading.abs(), PI, epsilon = 1e-9);
        assert_eq!(s.heading_rate, 0.0);
    }

    #[test]
    fn reverse_motion_heads_backwards() {
        let l = evaluate(
            &Path2::Line {
                start: [0.0, 0.0],
                heading: 0.0,
                speed: -1.0,
            },
            1.0,
        );
        assert_relative_eq!(l.heading.abs(), PI);
        let c = evaluate(
            &Path2::Circle {
                speed: -0.5,
                omega: 0.2,
                start: [0.0, 0.0],
                heading0: 0.3,
            },
            2.0,
        );
        assert_relative_eq!(
            wrap_angle(c.heading - c.vel.y.atan2(c.vel.x)),
            0.0,
            epsilon = 1e-12
        );
    }
}
