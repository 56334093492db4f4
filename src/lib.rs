//! The `fleet` package's library: the `fleet` command itself ([`main`]), and what the binary and
//! the tests share beyond the four crates: [`inprocess`], the one-process twin of a fleet run,
//! and [`progress`], the progress bar of `fleet run`.
//!
//! A binary that is `fleet` plus laws of its own is [`main_with`] and those laws' registry
//! entries (`examples/custom-law/`, docs/adding-a-law.md): every command, and every process of
//! a run it starts, knows them.
//!
//! Exit codes: 0 success; 1 the run failed (a process died, a bus error, a log that is not the
//! whole run); 2 bad input (a malformed scenario, a bad flag, an `--out` or a log that is not a
//! regular file or cannot be written, a Python law that cannot be loaded); 3 a vehicle's law
//! failed during the run (it raised, returned a number that is not finite or a malformed
//! output, or never returned): the run went on without it and its log is whole; 130
//! interrupted by SIGINT; 143 terminated by SIGTERM.

#![deny(missing_docs)]

mod bundled;
mod capacity;
mod cmd;
mod launch;
mod laws;
mod outlog;
mod overrides;
mod python;
mod session;
mod signals;
mod spawn;

pub mod inprocess;
pub mod progress;

pub use agents::control::{InternalsPlot, LawSpec};

/// The `fleet` command: parse the command line, run it, exit with its documented status.
pub fn main() -> ! {
    main_with(&[])
}

/// The `fleet` command with `laws` added to the registry of laws
/// ([`agents::control::registry::register`]): a scenario may name them in `control.law` and
/// `[[vehicle_law]]`, and the processes of a run, which are this same binary, run them.
pub fn main_with(laws: &[&'static LawSpec]) -> ! {
    use clap::Parser;
    if let Err(why) = agents::control::registry::register(laws) {
        eprintln!("fleet: error: {why}");
        std::process::exit(cmd::EXIT_INPUT);
    }
    let cli = cmd::Cli::parse();
    if cli.starts_fleets()
        && let Some(code) = session::enter()
    {
        std::process::exit(code);
    }
    let code = match cmd::execute(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("fleet: error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            cmd::exit_code_of(&err)
        }
    };
    std::process::exit(code);
}
