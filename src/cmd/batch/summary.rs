//! `summary.csv`, one row per run, and the CSV and file helpers the campaign's files share.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};

use super::plan::Run;
use super::runner::{Cell, Row};
use crate::overrides::{Setting, Spec};

/// One CSV field, RFC 4180: quoted when it holds a comma, a quote, a line break or edge
/// spaces, with quotes doubled.
pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub(super) fn csv_line(fields: &[String]) -> String {
    let mut line = fields
        .iter()
        .map(|f| csv_field(f))
        .collect::<Vec<_>>()
        .join(",");
    line.push('\n');
    line
}

/// Write `text` to `path` through a temporary file, so a reader never sees half a file.
pub(super) fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// The union of the rows' cell keys, in first-seen order (rows in job order).
pub(super) fn columns<'a>(rows: impl Iterator<Item = &'a Row>) -> Vec<String> {
    let mut cols: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.cells {
            if !cols.contains(k) {
                cols.push(k.clone());
            }
        }
    }
    cols
}

pub(super) fn write_summary(
    path: &Path,
    specs: &[Spec],
    combos: &[Vec<Setting>],
    runs: &[Run],
    rows: &[Option<Row>],
) -> Result<()> {
    let cols = columns(rows.iter().flatten());
    let mut header = vec!["seed".to_string()];
    header.extend(specs.iter().map(|s| s.key.clone()));
    header.extend(["status".into(), "reason".into()]);
    header.extend(cols.iter().cloned());
    header.extend(["casualties".into(), "command".into()]);
    let mut text = csv_line(&header);
    for (run, row) in runs.iter().zip(rows) {
        let Some(row) = row else { continue };
        let mut f = vec![run.seed.to_string()];
        f.extend(combos[run.combo].iter().map(|s| s.text.clone()));
        f.push(row.status.name().into());
        f.push(row.reasons.join("; "));
        let cells: BTreeMap<&str, &Cell> = row.cells.iter().map(|(k, c)| (k.as_str(), c)).collect();
        f.extend(
            cols.iter()
                .map(|c| cells.get(c.as_str()).map(|c| c.text()).unwrap_or_default()),
        );
        f.push(row.casualties.join("; "));
        f.push(run.command.clone());
        text.push_str(&csv_line(&f));
    }
    write_atomic(path, &text)
}
