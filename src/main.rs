//! `fleet`: run a team of car-like vehicles as separate processes over iceoryx2.
//!
//! The user's commands and the roles of a run (`plant`, `channel`, `recorder`, `viewer`,
//! `agent --vehicle ID`, hidden) are subcommands of this one binary, so `ps` shows which process
//! is which and one build makes everything. It is the library's [`fleet::main`]; the exit codes
//! are documented there.

fn main() {
    fleet::main()
}
