//! `s2es report`: aggregation over hand-made run folders equals hand-computed statistics, and every
//! figure comes out as a real PNG and SVG.

mod support;
use s2es_common::csvfile::CsvWriter;
use s2es_common::records::EpisodeRow;
use std::collections::BTreeMap;
use std::path::Path;
use support::*;

/// A complete run folder with `episodes` rows whose success rate is `rate(episode)`.
fn fake_run(
    dir: &Path,
    algo: &str,
    (size, agents, bombs): (u32, u32, u32),
    seed: u64,
    episodes: u32,
    wall_s: f64,
    rate: impl Fn(u32) -> f64,
    comms: impl Fn(u32) -> u64,
) {
    std::fs::create_dir_all(dir).unwrap();
    let mut csv = CsvWriter::<EpisodeRow>::create(&dir.join("episodes.csv")).unwrap();
    let (mut packets, mut sum_comms) = (0u64, 0u64);
    let rates: Vec<f64> = (0..episodes).map(&rate).collect();
    for e in 0..episodes {
        let c = comms(e);
        packets += c;
        sum_comms += c;
        let row = EpisodeRow {
            episode: e,
            success_rate: rates[e as usize],
            timeouts: agents,
            steps: 30,
            packets: c,
            communications: c,
            elapsed_ms: e as f64 * 10.0,
            ..Default::default()
        };
        csv.row(&row).unwrap();
    }
    drop(csv);
    let last: Vec<f64> = rates.iter().rev().take(1000).copied().collect();
    let s = serde_json::json!({
        "status": "complete", "algo": algo, "agents": agents, "bombs": bombs, "size": size, "seed": seed,
        "transport": "inproc", "episodes_planned": episodes, "episodes_done": episodes, "steps": 30 * episodes,
        "packets": packets, "communications": sum_comms, "coordination": 0,
        "packets_per_episode": packets as f64 / episodes as f64,
        "communications_per_episode": sum_comms as f64 / episodes as f64,
        "success_rate_first_500": 0.0, "success_rate_last_500": 0.0, "success_rate_first_1000": 0.0,
        "success_rate_last_1000": last.iter().sum::<f64>() / last.len() as f64,
        "wall_s": wall_s, "steps_per_s": 1.0
    });
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&s).unwrap()).unwrap();
}

type Curves = BTreeMap<(String, String, u32), (usize, f64, f64, f64, f64)>;

/// curves.csv keyed by (algorithm, metric, block) → (runs, mean, std, ci low, ci high).
fn read_curves(path: &Path) -> (Vec<String>, Curves) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut out = BTreeMap::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        out.insert(
            (f[0].to_string(), f[4].to_string(), f[5].parse().unwrap()),
            (f[8].parse().unwrap(), num(9), num(10), num(11), num(12)),
        );
    }
    (header, out)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn aggregation_over_seeds_equals_the_hand_computation() {
    let dir = Scratch::new("report-stats");
    let sc = (16, 3, 5);
    // Block means of success per seed: block 0 = 0.2, 0.4, 0.6; block 1 = 0.5, 0.5, 0.8.
    let block = [[0.2, 0.5], [0.4, 0.5], [0.6, 0.8]];
    for (k, b) in block.iter().enumerate() {
        let b = *b;
        // Within a block, half the episodes 0.1 above and half 0.1 below the block mean.
        fake_run(
            &dir.path(&format!("runs/iql__16x16_a3_b5/seed_{}", k + 1)),
            "iql",
            sc,
            k as u64 + 1,
            200,
            10.0 * (k + 1) as f64,
            move |e| b[(e / 100) as usize] + if e % 2 == 0 { 0.1 } else { -0.1 },
            move |e| (k as u64 + 1) * (e % 3) as u64,
        );
    }
    fake_run(&dir.path("runs/s2es-q__16x16_a3_b5/seed_1"), "s2es-q", sc, 1, 200, 5.0, |_| 0.25, |_| 4);
    // A failed run is left out.
    fake_run(&dir.path("runs/iql__16x16_a3_b5/seed_4"), "iql", sc, 4, 200, 1.0, |_| 1.0, |_| 0);
    let p = dir.path("runs/iql__16x16_a3_b5/seed_4/summary.json");
    std::fs::write(&p, std::fs::read_to_string(&p).unwrap().replace("\"complete\"", "\"failed\"")).unwrap();

    let o = s2es(&["report", &dir.s("runs")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, curves) = read_curves(&dir.path("runs/report/curves.csv"));
    assert_eq!(
        header,
        [
            "algorithm",
            "size",
            "agents",
            "bombs",
            "metric",
            "block",
            "episode_from",
            "episode_to",
            "runs",
            "mean",
            "std",
            "ci95_low",
            "ci95_high"
        ]
    );
    let t2 = 4.302_652_729_911_275; // t(0.975, 2)
    for (b, vals) in [(0u32, [0.2, 0.4, 0.6]), (1, [0.5, 0.5, 0.8])] {
        let mean = vals.iter().sum::<f64>() / 3.0;
        let std = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        let half = t2 * std / 3f64.sqrt();
        let (n, m, s, lo, hi) = curves[&("iql".to_string(), "success_rate".to_string(), b)];
        assert_eq!(n, 3, "the failed seed is left out");
        assert!(
            close(m, mean) && close(s, std) && close(lo, mean - half) && close(hi, mean + half),
            "block {b}: {m} {s} {lo} {hi} vs {mean} {std} {half}"
        );
    }
    // Block 0: mean 0.4, std 0.2 → CI 0.4 ± 4.302653·0.2/√3 = 0.4 ± 0.4968276.
    let (_, _, s, lo, _) = curves[&("iql".to_string(), "success_rate".to_string(), 0)];
    assert!(close(s, 0.2) && (lo - (0.4 - 0.4968276)).abs() < 1e-7, "{s} {lo}");
    // Communications per episode: seed k sends k·(e mod 3); block 0 mean of e mod 3 over 0..99 is 99/100.
    let per = |k: f64, from: u32| k * (from..from + 100).map(|e| (e % 3) as f64).sum::<f64>() / 100.0;
    let vals = [per(1.0, 0), per(2.0, 0), per(3.0, 0)];
    let (_, m, s, _, _) = curves[&("iql".to_string(), "communications".to_string(), 0)];
    assert!(close(m, vals.iter().sum::<f64>() / 3.0) && close(s, (vals[1] - vals[0]) * 1.0), "{m} {s} {vals:?}");
    // One run: std and CI are nan.
    let (n, m, s, lo, _) = curves[&("s2es-q".to_string(), "success_rate".to_string(), 1)];
    assert!(n == 1 && close(m, 0.25) && s.is_nan() && lo.is_nan());

    let time = std::fs::read_to_string(dir.path("runs/report/compute_time.md")).unwrap();
    assert!(time.contains("| iql | 20.0 ± 10.0 (n=3) |"), "{time}");
    assert!(time.contains("| s2es-q | 5.0 (n=1) |"), "{time}");
    let packets = std::fs::read_to_string(dir.path("runs/report/packets_per_episode.md")).unwrap();
    assert!(packets.contains("| s2es-q | 4.0 (n=1) |"), "{packets}");
    let md = std::fs::read_to_string(dir.path("runs/report/report.md")).unwrap();
    for needle in [
        "curves.csv",
        "success.png",
        "success.svg",
        "communications.png",
        "compute_time.md",
        "packets_per_episode.md",
        "sample standard deviation",
        "Student",
        "seed_4",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle}:\n{md}");
    }
}

/// PNG signature, IHDR size, and a picture that is more than a blank page.
fn assert_png(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}: PNG signature", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}", path.display());
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(w >= 400 && h >= 300, "{}: {w}x{h}", path.display());
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (w, h));
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    let inked = px.iter().filter(|p| p.iter().any(|&c| c < 200)).count();
    let colours: std::collections::HashSet<&[u8]> = px.iter().copied().collect();
    assert!(inked * 100 > px.len(), "{}: almost blank ({inked} of {} pixels)", path.display(), px.len());
    assert!(colours.len() > 20, "{}: {} colours", path.display(), colours.len());
    // Nothing is cut at the image's edges: every title, label and legend lies inside.
    let rgb = &buf[..info.buffer_size()];
    let (x0, x1, y0, y1) = s2es_analysis::plot::ink_bounds(w, rgb, 0..h).unwrap();
    assert!(x0 >= 2 && y0 >= 2 && x1 + 3 <= w && y1 + 3 <= h, "{}: ink at the edge", path.display());
    let (t0, t1, _, _) = s2es_analysis::plot::ink_bounds(w, rgb, 0..40).unwrap();
    assert!(t0 >= 12 && t1 + 12 < w, "{}: the title spans x {t0}..{t1} of {w}", path.display());
    (w, h)
}

fn assert_svg(path: &Path, words: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let body = text.trim_start().trim_start_matches(|c| c != '<');
    assert!(
        body.starts_with("<svg") || body.starts_with("<?xml"),
        "{}: {}",
        path.display(),
        &text[..80.min(text.len())]
    );
    assert!(text.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(text.matches("<text").count() >= 10, "{}: axis labels and titles are text", path.display());
    assert!(
        text.matches("<polyline").count() + text.matches("<path").count() + text.matches("<rect").count() >= 10,
        "{}",
        path.display()
    );
    for w in words {
        assert!(text.contains(w), "{} lacks `{w}`", path.display());
    }
}

#[test]
fn every_figure_is_a_real_png_and_svg() {
    let dir = Scratch::new("report-figures");
    let root = dir.path("runs");
    // Ablation-style scenario with every algorithm, and a scalability family of four tank counts.
    let algos = ["iql", "es-exp-er", "es-aexp-er", "es-exp-sync", "es-aexp-sync-all", "s2es-q", "s2es-h", "etl"];
    for (i, algo) in algos.iter().enumerate() {
        for seed in 1..=3u64 {
            let lift = 0.05 * i as f64 + 0.02 * seed as f64;
            fake_run(
                &root.join(format!("abl/{algo}__16x16_a5_b10/seed_{seed}")),
                algo,
                (16, 5, 10),
                seed,
                500,
                3.0 + seed as f64,
                move |e| (0.1 + lift + e as f64 / 1000.0).min(1.0),
                move |e| if *algo == "iql" { 0 } else { 40 + (e % 7) as u64 + i as u64 },
            );
        }
    }
    for algo in ["s2es-q", "etl"] {
        for n in [5u32, 10, 20, 30] {
            for seed in 1..=3u64 {
                let f = n as f64;
                fake_run(
                    &root.join(format!("scal/{algo}__25x25_a{n}_b10/seed_{seed}")),
                    algo,
                    (25, n, 10),
                    seed,
                    300,
                    f.powf(1.5) * (1.0 + 0.1 * seed as f64),
                    move |_| 0.5 + 0.1 * seed as f64 - f / 100.0,
                    move |_| (f * f) as u64,
                );
            }
        }
    }
    let out = dir.path("report");
    let o = s2es(&["report", &root.display().to_string(), "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let figures = [
        ("success", vec!["success rate", "training episodes", "s2es-q (n=3)"]),
        ("communications", vec!["communications per episode"]),
        ("ablation_fig7_replay_vs_synchronized", vec!["es-exp-er"]),
        ("ablation_fig8_regular_vs_augmented", vec!["es-aexp-sync-all"]),
        ("ablation_fig9_when_to_share", vec!["s2es-h"]),
        ("scalability_25x25_b10", vec!["tanks n", "n^1.50", "n^2.00"]),
        ("performance_profiles", vec!["fraction of runs with success", "s2es-q (n=15)"]),
        ("iqm_curves", vec!["IQM of success rate"]),
    ];
    for (stem, words) in &figures {
        assert_png(&out.join(format!("{stem}.png")));
        assert_svg(&out.join(format!("{stem}.svg")), words);
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for (stem, _) in &figures {
        assert!(
            md.contains(&format!("({stem}.png)")) && md.contains(&format!("({stem}.svg)")),
            "report.md does not link {stem}"
        );
    }
    assert!(md.contains("∝ n^1.50") && md.contains("∝ n^2.00"), "fitted exponents: {md}");
}

/// rliable's statistics on runs of known final success: seeds 1–8 of `hi` score 0.5 + seed/100 in
/// two scenarios, `iql` 0.3 + seed/100 in one of them and 0.555 + seed/100 in the other.
#[test]
fn robust_statistics_equal_the_hand_computation() {
    let dir = Scratch::new("report-robust");
    let root = dir.path("runs");
    for (algo, base) in [("s2es-q", [0.5, 0.5]), ("iql", [0.3, 0.555])] {
        for (k, bombs) in [5u32, 10].iter().enumerate() {
            for seed in 1..=8u64 {
                let v = base[k] + seed as f64 / 100.0;
                fake_run(
                    &root.join(format!("{algo}__16x16_a3_b{bombs}/seed_{seed}")),
                    algo,
                    (16, 3, *bombs),
                    seed,
                    100,
                    1.0,
                    move |_| v,
                    |_| 0,
                );
            }
        }
    }
    let out = dir.path("report");
    let o =
        s2es(&["report", &root.display().to_string(), "--out", &out.display().to_string(), "--bootstrap-reps", "500"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |name: &str| -> Vec<BTreeMap<String, String>> {
        let mut r = csv::Reader::from_path(out.join(name)).unwrap();
        let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        r.records().map(|row| h.iter().cloned().zip(row.unwrap().iter().map(String::from)).collect()).collect()
    };
    let num = |row: &BTreeMap<String, String>, k: &str| row[k].parse::<f64>().unwrap();
    let iqm = read("iqm.csv");
    let of = |m: &str| iqm.iter().find(|r| r["method"] == m).unwrap().clone();
    // s2es-q: 16 scores 0.51…0.58 twice; the middle 8 are 0.53…0.56 twice → 0.545.
    let q = of("s2es-q");
    assert!(close(num(&q, "iqm"), 0.545) && num(&q, "runs") == 16.0 && num(&q, "scenarios") == 2.0, "{q:?}");
    assert!(num(&q, "ci95_low") <= 0.545 && num(&q, "ci95_high") >= 0.545, "{q:?}");
    // iql: 0.31…0.38 and 0.565…0.635; the middle 8 of the 16 are 0.35…0.38 and 0.565…0.595 → 0.4725.
    assert!(close(num(&of("iql"), "iqm"), 0.4725), "{:?}", of("iql"));
    let imp = read("improvement.csv");
    assert_eq!(imp.len(), 1);
    let p = &imp[0];
    // The paper's order puts s2es-q first. Scenario b5: every s2es-q run beats every iql run (1).
    // Scenario b10: 0.5 + i/100 > 0.555 + j/100 iff i ≥ j + 6: (7, 1), (8, 1), (8, 2), 3 of 64 pairs.
    assert_eq!((p["x"].as_str(), p["y"].as_str()), ("s2es-q", "iql"));
    assert!(close(num(p, "p_improvement"), (1.0 + 3.0 / 64.0) / 2.0), "{p:?}");
    assert!(close(num(p, "iqm_difference"), 0.545 - 0.4725), "{p:?}");
    let prof = read("profiles.csv");
    let at = |m: &str, tau: &str| prof.iter().find(|r| r["method"] == m && r["tau"] == tau).map(|r| num(r, "fraction"));
    assert_eq!(at("s2es-q", "0.5"), Some(1.0));
    assert_eq!(at("iql", "0.5"), Some(0.5));
    assert_eq!(at("iql", "0.6"), Some(4.0 / 16.0), "0.605 … 0.635");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Robust statistics (rliable)") && md.contains("500 replicates"), "{md}");
    let bad = s2es(&["report", &root.display().to_string(), "--bootstrap-reps", "5"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn a_folder_without_runs_is_a_usage_error() {
    let dir = Scratch::new("report-empty");
    let o = s2es(&["report", &dir.s("")]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("no complete run"), "{err}");
    assert_eq!(s2es(&["report", &dir.s("nosuch")]).status.code(), Some(2));
}

/// claims.csv as (header, rows of named fields).
fn read_claims(path: &Path) -> (Vec<String>, Vec<BTreeMap<String, String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows =
        r.records().map(|rec| header.iter().cloned().zip(rec.unwrap().iter().map(String::from)).collect()).collect();
    (header, rows)
}

fn p_of(row: &BTreeMap<String, String>, field: &str) -> f64 {
    row[field].parse().unwrap()
}

#[test]
fn claims_are_decided_and_a_missing_algorithm_is_skipped_with_its_reason() {
    let dir = Scratch::new("report-claims");
    let sc = (16, 3, 5);
    // S²ES far above the others from the start; no episode-sharing runs at all.
    for (algo, base) in [("s2es-q", 0.8), ("s2es-h", 0.8), ("iql", 0.2), ("etl", 0.3)] {
        for seed in 1..=4u64 {
            fake_run(
                &dir.path(&format!("runs/{algo}__16x16_a3_b5/seed_{seed}")),
                algo,
                sc,
                seed,
                200,
                10.0,
                move |e| base + 0.02 * seed as f64 + 0.01 * (e % 4) as f64,
                |_| 3,
            );
        }
    }
    std::fs::write(dir.path("preamble.md"), "# The study\n\nHow it was made.\n").unwrap();
    let o = s2es(&["report", &dir.s("runs"), "--preamble", &dir.s("preamble.md")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_claims(&dir.path("runs/report/claims.csv"));
    assert_eq!(header, s2es_analysis::claims_report::CSV_HEADER);
    let here = |r: &&BTreeMap<String, String>| r["scenario"] == "16x16, 3 tanks, 5 mines";
    let find = |cmp: &str| rows.iter().filter(here).find(|r| r["comparison"] == cmp).unwrap_or_else(|| panic!("{cmp}"));
    let higher = find("s2es-q early success > iql early success");
    assert_eq!(higher["verdict"], "holds", "{higher:?}");
    assert_eq!((higher["n_a"].as_str(), higher["n_b"].as_str()), ("4", "4"));
    let effect: f64 = higher["effect"].parse().unwrap();
    assert!((effect - 0.6).abs() < 1e-9 && p_of(higher, "ci95_low") > 0.5, "{higher:?}");
    let (p, p_holm) = (p_of(higher, "p"), p_of(higher, "p_holm"));
    assert!(p < p_holm && p_holm < 0.05, "Holm over the report raises p: {higher:?}");
    let skipped = find("s2es-q converged success > episode-sharing converged success");
    assert_eq!(skipped["verdict"], "skipped");
    assert_eq!(skipped["note"], "no complete runs of episode-sharing on 16x16, 3 tanks, 5 mines");
    // Scenarios and experiments without runs are listed as skipped too, none decided.
    assert!(rows.iter().filter(|r| !here(r)).all(|r| r["verdict"] == "skipped"));
    let md = std::fs::read_to_string(dir.path("runs/report/report.md")).unwrap();
    assert!(md.starts_with("# The study\n\nHow it was made.\n\n# Report of "), "the preamble comes first");
    for needle in [
        "## Claims",
        "first 10 %",
        "last 10 %",
        "Holm",
        "TOST",
        "no complete runs of episode-sharing on 16x16, 3 tanks, 5 mines",
        "| **holds** |",
        "claims.csv",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle}");
    }
}

/// A summary that says complete over an `episodes.csv` cut short is not counted as complete: the run
/// is left out with a warning naming the folder and both counts.
#[test]
fn a_complete_summary_over_cut_records_is_left_out_with_a_warning() {
    let dir = Scratch::new("report-cut");
    let root = dir.path("runs");
    for seed in 1..=2u64 {
        fake_run(&root.join(format!("iql/seed_{seed}")), "iql", (16, 3, 5), seed, 200, 1.0, |_| 0.5, |_| 0);
    }
    let cut = root.join("iql/seed_2/episodes.csv");
    let text = std::fs::read_to_string(&cut).unwrap();
    std::fs::write(&cut, text.lines().take(101).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    let o = s2es(&["report", &root.display().to_string()]);
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{err}");
    assert!(out.contains("1 runs in 1 groups (1 incomplete left out)"), "{out}");
    let warning = err.lines().find(|l| l.starts_with("warning: ")).expect("a warning line");
    assert!(
        warning.contains("seed_2") && warning.contains("100 episode rows") && warning.contains("200 of 200"),
        "{err}"
    );
    let md = std::fs::read_to_string(root.join("report/report.md")).unwrap();
    assert!(md.contains("seed_2: damaged"), "{md}");
}

/// A small scalability family run on both transports: the report sets the processes' growth of the
/// time per episode beside the in-process one, and a seed run on both transports (the same records)
/// counts once everywhere else.
#[test]
fn the_transports_time_growth_is_set_side_by_side_and_a_seed_counts_once() {
    let dir = Scratch::new("report-transports");
    for n in ["2", "3", "4"] {
        for t in ["processes", "inproc"] {
            let args = ["--algo", "s2es-q", "--agents", n, "--bombs", "3", "--episodes", "30", "--seed", "1"];
            run_with(&dir, &format!("{t}/a{n}"), t, &args, std::time::Duration::from_secs(120));
        }
    }
    let out = dir.path("report");
    let o = s2es(&["report", &dir.0.display().to_string(), "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let row = md
        .lines()
        .find(|l| l.starts_with("| s2es-q | 16x16, 3 mines |") && l.contains("ms at n = 4"))
        .unwrap_or_else(|| panic!("no transport row in:\n{md}"));
    let cells: Vec<&str> = row.split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
    assert_eq!(cells.len(), 5, "{row}");
    assert!(cells[2].contains("∝ n^") && cells[3].contains("∝ n^"), "both transports fitted: {row}");
    assert!(cells[4].parse::<f64>().is_ok_and(|r| r > 0.0), "a ratio: {row}");
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    let mut lines = curves.lines();
    let runs = lines.next().unwrap().split(',').position(|h| h == "runs").unwrap();
    assert!(lines.all(|l| l.split(',').nth(runs) == Some("1")), "one seed is one sample:\n{curves}");
}
