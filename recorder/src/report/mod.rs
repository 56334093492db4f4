//! The run report, computed from the MCAP file alone.
//!
//! [`Digest::load`] streams a log for what the report needs, each car's error series, the
//! smallest separation, the events (`digest`); [`Report::from_digest`] condenses it into the
//! report `fleet run` prints and saves (`summary`), [`table`] prints it (`table`) and [`check`]
//! judges it against the scenario's `[expect]` (`check`). [`Log::load`] reads a log whole into
//! per-vehicle time series, every per-tick topic decoded, for the figures and the tests; its
//! methods answer questions over arbitrary time windows ([`Log::rms_error`],
//! [`Log::min_separation`], …) (`log`), and [`Digest::of`] digests it. The measures both use are
//! written once (`measures`).
//!
//! Definitions:
//!
//! - **Position error** of a simulated car at log time τ: the distance between its true (x, y)
//!   on `/plant/vehicles/<id>/state` and its agent's (x, y) on `/agents/<id>/reference` at the
//!   same log time (only ticks where both were written count).
//! - **rms_error_m**, **max_error_m**: over t ∈ [`expect.settle_s`, end], the window the report
//!   names (`settle_s` in the JSON, the line above the table); **max_error_whole_run_m**: the
//!   largest over the whole run, the start included; **final_error_m**: the last sample.
//! - **min_separation_m**: the smallest distance between the (x, y) of two simulated cars at
//!   the same log time, over all pairs and the whole run (`null` with fewer than two cars).
//! - **Faults** come from `fault_onset` events (their kind as the plant names it in the event's
//!   message, else from the scenario's fault at that vehicle, channel and time).
//!   **detected_at_s**: the first `detected` event about that vehicle
//!   at or after the onset. **recovered_at_s**, from the agents' events too: `null` when the
//!   vehicle was `excluded` at or after the onset; else the first `accommodated` event about it
//!   at or after the onset (the agent compensates the fault and holds its slot again); and for a
//!   law that reports neither (no fault tolerance, e.g. a `--baseline` run), the first time
//!   t ≥ onset from which the vehicle's error stays below [`RECOVERY_BAND_M`] for
//!   [`RECOVERY_HOLD_S`] (so the onset itself when the error never left the band; `null` when it
//!   never settles back). **peak_error_m**: the largest error from the onset to the recovery (or
//!   the end).
//! - **Exclusion** comes from the first `excluded` event about the vehicle, or the plant's
//!   `process_died` about it (a dead agent's car leaves the formation: it brakes to rest and its
//!   neighbours treat it as excluded), whichever is first.
//! - **ticks** are the ticks the log holds, **ticks_expected** those the run has: a log cut
//!   short (the recorder stopped early, the plant died, a recovered file) holds fewer.
//! - **dropped_messages** is the recorder's own count (metadata `recording`): every bus message
//!   (a truth, an agent's output, a tick's links) that the ticks up to the last one written
//!   should hold and do not.
//!
//! An event is "about" a vehicle when its `vehicle` field names it or, if that is empty, when
//! an agent of that vehicle sent it.

mod check;
mod digest;
mod log;
mod measures;
mod summary;
mod table;

pub use check::check;
pub use digest::Digest;
pub use log::{
    AssignmentRow, DiagnosticsRow, EventRow, LinkRow, Log, Recording, ReferenceRow, RunInfo,
    Stamped, StateRow, laws_of, scenario_of,
};
pub use summary::{
    FaultReport, RECOVERY_BAND_M, RECOVERY_HOLD_S, Report, VehicleReport, VehicleRole, report,
};
pub use table::{short_law, table};
