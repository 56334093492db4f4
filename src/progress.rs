//! The progress bar of `fleet run` on a terminal: simulated time, ticks per second and the
//! speed against real time, read from the tick the plant keeps in a file of the run directory
//! (`fleet plant --progress`). Nothing of it is shown when the output is not a terminal
//! ([`wanted`]): scripts and logs get the plain output alone.

use std::os::unix::fs::FileExt;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use plant::Scenario;

/// How often the bar is redrawn.
const REDRAW_EVERY: Duration = Duration::from_millis(100);

/// Whether `fleet run` shows its progress bar: only when both stdout and stderr are terminals
/// (the bar is drawn on stderr; a redirected stdout means a script is reading) and the report is
/// not asked for as JSON.
pub fn wanted(stdout_tty: bool, stderr_tty: bool, json: bool) -> bool {
    stdout_tty && stderr_tty && !json
}

/// [`wanted`] for this process's own stdout and stderr.
pub fn wanted_here(json: bool) -> bool {
    use std::io::IsTerminal;
    wanted(
        std::io::stdout().is_terminal(),
        std::io::stderr().is_terminal(),
        json,
    )
}

/// The bar of one run.
pub struct Progress {
    bar: indicatif::ProgressBar,
    file: PathBuf,
    period_s: f64,
    /// The first tick seen under way, and when: the rate is the plant's, start-up left out.
    origin: Option<(u64, Instant)>,
    drawn: Instant,
}

impl Progress {
    /// A bar for `s`, whose plant writes the tick under way into `file`.
    pub fn new(s: &Scenario, file: PathBuf) -> Self {
        let bar = indicatif::ProgressBar::new(s.ticks());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let now = Instant::now();
        Self {
            bar,
            file,
            period_s: s.timing.control_period_s,
            origin: None,
            drawn: now - REDRAW_EVERY,
        }
    }

    /// Redraw, at most every [`REDRAW_EVERY`].
    pub fn update(&mut self) {
        if self.drawn.elapsed() < REDRAW_EVERY {
            return;
        }
        self.drawn = Instant::now();
        let mut b = [0u8; 8];
        let Ok(f) = std::fs::File::open(&self.file) else {
            return;
        };
        if f.read_exact_at(&mut b, 0).is_err() {
            return;
        }
        let k = u64::from_le_bytes(b);
        let (k0, t0) = *self.origin.get_or_insert((k, Instant::now()));
        self.bar.set_position(k);
        self.bar
            .set_message(line(k, k - k0, self.period_s, t0.elapsed()));
    }

    /// Take the bar off the terminal.
    pub fn finish(self) {
        self.bar.finish_and_clear();
    }
}

/// "t = 12.30 s  18200 ticks/s  ×18.2 real time" at tick `k` of `period_s`, `done` ticks of
/// them in `wall`.
pub fn line(k: u64, done: u64, period_s: f64, wall: Duration) -> String {
    let w = wall.as_secs_f64().max(1e-9);
    let rate = done as f64 / w;
    format!(
        "t = {:.2} s  {rate:.0} ticks/s  ×{:.1} real time",
        k as f64 * period_s,
        rate * period_s
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shown_only_on_a_terminal_and_not_for_json() {
        assert!(wanted(true, true, false));
        assert!(!wanted(false, true, false), "stdout piped");
        assert!(!wanted(true, false, false), "stderr redirected");
        assert!(!wanted(false, false, false));
        assert!(!wanted(true, true, true), "--json");
    }

    #[test]
    fn the_line_gives_sim_time_rate_and_speed() {
        assert_eq!(
            line(30_000, 20_000, 0.001, Duration::from_secs(2)),
            "t = 30.00 s  10000 ticks/s  ×10.0 real time"
        );
    }
}
