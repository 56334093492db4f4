//! The recorder's description of a run's laws ([`recorder::laws::Laws`]), built from the agents'
//! catalogue: the root crate is where both are known, so `fleet recorder`, `fleet run` (the
//! layout beside the log) and `fleet bench` hand the recorder this rather than it asking the
//! agents.

use plant::scenario::Scenario;
use recorder::laws::{InternalsPlot, Law, Laws};

/// Which law each agent of `s` runs, with each of those laws' diagnostic names and plots.
pub fn of(s: &Scenario) -> Laws {
    let agents: std::collections::BTreeMap<_, _> = s
        .vehicle_ids()
        .into_iter()
        .map(|id| (id, agents::catalog::law_of(s, id).to_string()))
        .collect();
    let laws = agents
        .values()
        .map(|name| (name.clone(), law(name)))
        .collect();
    Laws { agents, laws }
}

fn law(name: &str) -> Law {
    let text = |x: &&str| (*x).to_string();
    Law {
        diagnostics: agents::control::diagnostic_names(name)
            .iter()
            .map(text)
            .collect(),
        plots: agents::catalog::internals(name)
            .iter()
            .map(|p| InternalsPlot {
                title: p.title.to_string(),
                series: p
                    .series
                    .iter()
                    .map(|(field, label)| (text(field), text(label)))
                    .collect(),
            })
            .collect(),
    }
}
