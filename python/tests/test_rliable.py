"""`s2es report`'s robust statistics against rliable itself (Agarwal et al., NeurIPS 2021) on the
same real runs: IQM, probability of improvement and profile values equal, bootstrap intervals within
the bootstrap's own tolerance (the two draw different resamples)."""

import math
import subprocess

import numpy as np
import pandas as pd
import pytest
from rliable import library as rly
from rliable import metrics

METHODS = {"iql": [], "es-aexp-sync-all": ["--set", "transfer.when=random", "--set", "transfer.bandwidth=0.5"]}
# Method labels as the report writes them (`grid::method_label`: algorithm, then sorted settings).
LABELS = {"iql": "iql", "es-aexp-sync-all": "es-aexp-sync-all bandwidth=0.5 when=random"}
SCENARIOS = [2, 4]  # mines on 8x8 with 3 tanks: two tasks
SEEDS = range(1, 9)
EPISODES = 50
REPS = 5000
# Monte Carlo error of a 2.5 % / 97.5 % bootstrap quantile at 5000 replicates is ~0.003 here.
CI_TOLERANCE = 0.03


@pytest.fixture(scope="module")
def report(s2es_bin, tmp_path_factory):
    root = tmp_path_factory.mktemp("rliable")
    scores = {m: np.zeros((len(SEEDS), len(SCENARIOS))) for m in METHODS}
    for m, extra in METHODS.items():
        for j, bombs in enumerate(SCENARIOS):
            for i, seed in enumerate(SEEDS):
                out = root / "runs" / m / f"b{bombs}" / f"seed_{seed}"
                subprocess.run(
                    [s2es_bin, "run", "--transport", "inproc", "--algo", m, "--size", "8", "--agents", "3",
                     "--bombs", str(bombs), "--episodes", str(EPISODES), "--seed", str(seed), "--out", out, *extra],
                    check=True, capture_output=True,
                )
                eps = pd.read_csv(out / "episodes.csv")
                # Final success: the last 10 % of the episodes (ceil), as the report defines it.
                width = max(1, math.ceil(EPISODES * 0.1))
                scores[m][i, j] = eps.success_rate.iloc[-width:].mean()
    out = root / "report"
    subprocess.run(
        [s2es_bin, "report", root / "runs", "--out", out, "--bootstrap-reps", str(REPS), "--bootstrap-seed", "3"],
        check=True, capture_output=True,
    )
    return scores, out


def test_iqm_and_its_interval_match_rliable(report):
    scores, out = report
    iqm = pd.read_csv(out / "iqm.csv").set_index("method")
    np.random.seed(0)  # rliable draws from numpy's global stream
    points, cis = rly.get_interval_estimates(scores, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=REPS)
    for m, label in LABELS.items():
        row = iqm.loc[label]
        assert row.runs == len(SEEDS) * len(SCENARIOS) and row.scenarios == len(SCENARIOS)
        assert abs(row.iqm - points[m][0]) < 1e-9, (m, row.iqm, points[m])
        low, high = cis[m][:, 0]
        assert abs(row.ci95_low - low) < CI_TOLERANCE and abs(row.ci95_high - high) < CI_TOLERANCE, (m, row, low, high)


def test_probability_of_improvement_and_its_interval_match_rliable(report):
    scores, out = report
    imp = pd.read_csv(out / "improvement.csv")
    (row,) = imp.to_dict("records")
    x, y = (next(m for m, l in LABELS.items() if l == row[k]) for k in ("x", "y"))
    assert row["scenarios"] == len(SCENARIOS)
    assert abs(row["p_improvement"] - metrics.probability_of_improvement(scores[x], scores[y])) < 1e-9, row
    np.random.seed(0)
    _, cis = rly.get_interval_estimates(
        {"xy": [scores[x], scores[y]]}, lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), reps=REPS
    )
    low, high = cis["xy"][:, 0]
    assert abs(row["ci95_low"] - low) < CI_TOLERANCE and abs(row["ci95_high"] - high) < CI_TOLERANCE, (row, low, high)
    # The IQM difference is the difference of the two IQMs.
    iqm = pd.read_csv(out / "iqm.csv").set_index("method").iqm
    assert abs(row["iqm_difference"] - (iqm[row["x"]] - iqm[row["y"]])) < 1e-12


def test_performance_profiles_match_rliable(report):
    scores, out = report
    prof = pd.read_csv(out / "profiles.csv")
    taus = np.linspace(0.0, 1.0, 101)
    np.random.seed(0)
    points, cis = rly.create_performance_profile(scores, taus, reps=REPS)
    for m, label in LABELS.items():
        mine = prof[prof.method == label].sort_values("tau")
        assert np.allclose(mine.tau, taus)
        assert np.abs(mine.fraction.to_numpy() - points[m]).max() < 1e-12, m
        # A profile moves in steps of 1/16 (16 runs), so two bootstraps' quantiles may sit a step apart.
        assert np.abs(mine.ci95_low.to_numpy() - cis[m][0]).max() <= 1 / 16 + 1e-9, m
        assert np.abs(mine.ci95_high.to_numpy() - cis[m][1]).max() <= 1 / 16 + 1e-9, m
    # The figures are written beside them.
    for stem in ("performance_profiles", "iqm_curves"):
        assert (out / f"{stem}.png").stat().st_size > 0 and (out / f"{stem}.svg").stat().st_size > 0
