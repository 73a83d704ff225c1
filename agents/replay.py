"""Run an estimator over a recorded episode and measure it (REFERENCE.md section 5)."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from agents.estimator import Estimator, ReportsDiagnostics
from slam_env.log import EpisodeLog

__all__ = ["RunResult", "finite_mean", "replay"]


def finite_mean(values: np.ndarray) -> float:
    """Mean of the finite values; NaN (without a warning) when there are none."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else float("nan")


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What one estimator did on one episode.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Time stamps of the steps [s].
    path : ndarray, shape (T, 3)
        Estimated pose after each step.
    landmarks : ndarray, shape (M, 2)
        Final estimated landmark positions by id; NaN for landmarks never seen.
    position_error : ndarray, shape (T,)
        ||(x, y)_est - (x, y)_true|| at each step [m] (NaN where there is no truth).
    landmark_error : ndarray, shape (T,)
        Mean over the landmarks mapped so far of ||mu_est - mu_true|| [m]; NaN
        before the first scan; held between scans (the map only changes at scans).
    nees : ndarray, shape (S,)
        Pose NEES e^T P^-1 e one step before each scan (P: the estimate's pose
        covariance, through a pseudo-inverse; the heading error wrapped). It is
        taken before rather than right after a scan because sampling zeroes the
        particles' own pose covariances, and a depleted cloud is then degenerate.
    nees_times : ndarray, shape (S,)
        Time of each NEES value [s].
    wall_time_s : float
        Wall time of the replay [s].
    diagnostics : dict
        The estimator's ``diagnostics()`` when it has one (resampling count,
        N_eff per scan, covariance repairs per slot).
    landmark_count : int
        Landmarks in the final map.
    map_ospa : float
        OSPA distance (cutoff 5 m, order 1) between the final map and the true
        landmarks [m].

    For an estimator with ``association == "ml"`` the map is compared with the
    truth as point sets: ``landmark_error`` is the mean distance under the
    optimal one-to-one assignment to the true landmarks observed so far, and
    ``landmarks`` holds each true landmark's assigned estimate.
    """

    times: np.ndarray
    path: np.ndarray
    landmarks: np.ndarray
    position_error: np.ndarray
    landmark_error: np.ndarray
    nees: np.ndarray
    nees_times: np.ndarray
    wall_time_s: float
    diagnostics: dict[str, Any]
    landmark_count: int = 0
    map_ospa: float = float("nan")

    @property
    def position_error_mean(self) -> float:
        """Time-averaged position error norm [m]."""
        return finite_mean(self.position_error)

    @property
    def position_rmse(self) -> float:
        """Time-averaged position RMSE sqrt(mean ||e||^2) [m]."""
        return float(np.sqrt(finite_mean(self.position_error**2)))

    @property
    def final_position_error(self) -> float:
        """Position error at the last step [m]."""
        return float(self.position_error[-1])

    @property
    def landmark_error_mean(self) -> float:
        """Time-averaged landmark error norm (from the first scan on) [m]."""
        return finite_mean(self.landmark_error)

    @property
    def final_landmark_error(self) -> float:
        """Landmark error at the last step [m]."""
        return float(self.landmark_error[-1])

    @property
    def nees_mean(self) -> float:
        """Mean pose NEES over the scans (3 for a consistent filter)."""
        return finite_mean(self.nees)


def _pose_nees(error: np.ndarray, cov: np.ndarray) -> float:
    """e^T P^+ e through the eigendecomposition (P may be singular: directions
    with no spread are left out, as a pseudo-inverse does)."""
    values, vectors = np.linalg.eigh(cov)
    keep = values > 1e-12 * max(values[-1], 1e-300)
    projected = vectors.T @ error
    return float(np.sum(projected[keep] ** 2 / values[keep]))


def replay(estimator: Estimator, log: EpisodeLog, *, seed: int | None = None) -> RunResult:
    """Feed every step of ``log`` to ``estimator`` and measure it against the log's truth.

    Parameters
    ----------
    estimator : Estimator
        Any object with the protocol; it is reset at ``log.initial_pose``.
    log : EpisodeLog
    seed : int, optional
        Passed to ``estimator.reset``.

    Returns
    -------
    RunResult

    Raises
    ------
    FloatingPointError
        If the estimate becomes non-finite (the estimator diverged).
    """
    from agents.metrics import matched_landmark_error, ospa
    from slam_env.geometry import wrap_angle

    true_lms = log.true_landmarks
    t = log.n_steps
    # estimated association: the estimate's ids mean nothing, so maps are compared as point sets
    by_id = estimator.association_mode == "known"
    true_ids_seen: set[int] = set()
    scan_index = {int(k): s for s, k in enumerate(log.scan_steps)}
    landmark_error = np.full(t, np.nan)
    nees, nees_times = [], []
    scan_steps = set(log.scan_steps.tolist())
    nees_steps = {k - 1 for k in scan_steps if k > 0}
    start = time.perf_counter()
    estimator.reset(log.initial_pose.copy(), seed=seed)
    current = np.nan
    for k, obs in enumerate(log.observations()):
        estimator.observe(obs)
        if k in scan_steps:
            est = estimator.estimate()
            if not np.all(np.isfinite(est.pose_mean)):
                raise FloatingPointError(f"the pose estimate became non-finite at step {k}")
            if by_id:
                ids = np.asarray(est.landmark_ids)
                sel = ids < len(true_lms)
                if sel.any():
                    errors = np.linalg.norm(est.landmark_means[sel] - true_lms[ids[sel]], axis=1)
                    current = float(np.mean(errors))
            else:
                a, b = log.scan_offsets[scan_index[k]], log.scan_offsets[scan_index[k] + 1]
                true_ids_seen.update(int(i) for i in log.scan_true_ids[a:b] if 0 <= i < len(true_lms))
                seen = true_lms[sorted(true_ids_seen)]
                current = matched_landmark_error(est.landmark_means, seen)
        if k in nees_steps and np.all(np.isfinite(log.true_poses[k])):
            est = estimator.estimate()
            e = est.pose_mean - log.true_poses[k]
            e[2] = wrap_angle(e[2])
            nees.append(_pose_nees(e, est.pose_cov))
            nees_times.append(log.times[k])
        landmark_error[k] = current
    wall = time.perf_counter() - start
    path = np.asarray(estimator.path)[-t:]
    if not np.all(np.isfinite(path)):
        raise FloatingPointError("the estimated path has non-finite values")
    est = estimator.estimate()
    landmarks = np.full((len(true_lms), 2), np.nan)
    ids = np.asarray(est.landmark_ids)
    if by_id:
        sel = ids < len(true_lms)
        landmarks[ids[sel]] = est.landmark_means[sel]
    elif len(est.landmark_means) and len(true_lms):  # each true landmark's optimally assigned estimate
        from scipy.optimize import linear_sum_assignment

        cost = np.linalg.norm(est.landmark_means[:, None] - true_lms[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        landmarks[cols] = est.landmark_means[rows]
    map_ospa = ospa(est.landmark_means, true_lms) if len(true_lms) else float("nan")
    position_error = np.linalg.norm(path[:, :2] - log.true_poses[:, :2], axis=1)
    diagnostics = estimator.diagnostics() if isinstance(estimator, ReportsDiagnostics) else {}
    return RunResult(
        times=log.times.copy(),
        path=path,
        landmarks=landmarks,
        position_error=position_error,
        landmark_error=landmark_error,
        nees=np.asarray(nees),
        nees_times=np.asarray(nees_times),
        wall_time_s=wall,
        diagnostics=diagnostics,
        landmark_count=len(ids),
        map_ospa=map_ospa,
    )
