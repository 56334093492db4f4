//! What the channel delivers: every link's sample of one tick (`fleet/channel/links`), the
//! receiver's view beside the sender's and the fading factor that separates them.

use iceoryx2::prelude::ZeroCopySend;

use super::Broadcast;

/// One directed link at tick k.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet/channel/LinkSample/v1")]
#[repr(C)]
pub struct LinkSample {
    /// Sender.
    pub from: u32,
    /// Receiver.
    pub to: u32,
    /// 1 when a fading schedule acted on this link at this tick.
    pub faded: u32,
    /// 1 when the sender's broadcast of this tick reached the channel (0: silent link).
    pub valid: u32,
    /// δ_ji, the factor applied (1 on clean links).
    pub delta: f64,
    /// δ*, the mean the receiver knows (1 on clean links).
    pub delta_mean: f64,
    /// What the sender sent.
    pub sent: Broadcast,
    /// What the receiver gets: δ_ji × (x, y, φ, v, w, vel, acc); health and flags pass clean.
    pub received: Broadcast,
}
