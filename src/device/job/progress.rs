//! The progress display of the CLI (an indicatif bar on a terminal, a plain line every 5 s
//! otherwise), built only from [`JobEvent`]s, the way any other front end would build its own.

use super::events::JobEvent;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressStyle {
    /// Nothing.
    Quiet,
    /// A plain line on stderr every few seconds.
    Lines,
    /// An indicatif bar on stderr.
    Bar,
}

impl ProgressStyle {
    /// A bar when stderr is a terminal, plain lines otherwise.
    pub fn auto() -> Self {
        if std::io::stderr().is_terminal() {
            ProgressStyle::Bar
        } else {
            ProgressStyle::Lines
        }
    }
}

/// Shows progress on stderr from the job's events.
pub struct Progress {
    style: ProgressStyle,
    bar: Option<indicatif::ProgressBar>,
    last_line: Instant,
    started: Instant,
    total: usize,
    acked: usize,
    state: String,
    /// Cumulative naive seconds after each streamed line (the job model).
    cumulative: Vec<f64>,
    est_seconds: f64,
}

impl Progress {
    /// A display for `cumulative.len()` lines, `est_seconds` long by the planner estimate.
    pub fn new(style: ProgressStyle, cumulative: Vec<f64>, est_seconds: f64) -> Progress {
        let total = cumulative.len();
        let bar = (style == ProgressStyle::Bar).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            let s = indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} {pos}/{len} lines {percent:>3}% {msg}")
                .expect("valid template");
            b.set_style(s);
            b
        });
        Progress {
            style,
            bar,
            last_line: Instant::now(),
            started: Instant::now(),
            total,
            acked: 0,
            state: "Idle".into(),
            cumulative,
            est_seconds,
        }
    }

    /// Time left from the estimate, scaled by how the job is actually going.
    fn time_left(&self, elapsed: f64) -> Option<f64> {
        let total_weight = self.cumulative.last().copied().unwrap_or(0.0);
        if total_weight <= 0.0 {
            return None;
        }
        let done_weight = self.acked.checked_sub(1).map_or(0.0, |i| self.cumulative[i]);
        let frac = (done_weight / total_weight).clamp(0.0, 1.0);
        let mut left = self.est_seconds * (1.0 - frac);
        if frac > 0.05 && elapsed > 2.0 {
            let expected_elapsed = self.est_seconds * frac;
            if expected_elapsed > 0.0 {
                left *= (elapsed / expected_elapsed).clamp(0.2, 5.0);
            }
        }
        Some(left)
    }

    /// Takes in one event.
    pub fn on_event(&mut self, ev: &JobEvent) {
        match ev {
            JobEvent::LineAcked { index, .. } => self.acked = (index + 1).min(self.total),
            JobEvent::Machine { state, .. } => self.state.clone_from(state),
            JobEvent::Finished(_) => return self.finish(),
            _ => return,
        }
        let left = || {
            self.time_left(self.started.elapsed().as_secs_f64()).map(|s| format!(", {s:.0} s left")).unwrap_or_default()
        };
        match self.style {
            ProgressStyle::Quiet => {}
            ProgressStyle::Bar => {
                if let Some(b) = &self.bar {
                    let left = left();
                    b.set_position(self.acked as u64);
                    b.set_message(format!("{}{left}", self.state));
                }
            }
            ProgressStyle::Lines => {
                if self.last_line.elapsed() >= Duration::from_secs(5) {
                    let left = left();
                    self.last_line = Instant::now();
                    let (acked, total) = (self.acked, self.total);
                    let pct = if total == 0 { 100.0 } else { 100.0 * acked as f64 / total as f64 };
                    // Not eprintln!: a closed stderr must not panic in the middle of a job.
                    let _ =
                        writeln!(std::io::stderr(), "send: {acked}/{total} lines ({pct:.0}%), {}{left}", self.state);
                }
            }
        }
    }

    /// Clears the bar.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
