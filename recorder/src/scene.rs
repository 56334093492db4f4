//! The 3D scene of the log: cars as boxes coloured by health, their trails, the leader's
//! reference path and name labels (`/scene`), and one frame per car (`/tf`).
//!
//! Foxglove shows, after a seek, only the latest message of a scene topic, so every update is
//! the whole of its topic's scene. The leader's reference path never changes, so it has its own
//! topic (`/scene/path`, once per simulated second) instead of riding in every 20 Hz update,
//! where it was half the bytes of `/scene`. Trails keep a point every [`TRAIL_STEP_S`] plus the
//! car's current position. Coordinates are rounded to 0.1 mm (orientations to 10⁻⁶), which
//! keeps updates small and changes nothing the eye can see.

use std::collections::{BTreeMap, VecDeque};

use plant::bus::{AgentOutput, LEADER, TruthState, VehicleId, truth_flags, vehicle_name};
use plant::scenario::path::evaluate;
use plant::scenario::{LeaderKind, Path2, Scenario};

use crate::foxglove::{
    Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, LineType, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, TextPrimitive, Timestamp, Vector3, WORLD_FRAME,
    vehicle_frame,
};

/// Length of a car's box, m.
pub const CAR_LENGTH_M: f64 = 0.39;
/// Width of a car's box, m.
pub const CAR_WIDTH_M: f64 = 0.21;
/// Height of a car's box, m.
pub const CAR_HEIGHT_M: f64 = 0.15;
/// The box's centre lies this far ahead of the rear-axle midpoint (x, y), m.
pub const CAR_CENTRE_AHEAD_M: f64 = 0.1;

/// Healthy car (health 1, motors on).
pub const HEALTHY: Color = Color::rgb(0.20, 0.80, 0.25);
/// Accommodating a partial fault (0 < health < 1).
pub const PARTIAL: Color = Color::rgb(1.00, 0.60, 0.05);
/// Excluded (health 0) or motors off.
pub const EXCLUDED: Color = Color::rgb(0.90, 0.12, 0.12);
/// A virtual leader: where the reference is, drawn as a translucent box.
pub const VIRTUAL: Color = Color {
    r: 0.55,
    g: 0.65,
    b: 0.85,
    a: 0.35,
};
/// The leader's reference path.
pub const PATH: Color = Color {
    r: 0.35,
    g: 0.60,
    b: 1.00,
    a: 0.8,
};

/// Spacing of a trail's points, s: finer than this adds bytes, not shape, at the cars' speeds.
pub const TRAIL_STEP_S: f64 = 0.1;

/// Most points of the sampled reference path.
const PATH_POINTS: usize = 1000;
/// Finest spacing of the sampled reference path, s.
const PATH_STEP_S: f64 = 0.02;

/// The colour of a car of this health whose motors are (not) on.
pub fn health_color(health: f64, motors_on: bool) -> Color {
    if !motors_on || health <= 0.0 {
        EXCLUDED
    } else if health >= 1.0 - 1e-9 {
        HEALTHY
    } else {
        PARTIAL
    }
}

/// Where the leader's path is at time t (one evaluator for the whole product:
/// [`plant::scenario::path::evaluate`]).
pub fn path_point(path: &Path2, t: f64) -> [f64; 2] {
    let p = evaluate(path, t).pos;
    [p.x, p.y]
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn point(x: f64, y: f64, z: f64) -> Point3 {
    Vector3 {
        x: r4(x),
        y: r4(y),
        z: r4(z),
    }
}

fn yaw(phi: f64) -> Quaternion {
    let q = Quaternion::yaw(phi);
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: r6(q.z),
        w: r6(q.w),
    }
}

/// Builds `/scene` and `/tf` messages, keeping each car's trail between updates.
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    virtual_leader: bool,
    trail_cap: usize,
    trail_step_ns: u64,
    trails: BTreeMap<VehicleId, (u64, VecDeque<[f64; 2]>)>,
    health: BTreeMap<VehicleId, (f64, bool)>,
    /// Each vehicle's last known (x, y), for marks.
    last: BTreeMap<VehicleId, [f64; 2]>,
    path: Vec<Point3>,
    marks: Vec<SceneEntity>,
}

/// Where a fault began.
pub const FAULT_MARK: Color = Color::rgb(1.00, 0.85, 0.10);
/// Where a car was excluded (or its process died).
pub const EXCLUDED_MARK: Color = Color::rgb(0.85, 0.20, 0.85);

/// What a mark on the ground says happened there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// An actuator fault began.
    Fault,
    /// The car was excluded from the formation, or its agent died.
    Excluded,
}

impl SceneBuilder {
    /// For this scenario: trails of `record.trail_s`, a point every [`TRAIL_STEP_S`] (or every
    /// update if updates are rarer), the leader's path over the whole run.
    pub fn new(s: &Scenario) -> Self {
        let step = TRAIL_STEP_S.max(1.0 / s.record.scene_hz);
        let trail_cap = ((s.record.trail_s / step).ceil().max(1.0) as usize).saturating_add(1);
        let n = ((s.duration_s / PATH_STEP_S).ceil() as usize).clamp(2, PATH_POINTS);
        let path = (0..=n)
            .map(|i| {
                let p = path_point(&s.leader.path, s.duration_s * i as f64 / n as f64);
                point(p[0], p[1], 0.002)
            })
            .collect();
        Self {
            virtual_leader: s.leader.kind == LeaderKind::Virtual,
            trail_cap,
            trail_step_ns: (step * 1e9).round() as u64,
            trails: BTreeMap::new(),
            health: BTreeMap::new(),
            last: BTreeMap::new(),
            path,
            marks: Vec::new(),
        }
    }

    /// The scene and frames at log time `ns` from the truth and the agents' outputs of that
    /// tick (either may miss entries: the last known health is kept). Appends to the trails.
    pub fn update(
        &mut self,
        ns: u64,
        truth: &[TruthState],
        agents: &[AgentOutput],
    ) -> (SceneUpdate, FrameTransforms) {
        let ts = Timestamp::from_nanos(ns);
        for a in agents {
            self.health
                .insert(a.vehicle, (a.state.health, a.motors_on != 0));
        }
        let mut entities = Vec::new();
        let mut transforms = Vec::new();
        let mut cars: Vec<&TruthState> = truth
            .iter()
            .filter(|s| s.flags & truth_flags::SIMULATED != 0)
            .collect();
        cars.sort_by_key(|s| s.vehicle);
        if self.virtual_leader
            && let Some(l) = agents.iter().find(|a| a.vehicle == LEADER)
        {
            let [x, y, h] = l.reference;
            self.last.insert(LEADER, [x, y]);
            let name = vehicle_name(LEADER);
            entities.push(car_entity(ts, &name, x, y, h, VIRTUAL, "L (virtual)"));
            transforms.push(frame(ts, &name, x, y, h));
        }
        for s in &cars {
            let name = vehicle_name(s.vehicle);
            let (health, agent_on) = self.health.get(&s.vehicle).copied().unwrap_or((1.0, true));
            let motors = s.flags & truth_flags::MOTORS_ON != 0 && agent_on;
            let color = health_color(health, motors);
            self.last.insert(s.vehicle, [s.x, s.y]);
            entities.push(car_entity(ts, &name, s.x, s.y, s.phi, color, &name));
            transforms.push(frame(ts, &name, s.x, s.y, s.phi));
            let (last, trail) = self.trails.entry(s.vehicle).or_insert((0, VecDeque::new()));
            if trail.is_empty() || ns >= *last + self.trail_step_ns {
                *last = ns;
                trail.push_back([s.x, s.y]);
                while trail.len() > self.trail_cap {
                    trail.pop_front();
                }
            }
            let mut e = SceneEntity::new(ts, WORLD_FRAME, &format!("trail_{name}"));
            e.lines.push(line(
                trail
                    .iter()
                    .chain(std::iter::once(&[s.x, s.y]))
                    .map(|p| point(p[0], p[1], 0.005))
                    .collect(),
                0.02,
                color.alpha(0.6),
            ));
            entities.push(e);
        }
        (
            SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            FrameTransforms { transforms },
        )
    }
}

impl SceneBuilder {
    /// Add a mark where `vehicle` was last seen and return every mark so far as the scene of
    /// `/scene/marks` at log time `ns` (Foxglove shows only a topic's latest update after a
    /// seek, so each update carries them all). None before the vehicle was ever seen.
    pub fn mark(
        &mut self,
        ns: u64,
        vehicle: VehicleId,
        kind: Mark,
        label: &str,
    ) -> Option<SceneUpdate> {
        let [x, y] = *self.last.get(&vehicle)?;
        let ts = Timestamp::from_nanos(ns);
        let color = match kind {
            Mark::Fault => FAULT_MARK,
            Mark::Excluded => EXCLUDED_MARK,
        };
        let mut e = SceneEntity::new(ts, WORLD_FRAME, &format!("mark_{}", self.marks.len()));
        e.cubes.push(CubePrimitive {
            pose: Pose {
                position: point(x, y, 0.004),
                orientation: Quaternion::IDENTITY,
            },
            size: Vector3 {
                x: 0.12,
                y: 0.12,
                z: 0.008,
            },
            color,
        });
        e.texts.push(TextPrimitive {
            pose: Pose {
                position: point(x, y, 0.05),
                orientation: Quaternion::IDENTITY,
            },
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color,
            text: label.into(),
        });
        self.marks.push(e);
        Some(SceneUpdate {
            deletions: Vec::new(),
            entities: self.marks.clone(),
        })
    }

    /// The leader's reference path as a scene of its own (`/scene/path`) at log time `ns`.
    pub fn path_update(&self, ns: u64) -> SceneUpdate {
        let mut e = SceneEntity::new(Timestamp::from_nanos(ns), WORLD_FRAME, "reference_path");
        e.lines.push(line(self.path.clone(), 0.015, PATH));
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![e],
        }
    }
}

fn line(points: Vec<Point3>, thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind: LineType::LineStrip as u8,
        pose: Pose::default(),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn car_entity(
    ts: Timestamp,
    name: &str,
    x: f64,
    y: f64,
    phi: f64,
    color: Color,
    label: &str,
) -> SceneEntity {
    let (s, c) = phi.sin_cos();
    let centre = point(
        x + CAR_CENTRE_AHEAD_M * c,
        y + CAR_CENTRE_AHEAD_M * s,
        0.5 * CAR_HEIGHT_M,
    );
    let mut e = SceneEntity::new(ts, WORLD_FRAME, &vehicle_frame(name));
    e.cubes.push(CubePrimitive {
        pose: Pose {
            position: centre,
            orientation: yaw(phi),
        },
        size: Vector3 {
            x: CAR_LENGTH_M,
            y: CAR_WIDTH_M,
            z: CAR_HEIGHT_M,
        },
        color,
    });
    e.texts.push(TextPrimitive {
        pose: Pose {
            position: point(x, y, CAR_HEIGHT_M + 0.15),
            orientation: Quaternion::IDENTITY,
        },
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Color::rgb(1.0, 1.0, 1.0),
        text: label.into(),
    });
    e
}

fn frame(ts: Timestamp, name: &str, x: f64, y: f64, phi: f64) -> FrameTransform {
    FrameTransform {
        timestamp: ts,
        parent_frame_id: WORLD_FRAME.into(),
        child_frame_id: vehicle_frame(name),
        translation: point(x, y, 0.0),
        rotation: yaw(phi),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_closed_form_matches_its_velocity() {
        let p = Path2::Circle {
            speed: 0.5,
            omega: 0.25,
            start: [1.0, -2.0],
            heading0: 0.3,
        };
        assert_eq!(path_point(&p, 0.0), [1.0, -2.0]);
        let (t, h) = (3.0, 1e-6);
        let a = path_point(&p, t - h);
        let b = path_point(&p, t + h);
        let vel = [(b[0] - a[0]) / (2.0 * h), (b[1] - a[1]) / (2.0 * h)];
        assert!((vel[0] - 0.5 * (0.25 * t + 0.3_f64).cos()).abs() < 1e-8);
        assert!((vel[1] - 0.5 * (0.25 * t + 0.3_f64).sin()).abs() < 1e-8);
    }

    #[test]
    fn colours_by_health() {
        assert_eq!(health_color(1.0, true), HEALTHY);
        assert_eq!(health_color(0.5, true), PARTIAL);
        assert_eq!(health_color(0.0, true), EXCLUDED);
        assert_eq!(health_color(1.0, false), EXCLUDED);
    }

    #[test]
    fn box_sits_ahead_of_the_rear_axle() {
        let e = car_entity(
            Timestamp::default(),
            "1",
            1.0,
            2.0,
            std::f64::consts::FRAC_PI_2,
            HEALTHY,
            "1",
        );
        let c = e.cubes[0].pose.position;
        assert!((c.x - 1.0).abs() < 1e-4 && (c.y - 2.1).abs() < 1e-4 && (c.z - 0.075).abs() < 1e-4);
    }
}
