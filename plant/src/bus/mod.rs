//! The bus: every message the processes of a run exchange, the names of the services that carry
//! them, how those services are opened and waited on, and what a run leaves on disk. Defined
//! once, here, in the crate every process already depends on.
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
//! real radio. The channel's hop is on the critical path once per tick: the agents wake only the
//! channel, and the channel wakes the plant once it has published the tick's links, so the plant
//! is woken once per tick rather than once per agent (after the channel has died, the agents
//! wake the plant themselves). A car that sends on no link (a sink of the graph, chapter 5's F2
//! and F3) wakes the plant itself too: the channel does not wait for it, so its output may reach
//! the plant after the channel's wake-up, and before that wake-up was added the plant slept to
//! its wait slice on every such tick (ch5 at 190 ticks/s instead of ~5 k on a loaded machine).
//!
//! The plant, the channel and each agent sleep on a doorbell of their own ([`Doorbells`]:
//! futexes in one shared page of the run, `doorbell.rs`) through [`wait_ready`]: a spin that
//! yields the CPU at every turn ([`spin_budget`], 200 µs unless [`SPIN_ENV`] says otherwise; the
//! launcher sets 0 for `--realtime`), then a sleep on the bell. The spin happens only while it
//! pays ([`SpinPolicy`]): on a machine that something else keeps busy, a yielding spinner loses
//! its CPU for whole scheduler slices, so there every wait blocks, and the launcher asks the
//! kernel for short slices ([`ask_for_short_slices`]) so that a blocked process, once woken, gets
//! a CPU at once. Data never travels in a doorbell, and every wake-up drains every subscriber.
//! The recorder takes no part in the lock-step and has no bell: it
//! drains its subscribers and sleeps between drains that bring nothing.

use iceoryx2::prelude::ZeroCopySend;

mod agent_to_all;
mod agent_to_recorder;
mod budget;
mod channel_to_agent;
mod crash;
mod doorbell;
mod events;
mod last_out;
mod liveness;
mod names;
mod open;
mod plant_to_agent;
mod plant_to_recorder;
mod shm;
mod wait;

pub use agent_to_all::{AgentOutput, Broadcast, MAX_DIAG};
pub use agent_to_recorder::Assignment;
pub use budget::{Footprint, footprint, shm_directory};
pub use channel_to_agent::LinkSample;
pub use crash::{CrashSchedule, die};
pub use doorbell::{Bell, Doorbells};
pub use events::{Event, EventKind, Level, Role};
pub use last_out::{LAUNCHER_ENV, LastOut, run_dir};
pub use names::{agent_node, parse_vehicle, vehicle_name};
pub use open::{
    ASSIGNMENT_BUFFER, Bus, BusError, DELIVERED_BUFFER, Ipc, Ports, RECORDER_BUFFER,
    handle_signals, publisher, remove_dead_node, send_slice,
};
pub use plant_to_agent::Measured;
pub use plant_to_recorder::{TruthState, truth_flags};
pub use shm::{leftovers, live_nodes, remove_leftovers};
pub use wait::{SLICE_ENV, SPIN_ENV, SpinPolicy, ask_for_short_slices, spin_budget, wait_ready};

/// A vehicle's number: 0 is the leader L, 1…N the followers, as in the thesis.
pub type VehicleId = u32;
/// The leader's id.
pub const LEADER: VehicleId = 0;
/// Most followers a run may have: the capacity of [`Assignment`]'s per-car arrays.
///
/// Every other message's size is independent of the team (one car's output, one link) or is a
/// slice sized when the run starts (measurements, truth, links), so the team is not capped by
/// the bus but by what the machine holds (`fleet run` checks /dev/shm, file descriptors and
/// processes before it starts, `src/launch.rs`). A re-assignment is the one message that lists
/// the whole team and is sent by every car of it: a fixed type keeps it one `ZeroCopySend`
/// value that the recorder reads as it reads every other, and a capacity twice the largest
/// bundled team costs 7 kB a sample; its queues are short ([`ASSIGNMENT_BUFFER`]), since a car
/// sends one per exclusion, so its memory grows with the team linearly, not with its square.
pub const MAX_FOLLOWERS: usize = 128;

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

/// What the processes of a run must agree on to share a bus: this build's version and the size
/// of every message it exchanges. A process built apart from the launcher (the Python module,
/// `python -m fleet`) shows it, and the launcher refuses one that differs, naming both.
pub fn wire() -> String {
    use std::mem::size_of;
    format!(
        "fleet {} (iceoryx2 0.10.0; Measured {}, AgentOutput {}, LinkSample {}, Event {}, Assignment {})",
        env!("CARGO_PKG_VERSION"),
        size_of::<Measured>(),
        size_of::<AgentOutput>(),
        size_of::<LinkSample>(),
        size_of::<Event>(),
        size_of::<Assignment>(),
    )
}
