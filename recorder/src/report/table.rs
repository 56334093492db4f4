//! The report as the short table `fleet run` and `fleet report` print.

use std::fmt::Write as _;

use super::summary::{Report, VehicleRole};

fn opt(x: Option<f64>, unit: &str, digits: usize) -> String {
    x.map_or_else(|| "—".into(), |v| format!("{v:.digits$}{unit}"))
}

/// A law as a table shows it: a Python law `python:/…/dir/my_law.py:MyLaw` as
/// `my_law.py:MyLaw (python)`, any other by its name.
pub fn short_law(law: &str) -> String {
    match law.strip_prefix("python:").and_then(|r| r.rsplit_once(':')) {
        Some((path, class)) => {
            let file = path.rsplit('/').next().unwrap_or(path);
            format!("{file}:{class} (python)")
        }
        None => law.to_string(),
    }
}

/// A short human-readable table of the report.
pub fn table(r: &Report) -> String {
    let mut out = String::new();
    let total: u64 = r.messages.values().sum();
    // A log that is not the whole run says so first thing.
    let ticks = if r.ticks < r.ticks_expected {
        format!(
            "{} of {} ticks ({} missing)",
            r.ticks,
            r.ticks_expected,
            r.ticks_expected - r.ticks
        )
    } else {
        format!("{} ticks", r.ticks)
    };
    let _ = writeln!(
        out,
        "{} (seed {}): {} s, {ticks}, {} messages, {} dropped",
        r.scenario, r.seed, r.duration_s, total, r.dropped_messages
    );
    let _ = writeln!(
        out,
        "position error: rms and max over t ∈ [{} s, end] (expect.settle_s); max all over the whole run",
        r.settle_s
    );
    let _ = writeln!(
        out,
        "{:<8} {:<9} {:>10} {:>10} {:>11} {:>10}  {:<10}  law",
        "vehicle", "role", "rms [m]", "max [m]", "max all [m]", "final [m]", "excluded"
    );
    for v in &r.vehicles {
        let role = match v.role {
            VehicleRole::Leader => "leader",
            VehicleRole::Follower => "follower",
        };
        let excl = v
            .excluded_at_s
            .map_or_else(|| "no".into(), |t| format!("at {t:.3} s"));
        let _ = writeln!(
            out,
            "{:<8} {:<9} {:>10} {:>10} {:>11} {:>10}  {:<10}  {}",
            v.id,
            role,
            opt(v.rms_error_m, "", 4),
            opt(v.max_error_m, "", 4),
            opt(v.max_error_whole_run_m, "", 4),
            opt(v.final_error_m, "", 4),
            excl,
            v.law.as_deref().map(short_law).unwrap_or_default()
        );
    }
    let _ = writeln!(out, "min separation: {}", opt(r.min_separation_m, " m", 3));
    for f in &r.faults {
        let _ = writeln!(
            out,
            "fault: vehicle {} {} {} at {:.3} s: detected {}, recovered {}, peak error {}",
            f.vehicle,
            f.channel,
            f.kind,
            f.onset_s,
            opt(f.detected_at_s, " s", 3),
            opt(f.recovered_at_s, " s", 3),
            opt(f.peak_error_m, " m", 4)
        );
    }
    out
}
