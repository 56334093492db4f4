//! Foxglove's well-known message types, as far as the log uses them: the official JSON schemas
//! (jsonschema encoding) and serde structs that serialize to messages matching them.
//!
//! Foxglove picks its 3D and Log panels by the schema *name* (`foxglove.SceneUpdate`, …), so the
//! names and the schema texts are kept exactly as Foxglove publishes them (see
//! `recorder/schemas/foxglove/README.md` for where the files come from).
//!
//! Frames: the scene lives in the `world` frame (x east, y north, z up, origin at the arena's
//! centre, as in [`plant::scenario`]); each car has a frame `vehicle_<name>` at its rear-axle
//! midpoint, x ahead, y left.

use serde::{Deserialize, Serialize};

/// Schema name of [`SceneUpdate`].
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema name of [`FrameTransforms`].
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of [`Log`].
pub const LOG: &str = "foxglove.Log";

/// The official JSON schema of `foxglove.SceneUpdate`.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/foxglove/SceneUpdate.json");
/// The official JSON schema of `foxglove.FrameTransforms`.
pub const FRAME_TRANSFORMS_SCHEMA: &str = include_str!("../schemas/foxglove/FrameTransforms.json");
/// The official JSON schema of `foxglove.Log`.
pub const LOG_SCHEMA: &str = include_str!("../schemas/foxglove/Log.json");

/// The fixed (world) frame of the scene.
pub const WORLD_FRAME: &str = "world";

/// The frame of a car: `vehicle_<name>` (`vehicle_L`, `vehicle_1`, …).
pub fn vehicle_frame(name: &str) -> String {
    format!("vehicle_{name}")
}

/// A point in time, `{sec, nsec}` (simulation time in the fleet's log).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, 0…999 999 999.
    pub nsec: u32,
}

impl Timestamp {
    /// From nanoseconds since t = 0.
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
    /// Back to nanoseconds.
    pub fn nanos(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }
}

/// A span of time, `{sec, nsec}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, 0…999 999 999.
    pub nsec: u32,
}

/// `foxglove.Vector3` (also used where the schema says `foxglove.Point3`: same fields).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `foxglove.Point3`.
pub type Point3 = Vector3;

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// A rotation by `yaw` rad about +z (CCW seen from above): (0, 0, sin(yaw/2), cos(yaw/2)).
    pub fn yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `foxglove.Color`, each channel in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha (1 opaque).
    pub a: f64,
}

impl Color {
    /// An opaque colour.
    pub const fn rgb(r: f64, g: f64, b: f64) -> Self {
        Self { r, g, b, a: 1.0 }
    }
    /// The same colour with alpha `a`.
    pub const fn alpha(self, a: f64) -> Self {
        Self { a, ..self }
    }
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.CubePrimitive`: a box centred at `pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Size along each axis, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.LineType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum LineType {
    /// Connected points.
    LineStrip = 0,
    /// Connected points, closed.
    LineLoop = 1,
    /// Pairs of points.
    LineList = 2,
}

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// [`LineType`] as its number.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points in the entity's frame.
    pub pose: Pose,
    /// Thickness, m (or px when `scale_invariant`).
    pub thickness: f64,
    /// `thickness` in screen pixels.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Point3>,
    /// Colour of the whole line (when `colors` is empty).
    pub color: Color,
    /// Per-point colours (empty: use `color`).
    pub colors: Vec<Color>,
    /// Indices into `points` (empty: all, in order).
    pub indices: Vec<u32>,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Position of the text box's centre.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Height of a line of text (px when `scale_invariant`, else m).
    pub font_size: f64,
    /// `font_size` in screen pixels.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// `foxglove.SceneEntity`. The primitive kinds the fleet does not use are kept as raw JSON
/// (always empty here) so that every field the schema requires is present.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Timestamp,
    /// Frame of its primitives.
    pub frame_id: String,
    /// Replaces any earlier entity of the same id on the topic.
    pub id: String,
    /// Zero: shown until replaced.
    pub lifetime: Duration,
    /// Follow `frame_id` as it moves (true) or stay put in the fixed frame (false).
    pub frame_locked: bool,
    /// Extra key/value pairs.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (unused).
    pub arrows: Vec<serde_json::Value>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres (unused).
    pub spheres: Vec<serde_json::Value>,
    /// Cylinders (unused).
    pub cylinders: Vec<serde_json::Value>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles (unused).
    pub triangles: Vec<serde_json::Value>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (unused).
    pub models: Vec<serde_json::Value>,
}

impl SceneEntity {
    /// An empty entity in `frame_id` at `timestamp`, shown until replaced.
    pub fn new(timestamp: Timestamp, frame_id: &str, id: &str) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Duration::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    /// Only entities older than this are deleted.
    pub timestamp: Timestamp,
    /// 0: the entity with `id`; 1: all.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Id to match for type 0.
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Entities to delete.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`: where `child_frame_id` sits in `parent_frame_id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// Time of the transform.
    pub timestamp: Timestamp,
    /// Parent frame.
    pub parent_frame_id: String,
    /// Child frame.
    pub child_frame_id: String,
    /// Child origin in the parent frame, m.
    pub translation: Vector3,
    /// Child orientation in the parent frame.
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Log {
    /// Time of the message.
    pub timestamp: Timestamp,
    /// 0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal.
    pub level: u8,
    /// The text.
    pub message: String,
    /// The process that logged it (`plant`, `agent 2`, …).
    pub name: String,
    /// Source file (empty).
    pub file: String,
    /// Source line (0).
    pub line: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_the_official_ones() {
        for (name, text, top) in [
            (
                SCENE_UPDATE,
                SCENE_UPDATE_SCHEMA,
                vec!["deletions", "entities"],
            ),
            (
                FRAME_TRANSFORMS,
                FRAME_TRANSFORMS_SCHEMA,
                vec!["transforms"],
            ),
            (
                LOG,
                LOG_SCHEMA,
                vec!["timestamp", "level", "message", "name", "file", "line"],
            ),
        ] {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["title"], name);
            assert_eq!(
                v["$comment"],
                "Generated by https://github.com/foxglove/foxglove-sdk"
            );
            for key in top {
                assert!(v["properties"].get(key).is_some(), "{name} lacks {key}");
            }
        }
    }

    /// Every field the official schema marks required is produced, recursively.
    #[test]
    fn messages_carry_every_required_field() {
        fn check(schema: &serde_json::Value, value: &serde_json::Value, at: &str) {
            if let Some(req) = schema.get("required").and_then(|r| r.as_array()) {
                for key in req {
                    let key = key.as_str().unwrap();
                    assert!(value.get(key).is_some(), "{at}: missing required `{key}`");
                }
            }
            if let (Some(props), Some(obj)) = (schema.get("properties"), value.as_object()) {
                for (k, v) in obj {
                    let sub = &props[k.as_str()];
                    assert!(!sub.is_null(), "{at}: `{k}` is not in the schema");
                    check(sub, v, &format!("{at}.{k}"));
                }
            }
            if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
                for (i, v) in arr.iter().enumerate() {
                    check(items, v, &format!("{at}[{i}]"));
                }
            }
        }
        let ts = Timestamp::from_nanos(1_500_000_001);
        assert_eq!(
            ts,
            Timestamp {
                sec: 1,
                nsec: 500_000_001
            }
        );
        assert_eq!(ts.nanos(), 1_500_000_001);
        let pose = Pose {
            position: Vector3 {
                x: 1.0,
                y: 2.0,
                z: 0.0,
            },
            orientation: Quaternion::yaw(0.5),
        };
        let mut e = SceneEntity::new(ts, WORLD_FRAME, "vehicle_1");
        e.cubes.push(CubePrimitive {
            pose,
            size: Vector3 {
                x: 0.39,
                y: 0.21,
                z: 0.15,
            },
            color: Color::rgb(0.0, 1.0, 0.0),
        });
        e.lines.push(LinePrimitive {
            kind: LineType::LineStrip as u8,
            pose: Pose::default(),
            thickness: 0.02,
            scale_invariant: false,
            points: vec![Vector3::default(); 2],
            color: Color::rgb(1.0, 1.0, 1.0),
            colors: vec![],
            indices: vec![],
        });
        e.texts.push(TextPrimitive {
            pose,
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Color::rgb(1.0, 1.0, 1.0),
            text: "1".into(),
        });
        let update = SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: ts,
                kind: 1,
                id: String::new(),
            }],
            entities: vec![e],
        };
        let tf = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: ts,
                parent_frame_id: WORLD_FRAME.into(),
                child_frame_id: vehicle_frame("1"),
                translation: Vector3::default(),
                rotation: Quaternion::IDENTITY,
            }],
        };
        let log = Log {
            timestamp: ts,
            level: 2,
            message: "hi".into(),
            name: "plant".into(),
            file: String::new(),
            line: 0,
        };
        for (schema, value) in [
            (SCENE_UPDATE_SCHEMA, serde_json::to_value(&update).unwrap()),
            (FRAME_TRANSFORMS_SCHEMA, serde_json::to_value(&tf).unwrap()),
            (LOG_SCHEMA, serde_json::to_value(&log).unwrap()),
        ] {
            let schema: serde_json::Value = serde_json::from_str(schema).unwrap();
            check(&schema, &value, schema["title"].as_str().unwrap());
        }
    }

    #[test]
    fn yaw_quaternion() {
        let q = Quaternion::yaw(std::f64::consts::FRAC_PI_2);
        assert!((q.z - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        assert!((q.w - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
    }
}
