//! The largest runs the tests make: 128 tank processes (and the world) over iceoryx2, twice the 64 the
//! protocol once capped a run at, alone in its test binary so it has the machine to itself. Knowledge is
//! conserved (every experience a tank published reached all 127 peers, and the peers received exactly
//! that many), and the run writes the records of the same run in one process.

mod support;

use std::time::Duration;
use support::*;

#[test]
fn a_hundred_and_twenty_eight_tank_processes_conserve_knowledge_and_write_the_in_process_records() {
    let n = 128;
    let dir = Scratch::new("scale128");
    let args = ["--algo", "es-aexp-sync-all", "--agents", "128", "--bombs", "3", "--episodes", "2", "--seed", "5"];
    let run = run_with(&dir, "run", "iceoryx2", &args, Duration::from_secs(300));
    assert_eq!(summary(&run)["status"], "complete");
    let (mut sent, mut deliveries, mut received) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let t = csv_without_timing(&run.join(format!("traffic/agent_{i}.csv")));
        sent += column(&t, "augmented_sent").iter().sum::<f64>();
        deliveries += column(&t, "augmented_deliveries").iter().sum::<f64>();
        received += column(&t, "augmented_received").iter().sum::<f64>();
    }
    let episodes = csv_without_timing(&run.join("episodes.csv"));
    assert!(sent > 0.0, "every tank shares every step");
    assert_eq!(sent, column(&episodes, "communications").iter().sum::<f64>(), "the world counted every send");
    assert_eq!(deliveries, sent * (n - 1) as f64, "each send reached all peers");
    assert_eq!(received, deliveries, "and each peer received it");
    assert_no_shm_left(&run);
    let alone = run_with(&dir, "inproc", "inproc", &args, Duration::from_secs(120));
    assert_same_records(&run, &alone, n);
}
