//! The screens drawn against ratatui's test backend, from run folders the tests write with the
//! records' own writers: specific lines and cells, not whole-screen snapshots.

use super::Target;
use super::draw::{View, draw_run, draw_sweep};
use super::run::{RunWatch, block_for};
use super::sweep::SweepWatch;
use ratatui::backend::TestBackend;
use ratatui::style::Color;
use ratatui::{Frame, Terminal};
use s2es_agent::checkpoint::{checkpoint_path, encode_network};
use s2es_agent::learner::Learner;
use s2es_common::Config;
use s2es_common::config::build::ConfigBuilder;
use s2es_common::csvfile::CsvWriter;
use s2es_common::failure::{Failure, What};
use s2es_common::files;
use s2es_common::messages::KnowledgeKind;
use s2es_common::names::WORLD;
use s2es_common::records::{EpisodeRow, RunStatus, RunTotals, Summary, TrafficRow};
use s2es_launch::rundir::RunDir;
use std::path::{Path, PathBuf};

fn scratch(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
    let p = std::env::temp_dir().join(format!("s2es-watch-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn config(seed: u64, episodes: u32) -> Config {
    let mut b = ConfigBuilder::new();
    for s in [format!("run.seed={seed}"), format!("run.episodes={episodes}"), "transport.kind=inproc".into()] {
        b.set(&s).unwrap();
    }
    b.build().unwrap()
}

/// A run folder of `cfg` with `done` episodes (success 0 in the first half, 1 after), tank `i`'s
/// traffic log holding `tank_rows[i]` rows, checkpoints of episode 0 and `done`, and a summary.
fn make_run(dir: &Path, cfg: &Config, done: u32, tank_rows: &[u32], status: RunStatus, error: Option<&str>) {
    drop(RunDir::prepare(dir, cfg, false).unwrap());
    let mut w = CsvWriter::<EpisodeRow>::create(&dir.join(files::EPISODES)).unwrap();
    let mut totals = RunTotals::default();
    for e in 0..done {
        let win = u32::from(e >= done / 2);
        let row = EpisodeRow {
            episode: e,
            successes: 3 * win,
            success_rate: win as f64,
            timeouts: 3 * (1 - win),
            steps: 10,
            packets: 4,
            communications: 4,
            elapsed_ms: e as f64 * 10.0,
            ..Default::default()
        };
        w.row(&row).unwrap();
        totals.add(&row);
    }
    w.flush().unwrap();
    for (i, &n) in tank_rows.iter().enumerate() {
        let mut t = CsvWriter::<TrafficRow>::create(&dir.join(files::traffic(i))).unwrap();
        for e in 0..n {
            let mut row = TrafficRow { episode: e, coord_sent: 10, coord_received: 10, ..Default::default() };
            let k = row.kind_mut(KnowledgeKind::Augmented);
            (k.sent, k.packets, k.deliveries, k.received) = (1, 1 + i as u64, 2, 2);
            t.row(&row).unwrap();
        }
        t.flush().unwrap();
    }
    for i in 0..cfg.run.agents as usize {
        let net = encode_network(Learner::new(cfg, i).network());
        for k in [0, done] {
            let p = checkpoint_path(dir, i, k);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, &net).unwrap();
        }
    }
    // The watch shows a failure's line; who and what do not matter here.
    let failure = error.map(|line| Failure::new(WORLD, What::Other, line, WORLD));
    Summary::new(cfg, status, failure, &totals, 2.0).write(dir).unwrap();
}

/// A run folder made by `make_run` under a fresh scratch folder (`dir`), read once.
fn watched(tag: &str, cfg: &Config, done: u32, rows: &[u32], status: RunStatus, error: Option<&str>) -> RunWatch {
    let dir = scratch(tag);
    make_run(&dir, cfg, done, rows, status, error);
    let mut w = RunWatch::open(&dir).unwrap();
    w.refresh();
    w
}

/// The screen's lines, and the terminal (for cell styles), after one draw.
fn screen(w: u16, h: u16, draw: impl FnOnce(&mut Frame)) -> (Vec<String>, Terminal<TestBackend>) {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(draw).unwrap();
    let buf = t.backend().buffer().clone();
    let lines = (0..h).map(|y| (0..w).map(|x| buf[(x, y)].symbol().to_string()).collect()).collect();
    (lines, t)
}

fn line_with<'a>(lines: &'a [String], what: &str) -> &'a str {
    lines.iter().find(|l| l.contains(what)).unwrap_or_else(|| panic!("no line with {what:?} in\n{}", lines.join("\n")))
}

#[test]
fn a_finished_run_shows_its_status_numbers_tanks_and_greedy_paths() {
    let w = watched("run", &config(7, 200), 200, &[200, 150, 200], RunStatus::Complete, None);
    let dir = PathBuf::from(&w.model.dir);
    let (lines, _) = screen(160, 50, |f| draw_run(f, &w.model, &View::default()));
    assert!(lines[0].starts_with(" s2es-q 16x16 tanks=3 mines=5 seed=7 · inproc · status: complete"), "{}", lines[0]);
    assert!(lines[1].contains("episode 200/200 · ε "), "{}", lines[1]);
    assert!(lines[2].contains("success first 500 0.500, last 500 0.500 · packets/episode 4.00"), "{}", lines[2]);
    assert!(lines[2].contains("tank ends: target 300 mine 0 collision 0 timeout 300"), "{}", lines[2]);
    // Tank 1's log stopped 50 episodes before the world's: marked; the others are not.
    let row = |c: &str| line_with(&lines, &format!("│{c}     ")).to_string();
    assert!(row("1").contains("149") && row("1").contains("SILENT: stopped"), "{}", row("1"));
    assert!(row("0").contains("199") && !row("0").contains("SILENT"), "{}", row("0"));
    let row2 = row("2");
    let cells: Vec<&str> = row2.split_whitespace().collect();
    assert_eq!(&cells[1..9], ["200", "400", "600", "600", "0", "0", "0", "0"], "{row2}");
    // The minefield of the latest checkpoint, played as `s2es show --run` plays it.
    let shown = s2es_analysis::trajectory::show(&dir, 200, None, None).unwrap();
    assert!(line_with(&lines, "greedy paths after episode 200").contains('┐'));
    let reached = shown.lines().last().unwrap().split(" in ").next().unwrap().to_string();
    line_with(&lines, &reached);
    let grid_row = shown.lines().nth(2).unwrap().trim_end().to_string();
    line_with(&lines, &grid_row);
    assert!(line_with(&lines, "blocks of 2 episodes").contains("success rate"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_chosen_tank_is_highlighted_and_detailed() {
    let w = watched("select", &config(3, 40), 40, &[40, 40, 40], RunStatus::Running, None);
    let dir = PathBuf::from(&w.model.dir);
    let (lines, t) = screen(160, 50, |f| draw_run(f, &w.model, &View { selected: 1, help: false }));
    assert!(lines[0].contains("status: running"), "{}", lines[0]);
    let detail = line_with(&lines, " tank 1: coordination sent 400 received 400");
    assert!(detail.contains("augmented: 40 sends, 80 packets, 80 deliveries, 80 received"), "{detail}");
    // Tank 1's start cell in the minefield is drawn in the highlight colour.
    let y = lines.iter().position(|l| l.contains("[1]")).expect("tank 1's start");
    let x = lines[y].find("[1]").unwrap();
    let col = lines[y][..x].chars().count() as u16 + 1;
    assert_eq!(t.backend().buffer()[(col, y as u16)].fg, Color::Yellow);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn torn_rows_are_skipped_and_a_failed_run_names_its_cause() {
    let dir = scratch("torn");
    let cfg = config(1, 100);
    make_run(&dir, &cfg, 30, &[30, 30, 0], RunStatus::Failed, Some("agent_2 is dead (killed by signal 9)"));
    let mut f = std::fs::OpenOptions::new().append(true).open(dir.join(files::EPISODES)).unwrap();
    std::io::Write::write_all(&mut f, b"30,1,x,0,0,0,1,0,0,0,1.0\n31,1,0.5,0,0").unwrap();
    let mut w = RunWatch::open(&dir).unwrap();
    w.refresh();
    assert_eq!(w.model.rows.len(), 30, "the malformed and the cut row are passed over");
    let (lines, _) = screen(120, 40, |f| draw_run(f, &w.model, &View::default()));
    assert!(lines[0].contains("status: failed: agent_2 is dead (killed by signal 9)"), "{}", lines[0]);
    assert!(line_with(&lines, "│2     ").contains("SILENT: no rows"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_small_terminal_is_told_so_and_help_is_drawn_on_top() {
    let w = watched("small", &config(1, 20), 20, &[20, 20, 20], RunStatus::Complete, None);
    let dir = PathBuf::from(&w.model.dir);
    let (lines, _) = screen(70, 20, |f| draw_run(f, &w.model, &View::default()));
    line_with(&lines, "terminal 70x20 is too small: s2es watch needs 80x24");
    let (lines, _) = screen(100, 30, |f| draw_run(f, &w.model, &View { selected: 0, help: true }));
    line_with(&lines, "q: quit (the run goes on)");
    // 100 columns do not hold the 16x16 minefield beside the curves: said in its panel.
    line_with(&lines, "16x16 minefield");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_sweep_shows_its_runs_eta_and_mean_curves() {
    let root = scratch("sweep");
    let group = root.join("s2es-q__16x16_a3_b5");
    for seed in [1, 2] {
        make_run(&group.join(format!("seed_{seed}")), &config(seed, 40), 40, &[40; 3], RunStatus::Complete, None);
    }
    make_run(&group.join("seed_3"), &config(3, 40), 10, &[10; 3], RunStatus::Failed, Some("agent_1 is dead"));
    make_run(&group.join("seed_4"), &config(4, 40), 20, &[20; 3], RunStatus::Running, None);
    let Ok(Target::Sweep(_)) = Target::open(&root) else { panic!("a sweep folder") };
    let mut w = SweepWatch::open(&root);
    w.refresh();
    let rate = 20.0 / (190.0 / 1e3);
    assert_eq!(w.model.eta_s(), Some(20.0 / rate), "20 episodes left at 20 per 190 ms");
    let (lines, _) = screen(140, 40, |f| draw_sweep(f, &w.model, &View::default()));
    assert!(lines[1].contains("2 complete · 1 running · 1 failed · ETA 0s for the runs under way"), "{}", lines[1]);
    line_with(&lines, "s2es-q__16x16_a3_b5/seed_4  20/40");
    line_with(&lines, "s2es-q__16x16_a3_b5/seed_3: agent_1 is dead");
    line_with(&lines, "mean success rate on 16x16, 3 tanks, 5 mines (scenario 1/1), blocks of 1");
    line_with(&lines, "s2es-q (n=2)");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_folder_without_runs_is_refused() {
    let dir = scratch("empty");
    let Err(e) = Target::open(&dir) else { panic!("an empty folder is no run") };
    assert!(e.ends_with("is not a run folder (no summary.json and config.toml) and holds none"), "{e}");
    assert!(Target::open(&dir.join("absent")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn blocks_are_one_two_five_numbers() {
    assert_eq!([1, 100, 101, 250, 30_000, 1_000_000].map(block_for), [1, 1, 2, 5, 500, 10_000]);
}
