//! The registry of laws: everything the fleet knows of a law, in one [`LawSpec`] per law.
//!
//! The thesis' laws are listed in [`super::LAWS`]; a binary built on the `fleet` crate adds its
//! own with [`register`] before anything runs (`fleet::main_with`). Every place that needs to
//! know a law — [`super::build`], [`super::validate`], the recorder's description of a run's
//! laws, a Foxglove layout's internals plots, `fleet check`'s listing — asks [`find`], so a new
//! law is its own file and one entry in a registry, nothing else.
//!
//! A law run by another runtime — a Python class, `python:PATH:CLASS` — is not in the registry:
//! its process builds it ([`python_law`]), and the launcher learns its diagnostics by asking it.

use std::sync::OnceLock;

use plant::Scenario;
use plant::bus::VehicleId;

use super::Law;
use super::gains::GainKey;
use crate::error::GainsError;

/// A law's constructor: the law of follower `me` in a scenario as that car sees it.
pub type Build = fn(&Scenario, VehicleId) -> Result<Box<dyn Law>, GainsError>;

/// One law: its name, its constructor, its gains, its diagnostics and what a layout plots of it.
#[derive(Debug, Clone, Copy)]
pub struct LawSpec {
    /// The name `control.law` gives it.
    pub name: &'static str,
    /// One line on what it is, for `fleet check`'s listing.
    pub summary: &'static str,
    /// The law of follower `me` in the scenario, as that car sees it (its own `[control]`:
    /// [`Scenario::for_vehicle`]). Refuses gains that [`LawSpec::validate`] refuses.
    pub build: Build,
    /// Checks its `[control.gains]` (unknown keys refused, ranges) in a scenario as the car sees
    /// it; returns warnings about gains that are legal but doubtful.
    pub validate: fn(&Scenario) -> Result<Vec<String>, GainsError>,
    /// Every key of `[control.gains]` it reads, with its default, in the order it reads them.
    pub gain_keys: fn() -> Vec<GainKey>,
    /// The names of `Output::diag[0..n]`, in order (at most `plant::bus::MAX_DIAG`): the log's
    /// field names of `/agents/*/diagnostics`.
    pub diagnostics: &'static [&'static str],
    /// The plots of its internals a layout shows, in order.
    pub plots: &'static [InternalsPlot],
}

/// One plot of a law's internals: a title and its series, (field of a `/plot` car, label); a
/// field is `health` or `diag.<diagnostic name>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InternalsPlot {
    /// The panel's title.
    pub title: &'static str,
    /// (field, label) per car.
    pub series: &'static [(&'static str, &'static str)],
}

impl InternalsPlot {
    /// A plot titled `title` of `series`.
    pub const fn new(title: &'static str, series: &'static [(&'static str, &'static str)]) -> Self {
        Self { title, series }
    }
}

static EXTRA: OnceLock<Vec<&'static LawSpec>> = OnceLock::new();

/// Add `laws` to the registry, for the life of the process. Called once, before any scenario is
/// read; a name already taken, or a second call, is refused with the reason.
pub fn register(laws: &[&'static LawSpec]) -> Result<(), String> {
    let mut names: Vec<&str> = super::LAWS.iter().map(|l| l.name).collect();
    for l in laws {
        if names.contains(&l.name) || l.name == super::leader::NAME {
            return Err(format!("law `{}` is registered twice", l.name));
        }
        if python_law(l.name).is_some() || l.name.contains(':') {
            return Err(format!(
                "law `{}`: a registered name has no `:` (that marks a law of another runtime)",
                l.name
            ));
        }
        if l.diagnostics.len() > plant::bus::MAX_DIAG {
            return Err(format!(
                "law `{}` names {} diagnostics, at most {} fit",
                l.name,
                l.diagnostics.len(),
                plant::bus::MAX_DIAG
            ));
        }
        names.push(l.name);
    }
    EXTRA
        .set(laws.to_vec())
        .map_err(|_| "the registry takes extra laws once".to_string())
}

/// Every law of the registry: the thesis' ([`super::LAWS`]), then those [`register`]ed.
pub fn all() -> impl Iterator<Item = &'static LawSpec> {
    super::LAWS
        .iter()
        .copied()
        .chain(EXTRA.get().into_iter().flatten().copied())
}

/// The law called `name`, if the registry has it.
pub fn find(name: &str) -> Option<&'static LawSpec> {
    all().find(|l| l.name == name)
}

/// The names of every law of the registry, in order.
pub fn names() -> Vec<&'static str> {
    all().map(|l| l.name).collect()
}

/// The prefix of a law that is a Python class: `python:PATH:CLASS`.
pub const PYTHON: &str = "python:";

/// A Python law, `python:PATH:CLASS`, split into (PATH, CLASS); None for any other name. The
/// class is what follows the last `:`, so a path may hold one.
pub fn python_law(law: &str) -> Option<(&str, &str)> {
    let rest = law.strip_prefix(PYTHON)?;
    match rest.rsplit_once(':') {
        Some((path, class)) => Some((path, class)),
        None => Some((rest, "")),
    }
}
