//! The house rules that a reader can check without running anything: no source file over 800
//! lines, and no file that imports one that imports it back. Both are read from the
//! sources, so a new file that breaks them fails here rather than in a reviewer's head.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::util::root;

/// Each crate's source root.
const CRATES: [&str; 6] = [
    "plant/src",
    "agents/src",
    "agents/python/src",
    "channel/src",
    "recorder/src",
    "src",
];

/// Longest a source file may be, its inline tests included.
const MAX_LINES: usize = 800;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file below its crate's source root (`a/b.rs` and `a/b/mod.rs` are
/// `[a, b]`; lib.rs and main.rs are the root).
fn module_of(base: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(base).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|l| l == "mod") || parts == ["lib"] || parts == ["main"] {
        parts.pop();
    }
    parts
}

/// The file that defines the longest prefix of `path` (a module path below `base`).
fn file_of(base: &Path, path: &[String]) -> Option<PathBuf> {
    (1..=path.len()).rev().find_map(|n| {
        let p = path[..n].iter().fold(base.to_path_buf(), |p, s| p.join(s));
        [p.with_extension("rs"), p.join("mod.rs")]
            .into_iter()
            .find(|c| c.is_file())
    })
}

/// The files of its own crate that `file` names through `crate::…` or `super::…` outside its
/// tests.
fn imports(base: &Path, file: &Path) -> BTreeSet<PathBuf> {
    let text = std::fs::read_to_string(file).unwrap();
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let me = module_of(base, file);
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(i) = rest.find(['c', 's']) {
            let tail = &rest[i..];
            let boundary = i == 0
                || !rest[..i]
                    .chars()
                    .next_back()
                    .is_some_and(|c| c.is_alphanumeric() || c == '_');
            let head = ["crate::", "super::"]
                .into_iter()
                .find(|h| boundary && tail.starts_with(h));
            let Some(head) = head else {
                rest = &rest[i + 1..];
                continue;
            };
            let mut path: Vec<String> = Vec::new();
            let mut ups = 0;
            let mut t = tail;
            if head == "crate::" {
                t = &t["crate::".len()..];
            } else {
                while let Some(r) = t.strip_prefix("super::") {
                    ups += 1;
                    t = r;
                }
                path.extend(me[..me.len().saturating_sub(ups)].iter().cloned());
            }
            let segs: Vec<&str> = t
                .split("::")
                .map(|s| {
                    s.split(|c: char| !(c.is_alphanumeric() || c == '_'))
                        .next()
                        .unwrap()
                })
                .take_while(|s| !s.is_empty())
                .collect();
            path.extend(segs.iter().map(|s| s.to_string()));
            if let Some(f) = file_of(base, &path).filter(|f| f != file) {
                out.insert(f);
            }
            rest = &rest[i + head.len()..];
        }
    }
    out
}

#[test]
fn no_source_file_is_longer_than_the_house_allows() {
    let mut long = Vec::new();
    for c in CRATES {
        let mut files = Vec::new();
        rust_files(&root().join(c), &mut files);
        for f in files {
            let n = std::fs::read_to_string(&f).unwrap().lines().count();
            if n > MAX_LINES {
                long.push(format!("{} ({n} lines)", f.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "over {MAX_LINES} lines: split along a seam\n{}",
        long.join("\n")
    );
}

#[test]
fn no_file_imports_one_that_imports_it_back() {
    let (mut circles, mut edges) = (Vec::new(), 0);
    for c in CRATES {
        let base = root().join(c);
        let mut files = Vec::new();
        rust_files(&base, &mut files);
        let graph: BTreeMap<PathBuf, BTreeSet<PathBuf>> = files
            .iter()
            .map(|f| (f.clone(), imports(&base, f)))
            .collect();
        for (a, to) in &graph {
            edges += to.len();
            for b in to {
                if a < b && graph.get(b).is_some_and(|back| back.contains(a)) {
                    circles.push(format!("{} <-> {}", a.display(), b.display()));
                }
            }
        }
    }
    // A reader that found no imports at all would pass anything.
    assert!(
        edges > 50,
        "only {edges} imports found: the reader is broken"
    );
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}
