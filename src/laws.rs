//! The recorder's description of a run's laws ([`recorder::laws::Laws`]), built from the
//! registry of laws and, for Python laws, from what their interpreter said of them
//! ([`crate::python::probe`]): the root crate is where both are known, so the launcher hands
//! the recorder and the live view this (`--laws`) rather than them asking the agents.

use std::collections::BTreeMap;

use plant::scenario::Scenario;
use recorder::laws::{InternalsPlot, Law, Laws};

use crate::python::PythonLaw;

/// Which law each agent of `s` runs, with each of those laws' diagnostic names and plots; a
/// Python law's are `python`'s (none when it is not there).
pub fn of(s: &Scenario, python: &BTreeMap<String, PythonLaw>) -> Laws {
    let agents: BTreeMap<_, _> = s
        .vehicle_ids()
        .into_iter()
        .map(|id| (id, agents::catalog::law_of(s, id).into_owned()))
        .collect();
    let laws = agents
        .values()
        .map(|name| {
            let law = match python.get(name) {
                Some(p) => python_law(p),
                None => law(name),
            };
            (name.clone(), law)
        })
        .collect();
    Laws { agents, laws }
}

/// How many of a Python law's diagnostics its one internals plot shows.
const PLOTTED: usize = 4;

/// A Python law: its own diagnostics, and one plot of the first of them, so that its internals
/// appear in Foxglove as a Rust law's do.
fn python_law(p: &PythonLaw) -> Law {
    let shown: Vec<(String, String)> = p
        .diagnostics
        .iter()
        .take(PLOTTED)
        .map(|d| (format!("diag.{d}"), d.clone()))
        .collect();
    Law {
        diagnostics: p.diagnostics.clone(),
        plots: if shown.is_empty() {
            Vec::new()
        } else {
            vec![InternalsPlot {
                title: format!("{} internals", p.class),
                series: shown,
            }]
        },
    }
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

/// The followers' laws in one line: `law dftfc`, or for a mixed team `laws: dftfc (1, 3),
/// python:/…/pd.py:Pd (2)`, each with the vehicles that run it.
pub fn listing(s: &Scenario) -> String {
    let mut by_law: Vec<(String, Vec<plant::bus::VehicleId>)> = Vec::new();
    for f in &s.followers {
        let law = agents::catalog::law_of(s, f.id).into_owned();
        match by_law.iter_mut().find(|(l, _)| *l == law) {
            Some((_, ids)) => ids.push(f.id),
            None => by_law.push((law, vec![f.id])),
        }
    }
    if let [(law, _)] = by_law.as_slice() {
        return format!("law {law}");
    }
    let parts: Vec<String> = by_law
        .iter()
        .map(|(law, ids)| {
            let ids: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
            format!("{law} ({})", ids.join(", "))
        })
        .collect();
    format!("laws: {}", parts.join(", "))
}

/// Every follower's law, shortly, in one field: the law's name for a team that runs one law,
/// else `1:dftfc 2:pd.py:Pd (python) 3:dftfc`.
pub fn per_vehicle(s: &Scenario) -> String {
    let short = |id| recorder::report::short_law(&agents::catalog::law_of(s, id));
    let all: Vec<String> = s.followers.iter().map(|f| short(f.id)).collect();
    if all.windows(2).all(|w| w[0] == w[1]) {
        return all.into_iter().next().unwrap_or_default();
    }
    s.followers
        .iter()
        .zip(all)
        .map(|(f, l)| format!("{}:{l}", f.id))
        .collect::<Vec<_>>()
        .join(" ")
}
