//! The bus's liveness: whether the process behind a node of the run is still there.
//!
//! iceoryx2 answers this with its node list: a directory scan of every node on the machine that
//! reads and parses each node's TOML details and probes its lock. At 67 nodes that is ~700 files
//! touched, 5–15 ms of CPU here, and every process asks whenever someone has gone quiet: at 64
//! cars a few late ticks made every agent list the nodes (a neighbour's link fell silent, the
//! channel's links were late), and the lists themselves made the next ticks late — for minutes,
//! a third of both cores (`fleet soak --followers 64`, profiled with `perf record -a`).
//!
//! So a node is looked up in the list once, and its process is remembered: its pid (iceoryx2's
//! node id is made from it) and its start time in `/proc/PID/stat`. Afterwards a process whose
//! `/proc` entry still has that start time and is not a zombie is alive — a few µs, one small
//! file. Only a node that this fast look finds gone (or has never seen) is asked of the list,
//! which stays the authority: the fast path can say "alive", never "dead". A stopped process is
//! alive on both paths (state `T` is not a death), so a pause is never taken for a death.

use std::collections::HashMap;
use std::sync::Mutex;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeState, NodeView};
use iceoryx2::prelude::CallbackProgression;

use super::Ipc;

/// A process as `/proc` knows it: its pid and its start time (clock ticks since boot), which
/// together name one process for the machine's uptime, whatever pids are reused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Process {
    pid: i32,
    start: u64,
}

impl Process {
    /// The process `pid` as it is now, unless it has ended (gone, or a zombie its parent has not
    /// reaped yet: it holds no lock any more, so iceoryx2 calls its node dead too).
    fn current(pid: i32) -> Option<Self> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The command name, in parentheses, may hold spaces and parentheses: fields are counted
        // after the last ')'. Field 3 is the state, field 22 the start time.
        let rest = stat.get(stat.rfind(')')? + 1..)?;
        let mut fields = rest.split_ascii_whitespace();
        let state = fields.next()?;
        if state == "Z" || state == "X" {
            return None;
        }
        let start = fields.nth(18)?.parse().ok()?;
        Some(Self { pid, start })
    }

    fn is_running(&self) -> bool {
        Self::current(self.pid).is_some_and(|now| now == *self)
    }
}

/// Each node name's process, learnt from the node list; see the module documentation.
#[derive(Debug, Default)]
pub(super) struct Liveness {
    known: Mutex<HashMap<String, Process>>,
}

impl Liveness {
    /// Whether a node called `name` is alive on the bus of `config`: see [`super::Bus::node_alive`].
    pub(super) fn alive(&self, config: &Config, name: &str) -> bool {
        let known = self.known.lock().map(|k| k.get(name).copied());
        if let Ok(Some(p)) = known
            && p.is_running()
        {
            return true;
        }
        self.listed(config, name)
    }

    /// The authoritative answer, from iceoryx2's node list; remembers every live node's process
    /// on the way, so that the next questions about any of them take the fast path.
    fn listed(&self, config: &Config, name: &str) -> bool {
        let mut alive = false;
        let mut seen = Vec::new();
        let listed = Node::<Ipc>::list(config, |state| {
            alive |= match &state {
                NodeState::Alive(view) => match view.details() {
                    Some(d) => {
                        if let Ok(pid) = view.id().pid::<Ipc>()
                            && let Some(p) = Process::current(pid.value())
                        {
                            seen.push((d.name().as_str().to_string(), p));
                        }
                        d.name().as_str() == name
                    }
                    None => true,
                },
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => true,
                NodeState::Dead(_) => false,
            };
            CallbackProgression::Continue
        });
        if let Ok(mut known) = self.known.lock() {
            known.remove(name);
            known.extend(seen);
        }
        alive || listed.is_err()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_is_running_and_keeps_its_start_time() {
        let me = Process::current(std::process::id() as i32).expect("own /proc entry");
        assert!(me.is_running());
        assert!(me.start > 0);
        let other_start = Process {
            start: me.start + 1,
            ..me
        };
        assert!(!other_start.is_running(), "a reused pid is another process");
    }

    #[test]
    fn an_ended_child_is_not_running_even_unreaped() {
        let mut child = std::process::Command::new("true")
            .spawn()
            .expect("spawn true");
        let pid = child.id() as i32;
        // Until it is reaped it is a zombie: ended, though its /proc entry remains.
        for _ in 0..200 {
            if Process::current(pid).is_none() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert_eq!(Process::current(pid), None, "a zombie is not running");
        child.wait().expect("reap");
        assert_eq!(Process::current(pid), None);
    }

    #[test]
    fn a_stopped_process_is_running() {
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .expect("spawn sleep");
        let pid = child.id() as i32;
        let before = Process::current(pid).expect("started");
        unsafe { libc::kill(pid, libc::SIGSTOP) };
        std::thread::sleep(std::time::Duration::from_millis(50));
        assert!(before.is_running(), "a pause is not a death");
        let _ = child.kill();
        let _ = child.wait();
    }
}
