//! The plan of a campaign: every combination of the `--set` values × every seed, each loaded
//! (TOML, `--set`, draws, validation) into a [`Job`] with its log's path and the `fleet run`
//! command that reproduces it.

use std::path::{Path, PathBuf};

use anyhow::Result;
use plant::Scenario;

use crate::launch;
use crate::overrides::{Setting, Spec, shell_quote};

/// One run of the campaign, fully resolved.
pub(super) struct Job {
    pub(super) combo: usize,
    /// The combination's `--set` values, one per key.
    pub(super) settings: Vec<Setting>,
    pub(super) seed: u64,
    pub(super) scenario: Scenario,
    pub(super) log: PathBuf,
    pub(super) command: String,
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
            let log = logs.join(name);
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
            cmd.push(log.to_string_lossy().to_string());
            let command = cmd.iter().map(|c| shell_quote(c)).collect::<Vec<_>>();
            jobs.push(Job {
                combo: ci,
                settings: combo.clone(),
                seed,
                scenario,
                log,
                command: command.join(" "),
            });
        }
    }
    Ok((jobs, warnings))
}
