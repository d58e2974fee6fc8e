//! The largest run the project allows: 64 tank processes (and the world) over iceoryx2, alone in its
//! test binary so it has the machine to itself. Knowledge is conserved: every experience a tank
//! published reached all 63 peers, and the peers received exactly that many.

mod support;

use std::time::Duration;
use support::*;

#[test]
fn sixty_four_tank_processes_conserve_knowledge() {
    let n = 64;
    let dir = Scratch::new("scale64");
    let run = run_with(
        &dir,
        "run",
        "processes",
        &["--algo", "es-aexp-sync-all", "--agents", "64", "--bombs", "3", "--episodes", "2", "--seed", "5"],
        Duration::from_secs(300),
    );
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
}
