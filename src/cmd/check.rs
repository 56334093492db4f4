//! `fleet check [SCENARIO] [--seed S] [--duration T] [--set KEY=VALUE]… [--python PATH]`:
//! validate without running (no fleet process, no shared memory; a scenario with Python laws
//! has its interpreter load them), and say what the run would do: which law each follower
//! runs, and every fault it would inject, with the values `[[draws]]` resolved for the seed.

use plant::Scenario;

use crate::cmd::scenario_args::OneRunArgs;

/// Arguments of `fleet check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub run: OneRunArgs,
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let scenario = a.run.load(false)?;
    println!(
        "{}: ok — {} followers, {} links, {} ticks of {} s, {}",
        scenario.name,
        scenario.n_followers(),
        scenario.links().len(),
        scenario.ticks(),
        scenario.timing.control_period_s,
        crate::laws::listing(&scenario)
    );
    let python = crate::python::probe(&scenario)?;
    for (law, p) in &python {
        println!(
            "  {law}: class {} in {}, {} diagnostics ({}), run by {}",
            p.class,
            p.file.display(),
            p.diagnostics.len(),
            p.diagnostics.join(", "),
            crate::python::interpreter()
        );
    }
    for line in fault_lines(&scenario) {
        println!("  {line}");
    }
    Ok(0)
}

/// One line per scheduled fault: what, where, when, its signal's non-zero terms, and which
/// `[[draws]]` entry (if any) chose it for this seed.
fn fault_lines(s: &Scenario) -> Vec<String> {
    s.faults
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let terms: Vec<String> = f
                .signal
                .terms()
                .iter()
                .filter(|(_, x)| *x != 0.0)
                .map(|(name, x)| format!("{name} {x:.4}"))
                .collect();
            let until = f.end_s.map_or(String::new(), |e| format!(" to {e} s"));
            let drawn = s
                .draws
                .iter()
                .position(|d| d.faults.contains(&i))
                .map_or(String::new(), |d| {
                    format!(" (drawn by draws[{d}], seed {})", s.seed)
                });
            format!(
                "faults[{i}]: vehicle {}, {}, {} from {:.3} s{until}{drawn}: {}",
                f.vehicle,
                f.channel.name(),
                f.kind.name(),
                f.start_s,
                if terms.is_empty() {
                    "no signal terms".to_string()
                } else {
                    terms.join(", ")
                }
            )
        })
        .collect()
}
