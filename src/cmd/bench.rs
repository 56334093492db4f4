//! `fleet bench`: ticks per second of the fleet. Filled in below.

/// Arguments of `fleet bench`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn execute(_: Args) -> anyhow::Result<i32> {
    anyhow::bail!("not yet")
}
