//! `paths`: the cars' paths in the plane, x and y in m on equal scales; each follower's slot (its
//! reference, in a light shade of its colour, under its path); the leader's path (solid: a path
//! driven more than once would fill a dashed line's gaps); a triangle where each fault began (the
//! car's position at the onset), a cross where a car was excluded, a circle at every start.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::geometry::range_of;
use super::panel::{Axes, Panel, Shape, legend_strip, plot_size};
use super::style::{Drawn, EXCLUDED, FAULT, Figure, INK, Scale, light, save};
use super::{Outcome, Run};

/// Most points of one drawn path (a 40 s run at 1 kHz has 40 000): far more than a figure
/// resolves, and a dashed line needs segments longer than a pixel.
const MAX_POINTS: usize = 4000;

/// The axes' width, figure pixels; their height follows the arena's aspect.
const WIDTH: u32 = 640;
/// The legend's strip beside the axes (a path in the plane leaves no corner free).
const LEGEND: u32 = 210;

struct Car {
    name: String,
    color: RGBColor,
    path: Vec<(f64, f64)>,
    slot: Vec<(f64, f64)>,
}

struct Paths {
    size: (u32, u32),
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    cars: Vec<Car>,
    leader: Vec<(f64, f64)>,
    starts: Vec<(f64, f64)>,
    onsets: Vec<(f64, f64)>,
    exclusions: Vec<(f64, f64)>,
}

/// Every k-th point, and the last, so that at most [`MAX_POINTS`] remain.
fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let k = points.len().div_ceil(MAX_POINTS).max(1);
    if k == 1 {
        return points;
    }
    let last = points.last().copied();
    let mut out: Vec<(f64, f64)> = points.into_iter().step_by(k).collect();
    if last != out.last().copied() {
        out.extend(last);
    }
    out
}

/// Where `vehicle` was at the first sample at or after `t`.
fn position_at(run: &Run, vehicle: &str, t: f64) -> Option<(f64, f64)> {
    let rows = run.log.states.get(vehicle)?;
    let i = rows.partition_point(|r| r.data.t < t - 1e-9);
    rows.get(i).or(rows.last()).map(|r| (r.data.x, r.data.y))
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let names = run.cars();
    let cars: Vec<Car> = names
        .iter()
        .map(|name| Car {
            name: name.clone(),
            color: run.color(name),
            path: thin(
                run.log.states[name]
                    .iter()
                    .map(|r| (r.data.x, r.data.y))
                    .collect(),
            ),
            slot: thin(
                run.log
                    .references
                    .get(name)
                    .map(|rows| rows.iter().map(|r| (r.data.x, r.data.y)).collect())
                    .unwrap_or_default(),
            ),
        })
        .collect();
    // A virtual leader has a reference but no state: its path is the reference.
    let leader = if names.iter().any(|n| n == "L") {
        Vec::new()
    } else {
        thin(
            run.log
                .references
                .get("L")
                .map(|rows| rows.iter().map(|r| (r.data.x, r.data.y)).collect())
                .unwrap_or_default(),
        )
    };
    let starts = cars
        .iter()
        .filter_map(|c| c.path.first().copied())
        .collect();
    let mut onsets: Vec<(f64, f64)> = Vec::new();
    let mut seen: Vec<(String, f64)> = Vec::new();
    for f in &run.report.faults {
        if seen
            .iter()
            .any(|(v, t)| *v == f.vehicle && (t - f.onset_s).abs() < 1e-9)
        {
            continue;
        }
        seen.push((f.vehicle.clone(), f.onset_s));
        onsets.extend(position_at(run, &f.vehicle, f.onset_s));
    }
    let exclusions = run
        .report
        .vehicles
        .iter()
        .filter_map(|v| v.excluded_at_s.and_then(|t| position_at(run, &v.id, t)))
        .collect();

    // Equal scales: the figure's height follows the arena's aspect, then the shorter range
    // grows until one metre is as long on both axes.
    let all = || {
        cars.iter()
            .flat_map(|c| c.path.iter().chain(&c.slot))
            .chain(&leader)
    };
    let x = range_of(all().map(|p| p.0), 0.08);
    let y = range_of(all().map(|p| p.1), 0.08);
    let (pw, _) = plot_size(WIDTH, 100);
    let (_, chrome) = plot_size(WIDTH, 0);
    let ph = (pw * (y.end - y.start) / (x.end - x.start)).clamp(280.0, 660.0);
    let height = (ph - chrome).round() as u32;
    let (pw, ph) = plot_size(WIDTH, height);
    let (dx, dy) = (x.end - x.start, y.end - y.start);
    let (x, y) = if dx / dy < pw / ph {
        let grow = (dy * pw / ph - dx) / 2.0;
        (x.start - grow..x.end + grow, y)
    } else {
        let grow = (dx * ph / pw - dy) / 2.0;
        (x, y.start - grow..y.end + grow)
    };
    let fig = Paths {
        size: (WIDTH + LEGEND, height),
        x,
        y,
        cars,
        leader,
        starts,
        onsets,
        exclusions,
    };
    Ok(Outcome::Written(save(&fig, dir, "paths")?))
}

impl Figure for Paths {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let (axes, strip) = legend_strip(root, s, f64::from(LEGEND));
        let mut p = Panel::new(
            &axes,
            s,
            &Axes {
                x: self.x.clone(),
                y: self.y.clone(),
                x_desc: "x [m]",
                y_desc: "y [m]",
                title: None,
            },
        )?;
        if !self.leader.is_empty() {
            p.line(
                &self.leader,
                INK,
                1.0,
                false,
                Some("leader L (virtual)".into()),
            )?;
        }
        for c in &self.cars {
            if !c.slot.is_empty() && c.name != "L" {
                p.line(&c.slot, light(c.color, 0.45), 1.0, false, None)?;
            }
        }
        for c in &self.cars {
            p.line(
                &c.path,
                c.color,
                1.6,
                false,
                Some(format!("car {}", c.name)),
            )?;
        }
        p.line(
            &[],
            light(INK, 0.45),
            1.0,
            false,
            Some("slots (references)".into()),
        )?;
        p.markers(&self.starts, Shape::Circle, INK, Some("start".into()))?;
        if !self.onsets.is_empty() {
            p.markers(
                &self.onsets,
                Shape::Triangle,
                FAULT,
                Some("fault onset".into()),
            )?;
        }
        if !self.exclusions.is_empty() {
            p.markers(
                &self.exclusions,
                Shape::Cross,
                EXCLUDED,
                Some("excluded".into()),
            )?;
        }
        p.finish_beside(&strip)
    }
}
