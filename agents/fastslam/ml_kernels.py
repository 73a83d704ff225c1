"""The compiled kernel of ML association's search window (:mod:`agents.fastslam.ml`).

:func:`candidate_columns` is ``MaximumLikelihoodAssociation._candidate_columns``'
numpy arithmetic, the same sums in the same order, read from the particle arrays
in place instead of gathered per candidate column: on Victoria Park it was a
third of a run's time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["candidate_columns"]


@njit(cache=True)
def candidate_columns(world, poses, means, covs, exists, pose_covs, cols, base, distance_sq, limit, window,
                      max_drift_sq):  # fmt: skip
    """The columns of ``cols`` that some particle holds near the measurement's world point ``world`` (N, 2):
    agents.fastslam.ml's search window (``MaximumLikelihoodAssociation._candidate_columns``), the same sums in
    the same order, read from the particle arrays in place and stopping at the first particle near.

    ``base`` = R_rr + r^2 R_bb, ``distance_sq`` = r^2, ``limit`` = 4 gate_new; ``window`` (C, 11) the revisit
    drift's prefix-sum window of each column (``RevisitDrift.spread_window``; (0, 11) without the drift) and
    ``max_drift_sq`` its cap [m^2]. Returns a mask (C,)."""
    n_particles, n_cols = world.shape[0], cols.shape[0]
    drift = window.shape[0] > 0
    near = np.zeros(n_cols, dtype=np.bool_)
    for k in range(n_cols):
        c = cols[k]
        for i in range(n_particles):
            if not exists[i, c]:
                continue
            dx = means[i, c, 0] - world[i, 0]
            dy = means[i, c, 1] - world[i, 1]
            spread = base + (covs[i, c, 0, 0] + covs[i, c, 1, 1])
            spread = spread + ((pose_covs[i, 0, 0] + pose_covs[i, 1, 1]) + distance_sq * pose_covs[i, 2, 2])
            if drift:
                px, py = poses[i, 0], poses[i, 1]
                w = window[k]
                trace = w[7] + w[10] + w[0] * (px * px + py * py) - 2.0 * (px * w[1] + py * w[2]) + (w[3] + w[6])
                factor = max_drift_sq / trace if trace > max_drift_sq else 1.0
                spread = spread + factor * (trace + distance_sq * w[0])
            if dx * dx + dy * dy < limit * spread:
                near[k] = True
                break
    return near
