//! `internals`: the followers' law's internals against time, one panel per series of each plot its
//! Foxglove layout shows (the log's `laws` metadata, from `agents::catalog`: DFTFC health and residual r,
//! FTCC sliding surfaces s, AFTCC s and adaptive gains σ, the formation law's consensus error),
//! each series per follower, read from `/agents/<id>/diagnostics` under the names the recorder
//! gave them ([`recorder::topics::diag_keys`]).

use std::path::Path;

use plant::bus::parse_vehicle;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::geometry::range_of;
use super::panel::{Axes, Panel, legend_strip};
use super::style::{Drawn, Figure, Scale, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
/// The legend's strip beside the axes (noisy series leave no corner free).
const LEGEND: u32 = 110;
const PANEL_HEIGHT: u32 = 240;

struct Series {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

struct Plot {
    title: String,
    y_desc: String,
    series: Vec<Series>,
}

struct Internals {
    t: std::ops::Range<f64>,
    plots: Vec<Plot>,
}

/// The y axis' description: the series' label (`σ drive`), with the unit when the plot's title
/// ends in one (`Consensus error c [m]`).
fn y_desc(label: &str, title: &str) -> String {
    let unit = title
        .rfind('[')
        .filter(|_| title.ends_with(']'))
        .map(|i| format!(" {}", &title[i..]))
        .unwrap_or_default();
    format!("{label}{unit}")
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let Some(laws) = &run.laws else {
        return Ok(Outcome::Skipped(
            "the log holds no `laws` metadata (written before the recorder stored them)".into(),
        ));
    };
    let followers = run.followers();
    let mut plots = Vec::new();
    let mut names: Vec<&str> = Vec::new();
    for f in &followers {
        if let Some(law) = parse_vehicle(f).and_then(|id| laws.law_of(id))
            && !names.contains(&law)
        {
            names.push(law);
        }
    }
    for law in &names {
        let diag_names = laws.diagnostic_names(law);
        let keys = recorder::topics::diag_keys(diag_names);
        let mine: Vec<&String> = followers
            .iter()
            .filter(|f| parse_vehicle(f).and_then(|id| laws.law_of(id)) == Some(law))
            .collect();
        for p in laws.plots(law) {
            // One panel per series of the layout's plot (drive and steering apart: each has
            // its own scale), each car in its colour.
            for (field, label) in &p.series {
                let key = field
                    .strip_prefix("diag.")
                    .and_then(|d| diag_names.iter().position(|n| n == d))
                    .map(|i| &keys[i]);
                let mut series = Vec::new();
                for vehicle in &mine {
                    let Some(rows) = run.log.diagnostics.get(*vehicle) else {
                        continue;
                    };
                    let points = rows
                        .iter()
                        .map(|r| {
                            let v = match (field.as_str(), key) {
                                ("health", _) => r.data.health,
                                (_, Some(key)) => r.data.get(key).unwrap_or(f64::NAN),
                                _ => f64::NAN,
                            };
                            (r.data.t, v)
                        })
                        .collect();
                    series.push(Series {
                        label: format!("car {vehicle}"),
                        color: run.color(vehicle),
                        points,
                    });
                }
                let mut title = p.title.clone();
                if p.series.len() > 1 {
                    title = format!("{title}: {label}");
                }
                if names.len() > 1 {
                    title = format!("{title} ({law})");
                }
                plots.push(Plot {
                    title,
                    y_desc: y_desc(label, &p.title),
                    series,
                });
            }
        }
    }
    plots.retain(|p| !p.series.is_empty());
    if plots.is_empty() {
        return Ok(Outcome::Skipped(format!(
            "the followers' law ({}) has no internals to plot",
            names.join(", ")
        )));
    }
    let fig = Internals {
        t: run.t.clone(),
        plots,
    };
    Ok(Outcome::Written(save(&fig, dir, "internals")?))
}

impl Figure for Internals {
    fn size(&self) -> (u32, u32) {
        (WIDTH + LEGEND, PANEL_HEIGHT * self.plots.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let areas = root.split_evenly((self.plots.len(), 1));
        let tagged = self.plots.len() > 1;
        for (i, (plot, area)) in self.plots.iter().zip(&areas).enumerate() {
            let title = if tagged {
                format!("({}) {}", char::from(b'a' + (i % 26) as u8), plot.title)
            } else {
                plot.title.clone()
            };
            let y = range_of(
                plot.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1)),
                0.08,
            );
            let (axes, strip) = legend_strip(area, s, f64::from(LEGEND));
            let mut p = Panel::new(
                &axes,
                s,
                &Axes {
                    x: self.t.clone(),
                    y,
                    x_desc: "t [s]",
                    y_desc: &plot.y_desc,
                    title: Some(&title),
                },
            )?;
            for series in &plot.series {
                p.line(
                    &series.points,
                    series.color,
                    1.2,
                    false,
                    Some(series.label.clone()),
                )?;
            }
            p.finish_beside(&strip)?;
        }
        Ok(())
    }
}
