//! The command line: [`Cli`], one module per subcommand (`batch/` a directory of its own), the
//! arguments `run`, `check` and `batch` share (`scenario_args`), and the process roles of a run
//! as hidden subcommands (`roles`); [`execute`] dispatches and [`exit_code_of`] maps an error to
//! the documented exit status.

mod batch;
mod bench;
mod check;
mod compare;
pub mod layout;
mod plot;
mod procs;
mod recover;
mod report;
mod roles;
pub mod run;
mod scenario_args;
mod scenarios;
mod soak;
mod stress;
mod sweep;

use clap::{Parser, Subcommand};

/// Exit status: bad input.
pub const EXIT_INPUT: i32 = 2;
/// Exit status: the run failed.
pub const EXIT_FAILED: i32 = 1;
/// Exit status: a vehicle's law failed during the run (the run went on without that car and its
/// log is whole).
pub const EXIT_LAW: i32 = agents::process::EXIT_LAW_FAILED;

/// Fault-tolerant cooperative control of car-like vehicles, one OS process per vehicle.
#[derive(Parser, Debug)]
#[command(name = "fleet", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario as a fleet of processes and print its report.
    Run(run::Args),
    /// Compute the report of a run from its MCAP log.
    Report(report::Args),
    /// List the bundled scenarios.
    Scenarios(scenarios::Args),
    /// Validate a scenario without running it.
    Check(check::Args),
    /// Write a Foxglove layout made for a run: its team, its law, its faults and faded links.
    Layout(layout::Args),
    /// Write a run's figures (paths, errors, faults, δ, inputs, the law's internals) as PNG and SVG.
    Plot(plot::Args),
    /// Rewrite the log of a run whose recorder died as a finished, readable MCAP.
    Recover(recover::Args),
    /// A campaign: seeds × `--set` values, each a real fleet run, judged by `[expect]`.
    Batch(batch::Args),
    /// Measure ticks per second of the fleet (multi-process, in-process, Unix sockets).
    Bench(bench::Args),
    /// Run a large fleet for minutes, sampling every process's memory and the run's /dev/shm;
    /// fails if either grows or anything is left behind.
    Soak(soak::Args),
    /// The kill campaign: many runs, each with one random signal (TERM, INT, KILL, a STOP) to one
    /// random process; fails if any run hangs, loses ticks with exit 0, fails without saying why,
    /// or leaves anything behind.
    Stress(stress::Args),
    /// Chapter 4's fading sweep as markdown (docs/ftcc-sweep.md).
    #[command(hide = true, name = "sweep-ch4")]
    SweepCh4(sweep::Args),
    /// Chapter 5's comparison table and adaptation study as markdown (docs/aftcc.md).
    #[command(hide = true, name = "compare-ch5")]
    CompareCh5(compare::Args),
    /// Role: the plant process of a run.
    #[command(hide = true)]
    Plant(roles::PlantArgs),
    /// Role: the channel process of a run.
    #[command(hide = true)]
    Channel(roles::CommonArgs),
    /// Role: the recorder process of a run.
    #[command(hide = true)]
    Recorder(roles::RecorderArgs),
    /// Role: the live view of a run (`fleet run --live`).
    #[command(hide = true)]
    Viewer(roles::ViewerArgs),
    /// Role: one vehicle's controller.
    #[command(hide = true)]
    Agent(roles::AgentArgs),
    /// Role: one vehicle's controller on the benchmark's Unix-socket transport.
    #[command(hide = true)]
    BenchAgent(bench::AgentArgs),
    /// Role: the channel of the benchmark's Unix-socket twin with the fleet's processes.
    #[command(hide = true)]
    BenchChannel(bench::ChannelArgs),
    /// Role: the recorder of the benchmark's Unix-socket twin with the fleet's processes.
    #[command(hide = true)]
    BenchRecorder(bench::RecorderArgs),
    /// Role: `fleet bench --busy N`'s busy loops.
    #[command(hide = true)]
    BusyLoops { threads: usize },
}

impl Cli {
    /// Whether the command starts fleets of processes: it then runs in a session of its own
    /// ([`crate::session`]).
    pub fn starts_fleets(&self) -> bool {
        matches!(
            self.command,
            Command::Run(_)
                | Command::Batch(_)
                | Command::Bench(_)
                | Command::Soak(_)
                | Command::Stress(_)
                | Command::SweepCh4(_)
                | Command::CompareCh5(_)
        )
    }
}

/// Input errors (exit 2) are marked with this type in the error chain.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for InputError {}

/// Errors that come with their own exit status (interrupted runs).
#[derive(Debug)]
pub struct ExitWith(pub i32, pub String);

impl std::fmt::Display for ExitWith {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.1)
    }
}
impl std::error::Error for ExitWith {}

/// A log named on the command line must be there and be a regular file (a device such as
/// `/dev/zero` would be read without end): bad input otherwise.
pub fn check_log(path: &std::path::Path) -> Result<(), InputError> {
    if !path.exists() {
        return Err(InputError(format!("{}: no such file", path.display())));
    }
    recorder::logfile::open(path)
        .map(|_| ())
        .map_err(|e| InputError(e.to_string()))
}

/// Map an error to the documented exit status.
pub fn exit_code_of(err: &anyhow::Error) -> i32 {
    if let Some(e) = err.downcast_ref::<ExitWith>() {
        return e.0;
    }
    if err.downcast_ref::<InputError>().is_some()
        || err.downcast_ref::<plant::ScenarioError>().is_some()
    {
        return EXIT_INPUT;
    }
    EXIT_FAILED
}

/// Dispatch.
pub fn execute(cli: Cli) -> anyhow::Result<i32> {
    // A command that only prints ends quietly when its reader goes away (`fleet report | head`),
    // as a Unix filter does, instead of panicking in println!. The commands that start processes
    // keep Rust's SIGPIPE-ignored default: a launcher killed by a closed pipe would leave its
    // run to the orphan cleanup.
    if matches!(
        cli.command,
        Command::Report(_) | Command::Scenarios(_) | Command::Check(_)
    ) {
        // SAFETY: signal(2) with SIG_DFL, before any thread of ours exists.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    match cli.command {
        Command::Run(a) => run::execute(a),
        Command::Report(a) => report::execute(a),
        Command::Scenarios(a) => scenarios::execute(a),
        Command::Check(a) => check::execute(a),
        Command::Layout(a) => layout::execute(a),
        Command::Plot(a) => plot::execute(a),
        Command::Recover(a) => recover::execute(a),
        Command::Batch(a) => batch::execute(a),
        Command::Bench(a) => bench::execute(a),
        Command::Soak(a) => soak::execute(a),
        Command::Stress(a) => stress::execute(a),
        Command::SweepCh4(a) => sweep::execute(a),
        Command::CompareCh5(a) => compare::execute(a),
        Command::Plant(a) => roles::plant(a),
        Command::Channel(a) => roles::channel(a),
        Command::Recorder(a) => roles::recorder(a),
        Command::Viewer(a) => roles::viewer(a),
        Command::Agent(a) => roles::agent(a),
        Command::BenchAgent(a) => bench::agent(a),
        Command::BenchChannel(a) => bench::channel(a),
        Command::BenchRecorder(a) => bench::recorder(a),
        Command::BusyLoops { threads } => bench::busy_loops(threads),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn verify_cli() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
