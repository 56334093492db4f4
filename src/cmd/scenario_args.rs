//! The arguments that say which scenario a command loads and how it changes it first:
//! [`ScenarioArgs`] (the scenario and `--set`), which `fleet run`, `fleet check` and
//! `fleet batch` flatten, and [`OneRunArgs`] (that plus `--seed` and `--duration`), which
//! `fleet run` and `fleet check` flatten — one definition of each flag and its help.

use crate::bundled;
use crate::cmd::InputError;
use crate::launch;
use crate::overrides::{self, Setting, Spec};

/// The scenario and the keys `--set` changes before it is read.
#[derive(clap::Args, Debug)]
pub struct ScenarioArgs {
    /// A scenario file or a bundled scenario's name (default: the chapter 3 formation).
    pub scenario: Option<String>,
    /// Change one key of the scenario before it is read: a dotted TOML path and a value,
    /// e.g. `--set control.gains.k_c=[3,3]`, `--set fading.0.sigma=0.1` (docs/campaigns.md).
    /// `fleet batch` takes several values, `KEY=V1,V2,…`, and runs every combination of the
    /// keys' values.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The Python interpreter that runs the scenario's Python laws (`python:PATH:CLASS`); it
    /// needs the `fleet` module (pip install ./agents/python). Default: the active venv's
    /// python, else python3.
    #[arg(long, value_name = "PATH")]
    pub python: Option<std::path::PathBuf>,
}

impl ScenarioArgs {
    /// The scenario as named on the command line, or the default one.
    pub fn name(&self) -> &str {
        self.scenario.as_deref().unwrap_or(bundled::DEFAULT)
    }

    /// `--set` with its values, several per key (`fleet batch`). Also takes `--python` as the
    /// process's interpreter for Python laws (every command reads `--set` before it loads).
    pub fn specs(&self) -> anyhow::Result<Vec<Spec>> {
        crate::python::choose(self.python.as_deref());
        Ok(overrides::parse_specs(&self.set).map_err(InputError)?)
    }

    /// `--set` with one value per key (`fleet run`, `fleet check`).
    pub fn settings(&self) -> anyhow::Result<Vec<Setting>> {
        self.specs()?
            .into_iter()
            .map(|mut s| {
                if s.values.len() != 1 {
                    return Err(InputError(format!(
                        "--set {}: `fleet run` and `fleet check` take one value per key ({} given); `fleet batch` runs several",
                        s.key,
                        s.values.len()
                    ))
                    .into());
                }
                Ok(s.values.remove(0))
            })
            .collect()
    }
}

/// One run's scenario: [`ScenarioArgs`], its seed and its duration.
#[derive(clap::Args, Debug)]
pub struct OneRunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Override the scenario's seed (its noise, fading and `[[draws]]`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the scenario's duration, s.
    // A negative duration is a value for validation to refuse by name (`duration_s`), not an
    // unknown flag `-5`.
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
}

impl OneRunArgs {
    /// What [`launch::load`] applies to the scenario; `baseline` is `fleet run --baseline`.
    pub fn overrides(&self, baseline: bool) -> anyhow::Result<launch::Overrides> {
        Ok(launch::Overrides {
            seed: self.seed,
            duration_s: self.duration,
            baseline,
            set: self.scenario.settings()?,
        })
    }

    /// Load, override and validate the scenario, printing the law's warnings.
    pub fn load(&self, baseline: bool) -> anyhow::Result<plant::Scenario> {
        let (scenario, warnings) = launch::load(self.scenario.name(), &self.overrides(baseline)?)?;
        for w in &warnings {
            eprintln!("fleet: warning: {w}");
        }
        Ok(scenario)
    }
}
