//! Progress bars that also work in log files.
//!
//! indicatif draws nothing when stderr is not a terminal, so a long run
//! started with `nohup … > log 2>&1` would be silent for an hour. There the
//! bar is drawn instead as a plain line at most every [`LOG_EVERY`], which a
//! log keeps and `tail` shows.

use indicatif::{ProgressBar, ProgressDrawTarget, TermLike};
use std::io::{self, IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How often a bar writes its line to a non-terminal stderr.
pub const LOG_EVERY: Duration = Duration::from_secs(30);

/// A bar of `len` steps: drawn in place on a terminal, as a line every
/// [`LOG_EVERY`] otherwise.
pub fn bar(len: u64) -> ProgressBar {
    ProgressBar::with_draw_target(Some(len), draw_target())
}

/// Where a visible bar draws: stderr in place on a terminal, a line every
/// [`LOG_EVERY`] otherwise.
fn draw_target() -> ProgressDrawTarget {
    if io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::term_like(Box::new(LogLines::new(LOG_EVERY)))
    }
}

/// A bar of `len` steps, or a hidden one when `quiet`.
pub fn bar_unless(quiet: bool, len: u64) -> ProgressBar {
    if quiet { ProgressBar::hidden() } else { bar(len) }
}

/// [`bar_unless`] for a run that resumes at `pos` of `len`: the bar starts
/// there, and its rate and ETA count only the steps made from then on (set
/// after the bar was created, the resumed steps would read as one jump in no
/// time: a first line of billions of samples per second).
pub fn bar_from(quiet: bool, len: u64, pos: u64) -> ProgressBar {
    let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    b.set_position(pos.min(len));
    // Records the position with the rate estimator, then restarts its clock
    // (it keeps the recorded position as its baseline).
    b.tick();
    b.reset_eta();
    if !quiet {
        b.set_draw_target(draw_target());
    }
    b
}

/// Prints `msg` above `bar`, or to stderr when the bar is hidden
/// (`--quiet` hides the bar, not what a run reports along the way).
pub fn println(bar: &ProgressBar, msg: String) {
    if bar.is_hidden() {
        eprintln!("{msg}");
    } else {
        bar.println(msg);
    }
}

/// A "terminal" that writes a redraw as one stderr line, at most once per
/// period (the first redraw always shows; the commands print their own
/// summary line when they finish).
#[derive(Debug)]
struct LogLines {
    every: Duration,
    last: Mutex<Option<Instant>>,
}

impl LogLines {
    fn new(every: Duration) -> Self {
        Self {
            every,
            last: Mutex::new(None),
        }
    }

    fn due(&self) -> bool {
        let Ok(mut last) = self.last.lock() else {
            return false;
        };
        let now = Instant::now();
        match *last {
            Some(t) if now.duration_since(t) < self.every => false,
            _ => {
                *last = Some(now);
                true
            }
        }
    }

    fn line(&self, s: &str) -> io::Result<()> {
        let s = s.trim_end();
        if s.is_empty() || !self.due() {
            return Ok(());
        }
        writeln!(io::stderr(), "{s}")
    }
}

impl TermLike for LogLines {
    fn width(&self) -> u16 {
        120
    }
    fn move_cursor_up(&self, _n: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _n: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _n: usize) -> io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _n: usize) -> io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> io::Result<()> {
        self.line(s)
    }
    fn write_str(&self, s: &str) -> io::Result<()> {
        self.line(s)
    }
    fn clear_line(&self) -> io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> io::Result<()> {
        io::stderr().flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_bar_counts_only_new_steps() {
        let b = bar_from(true, 1_000_000, 500_000);
        assert_eq!(b.position(), 500_000);
        std::thread::sleep(Duration::from_millis(20));
        b.set_position(500_010);
        b.tick();
        // 10 steps in ~20 ms: ~500/s. Counting the resumed 500k steps would
        // read as millions per second.
        let rate = b.per_sec();
        assert!(rate > 0.0 && rate < 10_000.0, "rate {rate}");
    }

    #[test]
    fn lines_are_rate_limited() {
        let t = LogLines::new(Duration::from_secs(3600));
        assert!(t.due(), "the first redraw shows");
        assert!(!t.due(), "a redraw within the period does not");
        let t = LogLines::new(Duration::ZERO);
        assert!(t.due() && t.due(), "with no period every redraw shows");
    }
}
