//! Physical magnitudes within sane ranges: a finite number can still be absurd. A start at
//! x = 1e308 passed every other check and gave a 300-digit separation; a heading of 1e308° has
//! no digit left for its angle. The bounds are wide (a lab floor with room to spare, speeds a
//! car can drive), so that they only refuse what no experiment means.

use std::f64::consts::PI;

use super::Check;
use crate::scenario::load::ScenarioError;
use crate::scenario::path::Path2;
use crate::scenario::schema::Initial;

/// Farthest any position, offset, slot or path size may lie from the arena's centre, m.
pub const MAX_DISTANCE_M: f64 = 1e3;
/// Fastest speed of a car or a path, m/s (a QCar tops out near 10).
pub const MAX_SPEED_MPS: f64 = 50.0;
/// Fastest angular rate of a path or of steering, rad/s.
pub const MAX_RATE_RADPS: f64 = 100.0;
/// Largest position noise, m.
pub const MAX_POSITION_NOISE_M: f64 = 10.0;

/// A number, its key, and its bound ±max in `unit`.
#[derive(Clone)]
struct Bound {
    key: String,
    value: f64,
    max: f64,
    unit: &'static str,
}

fn bounds(key: impl Into<String>, xs: &[f64], max: f64, unit: &'static str) -> Vec<Bound> {
    let key = key.into();
    xs.iter()
        .map(|&value| Bound {
            key: key.clone(),
            value,
            max,
            unit,
        })
        .collect()
}

/// A pose: position, heading within one turn, speed (ψ has its own check, the steering limit).
fn pose(key: &str, i: &Initial) -> Vec<Bound> {
    [
        bounds(format!("{key}.x"), &[i.x], MAX_DISTANCE_M, " m"),
        bounds(format!("{key}.y"), &[i.y], MAX_DISTANCE_M, " m"),
        bounds(format!("{key}.phi_deg"), &[i.phi_deg], 360.0, "°"),
        bounds(format!("{key}.v"), &[i.v], MAX_SPEED_MPS, " m/s"),
    ]
    .concat()
}

fn path(p: &Path2) -> Vec<Bound> {
    let key = |k: &str| format!("leader.path.{k}");
    let (m, mps, radps, turn) = (MAX_DISTANCE_M, MAX_SPEED_MPS, MAX_RATE_RADPS, 2.0 * PI);
    match p {
        Path2::Circle {
            speed,
            omega,
            start,
            heading0,
        } => [
            bounds(key("speed"), &[*speed], mps, " m/s"),
            bounds(key("omega"), &[*omega], radps, " rad/s"),
            bounds(key("start"), start, m, " m"),
            bounds(key("heading0"), &[*heading0], turn, " rad"),
        ]
        .concat(),
        Path2::Lissajous {
            amplitude,
            omega,
            phase,
            center,
        } => [
            bounds(key("amplitude"), amplitude, m, " m"),
            bounds(key("omega"), omega, radps, " rad/s"),
            bounds(key("phase"), phase, turn, " rad"),
            bounds(key("center"), center, m, " m"),
        ]
        .concat(),
        Path2::Line {
            start,
            heading,
            speed,
        } => [
            bounds(key("start"), start, m, " m"),
            bounds(key("heading"), &[*heading], turn, " rad"),
            bounds(key("speed"), &[*speed], mps, " m/s"),
        ]
        .concat(),
    }
}

impl Check<'_> {
    /// Positions, offsets, slots and path sizes within ±[`MAX_DISTANCE_M`], speeds within
    /// ±[`MAX_SPEED_MPS`], rates within ±[`MAX_RATE_RADPS`], headings and phases within one
    /// turn, measurement noise no larger than what it blurs could be.
    pub(super) fn magnitudes(&self) -> Result<(), ScenarioError> {
        let s = self.s;
        let mut all = path(&s.leader.path);
        if let Some(i) = &s.leader.initial {
            all.extend(pose("leader.initial", i));
        }
        for f in &s.followers {
            let key = format!("followers[{}]", f.id);
            all.extend(bounds(
                format!("{key}.offset"),
                &f.offset,
                MAX_DISTANCE_M,
                " m",
            ));
            all.extend(pose(&format!("{key}.initial"), &f.initial));
        }
        // A generated pattern is widest for the whole team.
        if let Some(g) = s.formation.generated() {
            all.extend(bounds(
                "formation",
                g.slots(s.n_followers()).as_flattened(),
                MAX_DISTANCE_M,
                " m",
            ));
        }
        for (k, p) in s.formation.listed().iter().enumerate() {
            let slots = p.slots.as_flattened();
            all.extend(bounds(
                format!("formation[{k}].slots"),
                slots,
                MAX_DISTANCE_M,
                " m",
            ));
        }
        let n = &s.noise;
        all.extend(bounds(
            "noise.position_m",
            &[n.position_m],
            MAX_POSITION_NOISE_M,
            " m",
        ));
        all.extend(bounds("noise.angle_rad", &[n.angle_rad], PI, " rad"));
        all.extend(bounds(
            "noise.speed_mps",
            &[n.speed_mps],
            MAX_SPEED_MPS,
            " m/s",
        ));
        all.extend(bounds(
            "noise.steer_rate_radps",
            &[n.steer_rate_radps],
            MAX_RATE_RADPS,
            " rad/s",
        ));
        for b in all {
            self.within(&b.key, b.value, b.max, b.unit)?;
        }
        Ok(())
    }
}
