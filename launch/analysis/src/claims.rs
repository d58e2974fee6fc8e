//! The paper's claims as tests over seeds: what each claim compares ([`Test`]), the per-run
//! measures it compares ([`Measure`]), and the verdict rules. The claims themselves, in the paper's
//! words, are listed in `paper_claims.rs`; the statistics are in `stats.rs`.

use crate::runs::{GroupKey, RunRecord, Scenario};
use crate::stats::{self, Difference};
use s2es_common::records::EpisodeRow;
use std::collections::BTreeMap;

/// "Early" is the first and "converged" the last `WINDOW` fraction of a run's episodes.
pub const WINDOW: f64 = 0.10;
/// Significance level of every test, after Holm's correction over the report.
pub const ALPHA: f64 = 0.05;
/// Fewer seeds than this on a side leave a claim inconclusive, whatever the numbers.
pub const MIN_SEEDS: usize = 3;
/// Equivalence margin of success rates (absolute).
pub const SUCCESS_MARGIN: f64 = 0.05;
/// Equivalence margin of every other measure, relative to the mean of the compared-against side.
pub const RELATIVE_MARGIN: f64 = 0.10;
/// A growth exponent "is" k when its bootstrap 95 % CI lies within k ± this.
pub const EXPONENT_MARGIN: f64 = 0.25;
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
/// Fixed, so the same records always give the same report.
pub const BOOTSTRAP_SEED: u64 = 2021;

/// One number per run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measure {
    EarlySuccess,
    ConvergedSuccess,
    /// Success in the peak window: the early-sized window, ending before the converged one, whose
    /// mean over the group's runs is highest.
    PeakSuccess,
    /// PeakSuccess − ConvergedSuccess.
    SuccessDrop,
    WallTime,
    Packets,
    Comms,
    EarlyComms,
    ConvergedComms,
    /// 1 − ConvergedComms / EarlyComms.
    CommsFall,
    Log10Comms,
    /// EarlyComms over the mean EarlyComms of the named algorithm's runs on the same scenario.
    EarlyCommsShareOf(&'static str),
    ConvergedCommsShareOf(&'static str),
}

impl Measure {
    pub fn describe(self) -> String {
        match self {
            Measure::EarlySuccess => "early success".into(),
            Measure::ConvergedSuccess => "converged success".into(),
            Measure::PeakSuccess => "peak-window success".into(),
            Measure::SuccessDrop => "success drop (peak − converged)".into(),
            Measure::WallTime => "wall time per run (s)".into(),
            Measure::Packets => "packets per episode".into(),
            Measure::Comms => "communications per episode".into(),
            Measure::EarlyComms => "early communications per episode".into(),
            Measure::ConvergedComms => "converged communications per episode".into(),
            Measure::CommsFall => "relative fall of communications (1 − converged/early)".into(),
            Measure::Log10Comms => "log10 communications per episode".into(),
            Measure::EarlyCommsShareOf(a) => format!("early communications / {a}'s"),
            Measure::ConvergedCommsShareOf(a) => format!("converged communications / {a}'s"),
        }
    }

    fn is_success(self) -> bool {
        matches!(self, Measure::EarlySuccess | Measure::ConvergedSuccess | Measure::PeakSuccess | Measure::SuccessDrop)
    }
}

/// One side of a comparison: a measure over the runs of one algorithm on one scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    pub algo: &'static str,
    pub scenario: Scenario,
    pub measure: Measure,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Want {
    Greater,
    Less,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Test {
    /// `a − b` is beyond `null` in the wanted direction (Welch, or paired when both arms are the
    /// same runs).
    Directional { a: Arm, b: Arm, want: Want, null: f64 },
    /// `a` and `b` within the equivalence margin (TOST).
    Similar { a: Arm, b: Arm },
    /// `a` spreads less over seeds than `b` (Brown–Forsythe: Welch on |x − median|).
    LessSpread { a: Arm, b: Arm },
    /// The measure of `algo` against the tank count on a (grid, mines) family grows as n^expected.
    Growth { algo: &'static str, size: u32, bombs: u32, measure: Measure, expected: f64 },
}

/// One claim of the paper: where it was made, its words, and the test that decides it.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub experiment: &'static str,
    pub words: &'static str,
    pub test: Test,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Holds(String),
    /// Significant in the claimed direction, and its 95 % CI inside the equivalence margin: real but small.
    HoldsNegligible(String),
    /// Not significant in the claimed direction, and its 95 % CI inside the margin: no difference that
    /// matters, so that a few seeds more or less (which move significance) do not flip the verdict.
    Negligible(String),
    DoesNotHold(String),
    Inconclusive(String),
    Skipped(String),
}

impl Verdict {
    pub fn word(&self) -> &'static str {
        match self {
            Verdict::Holds(_) => "holds",
            Verdict::HoldsNegligible(_) => "holds, negligible",
            Verdict::Negligible(_) => "negligible",
            Verdict::DoesNotHold(_) => "does not hold",
            Verdict::Inconclusive(_) => "inconclusive",
            Verdict::Skipped(_) => "skipped",
        }
    }
    pub fn note(&self) -> &str {
        match self {
            Verdict::Holds(s)
            | Verdict::HoldsNegligible(s)
            | Verdict::Negligible(s)
            | Verdict::DoesNotHold(s)
            | Verdict::Inconclusive(s)
            | Verdict::Skipped(s) => s,
        }
    }
}

/// A claim decided: one row of `claims.csv` and of the report's table.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub claim: Claim,
    pub scenario: String,
    pub comparison: String,
    pub statistic: String,
    pub n: (usize, usize),
    /// Difference of means (a − b), or the growth exponent; with its 95 % CI.
    pub effect: f64,
    pub ci: (f64, f64),
    /// The test's p before and after Holm's correction; NaN where no p enters the correction.
    pub p: f64,
    pub p_holm: f64,
    pub verdict: Verdict,
}

/// The runs of a report by group, and what the claims read from them.
pub struct Records<'a> {
    pub groups: &'a BTreeMap<GroupKey, Vec<&'a RunRecord>>,
}

/// Episodes `[from, to)` of a run: the mean of `f` over those rows (NaN when none).
pub fn window_mean(rows: &[EpisodeRow], from: u32, to: u32, f: impl Fn(&EpisodeRow) -> f64) -> f64 {
    let v: Vec<f64> = rows.iter().filter(|r| r.episode >= from && r.episode < to).map(f).collect();
    if v.is_empty() { f64::NAN } else { stats::mean(&v) }
}

/// Width of the early and converged windows of a run of `episodes` episodes (at least one).
pub fn window_width(episodes: u32) -> u32 {
    ((episodes as f64 * WINDOW).ceil() as u32).max(1)
}

/// [`early`] or [`converged`] of one column.
type WindowMean = fn(&RunRecord, fn(&EpisodeRow) -> f64) -> f64;

pub fn early(r: &RunRecord, f: impl Fn(&EpisodeRow) -> f64) -> f64 {
    window_mean(&r.episodes, 0, window_width(r.summary.episodes_done), f)
}

pub fn converged(r: &RunRecord, f: impl Fn(&EpisodeRow) -> f64) -> f64 {
    let e = r.summary.episodes_done;
    window_mean(&r.episodes, e.saturating_sub(window_width(e)), e, f)
}

pub fn success(r: &EpisodeRow) -> f64 {
    r.success_rate
}

fn comms(r: &EpisodeRow) -> f64 {
    r.communications as f64
}

/// Start of the peak window of a group: among windows of the early width, stepped by a tenth of
/// it and ending at or before the converged window starts, the one with the highest mean success
/// over the runs. `None` when the runs are too short to hold one.
pub fn peak_window(runs: &[&RunRecord]) -> Option<(u32, u32)> {
    let e = runs.iter().map(|r| r.summary.episodes_done).min()?;
    let w = window_width(e);
    let step = (w / 10).max(1);
    let last_start = e.checked_sub(2 * w)?;
    (0..=last_start)
        .step_by(step as usize)
        .map(|s| {
            (s, stats::mean(&runs.iter().map(|r| window_mean(&r.episodes, s, s + w, success)).collect::<Vec<_>>()))
        })
        .filter(|(_, m)| m.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(s, _)| (s, s + w))
}

impl Records<'_> {
    pub fn runs(&self, algo: &str, scenario: Scenario) -> Option<&Vec<&RunRecord>> {
        self.groups.get(&GroupKey { scenario, algo: algo.to_string() })
    }

    /// The arm's value of every run of its group, in the group's run order (NaN where a run has
    /// none, e.g. a fall from zero); `Err` names what is missing.
    pub fn values(&self, arm: &Arm) -> Result<Vec<f64>, String> {
        let runs = self.runs(arm.algo, arm.scenario).ok_or_else(|| missing(arm.algo, arm.scenario))?;
        let peak = || peak_window(runs).ok_or_else(|| "runs too short for a peak window".to_string());
        let share = |other: &'static str, win: WindowMean| {
            let o = self.runs(other, arm.scenario).ok_or_else(|| missing(other, arm.scenario))?;
            let base = stats::mean(&o.iter().map(|r| win(r, comms)).collect::<Vec<_>>());
            Ok::<_, String>(runs.iter().map(|r| win(r, comms) / base).collect::<Vec<_>>())
        };
        let v: Vec<f64> = match arm.measure {
            Measure::EarlySuccess => runs.iter().map(|r| early(r, success)).collect(),
            Measure::ConvergedSuccess => runs.iter().map(|r| converged(r, success)).collect(),
            Measure::PeakSuccess => {
                let (from, to) = peak()?;
                runs.iter().map(|r| window_mean(&r.episodes, from, to, success)).collect()
            }
            Measure::SuccessDrop => {
                let (from, to) = peak()?;
                runs.iter().map(|r| window_mean(&r.episodes, from, to, success) - converged(r, success)).collect()
            }
            // Times only from the transport that stands for the group's times (processes, if it ran there).
            Measure::WallTime => crate::runs::timed(runs).iter().map(|r| r.summary.wall_s).collect(),
            Measure::Packets => runs.iter().map(|r| r.summary.packets_per_episode).collect(),
            Measure::Comms => runs.iter().map(|r| r.summary.communications_per_episode).collect(),
            Measure::EarlyComms => runs.iter().map(|r| early(r, comms)).collect(),
            Measure::ConvergedComms => runs.iter().map(|r| converged(r, comms)).collect(),
            Measure::CommsFall => runs.iter().map(|r| 1.0 - converged(r, comms) / early(r, comms)).collect(),
            Measure::Log10Comms => runs.iter().map(|r| r.summary.communications_per_episode.log10()).collect(),
            Measure::EarlyCommsShareOf(o) => share(o, early)?,
            Measure::ConvergedCommsShareOf(o) => share(o, converged)?,
        };
        Ok(v)
    }
}

fn finite(v: Vec<f64>) -> Vec<f64> {
    v.into_iter().filter(|x| x.is_finite()).collect()
}

fn missing(algo: &str, sc: Scenario) -> String {
    format!("no complete runs of {algo} on {}", sc.title())
}

/// The equivalence margin of a comparison against `b` (see the constants).
pub fn margin(measure: Measure, b: &[f64]) -> f64 {
    if measure.is_success() { SUCCESS_MARGIN } else { RELATIVE_MARGIN * stats::mean(b).abs() }
}

fn fmt_margin(m: f64) -> String {
    format!("margin ±{}", crate::plot::significant(m))
}

fn arm_text(a: &Arm) -> String {
    format!("{} {}", a.algo, a.measure.describe())
}

/// Evaluate every claim, correct the p-values over all of them (Holm) and decide.
pub fn evaluate(claims: &[Claim], records: &Records) -> Vec<Outcome> {
    let mut rows: Vec<(Outcome, Option<Difference>)> = claims.iter().map(|c| measure(c, records)).collect();
    let adjusted = stats::holm(&rows.iter().map(|(o, _)| o.p).collect::<Vec<_>>());
    for ((o, d), p_holm) in rows.iter_mut().zip(adjusted) {
        o.p_holm = p_holm;
        if let Some(d) = d {
            o.verdict = decide(&o.claim.test, *d, o.p_holm, records);
        }
    }
    rows.into_iter().map(|(o, _)| o).collect()
}

/// The numbers of one claim, before the correction; growth claims are decided here already.
fn measure(claim: &Claim, records: &Records) -> (Outcome, Option<Difference>) {
    let mut o = Outcome {
        claim: claim.clone(),
        scenario: String::new(),
        comparison: String::new(),
        statistic: String::new(),
        n: (0, 0),
        effect: f64::NAN,
        ci: (f64::NAN, f64::NAN),
        p: f64::NAN,
        p_holm: f64::NAN,
        verdict: Verdict::Skipped(String::new()),
    };
    let (a, b) = match &claim.test {
        Test::Growth { algo, size, bombs, measure, expected } => {
            growth(&mut o, records, algo, *size, *bombs, *measure, *expected);
            return (o, None);
        }
        Test::Directional { a, b, .. } | Test::Similar { a, b } | Test::LessSpread { a, b } => (a, b),
    };
    o.scenario = a.scenario.title();
    let paired = a.algo == b.algo && a.scenario == b.scenario;
    o.comparison = match &claim.test {
        Test::Directional { want, null, .. } => {
            let rel = if *want == Want::Greater { ">" } else { "<" };
            let shift = if *null != 0.0 { format!(" + {null}") } else { String::new() };
            format!("{} {rel} {}{shift}", arm_text(a), arm_text(b))
        }
        Test::Similar { .. } => format!("{} ≈ {}", arm_text(a), arm_text(b)),
        _ => format!("spread over seeds of {} < of {}", arm_text(a), arm_text(b)),
    };
    let (va, vb) = match (records.values(a), records.values(b)) {
        // Two measures of the same runs stay paired: a run without either value is left out.
        (Ok(va), Ok(vb)) if paired => va.into_iter().zip(vb).filter(|(x, y)| x.is_finite() && y.is_finite()).unzip(),
        (Ok(va), Ok(vb)) => (finite(va), finite(vb)),
        (Err(e), _) | (_, Err(e)) => {
            o.verdict = Verdict::Skipped(e);
            return (o, None);
        }
    };
    let spread = matches!(claim.test, Test::LessSpread { .. });
    let (xa, xb) = if spread { (stats::abs_deviations(&va), stats::abs_deviations(&vb)) } else { (va, vb.clone()) };
    o.n = (xa.len(), xb.len());
    o.statistic = match (&claim.test, paired) {
        (Test::LessSpread { .. }, _) => "Brown–Forsythe (Welch t on absolute deviations from the median)".into(),
        (Test::Similar { .. }, true) => "TOST, paired t".into(),
        (Test::Similar { .. }, false) => "TOST, Welch t".into(),
        (_, true) => "paired t".into(),
        (_, false) => "Welch t".into(),
    };
    let d = if paired { stats::paired(&xa, &xb) } else { stats::welch(&xa, &xb) };
    let Some(d) = d else {
        o.verdict = Verdict::Inconclusive(format!("too few seeds (n < {MIN_SEEDS})"));
        return (o, None);
    };
    o.effect = d.diff;
    o.ci = d.ci(0.95);
    if o.n.0 < MIN_SEEDS || o.n.1 < MIN_SEEDS {
        o.verdict = Verdict::Inconclusive(format!("too few seeds (n < {MIN_SEEDS})"));
        return (o, None);
    }
    o.p = match &claim.test {
        Test::Directional { null, .. } => d.p_two_sided(*null),
        Test::Similar { a, .. } => d.p_equivalent(margin(a.measure, &vb)),
        _ => d.p_two_sided(0.0),
    };
    o.verdict = Verdict::Inconclusive(String::new());
    (o, Some(d))
}

/// The verdict of a tested claim from its difference and Holm-corrected p.
fn decide(test: &Test, d: Difference, p_holm: f64, records: &Records) -> Verdict {
    let significant = p_holm < ALPHA;
    let b_values = |b: &Arm| finite(records.values(b).unwrap_or_default());
    match test {
        Test::Directional { b, want, null, .. } => {
            let m = margin(b.measure, &b_values(b));
            let right = if *want == Want::Greater { d.diff > *null } else { d.diff < *null };
            let (lo, hi) = d.ci(0.95);
            if *null == 0.0 && -m < lo && hi < m {
                let inside = format!("95 % CI inside the {}", fmt_margin(m));
                if significant && right { Verdict::HoldsNegligible(inside) } else { Verdict::Negligible(inside) }
            } else if significant && right {
                Verdict::Holds(String::new())
            } else if significant {
                Verdict::DoesNotHold("significant the other way".into())
            } else if *null == 0.0 && d.p_equivalent(m) < ALPHA {
                Verdict::DoesNotHold(format!("no difference: TOST, {}", fmt_margin(m)))
            } else {
                Verdict::Inconclusive("no significant difference".into())
            }
        }
        Test::Similar { a, b } => {
            let m = margin(a.measure, &b_values(b));
            let (lo, hi) = d.ci(0.95);
            if significant {
                Verdict::Holds(fmt_margin(m))
            } else if lo > m || hi < -m {
                Verdict::DoesNotHold(format!("differs by more than the {}", fmt_margin(m)))
            } else {
                Verdict::Inconclusive(format!("equivalence not shown, {}", fmt_margin(m)))
            }
        }
        Test::LessSpread { .. } => {
            if significant && d.diff < 0.0 {
                Verdict::Holds(String::new())
            } else if significant {
                Verdict::DoesNotHold("spreads significantly more".into())
            } else {
                Verdict::Inconclusive("no significant difference".into())
            }
        }
        Test::Growth { .. } => unreachable!("growth claims are decided by their bootstrap CI"),
    }
}

/// A growth claim: the exponent with its bootstrap CI against `expected ± EXPONENT_MARGIN`.
fn growth(o: &mut Outcome, records: &Records, algo: &'static str, size: u32, bombs: u32, m: Measure, k: f64) {
    o.scenario = format!("{size}x{size}, {bombs} mines, n tanks");
    o.comparison = format!("{algo} {} ∝ n^b, b = {k}", m.describe());
    o.statistic = format!("log-log exponent, bootstrap 95 % CI over seeds ({BOOTSTRAP_RESAMPLES} resamples)");
    let mut groups: Vec<(f64, Vec<f64>)> = Vec::new();
    for key in records.groups.keys().filter(|k| k.algo == algo) {
        let sc = key.scenario;
        if sc.size == size && sc.bombs == bombs {
            let v = finite(records.values(&Arm { algo, scenario: sc, measure: m }).unwrap_or_default());
            groups.push((sc.agents as f64, v));
        }
    }
    let margin = format!("k ± {EXPONENT_MARGIN}");
    if groups.len() < 3 {
        o.verdict = Verdict::Skipped(format!(
            "{} tank count(s) of {algo} on {size}x{size} with {bombs} mines; a growth needs 3",
            groups.len()
        ));
        return;
    }
    let Some(e) = stats::growth_exponent(&groups, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED) else {
        o.verdict = Verdict::Inconclusive("no positive values to fit".into());
        return;
    };
    o.n = (e.min_n, groups.len());
    o.effect = e.estimate;
    o.ci = e.ci;
    let (lo, hi) = (k - EXPONENT_MARGIN, k + EXPONENT_MARGIN);
    o.verdict = if e.min_n < MIN_SEEDS {
        Verdict::Inconclusive(format!("too few seeds (n < {MIN_SEEDS})"))
    } else if e.ci.0 >= lo && e.ci.1 <= hi {
        Verdict::Holds(margin)
    } else if e.ci.1 < lo || e.ci.0 > hi {
        Verdict::DoesNotHold(format!("exponent outside {margin}"))
    } else {
        Verdict::Inconclusive(format!("CI overlaps the edge of {margin}"))
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::config::TransportKind;
    use s2es_common::records::Summary;

    const SC: Scenario = Scenario { size: 16, agents: 3, bombs: 5 };

    /// A complete run of 100 episodes with success `rate` throughout and `comms` per episode.
    fn run(algo: &str, sc: Scenario, seed: u64, rate: f64, comms: f64, wall_s: f64) -> RunRecord {
        let episodes: Vec<EpisodeRow> = (0..100)
            .map(|e| EpisodeRow { episode: e, success_rate: rate, communications: comms as u64, ..Default::default() })
            .collect();
        let summary: Summary = serde_json::from_value(serde_json::json!({
            "status": "complete", "algo": algo, "agents": sc.agents, "bombs": sc.bombs, "size": sc.size,
            "seed": seed, "transport": "inproc", "episodes_planned": 100, "episodes_done": 100, "steps": 0,
            "packets": 0, "communications": 0, "coordination": 0, "packets_per_episode": comms,
            "communications_per_episode": comms, "success_rate_first_500": rate, "success_rate_last_500": rate,
            "success_rate_first_1000": rate, "success_rate_last_1000": rate, "wall_s": wall_s, "steps_per_s": 1.0
        }))
        .unwrap();
        RunRecord { dir: format!("{algo}/{seed}").into(), summary, episodes, settings: Vec::new() }
    }

    /// Runs of `algo` whose early success is `base` plus a small, seed-dependent spread.
    fn runs(algo: &str, base: f64, seeds: u64) -> Vec<RunRecord> {
        (1..=seeds).map(|k| run(algo, SC, k, base + 0.01 * (k % 3) as f64, 0.0, 1.0)).collect()
    }

    fn decide_one(claim: Test, runs: &[RunRecord]) -> Outcome {
        let groups = crate::runs::group(runs);
        let c = Claim { experiment: "test", words: "test", test: claim };
        evaluate(&[c], &Records { groups: &groups }).remove(0)
    }

    fn early_greater(a: &'static str, b: &'static str) -> Test {
        Test::Directional {
            a: Arm { algo: a, scenario: SC, measure: Measure::EarlySuccess },
            b: Arm { algo: b, scenario: SC, measure: Measure::EarlySuccess },
            want: Want::Greater,
            null: 0.0,
        }
    }

    #[test]
    fn a_clear_difference_holds() {
        let rs: Vec<RunRecord> = [runs("a", 0.8, 5), runs("b", 0.2, 5)].concat();
        let o = decide_one(early_greater("a", "b"), &rs);
        assert_eq!(o.verdict, Verdict::Holds(String::new()), "{o:?}");
        assert_eq!(o.n, (5, 5));
        assert!((o.effect - 0.6).abs() < 1e-9 && o.ci.0 > 0.55 && o.ci.1 < 0.65, "{o:?}");
        assert!(o.p < 1e-6);
    }

    #[test]
    fn a_difference_the_other_way_does_not_hold() {
        let rs: Vec<RunRecord> = [runs("a", 0.2, 5), runs("b", 0.8, 5)].concat();
        let o = decide_one(early_greater("a", "b"), &rs);
        assert_eq!(o.verdict, Verdict::DoesNotHold("significant the other way".into()), "{o:?}");
    }

    #[test]
    fn equal_groups_are_negligible() {
        let rs: Vec<RunRecord> = [runs("a", 0.5, 6), runs("b", 0.5, 6)].concat();
        let o = decide_one(early_greater("a", "b"), &rs);
        assert_eq!(o.verdict, Verdict::Negligible("95 % CI inside the margin ±0.05".into()), "{o:?}");
    }

    #[test]
    fn a_small_difference_is_negligible_at_any_seed_count() {
        // +0.004 in success: significant at 50 seeds, not at 10; inside the ±0.05 margin at both.
        let at =
            |seeds| decide_one(early_greater("a", "b"), &[runs("a", 0.504, seeds), runs("b", 0.5, seeds)].concat());
        let (many, few) = (at(50), at(10));
        assert!(many.p < ALPHA && few.p > ALPHA, "{many:?} {few:?}");
        assert_eq!(many.verdict.word(), "holds, negligible", "{many:?}");
        assert_eq!(few.verdict.word(), "negligible", "{few:?}");
        // A large difference is not negligible, however many seeds.
        assert_eq!(
            decide_one(early_greater("a", "b"), &[runs("a", 0.6, 50), runs("b", 0.5, 50)].concat()).verdict.word(),
            "holds"
        );
    }

    #[test]
    fn two_seeds_are_inconclusive_however_large_the_difference() {
        let rs: Vec<RunRecord> = [runs("a", 0.9, 2), runs("b", 0.1, 2)].concat();
        let o = decide_one(early_greater("a", "b"), &rs);
        assert_eq!(o.verdict, Verdict::Inconclusive(format!("too few seeds (n < {MIN_SEEDS})")), "{o:?}");
        assert!((o.effect - 0.8).abs() < 1e-9, "the effect is still reported");
        assert!(o.p.is_nan() && o.p_holm.is_nan(), "no p enters the correction");
    }

    #[test]
    fn similar_groups_are_equivalent_within_the_margin() {
        let rs: Vec<RunRecord> = [runs("a", 0.5, 6), runs("b", 0.505, 6)].concat();
        let arm = |algo| Arm { algo, scenario: SC, measure: Measure::ConvergedSuccess };
        let o = decide_one(Test::Similar { a: arm("a"), b: arm("b") }, &rs);
        assert_eq!(o.verdict, Verdict::Holds("margin ±0.05".into()), "{o:?}");
        let far: Vec<RunRecord> = [runs("a", 0.5, 6), runs("b", 0.7, 6)].concat();
        let o = decide_one(Test::Similar { a: arm("a"), b: arm("b") }, &far);
        assert_eq!(o.verdict.word(), "does not hold", "{o:?}");
    }

    #[test]
    fn a_missing_algorithm_skips_its_claim_and_names_it() {
        let o = decide_one(early_greater("a", "b"), &runs("a", 0.5, 5));
        assert_eq!(o.verdict, Verdict::Skipped(format!("no complete runs of b on {}", SC.title())), "{o:?}");
    }

    #[test]
    fn the_exponent_of_a_square_growth() {
        let mut rs = Vec::new();
        for n in [5u32, 10, 15, 20, 25, 30] {
            for seed in 1..=3u64 {
                let sc = Scenario { size: 25, agents: n, bombs: 10 };
                let noise = 1.0 + 0.05 * (seed as f64 - 2.0);
                rs.push(run("etl", sc, seed, 0.5, (n * n) as f64 * noise, 1.0));
            }
        }
        let growth = |expected| Test::Growth { algo: "etl", size: 25, bombs: 10, measure: Measure::Comms, expected };
        let o = decide_one(growth(2.0), &rs);
        assert_eq!(o.verdict, Verdict::Holds(format!("k ± {EXPONENT_MARGIN}")), "{o:?}");
        assert!((o.effect - 2.0).abs() < 0.01 && o.ci.0 <= o.effect && o.ci.1 >= o.effect, "{o:?}");
        assert_eq!(decide_one(growth(1.0), &rs).verdict.word(), "does not hold");
        let few: Vec<RunRecord> = rs.into_iter().filter(|r| r.summary.agents <= 10).collect();
        assert_eq!(decide_one(growth(2.0), &few).verdict.word(), "skipped", "two tank counts fit no growth");
    }

    /// Seeds 1–3 on processes (time ∝ n) beside seeds 1–6 in one process (time ∝ n², other records
    /// the same): the time claim is decided on the processes' runs alone, the communications on every
    /// seed; the per-transport growth compares the two on seeds 1–3 only.
    #[test]
    fn times_come_from_the_processes_where_a_group_ran_there() {
        let mut rs = Vec::new();
        for n in [5u32, 10, 20] {
            let sc = Scenario { size: 25, agents: n, bombs: 10 };
            for seed in 1..=6u64 {
                let noise = 1.0 + 0.01 * seed as f64;
                rs.push(run("etl", sc, seed, 0.5, (n * n) as f64 * noise, (n * n) as f64 * noise));
                if seed <= 3 {
                    let mut p = run("etl", sc, seed, 0.5, (n * n) as f64 * noise, n as f64 * noise);
                    p.summary.transport = TransportKind::Iceoryx.name().into();
                    rs.push(p);
                }
            }
        }
        let time = |expected| Test::Growth { algo: "etl", size: 25, bombs: 10, measure: Measure::WallTime, expected };
        let o = decide_one(time(1.0), &rs);
        assert_eq!(o.verdict.word(), "holds", "{o:?}");
        assert_eq!(o.n.0, 3, "three seeds on processes: {o:?}");
        let comms =
            decide_one(Test::Growth { algo: "etl", size: 25, bombs: 10, measure: Measure::Comms, expected: 2.0 }, &rs);
        assert_eq!((comms.verdict.word(), comms.n.0), ("holds", 6), "{comms:?}");
        for r in rs.iter_mut() {
            r.summary.stepping_s = r.summary.wall_s;
        }
        let g = crate::runs::transport_growth(&rs, "etl", 25, 10);
        let (p, i) = (g[TransportKind::Iceoryx.name()].0.unwrap(), g["inproc"].0.unwrap());
        assert!((p - 1.0).abs() < 0.05 && (i - 2.0).abs() < 0.05, "processes n^{p}, in one process n^{i}");
    }

    #[test]
    fn holm_is_applied_over_the_claims() {
        // A modest difference (p ≈ 0.02) holds alone but not among many significant-free claims.
        let a: Vec<RunRecord> =
            (1..=4).map(|k| run("a", SC, k, [0.50, 0.60, 0.55, 0.65][k as usize - 1], 0.0, 1.0)).collect();
        let b: Vec<RunRecord> =
            (1..=4).map(|k| run("b", SC, k, [0.45, 0.50, 0.40, 0.50][k as usize - 1], 0.0, 1.0)).collect();
        let rs = [a, b].concat();
        let groups = crate::runs::group(&rs);
        let one = Claim { experiment: "t", words: "t", test: early_greater("a", "b") };
        let alone = evaluate(std::slice::from_ref(&one), &Records { groups: &groups });
        assert!(alone[0].p < ALPHA && alone[0].p_holm == alone[0].p, "{:?}", alone[0]);
        assert_eq!(alone[0].verdict.word(), "holds");
        let many = evaluate(&vec![one; 10], &Records { groups: &groups });
        assert!((many[0].p_holm - (10.0 * many[0].p).min(1.0)).abs() < 1e-12);
        assert_eq!(many[0].verdict.word(), "inconclusive", "{:?}", many[0]);
    }

    #[test]
    fn the_peak_window_ends_before_the_converged_one() {
        let mut r = run("a", SC, 1, 0.0, 0.0, 1.0);
        for e in &mut r.episodes {
            e.success_rate = if (40..50).contains(&e.episode) { 1.0 } else { 0.2 };
        }
        assert_eq!(window_width(100), 10);
        assert_eq!(peak_window(&[&r]), Some((40, 50)));
        let groups = crate::runs::group(std::slice::from_ref(&r));
        let v = Records { groups: &groups }.values(&Arm { algo: "a", scenario: SC, measure: Measure::SuccessDrop });
        assert_eq!(v, Ok(vec![0.8]));
    }
}
