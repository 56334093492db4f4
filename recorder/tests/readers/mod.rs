//! The official readers the tests check logs with, as `tests/run.sh` installs them.

#![allow(dead_code)]

use std::path::Path;

/// The test tool `tests/run.sh` installs at `rel` (under the workspace root) or names in `var`.
pub fn test_tool(var: &str, rel: &str) -> std::path::PathBuf {
    let p = std::env::var_os(var)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel));
    assert!(
        p.exists(),
        "{} is missing: run the tests with `bash tests/run.sh`, which installs the MCAP readers",
        p.display()
    );
    p
}

/// Run a reader; its stdout, or a failure that shows what it printed.
pub fn stdout_of(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{cmd:?}: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// `@mcap/core`'s indexed reader, the one Foxglove is built on, over the whole file
/// (`tests/foxglove/check-mcap.mjs --strict-schemas`): its one-line JSON report.
pub fn mcap_core(path: &Path) -> String {
    let node = test_tool("FLEET_TEST_NODE", "tests/foxglove");
    stdout_of(
        std::process::Command::new("node")
            .arg(node.join("check-mcap.mjs"))
            .arg("--strict-schemas")
            .arg(path),
    )
}
