//! How a recording ended and what it lost: what [`super::LogWriter::finish`] writes as the
//! `recording` metadata and hands back, and what the report reads back.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// How a recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// Every tick of the run was written.
    Complete,
    /// SIGINT or SIGTERM arrived first.
    Terminated,
    /// The plant went away before the last tick.
    PlantGone,
    /// The bus failed; what had arrived was written.
    BusError,
}

impl End {
    /// snake_case name, as in the `recording` metadata.
    pub fn name(self) -> &'static str {
        match self {
            Self::Complete => "complete",
            Self::Terminated => "terminated",
            Self::PlantGone => "plant_gone",
            Self::BusError => "bus_error",
        }
    }
    /// The inverse of [`End::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        [
            Self::Complete,
            Self::Terminated,
            Self::PlantGone,
            Self::BusError,
        ]
        .into_iter()
        .find(|e| e.name() == s)
    }
}

/// What a recording lost, by cause.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Losses {
    /// Ticks missing between the link samples received (the channel's service overwrites the
    /// oldest samples rather than block a dead agent's neighbours).
    pub link_gaps: u64,
    /// Ticks written with a part missing (truth, an agent's output or the links). An agent the
    /// plant has called dead (`process_died`) owes no output from that tick on.
    pub incomplete_buckets: u64,
    /// Samples that arrived after their tick had been written (or twice), not written.
    pub late_samples: u64,
    /// Samples for ticks outside 0…ticks−1, not written (not counted as dropped).
    pub out_of_range: u64,
}

impl Losses {
    /// `link_gaps + incomplete_buckets + late_samples`.
    pub fn dropped(&self) -> u64 {
        self.link_gaps + self.incomplete_buckets + self.late_samples
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Ticks the run has.
    pub ticks_expected: u64,
    /// Ticks written (each with whatever of its data was there).
    pub ticks_written: u64,
    /// [`Losses::dropped`].
    pub dropped: u64,
    /// By cause.
    pub losses: Losses,
    /// How it ended.
    pub end: End,
}
