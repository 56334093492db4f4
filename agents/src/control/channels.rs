//! One value per actuator channel of a car, `[drive, steering]`, as its own type.
//!
//! The laws handle two kinds of pairs: world vectors (a position error, a velocity in x and y)
//! and per-channel quantities (a torque (τ₁, τ₂), ω̄ = (v, w), a sliding surface, a gain per
//! channel). Both used to be `nalgebra::Vector2`, so a world vector could be added to a torque
//! without complaint. [`Channels`] is the per-channel pair; `Vector2` stays the world vector.
//! The two meet only through the model's matrices (M̄, V̄, B̄ act on ω̄ in channel
//! coordinates), where [`Channels::to_vector`] and [`Channels::from_vector`] say so.

use std::ops::{Add, AddAssign, Div, Index, IndexMut, Mul, Neg, Sub, SubAssign};

use nalgebra::Vector2;

/// A value per actuator channel: the drive (τ₁, v, v̇, s_v, …) and the steering (τ₂, w, ẇ,
/// s_w, …). Indexed 0 (drive) and 1 (steering), as `[drive, steering]` in `[control.gains]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Channels {
    /// The drive channel (index 0).
    pub drive: f64,
    /// The steering channel (index 1).
    pub steering: f64,
}

impl Channels {
    /// (drive, steering).
    pub const fn new(drive: f64, steering: f64) -> Self {
        Self { drive, steering }
    }

    /// Zero on both channels.
    pub const fn zeros() -> Self {
        Self::new(0.0, 0.0)
    }

    /// `x` on both channels.
    pub const fn repeat(x: f64) -> Self {
        Self::new(x, x)
    }

    /// Channel k is `f(k)`.
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let drive = f(0);
        Self::new(drive, f(1))
    }

    /// `f` on each channel.
    pub fn map(self, mut f: impl FnMut(f64) -> f64) -> Self {
        Self::new(f(self.drive), f(self.steering))
    }

    /// Channel by channel product.
    pub fn component_mul(&self, o: &Self) -> Self {
        Self::new(self.drive * o.drive, self.steering * o.steering)
    }

    /// √(drive² + steering²) (only meaningful when both channels have one unit).
    pub fn norm(&self) -> f64 {
        self.to_vector().norm()
    }

    /// `[drive, steering]`.
    pub const fn to_array(self) -> [f64; 2] {
        [self.drive, self.steering]
    }

    /// The pair as a column of the model's channel coordinates, for M̄, V̄, B̄.
    pub fn to_vector(self) -> Vector2<f64> {
        Vector2::new(self.drive, self.steering)
    }

    /// Back from the model's channel coordinates.
    pub fn from_vector(v: Vector2<f64>) -> Self {
        Self::new(v.x, v.y)
    }
}

impl From<[f64; 2]> for Channels {
    fn from(x: [f64; 2]) -> Self {
        Self::new(x[0], x[1])
    }
}

impl From<Channels> for [f64; 2] {
    fn from(c: Channels) -> Self {
        c.to_array()
    }
}

impl Index<usize> for Channels {
    type Output = f64;
    fn index(&self, k: usize) -> &f64 {
        match k {
            0 => &self.drive,
            1 => &self.steering,
            _ => panic!("channel {k}: a car has two, 0 (drive) and 1 (steering)"),
        }
    }
}

impl IndexMut<usize> for Channels {
    fn index_mut(&mut self, k: usize) -> &mut f64 {
        match k {
            0 => &mut self.drive,
            1 => &mut self.steering,
            _ => panic!("channel {k}: a car has two, 0 (drive) and 1 (steering)"),
        }
    }
}

impl Add for Channels {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.drive + o.drive, self.steering + o.steering)
    }
}

impl Sub for Channels {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.drive - o.drive, self.steering - o.steering)
    }
}

impl Neg for Channels {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.drive, -self.steering)
    }
}

impl Mul<f64> for Channels {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.drive * k, self.steering * k)
    }
}

impl Div<f64> for Channels {
    type Output = Self;
    fn div(self, k: f64) -> Self {
        Self::new(self.drive / k, self.steering / k)
    }
}

impl AddAssign for Channels {
    fn add_assign(&mut self, o: Self) {
        self.drive += o.drive;
        self.steering += o.steering;
    }
}

impl SubAssign for Channels {
    fn sub_assign(&mut self, o: Self) {
        self.drive -= o.drive;
        self.steering -= o.steering;
    }
}

#[cfg(test)]
impl approx::AbsDiffEq for Channels {
    type Epsilon = f64;
    fn default_epsilon() -> f64 {
        f64::default_epsilon()
    }
    fn abs_diff_eq(&self, o: &Self, epsilon: f64) -> bool {
        self.drive.abs_diff_eq(&o.drive, epsilon) && self.steering.abs_diff_eq(&o.steering, epsilon)
    }
}

#[cfg(test)]
impl approx::RelativeEq for Channels {
    fn default_max_relative() -> f64 {
        f64::default_max_relative()
    }
    fn relative_eq(&self, o: &Self, epsilon: f64, max_relative: f64) -> bool {
        self.drive.relative_eq(&o.drive, epsilon, max_relative)
            && self
                .steering
                .relative_eq(&o.steering, epsilon, max_relative)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_are_indexed_drive_then_steering() {
        let mut c = Channels::from([1.0, 2.0]);
        assert_eq!((c[0], c[1]), (c.drive, c.steering));
        c[1] = 5.0;
        assert_eq!(c.to_array(), [1.0, 5.0]);
        assert_eq!((c * 2.0 - Channels::repeat(1.0)).to_array(), [1.0, 9.0]);
        assert_eq!(Channels::from_vector(c.to_vector()), c);
        assert_eq!(Channels::from_fn(|k| k as f64), Channels::new(0.0, 1.0));
    }
}
