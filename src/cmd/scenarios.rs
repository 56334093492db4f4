//! `fleet scenarios`: the bundled scenarios, one line each.

use crate::bundled;

/// Arguments of `fleet scenarios`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn execute(_: Args) -> anyhow::Result<i32> {
    for (name, text) in bundled::SCENARIOS {
        let path = std::path::PathBuf::from(format!("scenarios/{name}.toml"));
        let desc = plant::Scenario::parse(text, &path)
            .map(|s| s.description)
            .unwrap_or_default();
        let default = if *name == bundled::DEFAULT {
            " (default)"
        } else {
            ""
        };
        println!("{name:<28} {desc}{default}");
    }
    Ok(0)
}
