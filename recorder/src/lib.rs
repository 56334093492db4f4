//! The recorder: one process of a fleet run that listens to everything on the bus and writes
//! one MCAP file — chunked, zstd-compressed, indexed, with a summary — for Foxglove and for the
//! official MCAP readers; and the run report, computed back from that file alone.
//!
//! - [`process::run`] is the process: it subscribes to the plant's truth, the agents' outputs,
//!   the channel's links and the events (`fleet/plant/truth`, `fleet/agents/output`,
//!   `fleet/channel/links`, `fleet/events`, see [`plant::bus`]), never takes part in the
//!   lock-step, and writes each tick once all of it is in, in a fixed order, so that the same
//!   scenario and seed give the same log, message for message.
//!   [`collect::Collector`] files what it reads into per-tick buckets and decides when a tick is
//!   written and what was lost; a slow or stopped recorder holds the fleet back through
//!   iceoryx2's back-pressure rather than losing data.
//! - [`writer::LogWriter`] turns a tick's data and events into messages: the fleet's own topics
//!   ([`topics`], protobuf per [`proto`]) and, for the eye, a 3D scene and frame tree
//!   ([`scene`], [`foxglove`]).
//! - [`laws::Laws`] is what the recorder knows of the controllers: which law each agent runs,
//!   each law's diagnostic names and the plots of its internals. The recorder does not depend on
//!   the agents: the process that starts it (`fleet recorder`, in the root crate, which builds
//!   a [`laws::Laws`] from `agents::catalog`) hands it to [`process::run`]; the writer names the
//!   diagnostics and fills `/plot` by it and stores it in the log's `laws` metadata, and what
//!   reads a log later ([`report::laws_of`], `fleet layout LOG`) takes it from there.
//! - [`layout::layout`] is the Foxglove layout made for a run (`fleet layout`, and beside every
//!   log `fleet run` writes): 3D, errors, fault estimates beside the injected faults, δ, the
//!   law's internals and the events, fitted to the team and the run's laws.
//! - [`live::run`] is the live view (`fleet run --live`): another reader of the bus that
//!   serves the same topics to Foxglove over its WebSocket protocol while the run goes on.
//! - [`logfile`] is the log as a file: written as a hidden partial file beside its target and
//!   renamed into place once finished, 0600 unless asked otherwise; read only if it is a
//!   regular file, and no further than its size.
//! - [`recover::recover`] rewrites the log of a recorder that died mid-run (a truncated file)
//!   as a finished one, keeping every complete chunk.
//! - [`report::Log`] loads a log into time series; [`report::Report`] is what `fleet run`
//!   prints ([`report::table`]) and saves as JSON.
//!
//! Log time is simulation time; nothing in the file comes from the wall clock.
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::Error> {
//! let report = recorder::report(std::path::Path::new("run.mcap"))?;
//! print!("{}", recorder::table(&report));
//! # Ok(())
//! # }
//! ```

#![deny(missing_docs)]

pub mod collect;
pub mod error;
pub mod foxglove;
pub mod laws;
pub mod layout;
pub mod live;
pub mod logfile;
pub mod process;
pub mod proto;
pub mod recover;
pub mod report;
pub mod scene;
pub mod topics;
pub mod writer;

pub use error::Error;
pub use process::run;
pub use report::{Digest, Log, Report, report, table};
pub use writer::{End, LogWriter, Losses, Summary, TickData};
