//! The fleet as its users run it: the real `fleet` binary, real processes, real MCAP files.

// Helpers: temp dirs, running the binary, reading and validating logs.
mod util;

// Malformed scenarios and flags end in clear messages and exit status 2, never a panic.
mod cli;
// `fleet run` as separate processes: the default scenario, determinism, isolation, cleanup.
mod fleet_run;
// The log's truth obeys the kinematics; the in-process twin agrees with the processes.
mod physics;
// Chapter 3 (DFTFC): partial fault, severe fault, re-assignment as real fleets, their done-when
// numbers from the logs, at 1 ms and 10 ms, and a byte-identical re-run.
mod ch3;
// Chapter 4 (FTCC): both scenarios as real fleets, their done-when numbers from the logs.
mod ch4;
// Chapter 5 (AFTCC): both scenarios as real fleets, the baseline, the fading; σ over ten lengths.
mod ch5;
// Every bundled scenario's states and report numbers, pinned against tests/golden/outcomes.json.
mod golden;
// The house rules read from the sources: file lengths, no import circles.
mod house;
// Every gain of every law, defaults included, refused by name as NaN or ±inf by `fleet check`.
mod gains;
// Laws in Python (`python:PATH:CLASS`): the port of `formation` drives as the Rust law, a mixed
// team meets its expect, every bad law ends in its message and exit status, nothing left behind.
mod python_laws;
// examples/custom-law: a law added by `fleet::main_with` alone runs a fleet to its expect.
mod custom_law;
// `fleet bench`'s sides do the same work: the fleet, the in-process run and both socket twins
// write the same per-tick log.
mod bench;
// `fleet batch` campaigns: summary and aggregate files, `--set` products and bad keys, draws.
mod batch;
// `fleet plot` figures of ch3/ch4/ch5 fault runs (valid PNG and SVG, the error data equal to the
// report's) and `fleet batch`'s campaign figure; bad input is exit 2.
mod plot;
// Campaigns cut into shards and merged back; the Slurm and Kubernetes examples checked.
mod shard;
// Process faults: an agent, the channel, the recorder or the plant dies (scheduled or killed);
// re-assignment, leader-only tracking, clear failures, recovered logs, nothing left behind.
mod crash;
// Processes paused with SIGSTOP and continued: below the deadline nothing changes; beyond it the
// misses are logged, the process rejoins, nobody is taken for dead.
mod pause;
// `fleet soak` at a small size: a real fleet passes it, one it cannot judge fails it.
mod soak;
// The log is the whole run or the run says it is not: the recorder stopped, asked to stop or dead
// before it wrote; --out a device, a directory, a read-only place; bounded readers; file modes.
mod recording;
// `fleet run --live`: a Foxglove WebSocket client gets the log's topics and messages as the run
// goes; a client that stops reading changes nothing in the log but /events. Two 6.5 s runs.
mod live;
// Every bundled scenario's log in a real Foxglove Studio with its generated layout (ignored by a
// plain `cargo test`; tests/run.sh runs it on its own).
mod foxglove;
// The bundled scale scenarios: 16 cars re-form optimally after three faults, 64 meet their
// criteria and leave nothing in /dev/shm (the longest runs of the suite: 16 and 64 agents).
mod scale;
