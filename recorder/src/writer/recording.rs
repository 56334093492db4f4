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
    /// Bus messages missing from the ticks up to the last one written: per tick the truth, the
    /// output of every agent the plant has not called dead (`process_died`) and the links (until
    /// the channel has gone), one each; a tick not written at all misses every one of them.
    #[serde(default)]
    pub missing_samples: u64,
    /// Ticks missing between the link samples received (the channel's service overwrites the
    /// oldest samples rather than block a dead agent's neighbours); also in `missing_samples`.
    pub link_gaps: u64,
    /// Ticks written with a part missing (truth, an agent's output or the links).
    pub incomplete_buckets: u64,
    /// Samples that arrived after their tick had been written (counted missing then), or twice.
    pub late_samples: u64,
    /// Samples for ticks outside 0…ticks−1, not written (not counted as dropped).
    pub out_of_range: u64,
}

impl Losses {
    /// Every message lost: `missing_samples`. The other counts say where; each of their
    /// messages is in it once (a link gap is a tick's missing links, a late sample was missing
    /// when its tick was written).
    pub fn dropped(&self) -> u64 {
        self.missing_samples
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
