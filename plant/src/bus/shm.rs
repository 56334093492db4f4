//! What a run leaves on disk, found and removed by the run's iceoryx2 prefix.
//!
//! iceoryx2 keeps a run in two places: its shared-memory segments in the platform's
//! shared-memory directory (`/dev/shm` on Linux, flat), and its service and node bookkeeping
//! under the config's root path (`/tmp/iceoryx2` by default, in `services/` and `nodes/`). Both
//! directories come from iceoryx2 itself — the root from the same config [`Bus::config`] builds a
//! run's nodes from — so a changed root cannot leave a run's files behind unnoticed. Every file
//! and directory of a run starts with its prefix; a prefix of prefixes (`fleet<pid>x`) matches
//! every run of one launcher.

use std::fs;
use std::path::PathBuf;

use super::Bus;

/// The directories a run's files live in: the shared-memory directory (searched flat) and
/// iceoryx2's root path (searched recursively).
fn roots() -> [(PathBuf, bool); 2] {
    let shm = String::from_utf8_lossy(iceoryx2_pal_configuration::SHARED_MEMORY_DIRECTORY);
    let root = Bus::base_config().global.root_path().to_string();
    [(PathBuf::from(&*shm), false), (PathBuf::from(root), true)]
}

/// Every file and directory of iceoryx2's whose name starts with `prefix` (a matching directory
/// is listed, not its contents).
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs: Vec<(PathBuf, bool)> = roots().into();
    while let Some((dir, recurse)) = dirs.pop() {
        let Ok(rd) = fs::read_dir(&dir) else {
            continue;
        };
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(e.path());
            } else if recurse && e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push((e.path(), true));
            }
        }
    }
    out
}

/// How many nodes of the run `prefix` are alive (their process holds them), asked without
/// joining the run; a list that cannot be read counts as one, so that doubt never removes a run
/// under a live process.
pub fn live_nodes(prefix: &str) -> usize {
    use iceoryx2::node::{Node, NodeState};
    use iceoryx2::prelude::CallbackProgression;
    let Ok(config) = Bus::config(prefix) else {
        return 1;
    };
    let mut alive = 0;
    let listed = Node::<super::Ipc>::list(&config, |state| {
        if !matches!(state, NodeState::Dead(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    });
    if listed.is_err() { alive.max(1) } else { alive }
}

/// Remove every [`leftovers`] of `prefix`; returns how many entries went.
///
/// A node's details live in a directory of its own, named by its node id alone
/// (`nodes/<id>/<prefix>node.details`): once its files are gone, the emptied directory goes too,
/// or every run would leave a few behind, and every node list on the machine would scan them.
pub fn remove_leftovers(prefix: &str) -> usize {
    let nodes = PathBuf::from(Bus::base_config().global.root_path().to_string()).join("nodes");
    let mut emptied = Vec::new();
    let removed = leftovers(prefix)
        .into_iter()
        .filter(|p| {
            let is_dir = fs::symlink_metadata(p).is_ok_and(|m| m.is_dir());
            let gone = if is_dir {
                fs::remove_dir_all(p).is_ok()
            } else {
                fs::remove_file(p).is_ok()
            };
            if gone
                && let Some(parent) = p.parent()
                && parent.parent() == Some(nodes.as_path())
            {
                emptied.push(parent.to_path_buf());
            }
            gone
        })
        .count();
    for dir in emptied {
        // Only if empty: a directory that still holds anything is not only this run's.
        let _ = fs::remove_dir(dir);
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_open_run_is_found_and_removed_by_its_prefix() {
        let p = format!("fleettest{}leftovers_", std::process::id());
        let bus = Bus::open(&p, "test", 1).unwrap();
        let ports = bus.ports().unwrap();
        let found = leftovers(&p);
        assert!(found.iter().any(|f| f.starts_with("/dev/shm")), "{found:?}");
        assert!(
            found.iter().any(|f| !f.starts_with("/dev/shm")),
            "{found:?}"
        );
        let node_dir = PathBuf::from(Bus::base_config().global.root_path().to_string())
            .join("nodes")
            .join(bus.node.id().value().to_string());
        assert!(node_dir.is_dir(), "{node_dir:?}");
        // A process killed with its run open leaves exactly this behind.
        std::mem::forget(ports);
        std::mem::forget(bus);
        assert_eq!(remove_leftovers(&p), found.len());
        assert!(leftovers(&p).is_empty());
        assert!(
            !node_dir.exists(),
            "the node's emptied directory stays: {node_dir:?}"
        );
    }
}
