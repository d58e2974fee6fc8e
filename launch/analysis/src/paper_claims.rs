//! The S²ES paper's claims, each in its words and as the test that decides it (`claims.rs`), per
//! scenario of the experiment it was made in (the scenarios of `experiment.rs`).

use crate::claims::{Arm, Claim, Measure, Test, Want};
use crate::runs::Scenario;
use Measure::*;
use s2es_study::experiment::Experiment;

const S2ES: [&str; 2] = ["s2es-q", "s2es-h"];
const OTHERS: [&str; 3] = ["iql", "etl", "episode-sharing"];
const TRANSFER_OTHERS: [&str; 2] = ["etl", "episode-sharing"];

fn arm(algo: &'static str, scenario: Scenario, measure: Measure) -> Arm {
    Arm { algo, scenario, measure }
}

fn greater(experiment: &'static str, words: &'static str, a: Arm, b: Arm) -> Claim {
    Claim { experiment, words, test: Test::Directional { a, b, want: Want::Greater, null: 0.0 } }
}

fn less(experiment: &'static str, words: &'static str, a: Arm, b: Arm) -> Claim {
    Claim { experiment, words, test: Test::Directional { a, b, want: Want::Less, null: 0.0 } }
}

fn similar(experiment: &'static str, words: &'static str, a: Arm, b: Arm) -> Claim {
    Claim { experiment, words, test: Test::Similar { a, b } }
}

fn less_spread(experiment: &'static str, words: &'static str, a: Arm, b: Arm) -> Claim {
    Claim { experiment, words, test: Test::LessSpread { a, b } }
}

/// Every claim, in report order: comparison, ablations, scalability.
pub fn all() -> Vec<Claim> {
    let mut c = Vec::new();
    for s in Experiment::Comparison.scenarios() {
        c.extend(comparison(s));
    }
    c.extend(ablations(Experiment::Ablations.scenarios()[0]));
    c.extend(scalability(&Experiment::Scalability.scenarios()));
    c
}

fn comparison(sc: Scenario) -> Vec<Claim> {
    const E: &str = "comparison";
    let mut c = Vec::new();
    for m in [EarlySuccess, ConvergedSuccess] {
        for s in S2ES {
            for o in OTHERS {
                c.push(greater(
                    E,
                    "S²ES-Q and S²ES-H have a higher success rate than IQL, eTL and episode sharing, early and at convergence",
                    arm(s, sc, m),
                    arm(o, sc, m),
                ));
            }
        }
        c.push(similar(E, "S²ES-Q performs similarly to S²ES-H", arm("s2es-q", sc, m), arm("s2es-h", sc, m)));
    }
    for s in S2ES {
        for o in OTHERS {
            c.push(less_spread(
                E,
                "the std over runs of S²ES is lower than that of the others",
                arm(s, sc, ConvergedSuccess),
                arm(o, sc, ConvergedSuccess),
            ));
        }
    }
    for s in S2ES {
        for o in OTHERS {
            c.push(less(
                E,
                "S²ES's total compute time is the lowest, below IQL's",
                arm(s, sc, WallTime),
                arm(o, sc, WallTime),
            ));
        }
    }
    for s in S2ES {
        for o in TRANSFER_OTHERS {
            c.push(less(
                E,
                "S²ES transmits the fewest packets per episode of the knowledge-transfer methods",
                arm(s, sc, Packets),
                arm(o, sc, Packets),
            ));
        }
    }
    for s in ["s2es-q", "s2es-h", "etl"] {
        c.push(greater(
            E,
            "the communications per episode of S²ES-Q, S²ES-H and eTL trend downward during learning",
            arm(s, sc, EarlyComms),
            arm(s, sc, ConvergedComms),
        ));
    }
    for s in S2ES {
        c.push(greater(
            E,
            "S²ES's communications trend downward more strongly than eTL's",
            arm(s, sc, CommsFall),
            arm("etl", sc, CommsFall),
        ));
    }
    c
}

fn ablations(sc: Scenario) -> Vec<Claim> {
    const E: &str = "ablations";
    let mut c = vec![
        greater(
            E,
            "ES-EXP-ER learns faster than IQL early",
            arm("es-exp-er", sc, EarlySuccess),
            arm("iql", sc, EarlySuccess),
        ),
        greater(
            E,
            "ES-EXP-ER's success drops significantly later in learning (peak against the last episodes)",
            arm("es-exp-er", sc, PeakSuccess),
            arm("es-exp-er", sc, ConvergedSuccess),
        ),
        greater(
            E,
            "ES-AEXP-ER is faster early than ES-EXP-ER",
            arm("es-aexp-er", sc, EarlySuccess),
            arm("es-exp-er", sc, EarlySuccess),
        ),
        less(
            E,
            "ES-AEXP-ER drops less than ES-EXP-ER",
            arm("es-aexp-er", sc, SuccessDrop),
            arm("es-exp-er", sc, SuccessDrop),
        ),
        greater(
            E,
            "ES-EXP-SYNC beats ES-EXP-ER",
            arm("es-exp-sync", sc, ConvergedSuccess),
            arm("es-exp-er", sc, ConvergedSuccess),
        ),
        similar(
            E,
            "ES-EXP-SYNC converges near eTL",
            arm("es-exp-sync", sc, ConvergedSuccess),
            arm("etl", sc, ConvergedSuccess),
        ),
        similar(
            E,
            "ES-EXP-SYNC converges without a drop",
            arm("es-exp-sync", sc, PeakSuccess),
            arm("es-exp-sync", sc, ConvergedSuccess),
        ),
    ];
    for s in S2ES {
        c.push(less(
            E,
            "with the triggers (S²ES-Q/-H) communication falls significantly",
            arm(s, sc, Comms),
            arm("es-aexp-sync-all", sc, Comms),
        ));
        c.push(less(
            E,
            "with the triggers communication falls most of all late",
            arm(s, sc, ConvergedCommsShareOf("es-aexp-sync-all")),
            arm(s, sc, EarlyCommsShareOf("es-aexp-sync-all")),
        ));
        c.push(similar(
            E,
            "with the triggers success stays near ES-AEXP-SYNC-ALL",
            arm(s, sc, ConvergedSuccess),
            arm("es-aexp-sync-all", sc, ConvergedSuccess),
        ));
    }
    c
}

fn scalability(scenarios: &[Scenario]) -> Vec<Claim> {
    const E: &str = "scalability";
    let mut c = Vec::new();
    for &sc in scenarios {
        c.push(greater(
            E,
            "S²ES beats eTL in mean success at every n",
            arm("s2es-q", sc, ConvergedSuccess),
            arm("etl", sc, ConvergedSuccess),
        ));
        c.push(less_spread(
            E,
            "S²ES beats eTL in variance at every n",
            arm("s2es-q", sc, ConvergedSuccess),
            arm("etl", sc, ConvergedSuccess),
        ));
        c.push(Claim {
            experiment: E,
            words: "the communications of S²ES and eTL differ by orders of magnitude",
            test: Test::Directional {
                a: arm("etl", sc, Log10Comms),
                b: arm("s2es-q", sc, Log10Comms),
                want: Want::Greater,
                null: 1.0,
            },
        });
    }
    let (size, bombs) = (scenarios[0].size, scenarios[0].bombs);
    let growth = |words, algo, measure, expected| Claim {
        experiment: E,
        words,
        test: Test::Growth { algo, size, bombs, measure, expected },
    };
    c.push(growth("S²ES's time grows linearly in n", "s2es-q", WallTime, 1.0));
    c.push(growth("eTL's time grows quadratically in n", "etl", WallTime, 2.0));
    c.push(growth("S²ES's communications grow linearly in n", "s2es-q", Comms, 1.0));
    c.push(growth("eTL's communications grow quadratically in n", "etl", Comms, 2.0));
    c
}
