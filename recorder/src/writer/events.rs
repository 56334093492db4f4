//! Events and re-assignments: each event on `/events` (foxglove.Log) and `/events/structured`,
//! with a mark on `/scene/marks` where a fault began or a car left; each re-assignment on
//! `/formation/assignment`.

use std::io::{Seek, Write};

use plant::bus::{Assignment, Event, EventKind, Role, vehicle_name};
use plant::scenario::ActuatorChannel;

use super::LogWriter;
use crate::error::Error;
use crate::foxglove::{self, Timestamp};
use crate::scene::Mark;
use crate::topics::{AssignmentMsg, EventMsg};

/// "No vehicle / no channel" in an [`Event`] (`plant::bus::events::NONE`, not re-exported by
/// `plant::bus`).
const NONE: u32 = u32::MAX;

fn name_of(v: u32) -> Option<String> {
    (v != NONE).then(|| vehicle_name(v))
}

fn channel_name(c: u32) -> Option<String> {
    match c {
        0 => Some(ActuatorChannel::Drive.name().into()),
        1 => Some(ActuatorChannel::Steering.name().into()),
        NONE => None,
        other => Some(format!("input {other}")),
    }
}

/// The process an event came from, as foxglove.Log's `name`: `plant`, `agent 2`, `agent L`, …
fn event_source_name(e: &Event) -> String {
    let role = Role::from_u32(e.role);
    match (role, e.source) {
        (Role::Agent, s) if s != NONE => format!("agent {}", vehicle_name(s)),
        _ => role.name().into(),
    }
}

impl<W: Write + Seek> LogWriter<W> {
    /// Write one event to `/events` (foxglove.Log) and `/events/structured`, at the event's own
    /// simulation time.
    pub fn write_event(&mut self, e: &Event) -> Result<(), Error> {
        let ns = if e.t.is_finite() && e.t >= 0.0 {
            (e.t * 1e9).round() as u64
        } else {
            e.tick * self.period_ns
        };
        let level = if e.level <= 5 { e.level as u8 } else { 0 };
        let log = foxglove::Log {
            timestamp: Timestamp::from_nanos(ns),
            level,
            message: e.message().to_string(),
            name: event_source_name(e),
            file: String::new(),
            line: 0,
        };
        self.put(self.events, ns, &log)?;
        let role = Role::from_u32(e.role);
        let msg = EventMsg {
            t: e.t,
            tick: e.tick,
            kind: EventKind::from_u32(e.kind).name().into(),
            role: role.name().into(),
            source: if role == Role::Agent {
                name_of(e.source)
            } else {
                None
            },
            vehicle: name_of(e.vehicle),
            channel: channel_name(e.channel),
            value: e.value,
            message: e.message().to_string(),
        };
        self.put(self.events_structured, ns, &msg)?;
        let mark = match EventKind::from_u32(e.kind) {
            EventKind::FaultOnset => Some((Mark::Fault, "fault")),
            EventKind::Excluded => Some((Mark::Excluded, "excluded")),
            EventKind::ProcessDied if role == Role::Plant => Some((Mark::Excluded, "died")),
            _ => None,
        };
        if let Some((kind, what)) = mark
            && e.vehicle != NONE
        {
            let label = match channel_name(e.channel) {
                Some(c) => format!("{} {what} ({c})", vehicle_name(e.vehicle)),
                None => format!("{} {what}", vehicle_name(e.vehicle)),
            };
            if let Some(update) = self.scene.mark(ns, e.vehicle, kind, &label) {
                self.put(self.marks_channel, ns, &update)?;
            }
        }
        Ok(())
    }

    /// Write one re-assignment to `/formation/assignment`, at its tick's time.
    pub fn write_assignment(&mut self, a: &Assignment) -> Result<(), Error> {
        let ns = a.tick * self.period_ns;
        self.put(self.assignment, ns, &AssignmentMsg::from(a))
    }
}
