//! Events: start, end, fault onset, detection, exclusion, missed deadlines, process deaths, …
//! (`fleet/events`), logged as foxglove.Log.

use iceoryx2::prelude::ZeroCopySend;

/// Which kind of process sent an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u32)]
pub enum Role {
    /// `fleet run`.
    Launcher = 0,
    /// The plant.
    Plant = 1,
    /// The channel.
    Channel = 2,
    /// The recorder.
    Recorder = 3,
    /// An agent.
    Agent = 4,
    /// The live view (`fleet viewer`, `fleet run --live`).
    Viewer = 5,
    /// Unknown value on the wire.
    Unknown = 255,
}

impl Role {
    /// From the wire.
    pub fn from_u32(v: u32) -> Self {
        match v {
            0 => Self::Launcher,
            1 => Self::Plant,
            2 => Self::Channel,
            3 => Self::Recorder,
            4 => Self::Agent,
            5 => Self::Viewer,
            _ => Self::Unknown,
        }
    }
    /// Name as in process command lines.
    pub fn name(self) -> &'static str {
        match self {
            Self::Launcher => "launcher",
            Self::Plant => "plant",
            Self::Channel => "channel",
            Self::Recorder => "recorder",
            Self::Agent => "agent",
            Self::Viewer => "viewer",
            Self::Unknown => "unknown",
        }
    }
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u32)]
pub enum EventKind {
    /// The run started.
    Start = 0,
    /// The run ended.
    End = 1,
    /// A scheduled actuator fault began (ground truth).
    FaultOnset = 2,
    /// A scheduled actuator fault ended.
    FaultEnd = 3,
    /// An agent's residual crossed its threshold.
    Detected = 4,
    /// An agent classified its fault (partial or severe).
    Classified = 5,
    /// An agent compensates its fault.
    Accommodated = 6,
    /// A car left the formation.
    Excluded = 7,
    /// The healthy cars took a new formation.
    Reassigned = 8,
    /// A controller missed its deadline.
    DeadlineMissed = 9,
    /// A process of the run died.
    ProcessDied = 10,
    /// A fading schedule began on a link.
    FadingOnset = 11,
    /// Something worth a look (a gain condition violated, …).
    Warning = 12,
    /// The fault estimate fell back below the threshold.
    Recovered = 13,
    /// A vehicle's law failed (raised, or returned a non-finite number or a malformed output):
    /// its motors are off and it is excluded from then on.
    LawFailed = 14,
    /// Unknown value on the wire.
    Unknown = 255,
}

impl EventKind {
    /// From the wire.
    pub fn from_u32(v: u32) -> Self {
        use EventKind::*;
        [
            Start,
            End,
            FaultOnset,
            FaultEnd,
            Detected,
            Classified,
            Accommodated,
            Excluded,
            Reassigned,
            DeadlineMissed,
            ProcessDied,
            FadingOnset,
            Warning,
            Recovered,
            LawFailed,
        ]
        .into_iter()
        .find(|k| *k as u32 == v)
        .unwrap_or(Unknown)
    }
    /// snake_case name, as in the log.
    pub fn name(self) -> &'static str {
        use EventKind::*;
        match self {
            Start => "start",
            End => "end",
            FaultOnset => "fault_onset",
            FaultEnd => "fault_end",
            Detected => "detected",
            Classified => "classified",
            Accommodated => "accommodated",
            Excluded => "excluded",
            Reassigned => "reassigned",
            DeadlineMissed => "deadline_missed",
            ProcessDied => "process_died",
            FadingOnset => "fading_onset",
            Warning => "warning",
            Recovered => "recovered",
            LawFailed => "law_failed",
            Unknown => "unknown",
        }
    }
}

/// foxglove.Log levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Level {
    /// DEBUG.
    Debug = 1,
    /// INFO.
    Info = 2,
    /// WARNING.
    Warning = 3,
    /// ERROR.
    Error = 4,
}

const TEXT: usize = 160;

/// One event. `vehicle` names the car it concerns (or `u32::MAX`); `channel` the actuator input
/// (0 drive, 1 steering, `u32::MAX` none); `value` a number that goes with it (a fault estimate,
/// a cost, …).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("fleet/Event/v1")]
#[repr(C)]
pub struct Event {
    /// Tick at which it happened.
    pub tick: u64,
    /// Simulation time, s.
    pub t: f64,
    /// [`Role`] of the sender.
    pub role: u32,
    /// The sender's vehicle id for agents, else `u32::MAX`.
    pub source: u32,
    /// [`EventKind`].
    pub kind: u32,
    /// [`Level`].
    pub level: u32,
    /// The vehicle it concerns.
    pub vehicle: u32,
    /// The actuator input it concerns.
    pub channel: u32,
    /// A value that goes with it.
    pub value: f64,
    /// Sequence number from this sender (orders events of one tick).
    pub seq: u32,
    /// Length of `text` in bytes.
    pub len: u32,
    /// UTF-8 message.
    pub text: [u8; TEXT],
}

/// No vehicle / no channel.
pub const NONE: u32 = u32::MAX;

impl Event {
    /// A new event with a message (cut at a char boundary if too long).
    pub fn new(tick: u64, t: f64, role: Role, kind: EventKind, level: Level, msg: &str) -> Self {
        let mut text = [0u8; TEXT];
        let mut n = msg.len().min(TEXT);
        while !msg.is_char_boundary(n) {
            n -= 1;
        }
        text[..n].copy_from_slice(&msg.as_bytes()[..n]);
        Self {
            tick,
            t,
            role: role as u32,
            source: NONE,
            kind: kind as u32,
            level: level as u32,
            vehicle: NONE,
            channel: NONE,
            value: 0.0,
            seq: 0,
            len: n as u32,
            text,
        }
    }
    /// Concerning this vehicle.
    pub fn vehicle(mut self, v: u32) -> Self {
        self.vehicle = v;
        self
    }
    /// Concerning this actuator input.
    pub fn channel(mut self, c: u32) -> Self {
        self.channel = c;
        self
    }
    /// With this value.
    pub fn value(mut self, v: f64) -> Self {
        self.value = v;
        self
    }
    /// The message.
    pub fn message(&self) -> &str {
        std::str::from_utf8(&self.text[..self.len as usize]).unwrap_or("")
    }
    /// The kind.
    pub fn event_kind(&self) -> EventKind {
        EventKind::from_u32(self.kind)
    }
}
