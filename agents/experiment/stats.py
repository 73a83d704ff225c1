"""Statistics over runs: means, percentile-bootstrap intervals, paired differences, runs needed."""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Any

import numpy as np

__all__ = ["bootstrap_ci", "paired_difference", "runs_needed"]


def bootstrap_ci(
    values: np.ndarray, *, level: float = 0.95, n_boot: int = 10_000, seed: int = 0
) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of the mean over runs.

    Parameters
    ----------
    values : ndarray, shape (R,)
        One value per run; NaN values are left out.
    level : float
        Coverage (0.95).
    n_boot : int
        Bootstrap resamples.
    seed : int
        Seed of the resampling (fixed, so reports are reproducible).

    Returns
    -------
    (lo, hi) : tuple of float
        NaN for no values; (v, v) for one value.
    """
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if values.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(n_boot, values.size))].mean(axis=1)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(means, [tail, 100 - tail])
    return float(lo), float(hi)


def paired_difference(a: np.ndarray, b: np.ndarray, **bootstrap: Any) -> dict[str, Any]:
    """Run-by-run difference a - b of the same runs (a paired comparison).

    Returns
    -------
    dict
        ``diff_mean``, ``diff_ci95`` (bootstrap of the mean difference),
        ``diff_sd`` (sample standard deviation), ``a_better_runs`` (runs where
        a < b) and ``n`` (runs where both are finite).
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired values need one shape, got {a.shape} and {b.shape}")
    both = np.isfinite(a) & np.isfinite(b)
    d = a[both] - b[both]
    return {
        "diff_mean": float(d.mean()) if d.size else math.nan,
        "diff_ci95": list(bootstrap_ci(d, **bootstrap)),
        "diff_sd": float(d.std(ddof=1)) if d.size > 1 else math.nan,
        "a_better_runs": int(np.sum(a[both] < b[both])),
        "n": int(d.size),
    }


def runs_needed(diff_mean: float, diff_sd: float, *, level: float = 0.95, power: float = 0.8) -> int | None:
    """Runs a paired comparison needs to resolve ``diff_mean`` at ``level`` with ``power``.

    ``n = ceil(((z_(1 - alpha/2) + z_power) sd / |mean|)^2)`` (normal
    approximation). None when the mean difference is zero or not finite.
    """
    if not (math.isfinite(diff_mean) and math.isfinite(diff_sd)) or diff_mean == 0:
        return None
    z = NormalDist().inv_cdf(1 - (1 - level) / 2) + NormalDist().inv_cdf(power)
    return max(2, math.ceil((z * diff_sd / abs(diff_mean)) ** 2))
