"""Statistics against values computed by hand on small arrays."""

import math

import numpy as np
import pytest

from agents.experiment import bootstrap_ci, paired_difference, runs_needed


def test_bootstrap_of_two_values_is_their_range():
    # resampled means of [0, 1] are 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4:
    # the 2.5% and 97.5% percentiles are 0 and 1
    assert bootstrap_ci(np.array([0.0, 1.0]), n_boot=20_000) == (0.0, 1.0)


def test_bootstrap_of_three_values():
    # P(mean = 1) = P(mean = 3) = 1/27 = 3.7% > 2.5%, so the interval is [1, 3]
    assert bootstrap_ci(np.array([1.0, 2.0, 3.0]), n_boot=20_000) == (1.0, 3.0)
    # at 90% coverage the 5% tails fall on the next means, 4/3 and 8/3 (P(mean <= 4/3) = 4/27 = 14.8%)
    lo, hi = bootstrap_ci(np.array([1.0, 2.0, 3.0]), level=0.8, n_boot=50_000)
    assert lo == pytest.approx(4 / 3) and hi == pytest.approx(8 / 3)


def test_bootstrap_is_reproducible_and_ignores_nan():
    v = np.array([0.3, 1.2, 0.7, np.nan, 2.0])
    assert bootstrap_ci(v, seed=3) == bootstrap_ci(v[np.isfinite(v)], seed=3)
    assert bootstrap_ci(np.array([2.5])) == (2.5, 2.5)
    assert all(math.isnan(x) for x in bootstrap_ci(np.array([np.nan])))
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci(v, level=95)


def test_paired_difference_by_hand():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([1.5, 1.0, 3.5, 5.0])
    d = paired_difference(a, b)
    # differences -0.5, 1.0, -0.5, -1.0: mean -0.25, sample sd sqrt(((-.25)^2 + 1.25^2 + .25^2 + .75^2) / 3)
    assert d["diff_mean"] == pytest.approx(-0.25)
    assert d["diff_sd"] == pytest.approx(math.sqrt((0.0625 + 1.5625 + 0.0625 + 0.5625) / 3))
    assert d["a_better_runs"] == 3 and d["n"] == 4
    lo, hi = d["diff_ci95"]
    assert -1.0 <= lo <= -0.25 <= hi <= 1.0


def test_paired_difference_drops_failed_runs():
    d = paired_difference(np.array([1.0, np.nan, 3.0]), np.array([0.0, 1.0, 1.0]))
    assert d["n"] == 2 and d["diff_mean"] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="shape"):
        paired_difference(np.zeros(2), np.zeros(3))


def test_runs_needed_by_hand():
    # (1.959964 + 0.841621)^2 * (sd / mean)^2 = 7.849 * 4 = 31.4 -> 32
    assert runs_needed(0.5, 1.0) == 32
    assert runs_needed(-0.5, 1.0) == 32
    assert runs_needed(0.0, 1.0) is None
    assert runs_needed(1.0, 0.01) == 2
