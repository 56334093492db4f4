//! `inputs`: the control inputs every car's controller commanded, τ_N (the state's `tau_cmd`,
//! N·m), drive and steering in two panels, against the actuator limits ±τ_max of the scenario
//! (`vehicle.tau_max`), beyond which the motors saturate.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::geometry::range_of;
use super::panel::{Axes, Panel};
use super::style::{Drawn, Figure, INK, Scale, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
const PANEL_HEIGHT: u32 = 280;
/// The axes show at most this many times the limit: a command far past saturation would
/// flatten everything else (the title says when it is cut).
const CLIP: f64 = 2.5;

struct Car {
    name: String,
    color: RGBColor,
    tau: Vec<[f64; 3]>,
}

struct Inputs {
    t: std::ops::Range<f64>,
    tau_max: [f64; 2],
    cars: Vec<Car>,
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let cars = run
        .cars()
        .into_iter()
        .map(|name| Car {
            color: run.color(&name),
            tau: run.log.states[&name]
                .iter()
                .map(|r| [r.data.t, r.data.tau_cmd[0], r.data.tau_cmd[1]])
                .collect(),
            name,
        })
        .collect();
    let fig = Inputs {
        t: run.t.clone(),
        tau_max: run.log.scenario.vehicle.tau_max,
        cars,
    };
    Ok(Outcome::Written(save(&fig, dir, "inputs")?))
}

impl Figure for Inputs {
    fn size(&self) -> (u32, u32) {
        (WIDTH, 2 * PANEL_HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let areas = root.split_evenly((2, 1));
        for (j, area) in areas.iter().enumerate() {
            let max = self.tau_max[j];
            let values = || {
                self.cars
                    .iter()
                    .flat_map(|c| c.tau.iter().map(|r| r[j + 1]))
            };
            let y = range_of(values().chain([-max, max]), 0.08);
            let cut = y.start < -CLIP * max || y.end > CLIP * max;
            let y = y.start.max(-CLIP * max)..y.end.min(CLIP * max);
            let title = format!(
                "{} input τ_N,{} commanded{}",
                if j == 0 { "(a) Drive" } else { "(b) Steering" },
                j + 1,
                if cut {
                    format!(" (axes cut at ±{CLIP} τ_max)")
                } else {
                    String::new()
                }
            );
            let mut p = Panel::new(
                area,
                s,
                &Axes {
                    x: self.t.clone(),
                    y,
                    x_desc: "t [s]",
                    y_desc: "torque [N·m]",
                    title: Some(&title),
                },
            )?;
            for c in &self.cars {
                let pts: Vec<(f64, f64)> = c.tau.iter().map(|r| (r[0], r[j + 1])).collect();
                p.line(&pts, c.color, 1.2, false, Some(format!("car {}", c.name)))?;
            }
            p.hline(max, INK, true, Some(format!("±τ_max = {max} N·m")))?;
            p.hline(-max, INK, true, None)?;
            p.finish()?;
        }
        Ok(())
    }
}
