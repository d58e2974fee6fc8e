//! The CSV records through the csv crate keep the bytes the hand-written formatter gave them: the
//! files of real runs, every row re-rendered with the old format (kept here as the reference), are
//! equal byte for byte, and read back to the same values.

mod support;
use s2es_common::records::EpisodeRow;
use support::*;

/// `episodes.csv` as the records were written before the csv crate: `{}` for every number and
/// `{:.3}` for `elapsed_ms`, one `\n` per row.
fn old_episodes_csv(rows: &[EpisodeRow]) -> String {
    let mut s = String::from(
        "episode,successes,success_rate,mines,collisions,timeouts,steps,packets,communications,coordination,elapsed_ms\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{:.3}\n",
            r.episode,
            r.successes,
            r.success_rate,
            r.mines,
            r.collisions,
            r.timeouts,
            r.steps,
            r.packets,
            r.communications,
            r.coordination,
            r.elapsed_ms
        ));
    }
    s
}

/// A traffic log as before: the same header, every field an integer printed with `{}`.
fn old_traffic_csv(text: &str) -> String {
    let mut lines = text.lines();
    let mut s = format!("{}\n", lines.next().expect("a header"));
    for l in lines {
        let values: Vec<u64> = l.split(',').map(|f| f.parse().expect("an integer field")).collect();
        s.push_str(&values.iter().map(u64::to_string).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s
}

#[test]
fn real_runs_write_the_bytes_of_the_old_formatter() {
    let dir = Scratch::new("csvbytes");
    // Every kind of knowledge: augmented with Q, regular, advice (inquiries and answers), episodes.
    for algo in ["s2es-q", "es-exp-sync", "etl", "episode-sharing"] {
        let out = dir.s(algo);
        let args = ["run", "--transport", "inproc", "--algo", algo, "--agents", "3", "--episodes", "60", "--seed", "7"];
        let o = s2es(&[&args[..], &["--out", &out]].concat());
        assert!(o.status.success(), "{algo}: {}", String::from_utf8_lossy(&o.stderr));
        let run = dir.path(algo);
        let bytes = std::fs::read(run.join("episodes.csv")).unwrap();
        let rows = EpisodeRow::read_all(&bytes);
        assert_eq!(rows.len(), 60, "{algo}");
        assert!(rows.iter().any(|r| r.success_rate > 0.0 && r.success_rate < 1.0), "{algo}: a fractional rate");
        assert_eq!(String::from_utf8(bytes).unwrap(), old_episodes_csv(&rows), "{algo}: episodes.csv");
        let s = summary(&run);
        let packets: u64 = rows.iter().map(|r| r.packets).sum();
        assert_eq!(s["packets"].as_u64(), Some(packets), "{algo}: the rows read back are the run's");
        for i in 0..3 {
            let text = std::fs::read_to_string(run.join(format!("traffic/agent_{i}.csv"))).unwrap();
            assert_eq!(text.lines().count(), 61, "{algo}: agent_{i}");
            assert_eq!(text, old_traffic_csv(&text), "{algo}: traffic/agent_{i}.csv");
        }
    }
}
