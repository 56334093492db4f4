//! The process roles of a run (`fleet plant`, `fleet channel`, `fleet recorder`, `fleet viewer`,
//! `fleet agent`).
//! Each reads the resolved scenario the launcher wrote and calls its crate's `run`; the
//! recorder and the live view also get the run's laws (`--laws`, [`crate::laws::of`]), which
//! they cannot ask the agents for themselves. Each holds a [`LastOut`] for its whole life: a run whose
//! launcher died is cleaned up by its last process out.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plant::Scenario;

use plant::bus::LastOut;

/// Flags every role takes.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    pub prefix: String,
    /// The resolved scenario (JSON, written by the launcher).
    #[arg(long)]
    pub scenario: PathBuf,
}

/// Flags of the plant.
#[derive(clap::Args, Debug)]
pub struct PlantArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Pace ticks at wall-clock speed.
    #[arg(long)]
    realtime: bool,
    /// Write the plant's wall-clock pace (JSON, `plant::process::Timing`) here at the end.
    #[arg(long)]
    timing: Option<PathBuf>,
    /// Create this (empty) file once every process has connected, before tick 0.
    #[arg(long)]
    started: Option<PathBuf>,
    /// Keep the tick under way in this (existing) file, for the launcher's progress bar.
    #[arg(long)]
    progress: Option<PathBuf>,
}

/// Flags of the recorder.
#[derive(clap::Args, Debug)]
pub struct RecorderArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// The MCAP file to write (through its partial file beside it, `recorder::logfile`).
    #[arg(long)]
    out: PathBuf,
    /// Permission bits of the finished log, octal.
    #[arg(long, value_parser = crate::outlog::parse_mode, default_value = "600")]
    log_mode: u32,
    /// Write the recording's summary (JSON, `recorder::Summary`) here once the log is in place.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// The run's laws (JSON, `recorder::laws::Laws`, written by the launcher); default: the
    /// registry's, which knows no Python law's diagnostics.
    #[arg(long)]
    laws: Option<PathBuf>,
}

/// Flags of the live view.
#[derive(clap::Args, Debug)]
pub struct ViewerArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Where to serve the Foxglove WebSocket protocol.
    #[arg(long)]
    addr: std::net::SocketAddr,
    /// Write what the live view did (JSON, `recorder::live::LiveSummary`) here at the end.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// The run's laws, as for the recorder.
    #[arg(long)]
    laws: Option<PathBuf>,
}

/// Flags of an agent.
#[derive(clap::Args, Debug)]
pub struct AgentArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Which vehicle: L for the leader, 1…N for a follower.
    #[arg(long)]
    vehicle: String,
}

fn laws(s: &Scenario, file: Option<&Path>) -> Result<recorder::laws::Laws> {
    match file {
        None => Ok(crate::laws::of(s, &Default::default())),
        Some(f) => {
            let text = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
            serde_json::from_slice(&text).with_context(|| format!("parsing {}", f.display()))
        }
    }
}

fn read(path: &Path) -> Result<Scenario> {
    let text = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&text).with_context(|| format!("parsing {}", path.display()))
}

pub fn plant(a: PlantArgs) -> Result<i32> {
    let _last = LastOut::new(&a.common.prefix);
    let s = read(&a.common.scenario)?;
    let outcome = plant::process::run(
        &a.common.prefix,
        &s,
        &plant::process::Options {
            realtime: a.realtime,
            started: a.started,
            progress: a.progress,
        },
    )?;
    if let Some(path) = &a.timing {
        std::fs::write(path, serde_json::to_vec(&outcome.timing)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(0)
}

pub fn channel(a: CommonArgs) -> Result<i32> {
    let _last = LastOut::new(&a.prefix);
    let s = read(&a.scenario)?;
    channel::run(&a.prefix, &s)?;
    Ok(0)
}

pub fn recorder(a: RecorderArgs) -> Result<i32> {
    let _last = LastOut::new(&a.common.prefix);
    let s = read(&a.common.scenario)?;
    let summary = recorder::run(
        &a.common.prefix,
        &s,
        &laws(&s, a.laws.as_deref())?,
        &a.out,
        a.log_mode,
    )?;
    if let Some(path) = &a.summary {
        std::fs::write(path, serde_json::to_vec(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(0)
}

pub fn viewer(a: ViewerArgs) -> Result<i32> {
    let _last = LastOut::new(&a.common.prefix);
    let s = read(&a.common.scenario)?;
    let summary = recorder::live::run(&a.common.prefix, &s, &laws(&s, a.laws.as_deref())?, a.addr)?;
    if let Some(path) = &a.summary {
        std::fs::write(path, serde_json::to_vec(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(0)
}

pub fn agent(a: AgentArgs) -> Result<i32> {
    let _last = LastOut::new(&a.common.prefix);
    let s = read(&a.common.scenario)?;
    let id = plant::bus::parse_vehicle(&a.vehicle)
        .filter(|&id| id == plant::bus::LEADER || s.follower(id).is_some())
        .ok_or_else(|| {
            crate::cmd::InputError(format!(
                "--vehicle {}: no such vehicle in {}",
                a.vehicle, s.name
            ))
        })?;
    match agents::process::run(&a.common.prefix, &s, id) {
        Ok(_) => Ok(0),
        // The run went on without this car; the launcher reads this line and the status.
        Err(e @ agents::process::AgentError::LawFailed(_)) => {
            eprintln!("fleet: error: {e}");
            Ok(e.exit_code())
        }
        Err(e) => Err(e.into()),
    }
}
