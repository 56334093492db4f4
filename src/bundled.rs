//! The scenarios that ship inside the binary, so `fleet run ch3-partial-fault` works from any
//! directory. A path to a file on disk always wins over a bundled name.

use std::path::{Path, PathBuf};

/// (name, TOML text).
pub const SCENARIOS: &[(&str, &str)] = &[
    (
        "ch3-formation",
        include_str!("../scenarios/ch3-formation.toml"),
    ),
    (
        "ch3-partial-fault",
        include_str!("../scenarios/ch3-partial-fault.toml"),
    ),
    (
        "ch3-severe-fault",
        include_str!("../scenarios/ch3-severe-fault.toml"),
    ),
    (
        "ch3-reassignment",
        include_str!("../scenarios/ch3-reassignment.toml"),
    ),
    ("ch4-fading", include_str!("../scenarios/ch4-fading.toml")),
    (
        "ch4-fading-faults",
        include_str!("../scenarios/ch4-fading-faults.toml"),
    ),
    (
        "ch5-fading-disturbance",
        include_str!("../scenarios/ch5-fading-disturbance.toml"),
    ),
    ("ch5-figure8", include_str!("../scenarios/ch5-figure8.toml")),
    (
        "scale-16-faults",
        include_str!("../scenarios/scale-16-faults.toml"),
    ),
    ("scale-64", include_str!("../scenarios/scale-64.toml")),
];

/// The default scenario of `fleet run`.
pub const DEFAULT: &str = "ch3-formation";

/// Where a scenario comes from: its text and the path to name in messages.
pub struct Source {
    /// The TOML text.
    pub text: String,
    /// The file (or `scenarios/<name>.toml` for a bundled one).
    pub path: PathBuf,
}

/// Resolve a path or a bundled name.
pub fn resolve(arg: &str) -> Result<Source, plant::ScenarioError> {
    let path = Path::new(arg);
    if path.exists() || arg.contains('/') || arg.ends_with(".toml") {
        let text = read_regular(path).map_err(|source| plant::ScenarioError::Read {
            path: path.into(),
            source,
        })?;
        return Ok(Source {
            text,
            path: path.into(),
        });
    }
    match SCENARIOS.iter().find(|(n, _)| *n == arg) {
        Some((n, text)) => Ok(Source {
            text: text.to_string(),
            path: PathBuf::from(format!("scenarios/{n}.toml")),
        }),
        None => Err(plant::ScenarioError::Read {
            path: path.into(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "no such file, and no bundled scenario of that name (bundled: {})",
                    SCENARIOS
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
        }),
    }
}

/// A scenario file's text: a regular file only, read no further than its size. A device such as
/// `/dev/zero` would otherwise be read until memory runs out, and a FIFO block the open.
fn read_regular(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let m = f.metadata()?;
    if !m.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file: a scenario must be a TOML file",
        ));
    }
    let mut text = String::with_capacity(m.len() as usize);
    f.take(m.len()).read_to_string(&mut text)?;
    Ok(text)
}
