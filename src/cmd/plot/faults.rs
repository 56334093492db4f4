//! `faults`: one panel per faulted car and input, the law's fault estimate (its diagnostics'
//! `fault_estimate`, N·m) beside the fault as injected: what the scenario's faults do to the
//! commanded torque, τ − τ_N = −γ τ_N + ϑ (eq. 4.28) before gain mismatch and saturation
//! (`plant::actuator::with_faults` on the state's `tau_cmd`, as the recorder's `/plot` does),
//! zero while the motors are off, which switches the faults off with them.

use std::collections::BTreeSet;
use std::path::Path;

use plant::bus::vehicle_name;
use plant::scenario::{ActuatorChannel, Fault};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::geometry::range_of;
use super::panel::{Axes, Panel};
use super::style::{Drawn, FAULT, Figure, INK, Scale, light, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
const PANEL_HEIGHT: u32 = 260;

struct Channel {
    vehicle: String,
    channel: ActuatorChannel,
    color: RGBColor,
    estimate: Vec<(f64, f64)>,
    injected: Vec<(f64, f64)>,
    onsets: Vec<f64>,
}

struct Faults {
    t: std::ops::Range<f64>,
    panels: Vec<Channel>,
}

/// What `faults` (one car's) do to the commanded torque at each state sample, N·m.
fn injected(run: &Run, vehicle: &str, faults: &[&Fault], j: usize) -> Vec<(f64, f64)> {
    let Some(rows) = run.log.states.get(vehicle) else {
        return Vec::new();
    };
    rows.iter()
        .map(|r| {
            let s = &r.data;
            if !s.alive {
                return (s.t, 0.0);
            }
            let tau = plant::actuator::with_faults(s.tau_cmd, faults.iter().copied(), s.t);
            (s.t, tau[j] - s.tau_cmd[j])
        })
        .collect()
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let faults = &run.log.scenario.faults;
    let faulted: BTreeSet<(u32, ActuatorChannel)> =
        faults.iter().map(|f| (f.vehicle, f.channel)).collect();
    if faulted.is_empty() {
        return Ok(Outcome::Skipped(
            "the scenario injects no actuator fault".into(),
        ));
    }
    let panels = faulted
        .into_iter()
        .map(|(id, channel)| {
            let vehicle = vehicle_name(id);
            let j = channel.index();
            let mine: Vec<&Fault> = faults.iter().filter(|f| f.vehicle == id).collect();
            let mut onsets: Vec<f64> = mine
                .iter()
                .filter(|f| f.channel == channel)
                .map(|f| f.start_s)
                .collect();
            onsets.sort_by(f64::total_cmp);
            onsets.dedup();
            Channel {
                estimate: run
                    .log
                    .diagnostics
                    .get(&vehicle)
                    .map(|rows| {
                        rows.iter()
                            .map(|r| (r.data.t, r.data.fault_estimate[j]))
                            .collect()
                    })
                    .unwrap_or_default(),
                injected: injected(run, &vehicle, &mine, j),
                color: run.color(&vehicle),
                vehicle,
                channel,
                onsets,
            }
        })
        .collect();
    let fig = Faults {
        t: run.t.clone(),
        panels,
    };
    Ok(Outcome::Written(save(&fig, dir, "faults")?))
}

impl Figure for Faults {
    fn size(&self) -> (u32, u32) {
        (WIDTH, PANEL_HEIGHT * self.panels.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let areas = root.split_evenly((self.panels.len(), 1));
        for (c, area) in self.panels.iter().zip(&areas) {
            let y = range_of(
                c.estimate
                    .iter()
                    .chain(&c.injected)
                    .map(|p| p.1)
                    .chain([0.0]),
                0.08,
            );
            let title = format!(
                "Car {}, {}: fault estimate and injected fault",
                c.vehicle,
                c.channel.name()
            );
            let mut p = Panel::new(
                area,
                s,
                &Axes {
                    x: self.t.clone(),
                    y,
                    x_desc: "t [s]",
                    y_desc: "fault [N·m]",
                    title: Some(&title),
                },
            )?;
            for &t in &c.onsets {
                p.vline(t, FAULT, false, Some("onset"))?;
            }
            // The injected fault under the estimate: a multiplicative fault follows the
            // command's chatter, a band that would hide the estimate.
            p.line(
                &c.injected,
                light(INK, 0.5),
                1.0,
                false,
                Some("injected τ − τ_N".into()),
            )?;
            p.line(
                &c.estimate,
                c.color,
                1.4,
                false,
                Some("estimate (diagnostics)".into()),
            )?;
            p.finish()?;
        }
        Ok(())
    }
}
