//! `s2es watch DIR`: a full-screen terminal view of a live or finished run folder, or of a folder of
//! runs (a sweep), refreshed about once a second. It reads only the files a run writes (so it works
//! on every transport and on a copy of a run folder) and writes nothing.

pub mod draw;
pub mod run;
pub mod sweep;

use crate::exit::{failed, usage};
use draw::View;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// `s2es watch`.
#[derive(clap::Args)]
pub struct WatchArgs {
    /// A run folder, or a folder holding run folders at any depth (a sweep).
    pub dir: PathBuf,
}

/// How often the files are read again.
const REFRESH: Duration = Duration::from_secs(1);

/// What is watched.
pub enum Target {
    Run(Box<run::RunWatch>),
    Sweep(sweep::SweepWatch),
}

impl Target {
    /// A run folder, else a folder with run folders below it; anything else is refused in one line.
    pub fn open(dir: &Path) -> Result<Target, String> {
        if !dir.is_dir() {
            return Err(format!("{} is not a folder", dir.display()));
        }
        if run::is_run(dir) {
            return run::RunWatch::open(dir).map(|w| Target::Run(Box::new(w)));
        }
        if sweep::has_runs(dir) {
            return Ok(Target::Sweep(sweep::SweepWatch::open(dir)));
        }
        Err(format!("{} is not a run folder (no summary.json and config.toml) and holds none", dir.display()))
    }

    pub fn refresh(&mut self) {
        match self {
            Target::Run(w) => w.refresh(),
            Target::Sweep(w) => w.refresh(),
        }
    }

    pub fn draw(&self, f: &mut ratatui::Frame, v: &View) {
        match self {
            Target::Run(w) => draw::draw_run(f, &w.model, v),
            Target::Sweep(w) => draw::draw_sweep(f, &w.model, v),
        }
    }

    /// How many things ←/→ choose among: tanks, or scenarios with curves.
    fn choices(&self) -> usize {
        match self {
            Target::Run(w) => w.model.tanks.len(),
            Target::Sweep(w) => w.model.curves.len(),
        }
    }
}

pub fn watch_main(args: WatchArgs) -> i32 {
    let mut target = match Target::open(&args.dir) {
        Ok(t) => t,
        Err(e) => return usage(e),
    };
    if !std::io::stdout().is_terminal() {
        return usage("s2es watch draws on a terminal, and stdout is not one");
    }
    target.refresh();
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => return failed(format!("cannot start the terminal view: {e}")),
    };
    let result = event_loop(&mut terminal, &mut target);
    ratatui::restore();
    match result {
        Ok(()) => 0,
        Err(e) => failed(format!("terminal: {e}")),
    }
}

/// Draw, wait for a key at most until the next refresh, repeat until `q` (or Ctrl-C).
fn event_loop(terminal: &mut ratatui::DefaultTerminal, target: &mut Target) -> std::io::Result<()> {
    let mut view = View::default();
    let mut read_at = Instant::now();
    loop {
        if read_at.elapsed() >= REFRESH {
            target.refresh();
            read_at = Instant::now();
        }
        terminal.draw(|f| target.draw(f, &view))?;
        if !event::poll(REFRESH.saturating_sub(read_at.elapsed()))? {
            continue;
        }
        let Event::Key(k) = event::read()? else { continue };
        if k.kind != KeyEventKind::Press {
            continue;
        }
        let n = target.choices().max(1);
        match k.code {
            KeyCode::Char('q') => return Ok(()),
            KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => return Ok(()),
            KeyCode::Left => view.selected = (view.selected + n - 1) % n,
            KeyCode::Right => view.selected = (view.selected + 1) % n,
            KeyCode::Char('?') => view.help = !view.help,
            KeyCode::Esc => view.help = false,
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests;
