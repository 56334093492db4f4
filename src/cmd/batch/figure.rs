//! `DIR/campaign.png` and `.svg`: the campaign at a glance, one column per combination of the
//! `--set` values — (a) its success rate against `[expect]`; (b) the distribution of its key
//! metric, the worst in-formation follower's RMS error over [`settle_s`, end]
//! (`worst_rms_error_m`, in mm), every run a point (passed or failed), with the combination's
//! mean and p95 as `aggregate.csv` gives them. Drawn in `fleet plot`'s style.

use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::aggregate::p95;
use super::plan::Run;
use super::runner::{Cell, Row, Status};
use crate::cmd::plot::panel::{Axes, Panel, Shape};
use crate::cmd::plot::style::{Drawn, EXCLUDED, Figure, INK, Scale, color, light, save};
use crate::overrides::{Setting, Spec};

/// The metric panel (b) shows.
const KEY_METRIC: &str = "worst_rms_error_m";

struct Column {
    label: String,
    runs: usize,
    pass: usize,
    /// (metric in mm, passed).
    values: Vec<(f64, bool)>,
}

struct Campaign {
    x_desc: String,
    columns: Vec<Column>,
}

/// Write the campaign figure into `dir`; returns the files.
pub(super) fn write(
    dir: &Path,
    specs: &[Spec],
    combos: &[Vec<Setting>],
    runs: &[Run],
    rows: &[Option<Row>],
) -> Result<Vec<PathBuf>> {
    // The keys that vary name the columns (their values under each); those with one value
    // are the same for every run, and the axis says so once.
    let varying: Vec<&str> = specs
        .iter()
        .filter(|s| s.values.len() > 1)
        .map(|s| s.key.as_str())
        .collect();
    let fixed: Vec<String> = specs
        .iter()
        .filter(|s| s.values.len() == 1)
        .map(|s| s.values[0].arg())
        .collect();
    let x_desc = match (varying.is_empty(), fixed.is_empty()) {
        (true, true) => "the scenario as written".to_string(),
        (true, false) => fixed.join(", "),
        (false, true) => varying.join(", "),
        (false, false) => format!("{}   (all runs: {})", varying.join(", "), fixed.join(", ")),
    };
    let columns = combos
        .iter()
        .enumerate()
        .map(|(ci, settings)| {
            let mine: Vec<&Row> = runs
                .iter()
                .zip(rows)
                .filter(|(r, _)| r.combo == ci)
                .filter_map(|(_, r)| r.as_ref())
                .collect();
            let values = mine
                .iter()
                .filter_map(|r| {
                    r.cells.iter().find_map(|(k, v)| match v {
                        Cell::Num(x) if k == KEY_METRIC && x.is_finite() => {
                            Some((x * 1e3, r.status == Status::Pass))
                        }
                        _ => None,
                    })
                })
                .collect();
            Column {
                label: if varying.is_empty() {
                    "all runs".into()
                } else {
                    settings
                        .iter()
                        .filter(|s| varying.contains(&s.key.as_str()))
                        .map(|s| s.text.clone())
                        .collect::<Vec<_>>()
                        .join(", ")
                },
                runs: mine.len(),
                pass: mine.iter().filter(|r| r.status == Status::Pass).count(),
                values,
            }
        })
        .collect();
    save(&Campaign { x_desc, columns }, dir, "campaign")
}

impl Figure for Campaign {
    fn size(&self) -> (u32, u32) {
        let w = 180 + 110 * self.columns.len() as u32;
        (w.clamp(520, 1400), 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let areas = root.split_evenly((2, 1));
        let labels: Vec<String> = self.columns.iter().map(|c| c.label.clone()).collect();
        let mut a = Panel::categorical(
            &areas[0],
            s,
            &Axes {
                x: 0.0..1.0,
                y: 0.0..110.0,
                x_desc: &self.x_desc,
                y_desc: "success rate [%]",
                title: Some("(a) Runs that met the scenario's [expect]"),
            },
            &labels,
        )?;
        for (i, c) in self.columns.iter().enumerate() {
            let rate = if c.runs == 0 {
                0.0
            } else {
                100.0 * c.pass as f64 / c.runs as f64
            };
            let x = i as f64;
            let bar = [(x - 0.3, 0.0), (x + 0.3, rate)];
            a.chart()
                .draw_series([Rectangle::new(bar, light(color(0), 0.75).filled())])?;
            a.chart()
                .draw_series([Rectangle::new(bar, color(0).stroke_width(s.stroke(1.0)))])?;
            let text = format!("{rate:.0} % of {}", c.runs);
            let font = s.font(13.0).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Bottom,
            ));
            a.chart()
                .draw_series([Text::new(text, (x, rate + 2.0), font)])?;
        }
        a.finish()?;

        let all = self
            .columns
            .iter()
            .flat_map(|c| c.values.iter().map(|v| v.0));
        let hi = all.fold(0.0, f64::max).max(1e-3) * 1.15;
        let mut b = Panel::categorical(
            &areas[1],
            s,
            &Axes {
                x: 0.0..1.0,
                y: 0.0..hi,
                x_desc: &self.x_desc,
                y_desc: "worst RMS error [mm]",
                title: Some("(b) Worst follower's RMS position error after settle_s, per run"),
            },
            &labels,
        )?;
        let (mut pass, mut fail, mut means, mut p95s) = (vec![], vec![], vec![], vec![]);
        for (i, c) in self.columns.iter().enumerate() {
            let n = c.values.len().max(1) as f64;
            for (k, &(v, ok)) in c.values.iter().enumerate() {
                // Spread the runs across the column, in seed order, so none hides another.
                let x = i as f64 - 0.25 + 0.5 * (k as f64 + 0.5) / n;
                if ok { &mut pass } else { &mut fail }.push((x, v));
            }
            if !c.values.is_empty() {
                let mut xs: Vec<f64> = c.values.iter().map(|v| v.0).collect();
                xs.sort_by(f64::total_cmp);
                let mean = xs.iter().sum::<f64>() / xs.len() as f64;
                means.push((i as f64, mean));
                p95s.push((i as f64, p95(&xs)));
            }
        }
        b.markers(&pass, Shape::Dot, color(0), Some("run, passed".into()))?;
        if !fail.is_empty() {
            b.markers(&fail, Shape::Cross, EXCLUDED, Some("run, failed".into()))?;
        }
        for (k, &(x, m)) in means.iter().enumerate() {
            let label = (k == 0).then(|| "mean".to_string());
            b.line(&[(x - 0.35, m), (x + 0.35, m)], INK, 1.8, false, label)?;
        }
        for (k, &(x, m)) in p95s.iter().enumerate() {
            let label = (k == 0).then(|| "p95".to_string());
            b.line(&[(x - 0.35, m), (x + 0.35, m)], INK, 1.2, true, label)?;
        }
        b.finish()
    }
}
