//! The fleet as its users run it: the real `fleet` binary, real processes, real MCAP files.

// Helpers: temp dirs, running the binary, reading and validating logs.
mod util;

// Malformed scenarios and flags end in clear messages and exit status 2, never a panic.
mod cli;
// `fleet run` as separate processes: the default scenario, determinism, isolation, cleanup.
mod fleet_run;
// The log's truth obeys the kinematics; the in-process twin agrees with the processes.
mod physics;
