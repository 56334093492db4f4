//! `fleet batch merge DIR… --out DIR`: the shards of one campaign back into one campaign.
//!
//! Each DIR is a shard's directory (it holds `manifest.json`) or one that holds shard
//! directories (`shard-K-of-N/`, as `--shard` writes them under a shared `--out`). Before
//! anything is written, the shards must be one campaign (same scenario text, `--set` values,
//! seeds and fleet version), all of the same N, each present exactly once, and each complete
//! (a preempted shard is re-run, which replaces its directory). The merged directory then holds
//! what the unsharded campaign would have written: `summary.csv`, the aggregate, and a manifest
//! of the whole campaign. Any refusal is exit status 2, naming the shard and the problem.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Result;

use super::manifest::{self, Entry, Manifest};
use super::plan::product;
use crate::cmd::InputError;
use crate::overrides;

/// Arguments of `fleet batch merge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Shard directories, or directories that hold `shard-K-of-N/` directories.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged campaign (summary.csv, aggregate.csv, aggregate.json).
    #[arg(long)]
    pub out: PathBuf,
}

/// The shard directories `dirs` name.
fn shard_dirs(dirs: &[PathBuf]) -> Result<Vec<PathBuf>, InputError> {
    let mut out = Vec::new();
    for d in dirs {
        if d.join("manifest.json").is_file() {
            out.push(d.clone());
            continue;
        }
        let mut inner: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| InputError(format!("{}: {e}", d.display())))?
            .flatten()
            .map(|e| e.path())
            // Only what `--shard` wrote: a `merged/` beside the shards is not one of them.
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("shard-") && n.contains("-of-"))
                    && p.join("manifest.json").is_file()
            })
            .collect();
        if inner.is_empty() {
            return Err(InputError(format!(
                "{}: no manifest.json in it, nor a shard-K-of-N/ directory with one: not a shard of a campaign",
                d.display()
            )));
        }
        inner.sort();
        out.extend(inner);
    }
    Ok(out)
}

/// Which field makes `b` another campaign than `a`.
fn difference(a: &manifest::Campaign, b: &manifest::Campaign) -> String {
    let mut d = Vec::new();
    if a.scenario != b.scenario {
        d.push(format!("scenario {} vs {}", a.scenario, b.scenario));
    }
    if a.scenario_digest != b.scenario_digest {
        d.push(format!(
            "the scenario's text (digest {} vs {})",
            a.scenario_digest, b.scenario_digest
        ));
    }
    if a.set != b.set {
        d.push(format!("--set {:?} vs {:?}", a.set, b.set));
    }
    if (a.first_seed, a.seeds) != (b.first_seed, b.seeds) {
        d.push(format!(
            "seeds {}+{} vs {}+{}",
            a.first_seed, a.seeds, b.first_seed, b.seeds
        ));
    }
    if a.fleet_version != b.fleet_version {
        d.push(format!("fleet {} vs {}", a.fleet_version, b.fleet_version));
    }
    d.join(", ")
}

/// Check that `shards` are one whole campaign; return its entries in campaign order.
fn check(shards: &[(PathBuf, Manifest, Vec<Entry>)]) -> Result<Vec<Entry>, InputError> {
    let (first_dir, first, _) = &shards[0];
    let show = |p: &Path| p.display().to_string();
    let Some(n) = first.shard.map(|s| s.n) else {
        return Err(InputError(format!(
            "{}: not a shard (a whole campaign already: it was run or merged without --shard)",
            show(first_dir)
        )));
    };
    let mut by_k: BTreeMap<usize, &PathBuf> = BTreeMap::new();
    for (dir, m, entries) in shards {
        if m.campaign != first.campaign {
            return Err(InputError(format!(
                "{} belongs to another campaign than {}: {}",
                show(dir),
                show(first_dir),
                difference(&first.campaign, &m.campaign)
            )));
        }
        let Some(s) = m.shard else {
            return Err(InputError(format!(
                "{}: not a shard (a whole campaign, run or merged without --shard)",
                show(dir)
            )));
        };
        if s.n != n {
            return Err(InputError(format!(
                "{} is shard {s} but {} is of {n} shards: one campaign is cut one way",
                show(dir),
                show(first_dir)
            )));
        }
        if let Some(other) = by_k.insert(s.k, dir) {
            return Err(InputError(format!(
                "shard {s} is given twice: {} and {}",
                show(other),
                show(dir)
            )));
        }
        let expected: Vec<usize> = (0..m.campaign_runs).filter(|&i| s.holds(i)).collect();
        let held: Vec<usize> = entries.iter().map(|e| e.run.index).collect();
        if m.runs != expected || m.done != m.runs.len() || held != expected {
            return Err(InputError(format!(
                "shard {s} in {} is incomplete: {} of its {} runs have a row (interrupted or \
                 preempted? re-run that shard: it replaces its own directory)",
                show(dir),
                held.len().min(m.done),
                expected.len()
            )));
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|k| !by_k.contains_key(k))
        .map(|k| k.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(InputError(format!(
            "shard{} {} of {n} missing (the campaign's runs are shards 0…{})",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            n - 1
        )));
    }
    let mut all: Vec<Entry> = shards.iter().flat_map(|(_, _, e)| e.clone()).collect();
    all.sort_by_key(|e| e.run.index);
    Ok(all)
}

pub fn execute(a: Args) -> Result<i32> {
    let dirs = shard_dirs(&a.dirs)?;
    let mut shards = Vec::new();
    for d in dirs {
        let (m, e) = manifest::read(&d).map_err(|e| InputError(format!("{e:#}")))?;
        shards.push((d, m, e));
    }
    let entries = check(&shards)?;
    let first = &shards[0].1;
    let specs = overrides::parse_specs(&first.campaign.set).map_err(InputError)?;
    let combos = product(&specs);
    std::fs::create_dir_all(&a.out)?;
    let manifest = Manifest {
        shard: None,
        runs: (0..first.campaign_runs).collect(),
        done: first.campaign_runs,
        ..first.clone()
    };
    super::write_files(&a.out, &specs, &combos, &manifest, &entries)?;
    println!(
        "merged {} shards of {} ({} runs) into {}",
        shards.len(),
        first.campaign.scenario,
        entries.len(),
        a.out.display()
    );
    let runs: Vec<_> = entries.iter().map(|e| e.run.clone()).collect();
    let rows: Vec<_> = entries.iter().map(|e| Some(e.row.clone())).collect();
    let agg = super::aggregate::aggregate(&combos, &runs, &rows);
    print!("{}", super::aggregate::aggregate_table(&specs, &agg));
    Ok(0)
}
