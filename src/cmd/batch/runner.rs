//! One job run to its row: a real fleet through [`launch::launch`], its report, its verdict
//! against `[expect]`, and the row's cells (what the draws resolved to, the report flattened).

use std::time::Instant;

use plant::Scenario;
use recorder::report::{Report, VehicleRole};

use super::plan::Job;
use crate::launch;

/// The wall time of a run, s: a column of `summary.csv` but not a result (it depends on the
/// machine and what else ran), so the aggregate leaves it out and a merged campaign's
/// aggregate is the unsharded one's exactly.
pub(super) const WALL_S: &str = "wall_s";

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub(super) enum Status {
    Pass,
    Fail,
    Error,
}

impl Status {
    pub(super) fn name(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "fail",
            Status::Error => "error",
        }
    }
}

/// A value of a CSV cell; only numbers are aggregated.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) enum Cell {
    Num(f64),
    Text(String),
}

impl Cell {
    pub(super) fn text(&self) -> String {
        match self {
            Cell::Num(x) => format!("{x}"),
            Cell::Text(s) => s.clone(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct Row {
    pub(super) status: Status,
    pub(super) reasons: Vec<String>,
    /// Drawn values, then the report's numbers, in a fixed order per shape of run.
    pub(super) cells: Vec<(String, Cell)>,
    pub(super) casualties: Vec<String>,
}

/// Run one job to its row; `None` when a signal interrupted it (it is no result).
pub(super) fn run_one(job: &Job, keep_logs: bool, log_mode: Option<u32>) -> Option<Row> {
    let opts = launch::LaunchOptions {
        realtime: false,
        keep_run_dir: false,
        quiet: true,
        log_mode,
        ..Default::default()
    };
    let drawn = drawn_cells(&job.scenario);
    let error = |why: String| Row {
        status: Status::Error,
        reasons: vec![why],
        cells: drawn.clone(),
        casualties: Vec::new(),
    };
    let start = Instant::now();
    let finished = match launch::launch(&job.scenario, &job.log, &opts) {
        Ok(f) => f,
        Err(e) => return Some(error(format!("{e:#}"))),
    };
    if finished.signal.is_some() {
        return None;
    }
    if let Some(why) = &finished.failure {
        return Some(error(format!("run failed: {why}")));
    }
    let wall = start.elapsed().as_secs_f64();
    let report = match recorder::report::report(&job.log) {
        Ok(r) => r,
        Err(e) => return Some(error(format!("report: {e}"))),
    };
    if !keep_logs {
        let _ = std::fs::remove_file(&job.log);
    }
    let reasons = recorder::report::check(&report, &job.scenario.expect);
    let mut cells = drawn;
    cells.extend(report_cells(&report));
    cells.push((WALL_S.into(), Cell::Num(wall)));
    Some(Row {
        status: if reasons.is_empty() {
            Status::Pass
        } else {
            Status::Fail
        },
        reasons,
        cells,
        casualties: finished.casualties,
    })
}

/// What the `[[draws]]` resolved to: `draw<i>_vehicle`, `draw<i>_channel`, `draw<i>_start_s`,
/// `draw<i>_signal_<field>`, read from the first fault each draw sets.
fn drawn_cells(s: &Scenario) -> Vec<(String, Cell)> {
    // Which law each follower ran: a campaign may compare a user's law with the thesis' ones.
    let mut out = vec![("laws".to_string(), Cell::Text(crate::laws::per_vehicle(s)))];
    for (i, d) in s.draws.iter().enumerate() {
        let Some(f) = d.faults.first().and_then(|&k| s.faults.get(k)) else {
            continue;
        };
        if d.vehicle.is_some() {
            out.push((
                format!("draw{i}_vehicle"),
                Cell::Text(f.vehicle.to_string()),
            ));
        }
        if d.channel.is_some() {
            out.push((
                format!("draw{i}_channel"),
                Cell::Text(f.channel.name().into()),
            ));
        }
        if d.start_s.is_some() {
            out.push((format!("draw{i}_start_s"), Cell::Num(f.start_s)));
        }
        for ((name, r), (_, x)) in d.signal.fields().into_iter().zip(f.signal.terms()) {
            if r.is_some() {
                out.push((format!("draw{i}_signal_{name}"), Cell::Num(x)));
            }
        }
    }
    out
}

fn num(out: &mut Vec<(String, Cell)>, key: String, x: Option<f64>) {
    if let Some(x) = x.filter(|x| x.is_finite()) {
        out.push((key, Cell::Num(x)));
    } else {
        // The column exists in every row of this shape; an empty cell says "no value".
        out.push((key, Cell::Text(String::new())));
    }
}

/// The report, flattened: headline numbers first, then per vehicle, then per fault.
fn report_cells(r: &Report) -> Vec<(String, Cell)> {
    let mut out = Vec::new();
    let in_formation: Vec<_> = r
        .vehicles
        .iter()
        .filter(|v| v.role == VehicleRole::Follower && !v.excluded)
        .collect();
    let worst = |f: fn(&recorder::report::VehicleReport) -> Option<f64>| {
        in_formation.iter().filter_map(|v| f(v)).reduce(f64::max)
    };
    num(
        &mut out,
        "worst_rms_error_m".into(),
        worst(|v| v.rms_error_m),
    );
    num(
        &mut out,
        "worst_final_error_m".into(),
        worst(|v| v.final_error_m),
    );
    num(&mut out, "min_separation_m".into(), r.min_separation_m);
    let exclusions = r.vehicles.iter().filter(|v| v.excluded).count();
    out.push(("exclusions".into(), Cell::Num(exclusions as f64)));
    let delays = r
        .faults
        .iter()
        .filter_map(|f| f.detected_at_s.map(|t| t - f.onset_s))
        .reduce(f64::max);
    num(&mut out, "max_detection_delay_s".into(), delays);
    out.push((
        "dropped_messages".into(),
        Cell::Num(r.dropped_messages as f64),
    ));
    out.push(("ticks".into(), Cell::Num(r.ticks as f64)));
    for v in &r.vehicles {
        let p = format!("v{}_", v.id);
        num(&mut out, format!("{p}rms_error_m"), v.rms_error_m);
        num(&mut out, format!("{p}max_error_m"), v.max_error_m);
        num(&mut out, format!("{p}final_error_m"), v.final_error_m);
        out.push((
            format!("{p}excluded"),
            Cell::Num(f64::from(u8::from(v.excluded))),
        ));
        num(&mut out, format!("{p}excluded_at_s"), v.excluded_at_s);
    }
    for (k, f) in r.faults.iter().enumerate() {
        let p = format!("fault{k}_");
        out.push((format!("{p}vehicle"), Cell::Text(f.vehicle.clone())));
        out.push((format!("{p}channel"), Cell::Text(f.channel.clone())));
        out.push((format!("{p}kind"), Cell::Text(f.kind.clone())));
        num(&mut out, format!("{p}onset_s"), Some(f.onset_s));
        num(&mut out, format!("{p}detected_at_s"), f.detected_at_s);
        num(
            &mut out,
            format!("{p}detection_delay_s"),
            f.detected_at_s.map(|t| t - f.onset_s),
        );
        num(&mut out, format!("{p}recovered_at_s"), f.recovered_at_s);
        num(&mut out, format!("{p}peak_error_m"), f.peak_error_m);
    }
    out
}
