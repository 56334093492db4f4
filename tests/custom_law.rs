//! A law added out of tree (`examples/custom-law/`, docs/adding-a-law.md route C): the binary
//! `fleet-custom-law`, which is `fleet::main_with` and one law of its own, runs its scenario as
//! a real fleet to its `[expect]`, the log names that law, and no file outside the example
//! names it. The law's name is read from the example's scenario, never written here.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use crate::util::{TempDir, bin, root};

/// The example's folder and its scenario.
const EXAMPLE: &str = "examples/custom-law";

fn scenario_file() -> PathBuf {
    root().join(EXAMPLE).join("scenario.toml")
}

/// The example's scenario: the team's law is the example's law.
fn scenario() -> plant::Scenario {
    plant::Scenario::load(&scenario_file()).expect("the example's scenario loads")
}

/// `fleet-custom-law`, beside the `fleet` under test: `cargo test --workspace` built it (the
/// example is a member of the workspace); a plain `cargo test` builds it here, with the same
/// profile, when it is missing or older than `fleet`.
fn custom_bin() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let fleet = bin();
        let dir = fleet.parent().expect("the fleet binary's directory");
        let exe = dir.join("fleet-custom-law");
        let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        if mtime(&exe).is_none_or(|t| mtime(&fleet).is_some_and(|f| t < f)) {
            let mut cargo = Command::new(std::env::var_os("CARGO").unwrap_or("cargo".into()));
            cargo
                .args(["build", "-p", "fleet-custom-law"])
                .current_dir(root());
            if dir.file_name().is_some_and(|n| n == "release") {
                cargo.arg("--release");
            }
            let out = cargo.output().expect("spawn cargo");
            assert!(
                out.status.success(),
                "cargo build -p fleet-custom-law:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert!(exe.is_file(), "{} is missing", exe.display());
        exe
    })
}

#[test]
fn the_example_binary_runs_its_own_law_to_its_expect() {
    let s = scenario();
    let law = s.control.law.clone();
    assert!(
        agents::control::registry::find(&law).is_none(),
        "`{law}` is a law of the workspace's registry: the example is to add one of its own"
    );
    let dir = TempDir::new("custom-law");
    let file = scenario_file().to_string_lossy().to_string();
    let args = ["run", &file, "--out", "custom.mcap", "--json"];
    let out = Command::new(custom_bin())
        .args(args)
        .current_dir(&dir.0)
        .output()
        .expect("spawn fleet-custom-law");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "fleet-custom-law {}\nstatus: {:?}\n{}\n{stderr}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout)
    );

    // The verdict: stdout is the report alone, `expect: pass` beside it, and the report's numbers
    // meet the scenario's `[expect]` when judged here.
    let report: recorder::Report = serde_json::from_slice(&out.stdout).expect("--json report");
    let fails = recorder::report::check(&report, &s.expect);
    assert!(fails.is_empty(), "expect failed: {fails:?}");
    assert!(stderr.contains("expect: pass"), "{stderr}");
    assert_eq!(
        report.ticks, report.ticks_expected,
        "the log is the whole run"
    );
    let followers = report
        .vehicles
        .iter()
        .filter(|v| v.role == recorder::report::VehicleRole::Follower);
    assert_eq!(followers.clone().count(), s.followers.len());
    assert!(followers.clone().all(|v| !v.excluded));

    // The log's `laws` metadata: each car's law as the scenario gives it, the example's law with
    // its diagnostics and its internals plot.
    let laws = recorder::report::laws_of(&dir.path("custom.mcap"))
        .expect("the log reads")
        .expect("the log has its `laws` metadata");
    for f in &s.followers {
        assert_eq!(
            laws.law_of(f.id),
            Some(s.control_of(f.id).law.as_str()),
            "vehicle {}",
            f.id
        );
    }
    assert!(
        s.vehicle_law.iter().any(|v| v.law != law),
        "the example's team is mixed: one car on a law of the workspace"
    );
    let mine = laws.laws.get(&law).expect("the example's law is described");
    assert!(!mine.diagnostics.is_empty() && !mine.plots.is_empty());
    for p in &mine.plots {
        for (field, _) in &p.series {
            let d = field.strip_prefix("diag.").unwrap_or(field);
            assert!(
                field == "health" || mine.diagnostics.iter().any(|n| n == d),
                "plot `{}` shows `{field}`, not a diagnostic of `{law}`",
                p.title
            );
        }
    }

    // The plain `fleet` does not know the law: it lives in the example binary alone.
    let check = Command::new(bin())
        .args(["check", &file])
        .output()
        .expect("spawn fleet");
    assert_eq!(check.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&check.stderr).contains(&format!("unknown control law `{law}`")),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
}

/// Directories that are not the repository's source: build output, dependencies, the logs and
/// virtual environments a user's runs leave behind.
fn skipped(dir: &Path) -> bool {
    let name = dir
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into());
    [".git", "target", "node_modules", "runs", "__pycache__"].contains(&name.as_str())
        || dir.join("pyvenv.cfg").exists()
}

fn mentions(dir: &Path, word: &[u8], out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            if !skipped(&p) {
                mentions(&p, word, out);
            }
        } else if std::fs::read(&p).is_ok_and(|b| b.windows(word.len()).any(|w| w == word)) {
            out.push(p);
        }
    }
}

#[test]
fn the_example_changes_no_file_of_the_workspace() {
    let law = scenario().control.law;
    let mut found = Vec::new();
    mentions(&root(), law.as_bytes(), &mut found);
    let inside = |p: &Path| p.starts_with(root().join(EXAMPLE));
    assert!(
        found.iter().any(|p| inside(p)),
        "`{law}` is nowhere in {EXAMPLE}: the search is broken"
    );
    let outside: Vec<String> = found
        .iter()
        .filter(|p| !inside(p) && *p != &root().join("docs/adding-a-law.md"))
        .map(|p| p.display().to_string())
        .collect();
    assert!(
        outside.is_empty(),
        "the example's law `{law}` is named outside {EXAMPLE}: a law added through \
         `fleet::main_with` needs no file of the workspace\n{}",
        outside.join("\n")
    );
}
