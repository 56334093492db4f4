//! `error`: each follower's position error against time — (a) the whole run, `settle_s` and the
//! fault onsets marked; (b) the window [`settle_s`, end] that the report's RMS and max cover,
//! those numbers in the legend — and `error.csv`, the figure's data: every sample the report
//! uses ([`recorder::report::Log::errors`]), `vehicle,t_s,error_m`, each number as Rust writes
//! an `f64` (the shortest text that reads back to the same value), so that the RMS and max of
//! its rows over [`settle_s`, end] are the report's `rms_error_m` and `max_error_m`.
//!
//! An excluded car is drawn up to its exclusion (its car then brakes to rest, and what it is
//! measured against is no slot of the formation's); `error.csv` keeps all of its samples, as
//! the report does.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::panel::{Axes, Panel, Shape};
use super::style::{Drawn, EXCLUDED, FAULT, Figure, INK, Scale, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
const PANEL_HEIGHT: u32 = 320;

struct Follower {
    name: String,
    color: RGBColor,
    error: Vec<(f64, f64)>,
    excluded_at: Option<f64>,
    rms: Option<f64>,
    max: Option<f64>,
}

struct Errors {
    t: std::ops::Range<f64>,
    settle: f64,
    onsets: Vec<f64>,
    followers: Vec<Follower>,
}

/// The largest error of the cars over `t0..`, each only while in the formation.
fn top(followers: &[Follower], t0: f64) -> f64 {
    followers
        .iter()
        .flat_map(|f| {
            let until = f.excluded_at.unwrap_or(f64::INFINITY);
            f.error
                .iter()
                .filter(move |(t, _)| *t >= t0 && *t <= until)
                .map(|(_, e)| *e)
        })
        .filter(|e| e.is_finite())
        .fold(0.0, f64::max)
}

/// The error of `f` at its first sample at or after `t`.
fn error_at(f: &Follower, t: f64) -> Option<(f64, f64)> {
    let i = f.error.partition_point(|(s, _)| *s < t - 1e-9);
    f.error.get(i).copied()
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let followers: Vec<Follower> = run
        .followers()
        .into_iter()
        .map(|name| {
            let v = run.report.vehicles.iter().find(|v| v.id == name);
            Follower {
                color: run.color(&name),
                error: run.log.errors(&name),
                excluded_at: run.excluded_at(&name),
                rms: v.and_then(|v| v.rms_error_m),
                max: v.and_then(|v| v.max_error_m),
                name,
            }
        })
        .collect();
    if followers.iter().all(|f| f.error.is_empty()) {
        return Ok(Outcome::Skipped(
            "no follower has both a state and a reference".into(),
        ));
    }
    let mut csv = String::from("vehicle,t_s,error_m\n");
    for f in &followers {
        for (t, e) in &f.error {
            let _ = writeln!(csv, "{},{t},{e}", f.name);
        }
    }
    let csv_path = dir.join("error.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let mut onsets: Vec<f64> = run.report.faults.iter().map(|f| f.onset_s).collect();
    onsets.sort_by(f64::total_cmp);
    onsets.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let fig = Errors {
        t: run.t.clone(),
        settle: run.report.settle_s,
        onsets,
        followers,
    };
    let mut files = save(&fig, dir, "error")?;
    files.push(csv_path);
    Ok(Outcome::Written(files))
}

impl Errors {
    /// The report's window has samples: draw panel (b).
    fn zoomed(&self) -> bool {
        self.settle > self.t.start && self.settle < self.t.end
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        s: Scale,
        from: f64,
        title: &str,
    ) -> Drawn<DB> {
        let zoom = from > self.t.start;
        // The window the report covers in mm: its errors are small.
        let unit = if zoom { 1e3 } else { 1.0 };
        // Headroom for the legend above the data.
        let hi = top(&self.followers, from).max(1e-4) * 1.35 * unit;
        let mut p = Panel::new(
            area,
            s,
            &Axes {
                x: from..self.t.end,
                y: 0.0..hi,
                x_desc: "t [s]",
                y_desc: if zoom {
                    "position error [mm]"
                } else {
                    "position error [m]"
                },
                title: Some(title),
            },
        )?;
        if !zoom {
            for &t in &self.onsets {
                p.vline(t, FAULT, false, None)?;
            }
            if !self.onsets.is_empty() {
                p.line(&[], FAULT, 1.0, false, Some("fault onset".into()))?;
            }
            if self.zoomed() {
                p.vline(self.settle, INK, true, Some("settle_s"))?;
            }
        }
        for f in &self.followers {
            let until = f.excluded_at.unwrap_or(f64::INFINITY);
            let pts: Vec<(f64, f64)> = f
                .error
                .iter()
                .copied()
                .filter(|(t, _)| *t >= from - 1e-9 && *t <= until + 1e-9)
                .map(|(t, e)| (t, e * unit))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let label = match (zoom, f.excluded_at) {
                (_, Some(t)) => format!("car {} (excluded at {t:.2} s)", f.name),
                (true, None) => {
                    format!("car {}: RMS {} mm, max {} mm", f.name, mm(f.rms), mm(f.max))
                }
                (false, None) => format!("car {}", f.name),
            };
            p.line(&pts, f.color, 1.4, false, Some(label))?;
        }
        let excluded: Vec<(f64, f64)> = self
            .followers
            .iter()
            .filter_map(|f| f.excluded_at.and_then(|t| error_at(f, t)))
            .filter(|(t, _)| *t >= from)
            .map(|(t, e)| (t, e * unit))
            .collect();
        if !excluded.is_empty() {
            p.markers(&excluded, Shape::Cross, EXCLUDED, Some("excluded".into()))?;
        }
        p.finish()
    }
}

/// A report number in mm, as the figure's legend writes it.
fn mm(x: Option<f64>) -> String {
    x.map_or_else(|| "—".into(), |x| format!("{:.1}", x * 1e3))
}

impl Figure for Errors {
    fn size(&self) -> (u32, u32) {
        let panels = if self.zoomed() { 2 } else { 1 };
        (WIDTH, panels * PANEL_HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        if !self.zoomed() {
            return self.panel(root, s, self.t.start, "Position error per follower");
        }
        let areas = root.split_evenly((2, 1));
        self.panel(
            &areas[0],
            s,
            self.t.start,
            "(a) Position error per follower",
        )?;
        self.panel(
            &areas[1],
            s,
            self.settle,
            &format!(
                "(b) From settle_s = {} s: the window of the report's RMS and max",
                self.settle
            ),
        )
    }
}
