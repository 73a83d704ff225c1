"""Revisit drift: the dead-reckoning pose drift since a landmark's last match, for the association gates.

A particle's map leaves out the drift of its own pose relative to landmarks it
saw long ago, so on returning to them (a loop closure) every particle's
innovation can exceed the gates and each would start a duplicate; the drift
since the last sighting is what the gates must allow. It is linearised and
computed in closed form from prefix sums over the scans (:meth:`RevisitDrift.drift`).
"""

from __future__ import annotations

import numpy as np

from agents.fastslam.particles import ParticleSet

__all__ = ["RevisitDrift"]

#: The 90-degree rotation J: a heading error e moves a later position offset d by J d e.
_ROTATION = np.array([[0.0, -1.0], [1.0, 0.0]])


def _position_trace(window: np.ndarray, p: np.ndarray) -> np.ndarray:
    """trace(D_xy) of a drift window (..., 11) at positions p (..., 2) (see :meth:`RevisitDrift.drift`):
    trace(Pxy) + a |p|^2 - 2 p.b + trace(c), since the rotation keeps the trace."""
    a, b = window[..., 0], window[..., 1:3]
    trace_c = window[..., 3] + window[..., 6]
    return window[..., 7] + window[..., 10] + a * np.sum(p**2, axis=-1) - 2 * np.sum(p * b, axis=-1) + trace_c


class RevisitDrift:
    """Prefix sums over the scans of each scan's pose-uncertainty increment, and the drift they give.

    Parameters
    ----------
    max_drift : float
        Cap [m] on the drift's position standard deviation, sqrt(trace D_xy): D
        is scaled down to it. Over a long log the drift since a landmark's last
        sighting grows to tens of metres, and a gate that wide would match a
        measurement to any old landmark nearby; the cap keeps loop closures to
        the drift a map can absorb.

    Scans are counted from 1; ``ParticleSet.last_seen`` holds the scan of each
    landmark's last match.
    """

    def __init__(self, max_drift: float) -> None:
        self.max_drift = float(max_drift)
        self.reset()

    def reset(self) -> None:
        """Forget every scan (a new episode)."""
        # per scan: a, b, c, Pxy (1 + 2 + 4 + 4 numbers)
        self._sums = np.zeros((64, 11))

    def record(self, ps: ParticleSet, predicted_covs: np.ndarray, scan: int) -> None:
        """Append scan ``scan``'s increment to the prefix sums.

        The increment is the weighted mean of the particles' predicted pose
        covariances since the previous scan (before this scan's updates), at
        the mean position p_i: its heading variance v_i, v_i p_i, v_i p_i p_i^T
        and its position covariance are summed over the scans.
        """
        w = ps.weights()
        increment = np.tensordot(w, predicted_covs, axes=1)
        p = w @ ps.poses[:, :2]
        v = increment[2, 2]
        if scan >= len(self._sums):  # grow by doubling
            self._sums = np.concatenate([self._sums, np.zeros_like(self._sums)])
        flat = np.concatenate([[v], v * p, (v * np.outer(p, p)).ravel(), increment[:2, :2].ravel()])
        self._sums[scan] = self._sums[scan - 1] + flat

    def cap(self, position_trace: np.ndarray) -> np.ndarray:
        """The factor that scales a drift down to ``max_drift`` (position standard deviation).

        Only a trace above the cap is scaled: a window the prefix sums' rounding
        leaves at zero or a hair below it keeps the factor 1 (a ratio there
        would flip the drift's sign)."""
        cap = self.max_drift**2
        over = position_trace > cap
        return np.where(over, cap / np.where(over, position_trace, 1.0), 1.0)

    def _window(self, ps: ParticleSet, cols: np.ndarray, scan: int) -> tuple[np.ndarray, ...]:
        """a (N, C), b (N, C, 2), c and Pxy (N, C, 2, 2) over the scans since each landmark's last match."""
        now = scan - 1  # the prefix up to the previous scan
        window = self._sums[now] - self._sums[np.minimum(ps.last_seen[:, cols], now)]  # (N, C, 11)
        p = ps.poses[:, None, :2]
        window = window * self.cap(_position_trace(window, p))[..., None]
        a = window[..., 0]
        return a, window[..., 1:3], window[..., 3:7].reshape(*a.shape, 2, 2), window[..., 7:11].reshape(*a.shape, 2, 2)

    def spread(self, ps: ParticleSet, cols: np.ndarray, distance: float, scan: int) -> np.ndarray:
        """trace(D_xy) + distance^2 D_hh of :meth:`drift`'s D, (N, C), without forming D.

        The rotation keeps the trace of a p p^T - p b^T - b p^T + c. For the
        search window only, so each landmark takes the drift since its oldest
        last match over the particles (the widest; the gate decides), which
        reads the prefix sums once per landmark rather than once per particle.
        """
        window = self.spread_window(ps, cols, scan)
        position_trace = _position_trace(window, ps.poses[:, None, :2])  # (N, C)
        return self.cap(position_trace) * (position_trace + distance**2 * window[:, 0])

    def spread_window(self, ps: ParticleSet, cols: np.ndarray, scan: int) -> np.ndarray:
        """The prefix-sum window (C, 11) of :meth:`spread`: since each landmark's oldest last match."""
        now = scan - 1
        seen = np.minimum(ps.last_seen[:, cols].min(axis=0), now)
        return self._sums[now] - self._sums[seen]

    def drift(self, ps: ParticleSet, cols: np.ndarray, scan: int) -> np.ndarray:
        """Dead-reckoning pose drift since each landmark's last match, (N, C, 3, 3).

        Linearised: a heading error v_i made at scan i (position p_i) moves every
        later position by (p - p_i) rotated by 90 degrees times the error, so
        between the last match j and now (pose p), with a = sum v_i, b = sum
        v_i p_i, c = sum v_i p_i p_i^T and Pxy = sum of the position covariances
        over the scans j < i < k,

            D_xy = Pxy + J (a p p^T - p b^T - b p^T + c) J^T,
            D_xh = J (a p - b),  D_hh = a,   J = [[0, -1], [1, 0]].

        The current scan's own increment is the pose covariance already in S,
        so a landmark matched in the previous scan gets no drift.
        """
        a, b, c, pxy = self._window(ps, cols, scan)
        p = ps.poses[:, None, :2]
        outer = a[..., None, None] * (p[..., :, None] * p[..., None, :])
        m = outer - p[..., :, None] * b[..., None, :] - b[..., :, None] * p[..., None, :] + c
        drift = np.empty((*a.shape, 3, 3))
        drift[..., :2, :2] = pxy + _ROTATION @ m @ _ROTATION.T
        cross = np.einsum("ij,ncj->nci", _ROTATION, a[..., None] * p - b)
        drift[..., :2, 2] = cross
        drift[..., 2, :2] = cross
        drift[..., 2, 2] = a
        return drift
