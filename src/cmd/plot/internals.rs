//! `internals`: the followers' law's internals against time, one panel per plot its Foxglove
//! layout shows (the log's `laws` metadata, from `agents::catalog`: DFTFC health and residual r,
//! FTCC sliding surfaces s, AFTCC s and adaptive gains σ, the formation law's consensus error),
//! each series per follower, read from `/agents/<id>/diagnostics` under the names the recorder
//! gave them ([`recorder::topics::diag_keys`]).

use std::path::Path;

use plant::bus::parse_vehicle;
use plotters::coord::Shift;
use plotters::prelude::*;
use recorder::laws::InternalsPlot;

use super::panel::{Axes, Panel, range_of};
use super::style::{Drawn, Figure, Scale, light, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
const PANEL_HEIGHT: u32 = 280;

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

/// The y axis' description: the series' symbols (`σ drive`, `σ steering` → `σ`), with the unit
/// when the title ends in one (`Consensus error c [m]`).
fn y_desc(p: &InternalsPlot) -> String {
    let mut symbols: Vec<&str> = Vec::new();
    for (_, label) in &p.series {
        let first = label.split_whitespace().next().unwrap_or(label);
        if !symbols.contains(&first) {
            symbols.push(first);
        }
    }
    let unit = p
        .title
        .rfind('[')
        .filter(|_| p.title.ends_with(']'))
        .map(|i| format!(" {}", &p.title[i..]))
        .unwrap_or_default();
    format!("{}{unit}", symbols.join(", "))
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
            let mut series = Vec::new();
            for vehicle in &mine {
                let Some(rows) = run.log.diagnostics.get(*vehicle) else {
                    continue;
                };
                for (k, (field, label)) in p.series.iter().enumerate() {
                    let key = match field.strip_prefix("diag.") {
                        Some(d) => diag_names.iter().position(|n| n == d).map(|i| &keys[i]),
                        None => None,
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
                    let base = run.color(vehicle);
                    series.push(Series {
                        label: format!("{label}, car {vehicle}"),
                        color: if k == 0 { base } else { light(base, 0.5) },
                        points,
                    });
                }
            }
            plots.push(Plot {
                title: if names.len() > 1 {
                    format!("{} ({law})", p.title)
                } else {
                    p.title.clone()
                },
                y_desc: y_desc(p),
                series,
            });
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
        (WIDTH, PANEL_HEIGHT * self.plots.len() as u32)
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
            let mut p = Panel::new(
                area,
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
            p.finish()?;
        }
        Ok(())
    }
}
