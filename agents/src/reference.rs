//! The reference path's closed-form evaluation, as the controllers import it.
//!
//! The evaluation lives beside [`Path2`](plant::scenario::Path2) in [`plant::scenario::path`]
//! (the plant and the recorder evaluate the same path); this module re-exports it under the
//! names the control laws use.

pub use plant::scenario::path::{PathState, evaluate, heading_of, wrap_angle};
