//! `s2es watch DIR`: a full-screen terminal view of a live or finished run folder, or of a folder of
//! runs (a sweep), refreshed about once a second. It reads only the files a run writes (so it works
//! on every transport and on a copy of a run folder) and writes nothing.

pub mod draw;
pub mod run;
pub mod sweep;

use draw::View;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::path::Path;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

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

/// Why the view could not be shown, or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("cannot start the terminal view: {0}")]
    Start(std::io::Error),
    #[error("terminal: {0}")]
    Terminal(std::io::Error),
}

/// How a run followed by [`follow`] ended: the view's result and the run's own exit status.
pub struct Followed {
    pub view: Result<(), ViewError>,
    pub status: std::io::Result<ExitStatus>,
}

/// Follow `child`, an `s2es run` writing the run folder `out` with its stdout and stderr piped: the view
/// starts once the folder is prepared, the child's output is held while the view is up and printed
/// after, and the child is waited for (`q` leaves the view, not the run).
pub fn follow(mut child: Child, out: &Path) -> Followed {
    // Ctrl-C after the view is left reaches the run, which stops itself and says so: we wait for it.
    // SAFETY: a signal's disposition set to ignore has no memory effects.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_IGN);
    }
    let held = Held::default();
    let threads = [held.forward(child.stdout.take(), false), held.forward(child.stderr.take(), true)];
    // The view starts once the run has prepared its folder (a refused run ends within the first wait).
    let mut target = None;
    loop {
        std::thread::sleep(Duration::from_millis(200));
        if target.is_some() || child.try_wait().ok().flatten().is_some() {
            break;
        }
        let live = s2es_common::records::Summary::read(out)
            .is_some_and(|s| s.status == s2es_common::records::RunStatus::Running);
        target = (live && run::is_run(out)).then(|| Target::open(out).ok()).flatten();
    }
    let view = target.map_or(Ok(()), show);
    held.release();
    let status = child.wait();
    threads.into_iter().for_each(|t| drop(t.join()));
    Followed { view, status }
}

/// A child's output, held in memory while the view owns the terminal.
#[derive(Clone, Default)]
struct Held(std::sync::Arc<std::sync::Mutex<Option<Vec<(bool, Vec<u8>)>>>>);

impl Held {
    fn forward(&self, from: Option<impl std::io::Read + Send + 'static>, err: bool) -> std::thread::JoinHandle<()> {
        let held = self.clone();
        *held.0.lock().expect("not poisoned") = Some(Vec::new());
        std::thread::spawn(move || {
            let Some(mut from) = from else { return };
            let mut buf = [0u8; 8192];
            while let Ok(n @ 1..) = from.read(&mut buf) {
                match held.0.lock().expect("not poisoned").as_mut() {
                    Some(kept) => kept.push((err, buf[..n].to_vec())),
                    None => write_out(err, &buf[..n]),
                }
            }
        })
    }

    /// Print what was held, and pass what comes after straight through.
    fn release(&self) {
        for (err, bytes) in self.0.lock().expect("not poisoned").take().unwrap_or_default() {
            write_out(err, &bytes);
        }
    }
}

fn write_out(err: bool, bytes: &[u8]) {
    use std::io::Write;
    let _ = if err { std::io::stderr().write_all(bytes) } else { std::io::stdout().write_all(bytes) };
}

/// The view in this terminal until `q`.
pub fn show(mut target: Target) -> Result<(), ViewError> {
    target.refresh();
    let mut terminal = ratatui::try_init().map_err(ViewError::Start)?;
    let result = event_loop(&mut terminal, &mut target);
    ratatui::restore();
    result.map_err(ViewError::Terminal)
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
