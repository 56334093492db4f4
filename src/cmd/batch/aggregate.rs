//! Per combination of `--set` values: counts, success rate, failed criteria, mean and p95 of
//! every number — `aggregate.csv`, `aggregate.json` and the table `fleet batch` prints.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use super::plan::Run;
use super::runner::{Cell, Row, Status, WALL_S};
use super::summary::{columns, csv_line, write_atomic};
use crate::overrides::{Setting, Spec};

/// Per combination: counts, success rate, failed criteria, mean and p95 of every number.
pub(super) struct Aggregate {
    pub(super) settings: Vec<Setting>,
    pub(super) runs: usize,
    pub(super) pass: usize,
    pub(super) fail: usize,
    pub(super) error: usize,
    /// criterion → runs that failed it.
    pub(super) failed: BTreeMap<String, usize>,
    /// metric → (n, mean, p95), in column order.
    pub(super) metrics: Vec<(String, usize, f64, f64)>,
}

/// p95 by the nearest-rank method: the smallest value at or above 95 % of the sorted values.
pub(super) fn p95(sorted: &[f64]) -> f64 {
    let rank = ((0.95 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

pub(super) fn aggregate(
    combos: &[Vec<Setting>],
    runs: &[Run],
    rows: &[Option<Row>],
) -> Vec<Aggregate> {
    let cols: Vec<String> = columns(rows.iter().flatten())
        .into_iter()
        .filter(|c| c != WALL_S)
        .collect();
    combos
        .iter()
        .enumerate()
        .map(|(ci, settings)| {
            let mine: Vec<&Row> = runs
                .iter()
                .zip(rows)
                .filter(|(r, _)| r.combo == ci)
                .filter_map(|(_, r)| r.as_ref())
                .collect();
            let count = |s: Status| mine.iter().filter(|r| r.status == s).count();
            let mut failed = BTreeMap::new();
            for r in &mine {
                let mut crit: Vec<String> = r
                    .reasons
                    .iter()
                    .map(|m| {
                        if r.status == Status::Error {
                            "error".to_string()
                        } else {
                            m.split(':').next().unwrap_or(m).to_string()
                        }
                    })
                    .collect();
                crit.dedup();
                for c in crit {
                    *failed.entry(c).or_insert(0) += 1;
                }
            }
            let metrics = cols
                .iter()
                .filter_map(|c| {
                    let mut xs: Vec<f64> = mine
                        .iter()
                        .filter_map(|r| r.cells.iter().find(|(k, _)| k == c))
                        .filter_map(|(_, v)| match v {
                            Cell::Num(x) if x.is_finite() => Some(*x),
                            _ => None,
                        })
                        .collect();
                    if xs.is_empty() {
                        return None;
                    }
                    xs.sort_by(f64::total_cmp);
                    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
                    Some((c.clone(), xs.len(), mean, p95(&xs)))
                })
                .collect();
            Aggregate {
                settings: settings.clone(),
                runs: mine.len(),
                pass: count(Status::Pass),
                fail: count(Status::Fail),
                error: count(Status::Error),
                failed,
                metrics,
            }
        })
        .collect()
}

pub(super) fn rate(a: &Aggregate) -> f64 {
    if a.runs == 0 {
        0.0
    } else {
        a.pass as f64 / a.runs as f64
    }
}

pub(super) fn write_aggregate(dir: &Path, specs: &[Spec], agg: &[Aggregate]) -> Result<()> {
    let mut metric_cols: Vec<String> = Vec::new();
    for a in agg {
        for (m, ..) in &a.metrics {
            if !metric_cols.contains(m) {
                metric_cols.push(m.clone());
            }
        }
    }
    let mut header: Vec<String> = specs.iter().map(|s| s.key.clone()).collect();
    header.extend(
        [
            "runs",
            "pass",
            "fail",
            "error",
            "success_rate",
            "failed_criteria",
        ]
        .map(String::from),
    );
    for m in &metric_cols {
        header.push(format!("{m}_mean"));
        header.push(format!("{m}_p95"));
    }
    let mut text = csv_line(&header);
    let mut json = Vec::new();
    for a in agg {
        let mut f: Vec<String> = a.settings.iter().map(|s| s.text.clone()).collect();
        f.extend([
            a.runs.to_string(),
            a.pass.to_string(),
            a.fail.to_string(),
            a.error.to_string(),
            format!("{}", rate(a)),
            a.failed
                .iter()
                .map(|(k, n)| format!("{k}={n}"))
                .collect::<Vec<_>>()
                .join("; "),
        ]);
        for m in &metric_cols {
            match a.metrics.iter().find(|(k, ..)| k == m) {
                Some((_, _, mean, p)) => f.extend([format!("{mean}"), format!("{p}")]),
                None => f.extend([String::new(), String::new()]),
            }
        }
        text.push_str(&csv_line(&f));
        let metrics: serde_json::Map<String, serde_json::Value> = a
            .metrics
            .iter()
            .map(|(k, n, mean, p)| {
                (
                    k.clone(),
                    serde_json::json!({ "n": n, "mean": mean, "p95": p }),
                )
            })
            .collect();
        let settings: serde_json::Map<String, serde_json::Value> = a
            .settings
            .iter()
            .map(|s| (s.key.clone(), serde_json::Value::String(s.text.clone())))
            .collect();
        json.push(serde_json::json!({
            "set": settings,
            "runs": a.runs,
            "pass": a.pass,
            "fail": a.fail,
            "error": a.error,
            "success_rate": rate(a),
            "failed_criteria": a.failed,
            "metrics": metrics,
        }));
    }
    write_atomic(&dir.join("aggregate.csv"), &text)?;
    write_atomic(
        &dir.join("aggregate.json"),
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )
}

/// The printed aggregate: one line per combination with the headline numbers.
pub(super) fn aggregate_table(specs: &[Spec], agg: &[Aggregate]) -> String {
    let mut out = String::new();
    let label = |a: &Aggregate| {
        if a.settings.is_empty() {
            "(as written)".to_string()
        } else {
            a.settings
                .iter()
                .map(Setting::arg)
                .collect::<Vec<_>>()
                .join(" ")
        }
    };
    let w = agg
        .iter()
        .map(|a| label(a).len())
        .max()
        .unwrap_or(0)
        .max(12);
    let _ = writeln!(
        out,
        "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>8}  {:>17}  {:>17}  {:>17}",
        if specs.is_empty() { "scenario" } else { "set" },
        "runs",
        "pass",
        "fail",
        "error",
        "success",
        "worst RMS [mm]",
        "min sep. [m]",
        "detection [s]"
    );
    let _ = writeln!(
        out,
        "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>8}  {:>17}  {:>17}  {:>17}",
        "", "", "", "", "", "", "mean / p95", "mean / p95", "mean / p95"
    );
    for a in agg {
        let m = |key: &str, scale: f64, digits: usize| {
            a.metrics.iter().find(|(k, ..)| k == key).map_or_else(
                || "—".to_string(),
                |(_, _, mean, p)| format!("{:.digits$} / {:.digits$}", mean * scale, p * scale),
            )
        };
        let _ = writeln!(
            out,
            "{:<w$}  {:>4} {:>4} {:>4} {:>5} {:>7.1}%  {:>17}  {:>17}  {:>17}",
            label(a),
            a.runs,
            a.pass,
            a.fail,
            a.error,
            100.0 * rate(a),
            m("worst_rms_error_m", 1e3, 2),
            m("min_separation_m", 1.0, 3),
            m("max_detection_delay_s", 1.0, 3)
        );
        if !a.failed.is_empty() {
            let _ = writeln!(
                out,
                "{:<w$}  failed: {}",
                "",
                a.failed
                    .iter()
                    .map(|(k, n)| format!("{k} ×{n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    out
}
