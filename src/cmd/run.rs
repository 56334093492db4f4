//! `fleet run [SCENARIO]`: run a scenario as real processes, write the Foxglove layout beside its
//! log, and print its report (a table, or `--json`), its `[expect]` verdict and the log's path.
//! With `--live` the run is served to Foxglove as it goes (`recorder::live`); on a terminal it
//! shows a progress bar (`crate::progress`).

use std::path::PathBuf;

use crate::cmd::scenario_args::OneRunArgs;
use crate::launch;

/// Arguments of `fleet run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub run: OneRunArgs,
    /// Where to write the MCAP log (default: runs/<scenario>-seed<seed>.mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pace the fleet at wall-clock speed.
    #[arg(long)]
    pub realtime: bool,
    /// Serve the running fleet to Foxglove (WebSocket protocol, `foxglove.websocket.v1`) at
    /// ADDR, default 127.0.0.1:8765: loopback, this machine only. Naming another address (e.g.
    /// 0.0.0.0:8765) lets anyone who reaches it watch the run, unauthenticated and unencrypted.
    /// In Foxglove: Open connection → Foxglove WebSocket → ws://ADDR. Pairs with --realtime;
    /// a slow or stalled viewer loses messages, never slows the run.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = recorder::live::DEFAULT_ADDR)]
    pub live: Option<std::net::SocketAddr>,
    /// Run the chapter's nominal law: fault tolerance and fading compensation off.
    #[arg(long)]
    pub baseline: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Permission bits of the log and its layout, octal (default 600: the owner's alone; e.g.
    /// 640 to share them with the group).
    #[arg(long, value_name = "OCTAL", value_parser = crate::outlog::parse_mode)]
    pub log_mode: Option<u32>,
    /// Keep the run directory (each process's stderr) in the temp dir.
    #[arg(long, hide = true)]
    pub keep_run_dir: bool,
}

pub fn execute(a: Args) -> anyhow::Result<i32> {
    let scenario = a.run.load(a.baseline)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let suffix = if scenario.control.baseline {
            "-baseline"
        } else {
            ""
        };
        PathBuf::from(format!(
            "runs/{}{}-seed{}.mcap",
            scenario.name, suffix, scenario.seed
        ))
    });
    let opts = launch::LaunchOptions {
        realtime: a.realtime,
        keep_run_dir: a.keep_run_dir,
        quiet: false,
        log_mode: a.log_mode,
        live: a.live,
        progress: crate::progress::wanted_here(a.json),
    };
    if let Some(addr) = a.live {
        eprintln!(
            "fleet: live view on ws://{addr} (Foxglove: Open connection → Foxglove WebSocket)"
        );
    }
    let finished = launch::launch(&scenario, &out, &opts)?;
    // Also when the run was interrupted (Ctrl-C is how a watched run usually ends).
    if let Some(l) = &finished.live {
        eprintln!("fleet: {}", l.line());
    }
    // A failed law is the user's result to see: the report first, then its exit status.
    let law_failed = finished.failure.is_none()
        && finished.signal.is_none()
        && !finished.law_failures.is_empty();
    if !law_failed {
        launch::outcome(&finished)?;
    }
    for c in &finished.casualties {
        eprintln!("fleet: note: {c}; the log names it on /events");
    }
    if let crate::outlog::Held::Finished { dropped, .. } = finished.held
        && dropped > 0
    {
        eprintln!(
            "fleet: note: the log lacks {dropped} messages of the ticks it holds (see `recorder` on /events)"
        );
    }
    let layout = crate::cmd::layout::path_for(&out);
    crate::cmd::layout::write(&scenario, &finished.laws, &layout)?;
    // The layout says what the scenario is: it gets the log's mode.
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = opts.log_mode.unwrap_or(recorder::logfile::PRIVATE);
        std::fs::set_permissions(&layout, std::fs::Permissions::from_mode(mode))?;
    }
    let report = recorder::report::report(&out)?;
    let verdict = scenario
        .expect
        .has_criteria()
        .then(|| recorder::report::check(&report, &scenario.expect));
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        // stdout stays the report alone, for scripts; the verdict goes beside it.
        if let Some(v) = &verdict {
            eprint!("{}", verdict_text(v));
        }
    } else {
        print!("{}", recorder::report::table(&report));
        if let Some(v) = &verdict {
            print!("{}", verdict_text(v));
        }
        // What the log holds, which `launch::outcome` has checked is every tick of the run.
        let ticks = finished.held.ticks().unwrap_or(0);
        let rate = ticks as f64 / finished.wall.as_secs_f64();
        println!(
            "log: {}  ({} ticks in {:.1} s wall, {:.0} ticks/s)",
            out.display(),
            ticks,
            finished.wall.as_secs_f64(),
            rate
        );
        println!(
            "layout: {}  (Foxglove: open the log, then Layouts → Import from file)",
            layout.display()
        );
    }
    if law_failed {
        launch::outcome(&finished)?;
    }
    Ok(0)
}

/// The scenario's `[expect]` verdict after the table: `expect: pass`, or each failed criterion.
fn verdict_text(fails: &[String]) -> String {
    if fails.is_empty() {
        "expect: pass\n".to_string()
    } else {
        let mut s = format!("expect: FAIL ({} criteria)\n", fails.len());
        for f in fails {
            s.push_str(&format!("  {f}\n"));
        }
        s
    }
}
