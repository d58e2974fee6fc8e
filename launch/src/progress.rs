//! The one progress style of `run`, `experiment` and `bench` (indicatif), drawn on stderr only when it
//! is a terminal: tests, CI and redirected output see plain lines or nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use s2es_common::records::EpisodeRow;
use std::collections::VecDeque;
use std::io::IsTerminal;
use std::time::Instant;

/// elapsed, bar, position of length, what is being done, ETA: the same for every command, short
/// enough for an 80-column terminal.
pub fn style() -> ProgressStyle {
    ProgressStyle::with_template("{elapsed:>4} [{bar:20}] {pos}/{len} {msg} ETA {eta}")
        .expect("the template is valid")
        .progress_chars("#>.")
}

/// A bar of `len` units in the one style; hidden unless `show` and stderr is a terminal.
pub fn bar(len: u64, show: bool) -> ProgressBar {
    let target = if show && std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr_with_hz(4)
    } else {
        ProgressDrawTarget::hidden()
    };
    ProgressBar::with_draw_target(Some(len), target).with_style(style())
}

/// A run's progress: episodes done, recent success rate, steps per second.
pub struct Progress {
    bar: ProgressBar,
    steps: u64,
    recent: VecDeque<f64>,
    started: Instant,
}

impl Progress {
    /// `show`: draw when stderr is a terminal (runs inside a sweep or benchmark pass false).
    pub fn new(total: u32, show: bool) -> Progress {
        Progress {
            bar: bar(total as u64, show),
            steps: 0,
            recent: VecDeque::with_capacity(100),
            started: Instant::now(),
        }
    }

    pub fn episode(&mut self, row: &EpisodeRow) {
        self.steps += row.steps as u64;
        if self.recent.len() == 100 {
            self.recent.pop_front();
        }
        self.recent.push_back(row.success_rate);
        self.bar.inc(1);
        if !self.bar.is_hidden() {
            let rate = self.recent.iter().sum::<f64>() / self.recent.len() as f64;
            let per_s = self.steps as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            self.bar.set_message(format!("episodes, success {rate:.2} (last 100), {per_s:.0} steps/s,"));
        }
    }

    /// Leave the last state on the terminal, and the cursor on a line of its own.
    pub fn finish(&self) {
        if !self.bar.is_hidden() {
            self.bar.abandon();
            eprintln!();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Off a terminal (CI, a redirected stderr) every bar is hidden, whatever the caller asks.
    #[test]
    fn off_a_terminal_nothing_is_drawn() {
        assert_eq!(bar(10, true).is_hidden(), !std::io::stderr().is_terminal());
        assert!(bar(10, false).is_hidden());
        let mut p = Progress::new(3, true);
        for e in 0..3 {
            p.episode(&EpisodeRow { episode: e, success_rate: 1.0, steps: 5, ..Default::default() });
        }
        assert_eq!(p.bar.position(), 3);
        assert_eq!(p.steps, 15);
        p.finish();
    }

    #[test]
    fn the_one_style_renders_every_field() {
        // A template error would panic here rather than on a user's terminal.
        let b = ProgressBar::with_draw_target(Some(4), ProgressDrawTarget::hidden()).with_style(style());
        b.set_position(2);
        b.set_message("runs");
        assert_eq!(b.length(), Some(4));
    }
}
