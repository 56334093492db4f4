//! `fleet`: run a team of car-like vehicles as separate processes over iceoryx2.
//!
//! The user's commands (`run`, `report`, `recover`, `scenarios`, `check`, `bench`) and the roles of
//! a run (`plant`, `channel`, `recorder`, `agent --vehicle ID`, hidden) are subcommands of this
//! one binary, so `ps` shows which process is which and one build makes everything. Each role's
//! code lives in its crate; this binary only parses and dispatches.
//! `soak` runs a large fleet for minutes and fails if any process's memory or the run's shared
//! memory grows, or anything is left in /dev/shm.
//!
//! Exit codes: 0 success; 1 the run failed (a process died, a bus error, a log that is not the
//! whole run); 2 bad input (a malformed scenario, a bad flag, an `--out` or a log that is not a
//! regular file or cannot be written); 130 interrupted by SIGINT; 143 terminated by SIGTERM.

mod bundled;
mod capacity;
mod cmd;
mod launch;
mod laws;
mod orphans;
mod outlog;
mod overrides;
mod session;
mod signals;

use clap::Parser;

fn main() {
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
