//! The `fleet` package's library: what the binary and the tests share beyond the four crates.
//! Today that is [`inprocess`], the one-process twin of a fleet run.

#![deny(missing_docs)]

pub mod inprocess;
