//! `fleet-custom-law`: the `fleet` command with one more law, `pursuit` ([`pursuit::LAW`]).
//!
//! Every command of `fleet` works as it does there (`fleet-custom-law run scenario.toml`,
//! `check`, `batch`, `plot`, …), and every process of a run is this binary, so the agents that
//! a scenario puts on `pursuit` run it. Nothing of the workspace changes.

mod pursuit;

fn main() {
    fleet::main_with(&[&pursuit::LAW])
}
