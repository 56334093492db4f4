//! The fleet's own topics: their names, their messages and how they are encoded.
//!
//! Vehicles are named as in the thesis ([`plant::bus::vehicle_name`]): `L` for the leader, `1`…`N`
//! for the followers. Units: m, rad, s, m/s, rad/s, N·m; world frame as in [`plant::scenario`].
//!
//! | topic | message | encoding | when |
//! | --- | --- | --- | --- |
//! | `/plant/vehicles/<id>/state` | [`StateMsg`] | protobuf `fleet.VehicleState` | every `record.every_ticks` ticks, simulated cars only |
//! | `/agents/<id>/reference` | [`ReferenceMsg`] | protobuf `fleet.Reference` | same ticks, every agent |
//! | `/agents/<id>/diagnostics` | [`DiagnosticsMsg`] | protobuf `fleet.Diagnostics_<law>` | same ticks, every agent |
//! | `/agents/<id>/error` | [`ErrorMsg`] | protobuf `fleet.TrackingError` | same ticks, simulated cars: truth − reference |
//! | `/channel/links/<from>_<to>` | [`LinkMsg`] | protobuf `fleet.Link` | same ticks, every link |
//! | `/events` | [`crate::foxglove::Log`] | JSON `foxglove.Log` | every event |
//! | `/events/structured` | [`EventMsg`] | JSON `fleet.Event` | every event, beside `/events` |
//! | `/formation/assignment` | [`AssignmentMsg`] | JSON `fleet.Assignment` | every re-assignment a car solved (eq. 3.50), one per solver |
//! | `/scene` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | `record.scene_hz` |
//! | `/scene/path` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | every simulated second |
//! | `/scene/marks` | [`crate::foxglove::SceneUpdate`] | JSON `foxglove.SceneUpdate` | at each fault onset and exclusion, every mark so far |
//! | `/plot` | [`PlotMsg`] | JSON `fleet.Plot` | `record.plot_hz`: the per-tick topics' plotted fields, decimated |
//! | `/tf` | [`crate::foxglove::FrameTransforms`] | JSON `foxglove.FrameTransforms` | `record.scene_hz` |
//!
//! This module names the topics and classifies a name ([`Topic`]); the messages live in
//! `per_tick` (protobuf, with [`diag_keys`]), `json` (events, re-assignments, `/plot`) and their
//! JSON schemas in `schemas`, all re-exported here.
//!
//! The per-tick topics are protobuf ([`crate::proto`] says why); their field tables are there.
//! Numbers that are not finite are written as they are in protobuf, and as JSON `null` (read
//! back as NaN) in the JSON topics.

mod json;
mod nan;
mod per_tick;
mod schemas;

pub use json::{AssignmentMsg, EventMsg, Inputs, PlotCar, PlotLink, PlotMsg, Point2};
pub use per_tick::{
    DIAG_FIXED, DiagnosticsMsg, ErrorMsg, Kinematics, Layout, LinkMsg, ReferenceMsg, StateMsg,
    diag_keys,
};
pub use schemas::{assignment_schema, event_schema, plot_schema, schema_name};

/// Foxglove scene: the cars, their trails and labels.
pub const SCENE: &str = "/scene";
/// Foxglove scene: the leader's reference path, once per simulated second.
pub const SCENE_PATH: &str = "/scene/path";
/// Frame transforms.
pub const TF: &str = "/tf";
/// Events as foxglove.Log.
pub const EVENTS: &str = "/events";
/// Events with their fields.
pub const EVENTS_STRUCTURED: &str = "/events/structured";
/// Formation re-assignments (eq. 3.49–3.50).
pub const ASSIGNMENT: &str = "/formation/assignment";
/// Foxglove scene: a mark where each fault began and each car was excluded.
pub const SCENE_MARKS: &str = "/scene/marks";
/// What a layout plots, every car and link in one message, at `record.plot_hz`.
pub const PLOT: &str = "/plot";

/// `/plant/vehicles/<name>/state`.
pub fn state(name: &str) -> String {
    format!("/plant/vehicles/{name}/state")
}
/// `/agents/<name>/reference`.
pub fn reference(name: &str) -> String {
    format!("/agents/{name}/reference")
}
/// `/agents/<name>/diagnostics`.
pub fn diagnostics(name: &str) -> String {
    format!("/agents/{name}/diagnostics")
}
/// `/agents/<name>/error`.
pub fn error(name: &str) -> String {
    format!("/agents/{name}/error")
}
/// `/channel/links/<from>_<to>`.
pub fn link(from: &str, to: &str) -> String {
    format!("/channel/links/{from}_{to}")
}

/// Which kind of fleet topic a topic name is, with the vehicle or link it names.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Topic<'a> {
    /// `/plant/vehicles/<id>/state`.
    State(&'a str),
    /// `/agents/<id>/reference`.
    Reference(&'a str),
    /// `/agents/<id>/diagnostics`.
    Diagnostics(&'a str),
    /// `/agents/<id>/error`.
    Error(&'a str),
    /// `/channel/links/<from>_<to>`: the `<from>_<to>` part.
    Link(&'a str),
    /// `/events`.
    Events,
    /// `/events/structured`.
    EventsStructured,
    /// `/formation/assignment`.
    Assignment,
    /// `/scene`.
    Scene,
    /// `/tf`.
    Tf,
    /// `/plot`.
    Plot,
    /// Anything else.
    Other,
}

impl<'a> Topic<'a> {
    /// Classify a topic name.
    pub fn parse(topic: &'a str) -> Self {
        if let Some(rest) = topic.strip_prefix("/plant/vehicles/")
            && let Some(id) = rest.strip_suffix("/state")
        {
            return Self::State(id);
        }
        if let Some(rest) = topic.strip_prefix("/agents/") {
            if let Some(id) = rest.strip_suffix("/reference") {
                return Self::Reference(id);
            }
            if let Some(id) = rest.strip_suffix("/diagnostics") {
                return Self::Diagnostics(id);
            }
            if let Some(id) = rest.strip_suffix("/error") {
                return Self::Error(id);
            }
        }
        if let Some(link) = topic.strip_prefix("/channel/links/") {
            return Self::Link(link);
        }
        match topic {
            EVENTS => Self::Events,
            EVENTS_STRUCTURED => Self::EventsStructured,
            ASSIGNMENT => Self::Assignment,
            SCENE | SCENE_PATH | SCENE_MARKS => Self::Scene,
            PLOT => Self::Plot,
            TF => Self::Tf,
            _ => Self::Other,
        }
    }
}

#[cfg(test)]
mod tests;
