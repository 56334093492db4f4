//! The channel: every vehicle-to-vehicle link of a fleet run, and the fading that impairs the
//! follower links (thesis chapters 4 and 5, eq. 4.10–4.11 and 5.8).
//!
//! The process ([`run`]) owns the links: each tick k it takes the broadcast of every sender from
//! `fleet/agents/output`, turns it into one [`LinkSample`](plant::bus::LinkSample) per directed
//! link of [`Scenario::links`](plant::Scenario::links) — what was sent, what the receiver gets,
//! the δ that separates them and the δ* the receiver knows — and publishes them as one slice on
//! `fleet/channel/links` (read by the agents at tick k + 1 and by the recorder). It rings the
//! plant's doorbell when the slice is out, sleeps on its own between outputs, and logs fading
//! onsets and silent senders on `fleet/events`.
//!
//! The impairment ([`fading`]) is eq. 4.11's multiplicative fading: on a scheduled follower link
//! j → i the receiver gets δ_ji × (p_j, ω̄_j) with δ_ji ~ N(δ*, σ²) truncated to (0, 1], and
//! divides by δ* itself. Links from the leader are never faded. Positions are absolute world
//! coordinates (origin at the arena's centre), as in the thesis, so the faded error grows with the
//! distance from the origin. Each δ is a pure function of (seed, link, tick), so runs repeat
//! exactly. `docs/channel.md` has the numbers.
//!
//! ```
//! use channel::{Schedule, TruncatedNormal, fade};
//! use plant::bus::Broadcast;
//! use plant::scenario::Fading;
//!
//! let schedule = Schedule::from_entries(vec![Fading {
//!     from: 2, to: Some(1), mean: 0.45, sigma: 0.05, start_s: 8.0, end_s: None,
//! }]);
//! let sent = Broadcast { x: 2.0, y: 1.0, health: 1.0, ..Default::default() };
//! let before = fade(1, &schedule, 2, 1, 7999, 7.999, &sent);
//! assert_eq!(before.received, sent);
//! let after = fade(1, &schedule, 2, 1, 8000, 8.0, &sent);
//! assert_eq!(after.faded, 1);
//! assert!(after.delta > 0.0 && after.delta <= 1.0);
//! assert_eq!(after.received.x, after.delta * 2.0);
//! assert_eq!(after.received.health, 1.0);
//! assert_eq!(TruncatedNormal::new(0.45, 0.0).expectation(), 0.45);
//! ```

#![deny(missing_docs)]

mod error;
pub mod fading;
pub mod process;

pub use error::Error;
pub use fading::{Impairment, Schedule, TruncatedNormal, delta, fade, fade_broadcast, key};
pub use process::{Outcome, run, silent_broadcast};
