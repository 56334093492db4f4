//! `fleet check SCENARIO`: validate without running (no process, no shared memory).

use crate::launch;

/// Arguments of `fleet check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A scenario file or a bundled scenario's name.
    pub scenario: String,
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let (scenario, warnings) = launch::load(&a.scenario, &launch::Overrides::default())?;
    for w in &warnings {
        eprintln!("fleet: warning: {w}");
    }
    println!(
        "{}: ok — {} followers, {} links, {} ticks of {} s, law {}",
        scenario.name,
        scenario.n_followers(),
        scenario.links().len(),
        scenario.ticks(),
        scenario.timing.control_period_s,
        scenario.control.law
    );
    Ok(0)
}
