//! `manifest.json` and `rows.json`: what a campaign's directory says of itself, so that shards
//! run on different machines can be checked and merged (`fleet batch merge`).
//!
//! The manifest names the campaign — the scenario as given and a digest of its text, the
//! `--set` values, the seeds, the fleet version — and which of its runs this directory holds.
//! `rows.json` keeps each run's row at full precision: `summary.csv` prints numbers for people,
//! and a merge that re-read them would compute an aggregate that differs in the last digits from
//! the unsharded campaign's.

use std::path::Path;

use anyhow::{Context, Result};

use super::plan::Run;
use super::runner::Row;
use super::shard::Shard;
use super::summary::write_atomic;
use crate::overrides::Spec;

/// The campaign a directory belongs to: two shards merge only if these are equal.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(super) struct Campaign {
    /// The scenario as given on the command line (a bundled name or a path).
    pub(super) scenario: String,
    /// FNV-1a (64 bits, hex) of the scenario file's text: a path that names another file on
    /// another machine is caught.
    pub(super) scenario_digest: String,
    /// Each `--set` as `KEY=V1,V2,…`, in order.
    pub(super) set: Vec<String>,
    pub(super) first_seed: u64,
    pub(super) seeds: u64,
    /// The `fleet` that ran it: other versions may compute other numbers.
    pub(super) fleet_version: String,
}

impl Campaign {
    pub(super) fn new(
        scenario: &str,
        text: &str,
        specs: &[Spec],
        first_seed: u64,
        seeds: u64,
    ) -> Self {
        Self {
            scenario: scenario.to_string(),
            scenario_digest: format!("{:016x}", fnv1a(text.as_bytes())),
            set: specs
                .iter()
                .map(|s| {
                    let values: Vec<&str> = s.values.iter().map(|v| v.text.as_str()).collect();
                    format!("{}={}", s.key, values.join(","))
                })
                .collect(),
            first_seed,
            seeds,
            fleet_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct Manifest {
    pub(super) campaign: Campaign,
    /// This directory's part of the campaign; None: the whole campaign (unsharded, or merged).
    pub(super) shard: Option<Shard>,
    /// Runs of the whole campaign.
    pub(super) campaign_runs: usize,
    /// The campaign indices of this directory's runs.
    pub(super) runs: Vec<usize>,
    /// Runs whose row is written: `runs.len()` once the directory is complete.
    pub(super) done: usize,
}

/// One line of `rows.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct Entry {
    pub(super) run: Run,
    pub(super) row: Row,
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Write `manifest.json` and `rows.json` into `dir`.
pub(super) fn write(dir: &Path, manifest: &Manifest, entries: &[Entry]) -> Result<()> {
    write_atomic(
        &dir.join("rows.json"),
        &serde_json::to_string_pretty(entries)?,
    )?;
    write_atomic(
        &dir.join("manifest.json"),
        &serde_json::to_string_pretty(manifest)?,
    )
}

/// Read `manifest.json` and `rows.json` from `dir`.
pub(super) fn read(dir: &Path) -> Result<(Manifest, Vec<Entry>)> {
    let load = |name: &str| -> Result<String> {
        let p = dir.join(name);
        std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))
    };
    let manifest: Manifest = serde_json::from_str(&load("manifest.json")?).with_context(|| {
        format!(
            "{}: not a campaign's manifest",
            dir.join("manifest.json").display()
        )
    })?;
    let entries: Vec<Entry> = serde_json::from_str(&load("rows.json")?)
        .with_context(|| format!("{}: not a campaign's rows", dir.join("rows.json").display()))?;
    Ok((manifest, entries))
}
