//! The claims as `claims.csv` and as the claims section of `report.md`, with the definitions the
//! verdicts rest on written beside them.

use crate::claims::{
    ALPHA, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, EXPONENT_MARGIN, MIN_SEEDS, Outcome, RELATIVE_MARGIN, SUCCESS_MARGIN,
    Test, Verdict, WINDOW,
};
use std::fmt::Write;
use std::path::Path;

/// One row of `claims.csv`.
#[derive(serde::Serialize)]
struct Row<'a> {
    id: usize,
    experiment: &'a str,
    scenario: &'a str,
    claim: &'a str,
    comparison: &'a str,
    statistic: &'a str,
    n_a: usize,
    n_b: usize,
    effect: f64,
    ci95_low: f64,
    ci95_high: f64,
    p: f64,
    p_holm: f64,
    verdict: &'a str,
    note: &'a str,
}

pub const CSV_HEADER: [&str; 15] = [
    "id",
    "experiment",
    "scenario",
    "claim",
    "comparison",
    "statistic",
    "n_a",
    "n_b",
    "effect",
    "ci95_low",
    "ci95_high",
    "p",
    "p_holm",
    "verdict",
    "note",
];

/// Write `claims.csv`: one row per claim and scenario, skipped ones included; NaN where a number
/// does not apply.
pub fn write_csv(path: &Path, outcomes: &[Outcome]) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_path(path)?;
    for (i, o) in outcomes.iter().enumerate() {
        w.serialize(Row {
            id: i + 1,
            experiment: o.claim.experiment,
            scenario: &o.scenario,
            claim: o.claim.words,
            comparison: &o.comparison,
            statistic: &o.statistic,
            n_a: o.n.0,
            n_b: o.n.1,
            effect: o.effect,
            ci95_low: o.ci.0,
            ci95_high: o.ci.1,
            p: o.p,
            p_holm: o.p_holm,
            verdict: o.verdict.word(),
            note: o.verdict.note(),
        })?;
    }
    w.flush()?;
    Ok(())
}

/// How the verdicts are reached, once, for the top of the section.
pub fn definitions() -> String {
    let w = WINDOW * 100.0;
    format!(
        "Definitions. **Early** is the first {w:.0} % and **converged** the last {w:.0} % of a run's episodes; a run's \
value is its mean over those episodes (success rate, or communications per episode). The **peak window** of an \
algorithm is the window of the same width, stepped by a tenth of it and ending before the converged window, whose \
mean over the algorithm's runs is highest (chosen on the same runs, so a drop from it is slightly favoured). Each \
seed is one independent value; two algorithms are compared with **Welch's t-test** (unequal variances), two \
measures of the same runs with a **paired t-test**. The effect is the difference of means (first − second) with \
its 95 % CI. Every p enters **Holm's correction** over all the tested claims of this report; a claim **holds** when \
its corrected p < {ALPHA} in the claimed direction, and **does not hold** when it is significant the other way or \
an equivalence test (TOST, uncorrected, α = {ALPHA}) shows no difference within the margin. A difference whose 95 % \
CI lies inside the margin is **negligible** whatever its significance: **holds, negligible** when it also holds, \
**negligible** when not, so that the paper's \"higher\" is seen to be real but small and the verdict does not turn \
on the seed count alone. \"Similar\" claims are \
**TOST** equivalence tests whose corrected p must be < {ALPHA}; they do not hold when the 95 % CI lies beyond the \
margin. Margins: ±{SUCCESS_MARGIN} for success rates, ±{rel:.0} % of the compared-against mean otherwise. Spread \
claims use the **Brown–Forsythe** test (Welch's t on the absolute deviations from the group's median; the effect is the difference of their means). **Growth** claims fit ln y = ln a + b ln n to the \
per-n means and resample the seeds within each n ({BOOTSTRAP_RESAMPLES} bootstrap draws, RNG seed \
{BOOTSTRAP_SEED}): b \"is\" k when its 95 % percentile CI lies within k ± {EXPONENT_MARGIN}, and is not when the CI \
misses that range; these carry no p. With fewer than {MIN_SEEDS} seeds on a side a claim is **inconclusive**; \
otherwise so is any claim not decided by the rules above. A claim whose runs are missing is **skipped**, with the \
reason. Wall times of runs that shared the machine with other jobs include that contention.",
        rel = RELATIVE_MARGIN * 100.0
    )
}

fn num(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let a = v.abs();
    if a != 0.0 && !(0.001..10_000.0).contains(&a) { format!("{v:.2e}") } else { format!("{v:.3}") }
}

fn p_text(p: f64) -> String {
    if !p.is_finite() {
        "–".into()
    } else if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

fn n_text(o: &Outcome) -> String {
    match &o.claim.test {
        Test::Growth { .. } => format!("≥ {} seeds × {} n", o.n.0, o.n.1),
        Test::Directional { a, b, .. } | Test::Similar { a, b } | Test::LessSpread { a, b }
            if a.algo == b.algo && a.scenario == b.scenario =>
        {
            format!("{} paired", o.n.0)
        }
        _ => format!("{} vs {}", o.n.0, o.n.1),
    }
}

fn verdict_text(v: &Verdict) -> String {
    if v.note().is_empty() { v.word().to_string() } else { format!("{} ({})", v.word(), v.note()) }
}

/// The claims section of `report.md`: counts, definitions, the table of decided claims, and the
/// skipped ones with their reasons.
pub fn markdown(outcomes: &[Outcome]) -> String {
    let count = |w: &str| outcomes.iter().filter(|o| o.verdict.word() == w).count();
    let mut md = String::from("## Claims\n\n");
    let _ = writeln!(
        md,
        "{} claims × scenarios: {} hold, {} hold but negligibly, {} negligible, {} do not hold, {} inconclusive, {} skipped. Every row is also in [claims.csv](claims.csv).\n",
        outcomes.len(),
        count("holds"),
        count("holds, negligible"),
        count("negligible"),
        count("does not hold"),
        count("inconclusive"),
        count("skipped")
    );
    md.push_str(&definitions());
    md.push_str("\n\n");
    // One table per claim (its rows across scenarios), in the order the claims first appear.
    let mut by_claim: Vec<(&str, Vec<(usize, &Outcome)>)> = Vec::new();
    for (i, o) in outcomes.iter().enumerate().filter(|(_, o)| !matches!(o.verdict, Verdict::Skipped(_))) {
        match by_claim.iter_mut().find(|(w, _)| *w == o.claim.words) {
            Some((_, rows)) => rows.push((i, o)),
            None => by_claim.push((o.claim.words, vec![(i, o)])),
        }
    }
    for (words, rows) in &by_claim {
        let tally = |w: &str| rows.iter().filter(|(_, o)| o.verdict.word() == w).count();
        let _ = writeln!(
            md,
            "**{words}** ({}): {} hold, {} hold but negligibly, {} negligible, {} do not hold, {} inconclusive.\n",
            rows[0].1.claim.experiment,
            tally("holds"),
            tally("holds, negligible"),
            tally("negligible"),
            tally("does not hold"),
            tally("inconclusive")
        );
        md.push_str("| # | scenario | comparison | statistic | n | effect [95 % CI] | p | p Holm | verdict |\n");
        md.push_str("|---:|---|---|---|---|---|---:|---:|---|\n");
        for (i, o) in rows {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} [{}, {}] | {} | {} | **{}** |",
                i + 1,
                o.scenario,
                o.comparison,
                o.statistic,
                n_text(o),
                num(o.effect),
                num(o.ci.0),
                num(o.ci.1),
                p_text(o.p),
                p_text(o.p_holm),
                verdict_text(&o.verdict)
            );
        }
        md.push('\n');
    }
    let skipped: Vec<(usize, &Outcome)> =
        outcomes.iter().enumerate().filter(|(_, o)| matches!(o.verdict, Verdict::Skipped(_))).collect();
    if !skipped.is_empty() {
        md.push_str("Skipped claims:\n\n");
        for (i, o) in skipped {
            let _ = writeln!(md, "- #{} {} — {}: {}", i + 1, o.claim.words, o.comparison, o.verdict.note());
        }
        md.push('\n');
    }
    md
}
