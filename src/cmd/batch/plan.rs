//! The plan of a campaign: every combination of the `--set` values × every seed, each loaded
//! (TOML, `--set`, draws, validation) into a [`Job`] with its log's path and the `fleet run`
//! command that reproduces it.

use std::path::{Path, PathBuf};

use anyhow::Result;
use plant::Scenario;

use crate::launch;
use crate::overrides::{Setting, Spec, shell_quote};

/// Which run of the campaign a row is: what `summary.csv` and the aggregate need of a job,
/// and all that a shard's `rows.json` keeps of it for `fleet batch merge`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(super) struct Run {
    /// The run's place in the whole campaign's list (combinations × seeds, seeds varying
    /// fastest): shards are cut from this list and merged back in its order.
    pub(super) index: usize,
    /// Which combination of `--set` values ([`product`]'s order).
    pub(super) combo: usize,
    pub(super) seed: u64,
    /// The `fleet run` command that reproduces it, its log relative to the campaign's directory
    /// (`logs/…`), so that it is the same command whichever machine or shard ran it.
    pub(super) command: String,
}

/// One run of the campaign, fully resolved.
pub(super) struct Job {
    pub(super) run: Run,
    pub(super) scenario: Scenario,
    pub(super) log: PathBuf,
}

/// Every combination of the specs' values, the first key varying slowest.
pub(super) fn product(specs: &[Spec]) -> Vec<Vec<Setting>> {
    let mut out: Vec<Vec<Setting>> = vec![Vec::new()];
    for spec in specs {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                spec.values.iter().map(move |v| {
                    let mut p = prefix.clone();
                    p.push(v.clone());
                    p
                })
            })
            .collect();
    }
    out
}

/// The jobs of a campaign of the scenario `scenario_name` over `seeds` × `combos`, logs under `logs`, with the
/// loader's warnings (each once).
pub(super) fn jobs(
    scenario_name: &str,
    seeds: std::ops::RangeInclusive<u64>,
    combos: &[Vec<Setting>],
    logs: &Path,
) -> Result<(Vec<Job>, Vec<String>)> {
    let mut jobs = Vec::new();
    let mut warnings: Vec<String> = Vec::new();
    for (ci, combo) in combos.iter().enumerate() {
        for seed in seeds.clone() {
            let o = launch::Overrides {
                seed: Some(seed),
                set: combo.clone(),
                ..Default::default()
            };
            let (scenario, w) = launch::load(scenario_name, &o)?;
            for w in w {
                if !warnings.contains(&w) {
                    warnings.push(w);
                }
            }
            let name = if combos.len() > 1 {
                format!("p{ci}-seed{seed}.mcap")
            } else {
                format!("seed{seed}.mcap")
            };
            let log = logs.join(&name);
            let mut cmd = vec![
                "fleet".to_string(),
                "run".into(),
                scenario_name.to_string(),
                "--seed".into(),
                seed.to_string(),
            ];
            for s in combo {
                cmd.push("--set".into());
                cmd.push(s.arg());
            }
            cmd.push("--out".into());
            cmd.push(format!("logs/{name}"));
            if crate::python::has_python(&scenario) {
                cmd.push("--python".into());
                cmd.push(crate::python::interpreter().program.display().to_string());
            }
            let command = cmd.iter().map(|c| shell_quote(c)).collect::<Vec<_>>();
            jobs.push(Job {
                run: Run {
                    index: jobs.len(),
                    combo: ci,
                    seed,
                    command: command.join(" "),
                },
                scenario,
                log,
            });
        }
    }
    Ok((jobs, warnings))
}
