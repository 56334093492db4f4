//! The hidden `fleet bench-agent` role: one car's controller in either socket twin.

use std::path::PathBuf;

use anyhow::Result;
use plant::Scenario;

/// Arguments of the hidden `fleet bench-agent` role.
#[derive(clap::Args, Debug)]
pub struct AgentArgs {
    /// The hub's socket.
    #[arg(long)]
    socket: PathBuf,
    /// The resolved scenario (JSON).
    #[arg(long)]
    scenario: PathBuf,
    /// Vehicle id (0 = leader).
    #[arg(long)]
    vehicle: u32,
    /// The channel's socket: the twin with the fleet's processes ([`super::split`]), where
    /// `--socket` is the plant's.
    #[arg(long, requires = "recorder")]
    channel: Option<PathBuf>,
    /// The recorder's socket (with `--channel`).
    #[arg(long, requires = "channel")]
    recorder: Option<PathBuf>,
}

/// Run the agent: in the twin with the fleet's processes when `--channel` and `--recorder` are
/// given, else in the one-hub twin.
pub fn agent(a: AgentArgs) -> Result<i32> {
    let s: Scenario = serde_json::from_slice(&std::fs::read(&a.scenario)?)?;
    match (&a.channel, &a.recorder) {
        (Some(channel), Some(recorder)) => {
            super::split::agent(&s, a.vehicle, &a.socket, channel, recorder)
        }
        _ => super::sockets::agent(&s, a.vehicle, &a.socket),
    }
}
