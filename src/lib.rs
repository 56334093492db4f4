//! The `fleet` package's library: what the binary and the tests share beyond the four crates.
//! Today that is [`inprocess`], the one-process twin of a fleet run, and [`progress`], the
//! progress bar of `fleet run` and the one function that decides whether it is shown.

#![deny(missing_docs)]

pub mod inprocess;
pub mod progress;
