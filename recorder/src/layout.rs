//! A Foxglove layout made for one run: what `fleet layout LOG` prints and `fleet run` writes
//! beside every log (`NAME-seedN.layout.json`). Foxglove: open the log, then Layouts → Import
//! from file.
//!
//! It fits the run's team size and law, from the scenario and the run's [`Laws`] (the log's
//! `scenario` and `laws` metadata):
//!
//! - a 3D view framed on the arena (the leader's path and every car's start), with the cars
//!   coloured by health, their trails, the path and the marks where faults began (`/scene`,
//!   `/scene/path`, `/scene/marks`);
//! - the followers' position errors;
//! - each faulted car's fault estimate beside the fault its actuators delivered;
//! - δ on every faded link (up to [`MAX_SERIES`]);
//! - the followers' laws' internals, one plot per [`crate::laws::InternalsPlot`] of each law the
//!   followers run, for the cars that run it (the registry of laws chooses them: DFTFC health
//!   and residual, FTCC sliding surfaces, AFTCC s and σ, the formation law's consensus error; a
//!   Python law's first diagnostics), for the faulted cars, else every follower;
//! - the event log.
//!
//! Every plot reads `/plot`, the decimated copy of the per-tick topics ([`crate::topics::PlotMsg`]):
//! Foxglove loads a plot of 1 kHz topics slowly (about 10 s of a 50 s log after 20 s), of a few
//! thousand points per series at once. Paths select a car by id, `/plot.cars[:]{id=="3"}.error`,
//! so a layout never depends on the order of the array.
//!
//! The panel configurations are Foxglove Studio 1.48's (the last open-source release, which the
//! tests open the layout in).

use std::collections::BTreeSet;

use plant::bus::{LEADER, VehicleId, vehicle_name};
use plant::scenario::{ActuatorChannel, Scenario};
use serde_json::{Value, json};

use crate::laws::Laws;
use crate::scene::path_point;
use crate::topics;

/// Most series in one plot: more is a legend, not a plot.
pub const MAX_SERIES: usize = 16;

/// The layout for a run of `s` whose agents run `laws`, as Foxglove imports it.
pub fn layout(s: &Scenario, laws: &Laws) -> Value {
    let followers: Vec<VehicleId> = s.followers.iter().map(|f| f.id).collect();
    let mut config = serde_json::Map::new();
    config.insert("3D!fleet".into(), scene_panel(s));
    config.insert(
        "RosOut!events".into(),
        json!({"searchTerms": [], "minLogLevel": 1, "topicToRender": topics::EVENTS}),
    );

    let mut plots: Vec<(String, Value)> = Vec::new();
    let errors: Vec<Value> = followers
        .iter()
        .take(MAX_SERIES)
        .map(|&id| series(&car(id, "error"), &vehicle_name(id)))
        .collect();
    plots.push((
        "Plot!errors".into(),
        plot(
            &titled(
                "Position error |p − p_ref| [m]",
                followers.len(),
                errors.len(),
            ),
            errors,
        ),
    ));

    let faulted: BTreeSet<(VehicleId, ActuatorChannel)> =
        s.faults.iter().map(|f| (f.vehicle, f.channel)).collect();
    if !faulted.is_empty() {
        let mut faults = Vec::new();
        for &(id, ch) in faulted.iter().take(MAX_SERIES / 2) {
            let name = vehicle_name(id);
            let c = ch.name();
            faults.push(series(
                &car(id, &format!("fault_estimate.{c}")),
                &format!("{name} {c} estimate"),
            ));
            faults.push(series(
                &car(id, &format!("fault.{c}")),
                &format!("{name} {c} injected"),
            ));
        }
        plots.push((
            "Plot!faults".into(),
            plot(
                &titled(
                    "Fault estimate beside the injected fault [N·m]",
                    2 * faulted.len(),
                    faults.len(),
                ),
                faults,
            ),
        ));
    }

    let faded = faded_links(s);
    if !faded.is_empty() {
        let deltas: Vec<Value> = faded
            .iter()
            .take(MAX_SERIES)
            .map(|&(from, to)| {
                let link = format!("{}_{}", vehicle_name(from), vehicle_name(to));
                series(
                    &format!("{}.links[:]{{link==\"{link}\"}}.delta", topics::PLOT),
                    &format!("δ {}→{}", vehicle_name(from), vehicle_name(to)),
                )
            })
            .collect();
        plots.push((
            "Plot!fading".into(),
            plot(
                &titled("δ on faded links", faded.len(), deltas.len()),
                deltas,
            ),
        ));
    }

    // The law's internals, for the faulted cars when there are any (that is where they move),
    // else for every follower.
    let watched: Vec<VehicleId> = {
        let f: BTreeSet<VehicleId> = faulted.iter().map(|(id, _)| *id).collect();
        if f.is_empty() {
            followers.clone()
        } else {
            f.into_iter().collect()
        }
    };
    // Each law the followers run (a mixed team runs several), for the cars that run it.
    let mut by_law: Vec<(&str, Vec<VehicleId>)> = Vec::new();
    for &id in &followers {
        let law = laws.law_of(id).unwrap_or(&s.control.law);
        match by_law.iter_mut().find(|(l, _)| *l == law) {
            Some((_, ids)) => ids.push(id),
            None => by_law.push((law, vec![id])),
        }
    }
    let mut i = 0;
    for (law, runs_it) in &by_law {
        let mine: Vec<VehicleId> = watched
            .iter()
            .copied()
            .filter(|id| runs_it.contains(id))
            .collect();
        let cars = if mine.is_empty() { runs_it } else { &mine };
        for p in laws.plots(law) {
            let per_car = p.series.len();
            let all: Vec<Value> = cars
                .iter()
                .flat_map(|&id| {
                    p.series.iter().map(move |(field, label)| {
                        series(&car(id, field), &format!("{} {label}", vehicle_name(id)))
                    })
                })
                .collect();
            let total = all.len();
            let shown: Vec<Value> = all
                .into_iter()
                .take(MAX_SERIES / per_car.max(1) * per_car)
                .collect();
            plots.push((
                format!("Plot!internals{i}"),
                plot(&titled(&p.title, total, shown.len()), shown),
            ));
            i += 1;
        }
    }

    let ids: Vec<String> = plots.iter().map(|(id, _)| id.clone()).collect();
    for (id, p) in plots {
        config.insert(id, p);
    }
    json!({
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "first": {
                "first": "3D!fleet",
                "second": "RosOut!events",
                "direction": "column",
                "splitPercentage": 72,
            },
            "second": stack(&ids),
            "direction": "row",
            "splitPercentage": 50,
        },
    })
}

/// The links a fading schedule of `s` acts on, in the channel's order.
pub fn faded_links(s: &Scenario) -> Vec<(VehicleId, VehicleId)> {
    s.links()
        .into_iter()
        .filter(|&(from, to)| {
            from != LEADER
                && s.fading
                    .iter()
                    .any(|f| f.from == from && f.to.is_none_or(|x| x == to))
        })
        .collect()
}

/// The path of a field of car `id` in `/plot`.
fn car(id: VehicleId, field: &str) -> String {
    format!(
        "{}.cars[:]{{id==\"{}\"}}.{field}",
        topics::PLOT,
        vehicle_name(id)
    )
}

fn series(path: &str, label: &str) -> Value {
    json!({"value": path, "enabled": true, "timestampMethod": "receiveTime", "label": label})
}

/// A title that says when a plot shows only some of the series it could.
fn titled(title: &str, all: usize, shown: usize) -> String {
    if shown < all {
        format!("{title} ({shown} of {all} series)")
    } else {
        title.to_string()
    }
}

fn plot(title: &str, paths: Vec<Value>) -> Value {
    json!({
        "paths": paths,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": false,
        "isSynced": true,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
        "foxglovePanelTitle": title,
    })
}

/// Panels one above the other, equal heights.
fn stack(ids: &[String]) -> Value {
    match ids {
        [] => Value::Null,
        [one] => json!(one),
        [first, rest @ ..] => json!({
            "first": first,
            "second": stack(rest),
            "direction": "column",
            "splitPercentage": 100.0 / ids.len() as f64,
        }),
    }
}

/// The 3D panel: top-down and a little tilted, framed on the leader's path and the cars'
/// starts, with a grid under the arena.
fn scene_panel(s: &Scenario) -> Value {
    let mut pts: Vec<[f64; 2]> = (0..=200)
        .map(|i| path_point(&s.leader.path, s.duration_s * f64::from(i) / 200.0))
        .collect();
    pts.extend(s.followers.iter().map(|f| [f.initial.x, f.initial.y]));
    if let Some(i) = &s.leader.initial {
        pts.push([i.x, i.y]);
    }
    let finite: Vec<[f64; 2]> = pts
        .into_iter()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    let (lo, hi) = finite.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let (centre, span) = if finite.is_empty() {
        ([0.0, 0.0], 6.0)
    } else {
        (
            [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])],
            (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0),
        )
    };
    let r = |x: f64| (x * 100.0).round() / 100.0;
    // Seen through a 45° field of view a span d fills the view from 1.2 d away; the tilt and the
    // panel's aspect want a margin.
    let distance = r(1.9 * span + 1.5);
    let grid = (span * 1.4).ceil().max(2.0);
    json!({
        "cameraState": {
            "perspective": true,
            "distance": distance,
            "phi": 20.0,
            "thetaOffset": 0.0,
            "targetOffset": [r(centre[0]), r(centre[1]), 0.0],
            "target": [0.0, 0.0, 0.0],
            "targetOrientation": [0.0, 0.0, 0.0, 1.0],
            "fovy": 45.0,
            "near": 0.05,
            "far": 5000.0,
        },
        "followMode": "follow-pose",
        "followTf": crate::foxglove::WORLD_FRAME,
        "scene": {"transforms": {
            "showLabel": false,
            "axisScale": 0.3,
            // No yellow line from the world origin to every car (a frame tree of depth one).
            "lineWidth": 0,
            "lineColor": "#00000000",
            // IMPORTANT: Foxglove preloads `/tf` over the whole log by default, which reads every
            // chunk of it (`/tf` is in all of them) before the plots' `/plot` chunks: a 60 s,
            // 16-car log then showed 18 s of its plots after 36 s, 60 s after 6 s without it.
            "enablePreloading": false,
        }},
        "transforms": {},
        "topics": {
            topics::SCENE: {"visible": true},
            topics::SCENE_PATH: {"visible": true},
            topics::SCENE_MARKS: {"visible": true},
            topics::TF: {"visible": true},
        },
        "layers": {
            "grid": {
                "visible": true,
                "frameLocked": true,
                "label": "Grid (1 m)",
                "instanceId": "grid",
                "layerId": "foxglove.Grid",
                "frameId": crate::foxglove::WORLD_FRAME,
                "size": grid,
                "divisions": grid as u64,
                "lineWidth": 1,
                "color": "#248eff60",
                "position": [r(centre[0]), r(centre[1]), 0.0],
                "rotation": [0, 0, 0],
                "order": 1,
            }
        },
        "publish": {
            "type": "point",
            "poseTopic": "/move_base_simple/goal",
            "pointTopic": "/clicked_point",
            "poseEstimateTopic": "/initialpose",
            "poseEstimateXDeviation": 0.5,
            "poseEstimateYDeviation": 0.5,
            "poseEstimateThetaDeviation": 0.26179939,
        },
        "imageMode": {},
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panels(v: &Value) -> Vec<String> {
        v["configById"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    }

    fn leaves(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => {}
        }
    }

    #[test]
    fn every_panel_is_placed_once() {
        use crate::laws::{InternalsPlot, Law};
        let text = include_str!("../../scenarios/ch5-figure8.toml");
        let s = Scenario::parse(text, std::path::Path::new("ch5-figure8.toml")).unwrap();
        let plot = |title: &str, field: &str| InternalsPlot {
            title: title.into(),
            series: vec![(field.into(), "label".into())],
        };
        let law = Law {
            diagnostics: vec!["s_v".into()],
            plots: vec![plot("s", "diag.s_v"), plot("health", "health")],
        };
        let laws = Laws {
            agents: s
                .vehicle_ids()
                .into_iter()
                .map(|id| (id, s.control.law.clone()))
                .collect(),
            laws: [(s.control.law.clone(), law)].into(),
        };
        let v = layout(&s, &laws);
        let mut placed = Vec::new();
        leaves(&v["layout"], &mut placed);
        let mut want = panels(&v);
        placed.sort();
        want.sort();
        assert_eq!(placed, want);
        assert!(want.iter().any(|p| p == "Plot!internals1"), "{want:?}");
    }
}
