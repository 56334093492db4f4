//! The bundled scale scenarios as real fleets: `scale-16-faults` re-forms optimally after each of
//! its three faults, and `scale-64` meets its `[expect]` and leaves nothing in /dev/shm.
//!
//! Both are the longest tests of the suite per run (16 and 64 agent processes): the first runs
//! the scenario's 20 s whole (three faults at 4, 8 and 12 s; about 25 s wall on 2 idle cores),
//! the second is shortened to 5 s with `--duration` (its criteria are measured from 4 s; about
//! 40 s wall).

use std::collections::BTreeMap;
use std::process::{Command, Stdio};

use pathfinding::matrix::Matrix;
use pathfinding::prelude::kuhn_munkres_min;

use crate::util::{TempDir, bin, describe, root, shm_entries};

/// `fleet run scenarios/<name>.toml --out <name>.mcap [extra…]` in `dir`; returns its stdout and
/// its launcher's pid (the run's iceoryx2 prefix is `fleet<pid>x…`).
fn run(dir: &TempDir, name: &str, extra: &[&str]) -> (String, u32) {
    let file = root().join(format!("scenarios/{name}.toml"));
    let out = format!("{name}.mcap");
    let mut args = vec!["run", file.to_str().unwrap(), "--out", &out];
    args.extend(extra);
    let child = Command::new(bin())
        .args(&args)
        .current_dir(&dir.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fleet");
    let pid = child.id();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", describe(&args, &o));
    (String::from_utf8_lossy(&o.stdout).into_owned(), pid)
}

/// The least Σ ‖p_i − s_j‖² over every assignment: by brute force up to 8 cars, by the
/// Hungarian method (on µm² integers, independently of the agents' tie-breaking) beyond.
fn optimum(p: &[[f64; 2]], s: &[[f64; 2]]) -> f64 {
    let c = |i: usize, j: usize| (p[i][0] - s[j][0]).powi(2) + (p[i][1] - s[j][1]).powi(2);
    let n = p.len();
    if n <= 8 {
        fn best(i: usize, used: &mut Vec<bool>, c: &dyn Fn(usize, usize) -> f64) -> f64 {
            if i == used.len() {
                return 0.0;
            }
            let mut b = f64::INFINITY;
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    b = b.min(c(i, j) + best(i + 1, used, c));
                    used[j] = false;
                }
            }
            b
        }
        return best(0, &mut vec![false; n], &c);
    }
    let w: Vec<i64> = (0..n)
        .flat_map(|i| (0..n).map(move |j| (c(i, j) * 1e12).round() as i64))
        .collect();
    let (_, sigma) = kuhn_munkres_min(&Matrix::from_vec(n, n, w).unwrap());
    sigma.iter().enumerate().map(|(i, &j)| c(i, j)).sum()
}

#[test]
fn scale_16_faults_reforms_optimally_after_each_fault() {
    let dir = TempDir::new("scale16");
    let (stdout, pid) = run(&dir, "scale-16-faults", &[]);
    assert!(stdout.contains("expect: pass"), "{stdout}");
    assert!(shm_entries(&format!("fleet{pid}x")).is_empty());
    let log = crate::util::load_log(&dir.path("scale-16-faults.mcap"));
    // Re-assignments by tick: every car that solved one at a tick.
    let mut by_tick: BTreeMap<u64, Vec<_>> = BTreeMap::new();
    for a in &log.assignments {
        by_tick.entry(a.data.tick).or_default().push(&a.data);
    }
    let onsets = [4.0, 8.0, 12.0];
    let teams = [15, 14, 13];
    assert_eq!(by_tick.len(), 3, "one re-assignment per fault: {by_tick:?}");
    for ((tick, solved), (onset, team)) in by_tick.iter().zip(onsets.iter().zip(teams)) {
        let first = solved[0];
        let t = first.t;
        assert!(
            t > *onset && t < onset + 2.0,
            "re-formed at {t} s, fault at {onset} s"
        );
        // Every healthy car solved it, and all reached the same assignment.
        assert_eq!(solved.len(), team, "tick {tick}");
        assert_eq!(first.vehicles.len(), team);
        for a in solved {
            assert_eq!(a.vehicles, first.vehicles, "tick {tick}");
            assert_eq!(a.assigned_slot, first.assigned_slot, "tick {tick}");
        }
        // Optimal, against an independent solve of the logged positions and slots.
        let p: Vec<[f64; 2]> = first.positions.iter().map(|q| [q.x, q.y]).collect();
        let s: Vec<[f64; 2]> = first.slots.iter().map(|q| [q.x, q.y]).collect();
        let best = optimum(&p, &s);
        assert!(
            (first.cost - best).abs() <= 1e-6 * best.max(1e-3),
            "tick {tick}: cost {} against the optimum {best}",
            first.cost
        );
        let mut slots = first.assigned_slot.clone();
        slots.sort_unstable();
        assert_eq!(slots, (0..team as u32).collect::<Vec<_>>(), "a permutation");
    }
}

/// The brute force and the Hungarian method agree where both apply, so that the 13–15-car
/// checks above stand on the same ground as a brute force would.
#[test]
fn the_two_optimum_solvers_agree_on_eight_cars() {
    let p: Vec<[f64; 2]> = (0..8)
        .map(|i| [(i * 7 % 5) as f64 * 0.9, (i * 3 % 8) as f64 * 0.4])
        .collect();
    let s: Vec<[f64; 2]> = (0..8).map(|i| [i as f64 * 0.5, (i % 3) as f64]).collect();
    let brute = optimum(&p, &s);
    let mut p9 = p.clone();
    let mut s9 = s.clone();
    // A ninth car sitting on its own slot adds nothing: the Hungarian path, same optimum.
    p9.push([50.0, 50.0]);
    s9.push([50.0, 50.0]);
    let hungarian = optimum(&p9, &s9);
    assert!((brute - hungarian).abs() < 1e-9, "{brute} vs {hungarian}");
}

#[test]
fn scale_64_meets_its_criteria_and_leaves_nothing_behind() {
    let dir = TempDir::new("scale64");
    let (stdout, pid) = run(&dir, "scale-64", &["--duration", "5"]);
    assert!(stdout.contains("expect: pass"), "{stdout}");
    assert!(stdout.contains("0 dropped"), "{stdout}");
    let left = shm_entries(&format!("fleet{pid}x"));
    assert!(left.is_empty(), "left behind: {left:?}");
}
