//! Progress on a terminal: episodes done, recent success rate, steps per second, ETA. Quiet when
//! stderr is not a terminal.

use s2es_common::records::EpisodeRow;
use std::collections::VecDeque;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub struct Progress {
    total: u32,
    done: u32,
    steps: u64,
    recent: VecDeque<f64>,
    started: Instant,
    last_draw: Instant,
    on_terminal: bool,
}

impl Progress {
    /// `show`: draw on stderr when it is a terminal (runs inside a sweep or benchmark pass false).
    pub fn new(total: u32, show: bool) -> Progress {
        let now = Instant::now();
        Progress {
            total,
            done: 0,
            steps: 0,
            recent: VecDeque::with_capacity(100),
            started: now,
            last_draw: now,
            on_terminal: show && std::io::stderr().is_terminal(),
        }
    }

    pub fn episode(&mut self, row: &EpisodeRow) {
        self.done += 1;
        self.steps += row.steps as u64;
        if self.recent.len() == 100 {
            self.recent.pop_front();
        }
        self.recent.push_back(row.success_rate);
        if self.on_terminal && self.last_draw.elapsed() > Duration::from_millis(200) {
            self.draw();
            self.last_draw = Instant::now();
        }
    }

    fn draw(&self) {
        let secs = self.started.elapsed().as_secs_f64();
        let rate = self.recent.iter().sum::<f64>() / self.recent.len().max(1) as f64;
        let eta = if self.done > 0 { secs / self.done as f64 * (self.total - self.done) as f64 } else { 0.0 };
        eprint!(
            "\r{}/{} episodes  success(last 100) {:.2}  {:.0} steps/s  ETA {:.0} s   ",
            self.done,
            self.total,
            rate,
            self.steps as f64 / secs.max(1e-9),
            eta
        );
        let _ = std::io::stderr().flush();
    }

    pub fn finish(&self) {
        if self.on_terminal && self.done > 0 {
            self.draw();
            eprintln!();
        }
    }
}
