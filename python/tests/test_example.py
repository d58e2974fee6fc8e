"""The example's independent Q-learners get better: a short seeded run of python/examples/."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import independent_q  # noqa: E402


def test_success_rate_rises():
    rates = independent_q.train(episodes=2000, seed=1)
    first, last = np.mean(rates[:300]), np.mean(rates[-300:])
    assert last > first + 0.25, (first, last)
