//! Statistics over seeds, as pure functions: summaries, Welch's and paired t-tests, equivalence
//! (TOST), Holm's correction, power-law fits with a bootstrap CI, and rliable's aggregates (IQM,
//! probability of improvement, performance profiles) with its stratified bootstrap. Distributions come from
//! `statrs`; nothing here reads files, so every function is tested on hand-made numbers.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean, sample standard deviation and 95 % confidence half-width (Student's t) of `n` values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN when n < 2.
    pub std: f64,
    /// Half-width of the 95 % CI of the mean, t(0.975, n − 1)·std/√n; NaN when n < 2.
    pub ci95: f64,
}

pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Sample variance (n − 1); NaN for fewer than two values.
pub fn variance(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return f64::NAN;
    }
    let m = mean(values);
    values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64
}

pub fn stat(values: &[f64]) -> Stat {
    let n = values.len();
    let std = variance(values).sqrt();
    let ci95 = if n < 2 { f64::NAN } else { t_quantile(0.975, (n - 1) as f64) * std / (n as f64).sqrt() };
    Stat { n, mean: if n == 0 { f64::NAN } else { mean(values) }, std, ci95 }
}

/// The `p` quantile of Student's t with `df` (> 0, need not be whole) degrees of freedom; NaN otherwise.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |t| t.inverse_cdf(p))
}

/// P(T ≤ x) for Student's t with `df` degrees of freedom.
fn t_cdf(x: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |t| t.cdf(x))
}

/// A difference of means `a − b` (or the mean of paired differences) with its standard error and
/// degrees of freedom: what every test below is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Difference {
    pub n_a: usize,
    pub n_b: usize,
    pub diff: f64,
    pub se: f64,
    pub df: f64,
}

/// Welch's two-sample comparison of `a − b` (unequal variances, Welch–Satterthwaite df). `None`
/// with fewer than two values on a side.
pub fn welch(a: &[f64], b: &[f64]) -> Option<Difference> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (va, vb) = (variance(a) / a.len() as f64, variance(b) / b.len() as f64);
    let se = (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va.powi(2) / (a.len() - 1) as f64 + vb.powi(2) / (b.len() - 1) as f64);
    Some(Difference { n_a: a.len(), n_b: b.len(), diff: mean(a) - mean(b), se, df })
}

/// The mean of the paired differences `a[i] − b[i]` (the same runs measured twice), as a
/// one-sample t. `None` with fewer than two pairs or unequal lengths.
pub fn paired(a: &[f64], b: &[f64]) -> Option<Difference> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len();
    Some(Difference { n_a: n, n_b: n, diff: mean(&d), se: (variance(&d) / n as f64).sqrt(), df: (n - 1) as f64 })
}

impl Difference {
    /// Two-sided p of H0: difference = `null`. With zero spread (every value equal per side) the
    /// difference is known exactly: p is 1 if it equals `null`, else 0.
    pub fn p_two_sided(&self, null: f64) -> f64 {
        if self.se == 0.0 || !self.df.is_finite() {
            return if self.diff == null { 1.0 } else { 0.0 };
        }
        let t = ((self.diff - null) / self.se).abs();
        (2.0 * (1.0 - t_cdf(t, self.df))).min(1.0)
    }

    /// One-sided p of H0: difference ≤ `null` (against "greater").
    pub fn p_greater(&self, null: f64) -> f64 {
        if self.se == 0.0 || !self.df.is_finite() {
            return if self.diff > null { 0.0 } else { 1.0 };
        }
        1.0 - t_cdf((self.diff - null) / self.se, self.df)
    }

    /// TOST p of equivalence within ±`margin`: the larger of the two one-sided p's (H0: diff ≤ −m,
    /// H0: diff ≥ m); below α, the difference lies within the margin.
    pub fn p_equivalent(&self, margin: f64) -> f64 {
        let lower = self.p_greater(-margin);
        let upper = Difference { diff: -self.diff, ..*self }.p_greater(-margin);
        lower.max(upper)
    }

    /// The `level` (e.g. 0.95) two-sided confidence interval of the difference.
    pub fn ci(&self, level: f64) -> (f64, f64) {
        if self.se == 0.0 {
            return (self.diff, self.diff);
        }
        let h = t_quantile(0.5 + level / 2.0, self.df) * self.se;
        (self.diff - h, self.diff + h)
    }
}

/// Holm's step-down adjusted p-values, in the input's order: the k-th smallest (from 0) of m is
/// multiplied by m − k, running maxima keep the order, capped at 1. NaN entries stay NaN and do not
/// count towards m.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..p.len()).filter(|&i| !p[i].is_nan()).collect();
    idx.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let m = idx.len();
    let mut out = vec![f64::NAN; p.len()];
    let mut running: f64 = 0.0;
    for (k, &i) in idx.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// Quantile by linear interpolation between order statistics (the common "type 7" definition).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Median absolute deviations `|x − median|`: Welch's test on these of two groups is the
/// Brown–Forsythe test of equal spread, robust where the F test is not (success rates are bounded).
pub fn abs_deviations(values: &[f64]) -> Vec<f64> {
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let med = quantile(&s, 0.5);
    values.iter().map(|v| (v - med).abs()).collect()
}

/// Least-squares fit of `ln y = ln a + b ln x` over the points with `x, y > 0`: `(a, b)`, or `None`
/// with fewer than two distinct x.
pub fn power_fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let logs: Vec<(f64, f64)> =
        points.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    if logs.len() < 2 {
        return None;
    }
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    Some(((my - b * mx).exp(), b))
}

/// A growth exponent: the log-log fit of the per-x means, and the 95 % percentile interval of the
/// exponent over `resamples` bootstrap draws that resample the seeds within each x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exponent {
    pub estimate: f64,
    pub ci: (f64, f64),
    /// Fewest seeds at any x.
    pub min_n: usize,
}

/// The bootstrap's RNG is seeded with `seed`, so a report is the same every time it is made.
pub fn growth_exponent(groups: &[(f64, Vec<f64>)], resamples: usize, seed: u64) -> Option<Exponent> {
    let groups: Vec<&(f64, Vec<f64>)> = groups.iter().filter(|g| !g.1.is_empty()).collect();
    let means: Vec<(f64, f64)> = groups.iter().map(|(x, v)| (*x, mean(v))).collect();
    let (_, estimate) = power_fit(&means)?;
    let sizes = vec![groups.iter().map(|g| g.1.len()).collect()];
    let ci = stratified_bootstrap(&sizes, resamples, seed, |draw| {
        let pts: Vec<(f64, f64)> = groups
            .iter()
            .zip(&draw[0])
            .map(|((x, v), idx)| (*x, idx.iter().map(|&i| v[i]).sum::<f64>() / v.len() as f64))
            .collect();
        vec![power_fit(&pts).map_or(f64::NAN, |f| f.1)]
    })[0];
    let min_n = groups.iter().map(|g| g.1.len()).min().unwrap_or(0);
    Some(Exponent { estimate, ci, min_n })
}

/// The interquartile mean, as rliable's `aggregate_iqm` (scipy's `trim_mean(x, 0.25)`): of the sorted
/// values, ⌊n/4⌋ are cut from each end and the rest averaged. NaN when nothing is left.
pub fn iqm(values: &[f64]) -> f64 {
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let cut = s.len() / 4;
    let kept = &s[cut..s.len() - cut];
    if kept.is_empty() { f64::NAN } else { mean(kept) }
}

/// The IQM over runs × strata (scenarios): of every run's score together, as rliable flattens them.
pub fn iqm_strata(strata: &[Vec<f64>]) -> f64 {
    iqm(&strata.concat())
}

/// P(X > Y) of one stratum: the Mann–Whitney U of `x` over `y` divided by n_x·n_y, a tie counting ½
/// (scipy's `mannwhitneyu(x, y).statistic`). NaN when a side is empty.
pub fn prob_greater(x: &[f64], y: &[f64]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    let u: f64 = x
        .iter()
        .flat_map(|a| {
            y.iter().map(move |b| match a.partial_cmp(b) {
                Some(std::cmp::Ordering::Greater) => 1.0,
                Some(std::cmp::Ordering::Equal) => 0.5,
                _ => 0.0,
            })
        })
        .sum();
    u / (x.len() * y.len()) as f64
}

/// rliable's `probability_of_improvement`: P(X > Y) per stratum, averaged over the strata; `x[s]`
/// and `y[s]` are the runs of stratum s.
pub fn prob_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    mean(&x.iter().zip(y).map(|(a, b)| prob_greater(a, b)).collect::<Vec<_>>())
}

/// rliable's score distribution (`run_score_deviation`): the fraction of all runs scoring above `tau`.
pub fn fraction_above(strata: &[Vec<f64>], tau: f64) -> f64 {
    let n: usize = strata.iter().map(Vec::len).sum();
    strata.iter().flatten().filter(|&&v| v > tau).count() as f64 / n as f64
}

/// 95 % percentile intervals by rliable's stratified bootstrap: each of `reps` replicates draws,
/// with replacement, `sizes[k][s]` runs from the `sizes[k][s]` runs of stratum s of sample k, every
/// sample and stratum independently (one sample: `StratifiedBootstrap`; several, as the two methods
/// of P(X > Y): `StratifiedIndependentBootstrap`). `stat` gets the drawn indices, `[k][s][i]`, and
/// returns its values (one per τ, per block, ...); the result is (2.5 %, 97.5 %) quantiles of each
/// over the replicates, NaN replicates left out. Seeded: the same report every time.
pub fn stratified_bootstrap(
    sizes: &[Vec<usize>],
    reps: usize,
    seed: u64,
    mut stat: impl FnMut(&[Vec<Vec<usize>>]) -> Vec<f64>,
) -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw: Vec<Vec<Vec<usize>>> = sizes.iter().map(|k| k.iter().map(|&n| vec![0; n]).collect()).collect();
    let mut values: Vec<Vec<f64>> = Vec::new();
    for _ in 0..reps {
        for sample in &mut draw {
            for stratum in sample.iter_mut() {
                let n = stratum.len();
                stratum.iter_mut().for_each(|i| *i = rng.random_range(0..n));
            }
        }
        let v = stat(&draw);
        values.resize_with(v.len(), Vec::new);
        values.iter_mut().zip(v).filter(|(_, x)| !x.is_nan()).for_each(|(col, x)| col.push(x));
    }
    values
        .into_iter()
        .map(|mut col| {
            col.sort_by(f64::total_cmp);
            (quantile(&col, 0.025), quantile(&col, 0.975))
        })
        .collect()
}

/// The runs `idx` picks of every stratum.
pub fn pick(strata: &[Vec<f64>], idx: &[Vec<usize>]) -> Vec<Vec<f64>> {
    strata.iter().zip(idx).map(|(v, i)| i.iter().map(|&j| v[j]).collect()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_hand() {
        let s = stat(&[0.2, 0.4, 0.6]);
        assert!((s.mean - 0.4).abs() < 1e-15);
        assert!((s.std - 0.2).abs() < 1e-15);
        assert!((s.ci95 - 4.302653 * 0.2 / 3f64.sqrt()).abs() < 1e-6);
        assert!(stat(&[1.0]).std.is_nan());
    }

    #[test]
    fn t_quantiles_match_tables() {
        // t(0.975, df) from published tables.
        for (df, t) in [(1.0, 12.706205), (2.0, 4.302653), (9.0, 2.262157), (30.0, 2.042272), (120.0, 1.979930)] {
            assert!((t_quantile(0.975, df) - t).abs() < 2e-6, "df {df}: {} vs {t}", t_quantile(0.975, df));
        }
    }

    #[test]
    fn welch_matches_a_worked_example() {
        // By hand: va = (5/3)/4, vb = 2.5/5, se = √(11/12) = 0.957427, t = −2.5/se = −2.611165,
        // df = (11/12)² / (va²/3 + vb²/4) = 6.980769; p by numerical integration of the t density.
        let a = [1.0, 2.0, 3.0, 4.0];
        let b = [3.0, 4.0, 5.0, 6.0, 7.0];
        let d = welch(&a, &b).unwrap();
        assert!((d.diff + 2.5).abs() < 1e-12);
        assert!((d.se - 0.957427).abs() < 1e-6 && (d.df - 6.980769).abs() < 1e-6, "{d:?}");
        let p = d.p_two_sided(0.0);
        assert!((p - 0.034939).abs() < 1e-5, "p {p}");
        assert!((d.p_greater(0.0) - (1.0 - p / 2.0)).abs() < 1e-9);
        let (lo, hi) = d.ci(0.95);
        let h = t_quantile(0.975, d.df) * d.se;
        assert!((lo + 2.5 + h).abs() < 1e-12 && (hi + 2.5 - h).abs() < 1e-12 && hi < 0.0, "{lo} {hi}");
    }

    #[test]
    fn equivalence_needs_the_interval_inside_the_margin() {
        let a = [0.50, 0.51, 0.49, 0.50, 0.50, 0.51, 0.49, 0.50];
        let b = [0.50, 0.50, 0.51, 0.49, 0.50, 0.49, 0.51, 0.50];
        let d = welch(&a, &b).unwrap();
        assert!(d.p_equivalent(0.05) < 1e-6);
        assert!(d.p_equivalent(0.0001) > 0.4);
    }

    #[test]
    fn holm_on_a_known_set() {
        // Sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04; the running maximum
        // makes the last 0.06. NaN (an untested claim) neither counts towards m nor gets a value.
        let adj = holm(&[0.01, 0.04, f64::NAN, 0.03, 0.005]);
        let want = [0.03, 0.06, f64::NAN, 0.06, 0.02];
        for (a, w) in adj.iter().zip(want) {
            assert!(a.is_nan() && w.is_nan() || (a - w).abs() < 1e-12, "{adj:?}");
        }
        // Capped at 1 and never smaller than a smaller p's value.
        assert_eq!(holm(&[0.6, 0.9]), vec![1.0, 1.0]);
        assert_eq!(holm(&[0.2]), vec![0.2]);
    }

    #[test]
    fn power_fit_recovers_an_exponent() {
        let pts: Vec<(f64, f64)> = [5.0, 10.0, 20.0, 40.0].iter().map(|&x: &f64| (x, 3.0 * x.powf(1.5))).collect();
        let (a, b) = power_fit(&pts).unwrap();
        assert!((a - 3.0).abs() < 1e-9 && (b - 1.5).abs() < 1e-12, "{a} {b}");
        assert_eq!(power_fit(&[(2.0, 1.0), (2.0, 3.0)]), None);
    }

    #[test]
    fn bootstrap_exponent_of_a_noisy_square() {
        let groups: Vec<(f64, Vec<f64>)> = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
            .iter()
            .map(|&n: &f64| (n, vec![n * n * 0.9, n * n, n * n * 1.1]))
            .collect();
        let e = growth_exponent(&groups, 2000, 7).unwrap();
        assert!((e.estimate - 2.0).abs() < 1e-9, "{e:?}");
        assert!(e.ci.0 < 2.0 && e.ci.1 > 2.0 && e.ci.1 - e.ci.0 < 0.3, "{e:?}");
        assert_eq!(growth_exponent(&groups, 2000, 7), Some(e), "seeded, so deterministic");
    }

    #[test]
    fn iqm_trims_a_quarter_from_each_end() {
        // n = 8: 2 cut from each end; n = 5: ⌊1.25⌋ = 1; n = 3: nothing cut.
        assert_eq!(iqm(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 100.0]), (3.0 + 5.0 + 6.0 + 7.0) / 4.0);
        assert_eq!(iqm(&[0.0, 10.0, 1.0, 2.0, 3.0]), 2.0);
        assert_eq!(iqm(&[1.0, 2.0, 6.0]), 3.0);
        assert!(iqm(&[]).is_nan());
        assert_eq!(iqm_strata(&[vec![0.0, 10.0], vec![1.0, 2.0, 3.0]]), 2.0);
    }

    #[test]
    fn probability_of_improvement_by_hand() {
        // x = (1, 2, 3), y = (2, 2): pairs 1<2 ×2, 2=2 ×2 (½ each), 3>2 ×2 → U = 3 of 6.
        assert_eq!(prob_greater(&[1.0, 2.0, 3.0], &[2.0, 2.0]), 0.5);
        assert_eq!(prob_greater(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(prob_greater(&[1.0], &[2.0]) + prob_greater(&[2.0], &[1.0]), 1.0);
        // Two strata, 1 and 0.25: the mean, not the pooled U.
        let x = [vec![3.0, 4.0], vec![0.0, 1.0]];
        let y = [vec![1.0, 2.0], vec![1.0, 2.0]];
        assert_eq!(prob_improvement(&x, &y), (1.0 + 0.125) / 2.0);
        assert_eq!(fraction_above(&x, 1.0), 0.5);
        assert_eq!(fraction_above(&x, 4.0), 0.0);
    }

    #[test]
    fn the_stratified_bootstrap_resamples_within_strata_only() {
        // Stratum 0 all 0 (4 runs), stratum 1 all 1 (6): every replicate's mean is exactly 0.6.
        let strata = [vec![0.0; 4], vec![1.0; 6]];
        let sizes = vec![strata.iter().map(Vec::len).collect()];
        let ci = stratified_bootstrap(&sizes, 500, 3, |d| vec![mean(&pick(&strata, &d[0]).concat())]);
        assert_eq!(ci, vec![(0.6, 0.6)]);
        // A spread stratum: the interval holds the estimate and is seeded.
        let strata = [vec![0.1, 0.4, 0.5, 0.7, 0.9, 0.2, 0.3, 0.8]];
        let sizes = vec![vec![8]];
        let f = |d: &[Vec<Vec<usize>>]| vec![iqm_strata(&pick(&strata, &d[0])), f64::NAN];
        let ci = stratified_bootstrap(&sizes, 2000, 9, f);
        let est = iqm_strata(&strata);
        assert!(ci[0].0 < est && est < ci[0].1 && ci[0].1 - ci[0].0 < 0.6, "{ci:?}");
        assert!(ci[1].0.is_nan(), "a statistic NaN in every replicate has no interval");
        assert_eq!(stratified_bootstrap(&sizes, 2000, 9, f)[0], ci[0], "seeded");
    }

    #[test]
    fn quartiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 1.0), 4.0);
    }
}
