"""Error measures for estimated maps and paths (REFERENCE.md section 5).

- :func:`matched_landmark_error`: mean distance between an estimated and a true
  landmark set under the optimal one-to-one assignment (for estimated data
  association, where the estimate's ids mean nothing).
- :func:`ospa`: the OSPA distance between two point sets (Schuhmacher, Vo and
  Vo, IEEE T-SP 2008), which also charges for missing and spurious landmarks.
- :func:`align_2d` and :func:`absolute_trajectory_error`: the trajectory error
  after the rigid 2-D alignment (rotation and translation, no scale) that best
  maps the estimate onto the truth (Horn's closed form).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["absolute_trajectory_error", "align_2d", "matched_landmark_error", "ospa"]


def _pairwise(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)


def matched_landmark_error(estimated: np.ndarray, true: np.ndarray) -> float:
    """Mean ||mu_est - mu_true|| [m] over the optimal one-to-one assignment.

    Parameters
    ----------
    estimated : ndarray, shape (K, 2)
    true : ndarray, shape (M, 2)

    Returns
    -------
    float
        NaN when either set is empty; min(K, M) pairs are matched.
    """
    estimated, true = np.asarray(estimated, float).reshape(-1, 2), np.asarray(true, float).reshape(-1, 2)
    if not (len(estimated) and len(true)):
        return float("nan")
    cost = _pairwise(estimated, true)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


def ospa(estimated: np.ndarray, true: np.ndarray, cutoff: float = 5.0, order: float = 1.0) -> float:
    """OSPA distance [m] between two finite point sets.

    ``((1/n) (min_pi sum_i min(c, d(x_i, y_pi(i)))^p + c^p (n - m)))^(1/p)``
    with m <= n the sizes of the smaller and larger set and c the cutoff.

    Parameters
    ----------
    estimated, true : ndarray, shape (K, 2) and (M, 2)
    cutoff : float
        c [m]: the price of a missing or spurious landmark, and the cap on a match.
    order : float
        p >= 1.
    """
    if cutoff <= 0 or order < 1:
        raise ValueError(f"ospa needs cutoff > 0 and order >= 1, got {cutoff!r}, {order!r}")
    x, y = np.asarray(estimated, float).reshape(-1, 2), np.asarray(true, float).reshape(-1, 2)
    if len(x) > len(y):
        x, y = y, x
    m, n = len(x), len(y)
    if n == 0:
        return 0.0
    if m == 0:
        return float(cutoff)
    cost = np.minimum(_pairwise(x, y), cutoff) ** order
    rows, cols = linear_sum_assignment(cost)
    total = cost[rows, cols].sum() + cutoff**order * (n - m)
    return float((total / n) ** (1.0 / order))


def align_2d(estimated: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation R (2, 2) and translation t (2,) minimising sum ||R x_i + t - y_i||^2.

    Parameters
    ----------
    estimated, true : ndarray, shape (T, 2)
        Corresponding positions (rows with NaN in either are left out).
    """
    x, y = np.asarray(estimated, float)[:, :2], np.asarray(true, float)[:, :2]
    ok = np.isfinite(x).all(axis=1) & np.isfinite(y).all(axis=1)
    x, y = x[ok], y[ok]
    if len(x) < 2:
        raise ValueError("align_2d needs at least two finite corresponding positions")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    h = (x - mx).T @ (y - my)
    angle = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return rot, my - rot @ mx


def absolute_trajectory_error(estimated: np.ndarray, true: np.ndarray, *, align: bool = True) -> float:
    """RMSE [m] of the positions after the best rigid 2-D alignment (ATE)."""
    x, y = np.asarray(estimated, float)[:, :2], np.asarray(true, float)[:, :2]
    ok = np.isfinite(x).all(axis=1) & np.isfinite(y).all(axis=1)
    x, y = x[ok], y[ok]
    if align:
        rot, t = align_2d(x, y)
        x = x @ rot.T + t
    return float(np.sqrt(np.mean(np.sum((x - y) ** 2, axis=1))))
