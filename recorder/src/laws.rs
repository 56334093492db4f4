//! The laws of a run, as the recorder needs to know them: which law each agent runs, the names
//! of each law's diagnostics (the `diag` entries of [`plant::bus::AgentOutput`]) and the plots
//! of its internals a layout shows.
//!
//! The recorder does not know the controllers: whoever starts it (`fleet recorder`, which
//! builds a [`Laws`] from the agents' catalogue) hands it one. The writer keys the diagnostics
//! schemas and `/plot` by it and stores it in the log's `laws` metadata ([`META_LAWS`]), so that
//! what reads a log later (`fleet layout LOG`, the report) takes it from the log.

use std::collections::BTreeMap;

use plant::bus::VehicleId;
use serde::{Deserialize, Serialize};

/// Name of the metadata record holding a run's [`Laws`] (one entry, `json`).
pub const META_LAWS: &str = "laws";

/// One plot of a law's internals: its title and its series, (field of a `/plot` car, label)
/// (a field is `health`, `error`, … or `diag.<name>` for a diagnostic).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct InternalsPlot {
    /// The panel's title.
    pub title: String,
    /// (field, label) per car.
    pub series: Vec<(String, String)>,
}

/// What the recorder knows of one law.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Law {
    /// Names of `diag[0..]`, in order.
    pub diagnostics: Vec<String>,
    /// The plots of its internals, in layout order.
    pub plots: Vec<InternalsPlot>,
}

/// The laws of one run.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Laws {
    /// The law each agent the scenario has runs, by vehicle id.
    pub agents: BTreeMap<VehicleId, String>,
    /// Each law named in `agents`, by name.
    pub laws: BTreeMap<String, Law>,
}

impl Laws {
    /// The law agent `id` runs, when the scenario has that agent.
    pub fn law_of(&self, id: VehicleId) -> Option<&str> {
        self.agents.get(&id).map(String::as_str)
    }

    /// The diagnostic names of `law`; none for a law this run does not describe.
    pub fn diagnostic_names(&self, law: &str) -> &[String] {
        self.laws.get(law).map_or(&[], |l| l.diagnostics.as_slice())
    }

    /// The plots of `law`'s internals; none for a law this run does not describe.
    pub fn plots(&self, law: &str) -> &[InternalsPlot] {
        self.laws.get(law).map_or(&[], |l| l.plots.as_slice())
    }

    /// The diagnostic names of `law` that its plots show, and so that `/plot` carries.
    pub fn plotted_diagnostics(&self, law: &str) -> Vec<&str> {
        self.plots(law)
            .iter()
            .flat_map(|p| &p.series)
            .filter_map(|(field, _)| field.strip_prefix("diag."))
            .collect()
    }
}
