//! One identity per process: a second process claiming a tank of a live run is refused in one line
//! before it opens anything, whatever the transport (issue 21, part 2).

mod support;

use s2es_common::runlock::RunLock;
use std::process::Command;
use support::{Scratch, bin_dir, s2es};

#[test]
fn a_second_tank_1_is_refused_in_one_line_and_touches_nothing() {
    let tmp = Scratch::new("second-tank");
    let run = tmp.path("run");
    let out =
        s2es(&["run", "--prepare-only", "--agents", "2", "--episodes", "3", "--seed", "1", "--out", &tmp.s("run")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let transports: &[&str] = if cfg!(feature = "zenoh") { &["iceoryx2", "zenoh"] } else { &["iceoryx2"] };
    let mut was = "iceoryx2";
    for &transport in transports {
        // The live tank 1 of the run holds its lock (here the test stands in for it).
        let live = RunLock::tank(&run, 1).expect("the first agent_1's lock");
        let config = run.join("config.toml");
        let text = std::fs::read_to_string(&config).unwrap();
        let (from, to) = (format!("kind = \"{was}\""), format!("kind = \"{transport}\""));
        assert!(text.contains(&from), "{text}");
        std::fs::write(&config, text.replacen(&from, &to, 1)).unwrap();
        was = transport;
        let second = Command::new(bin_dir().join("agent"))
            .args(["--run", &tmp.s("run"), "--id", "1"])
            .output()
            .expect("agent runs");
        let err = String::from_utf8_lossy(&second.stderr);
        assert_eq!(second.status.code(), Some(1), "{transport}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{transport}: one line: {err}");
        assert!(err.contains("a second agent_1 tried to join"), "{transport}: {err}");
        for f in ["traffic/agent_1.csv", "traffic/agent_1.csv.gz", "logs/agent_1.log"] {
            assert!(!run.join(f).exists(), "{transport}: the refused tank wrote {f}");
        }
        drop(live);
    }
}
