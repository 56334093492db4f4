//! The bus: every message the processes of a run exchange, the names of the services that carry
//! them, and how those services are opened. Defined once, here, in the crate every process
//! already depends on.
//!
//! One tick k of the lock-step (t_k = k T_c), with the data flowing one way:
//!
//! ```text
//! plant ──Measurements(k)──▶ agents ──AgentOutput(k)──▶ plant      (commands τ(k))
//!                                    └────────────────▶ channel ──Links(k)──▶ plant (done) and
//!                                                                              agents at k+1
//! plant ──Truth(k)──▶ recorder ◀── everything else (listening only)
//! ```
//!
//! The plant integrates [t_k, t_{k+1}) once it holds every command of tick k and the channel's
//! links of tick k, then publishes Measurements(k+1); agents read their neighbours' faded states
//! of tick k beside it. Neighbour information is therefore one control period old, as over a
//! real radio, and the channel never sits on the critical path of the tick.
//!
//! Each process has one inbox event it waits on (no busy spinning); data never travels in events,
//! and every wake-up drains every subscriber, because events coalesce.

use iceoryx2::prelude::ZeroCopySend;

mod agent_to_all;
mod agent_to_recorder;
mod channel_to_agent;
mod crash;
mod events;
mod names;
mod open;
mod plant_to_agent;
mod plant_to_recorder;
mod shm;

pub use agent_to_all::{AgentOutput, Broadcast, MAX_DIAG};
pub use agent_to_recorder::Assignment;
pub use channel_to_agent::LinkSample;
pub use crash::{CrashSchedule, die};
pub use events::{Event, EventKind, Level, Role};
pub use names::{agent_node, parse_vehicle, vehicle_name};
pub use open::{
    Bus, BusError, Ipc, Ports, RECORDER_BUFFER, SPIN_ENV, publisher, send_slice, spin_budget,
    wait_ready,
};
pub use plant_to_agent::Measured;
pub use plant_to_recorder::{TruthState, truth_flags};
pub use shm::{leftovers, remove_leftovers};

/// A vehicle's number: 0 is the leader L, 1…N the followers, as in the thesis.
pub type VehicleId = u32;
/// The leader's id.
pub const LEADER: VehicleId = 0;
/// Most followers a run may have (sizes the fixed arrays of the scenario checks).
pub const MAX_FOLLOWERS: usize = 16;

/// User header of every per-tick slice message.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet/TickHeader/v1")]
#[repr(C)]
pub struct TickHeader {
    /// k, the tick this message belongs to.
    pub tick: u64,
    /// t_k = k T_c, simulation time, s.
    pub t: f64,
}
