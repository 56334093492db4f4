//! What an agent tells the recorder alone: the formation re-assignments it solved
//! (`fleet/formation/assignment`, eq. 3.49–3.50).

use iceoryx2::prelude::ZeroCopySend;

use super::MAX_FOLLOWERS;

/// One re-assignment as one car solved it: the healthy cars, where they were, the slots of the
/// new pattern placed at the virtual vehicle, which slot each car takes, and the total cost.
/// Entries `0..n` of the arrays are used, in the order of `vehicles` (by id); v2 holds
/// [`MAX_FOLLOWERS`] cars (v1 held 16).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("fleet/agents/Assignment/v2")]
#[repr(C)]
pub struct Assignment {
    /// k, the tick it was solved at.
    pub tick: u64,
    /// t_k, s (the data are the broadcasts of tick k − 1).
    pub t: f64,
    /// The car that solved it.
    pub solver: u32,
    /// How many cars (and slots) it assigns.
    pub n: u32,
    /// The healthy cars' ids, ascending.
    pub vehicles: [u32; MAX_FOLLOWERS],
    /// p_i, each car's (x, y) as broadcast, m, world frame.
    pub positions: [[f64; 2]; MAX_FOLLOWERS],
    /// S*, the pattern's slot offsets (x ahead, y left of the virtual vehicle), m.
    pub offsets: [[f64; 2]; MAX_FOLLOWERS],
    /// p_j^v, the slots in the world frame (eq. 3.49), m.
    pub slots: [[f64; 2]; MAX_FOLLOWERS],
    /// The slot index each listed car takes.
    pub assigned_slot: [u32; MAX_FOLLOWERS],
    /// Σ ‖p_i − p_{σ(i)}^v‖², m² (eq. 3.50).
    pub cost: f64,
}

// Arrays past 32 elements have no derived `Default`.
impl Default for Assignment {
    fn default() -> Self {
        Self {
            tick: 0,
            t: 0.0,
            solver: 0,
            n: 0,
            vehicles: [0; MAX_FOLLOWERS],
            positions: [[0.0; 2]; MAX_FOLLOWERS],
            offsets: [[0.0; 2]; MAX_FOLLOWERS],
            slots: [[0.0; 2]; MAX_FOLLOWERS],
            assigned_slot: [0; MAX_FOLLOWERS],
            cost: 0.0,
        }
    }
}
