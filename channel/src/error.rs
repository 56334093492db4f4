//! The channel's one error type.

use plant::bus::BusError;

/// Why the channel process stopped before the run's last tick.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Opening the run's bus or one of its ports failed, sending a slice failed, SIGINT /
    /// SIGTERM arrived ([`BusError::Terminated`]), or the plant died ([`BusError::Died`]).
    #[error(transparent)]
    Bus(#[from] BusError),
    /// An iceoryx2 operation on an open port failed.
    #[error("channel: {what} on `{port}` at tick {tick}: {message}")]
    Port {
        /// What was tried: receive, send.
        what: &'static str,
        /// The port, named after its service.
        port: &'static str,
        /// The tick the channel was working on.
        tick: u64,
        /// iceoryx2's words.
        message: String,
    },
}
