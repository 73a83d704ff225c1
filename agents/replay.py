"""Run an estimator over a recorded episode; :mod:`agents.evaluation` scores what it recorded."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, cast

import numpy as np

from agents.estimator import Estimator, ReportsDiagnostics, ReportsLineage, ReportsPartialEstimates, missing_members
from agents.evaluation import RunResult, Trace, evaluate, finite_mean

if TYPE_CHECKING:  # the simulator is not loaded to replay a log
    from slam_env.log import EpisodeLog

__all__ = ["RunResult", "finite_mean", "record", "replay"]


def record(estimator: Estimator, log: EpisodeLog, *, seed: int | None = None) -> Trace:
    """Feed every step of ``log`` to ``estimator`` and record what the scorer needs.

    The map estimate is taken right after each scan (it only changes there),
    the pose estimate one step before each scan (for NEES).

    Raises
    ------
    TypeError
        If ``estimator`` does not implement :class:`agents.Estimator`.
    ValueError
        If the estimator's ``lineage_path()`` (:class:`agents.estimator.ReportsLineage`) is not shaped like its path.
    FloatingPointError
        If the estimate becomes non-finite (the estimator diverged).
    """
    if not isinstance(estimator, Estimator):
        raise TypeError(f"estimator does not implement agents.Estimator (missing {missing_members(estimator)})")
    t = log.n_steps
    scan_steps = set(log.scan_steps.tolist())
    nees_steps = {k - 1 for k in scan_steps if k > 0}
    scan_maps, pose_estimates = [], []
    partial = isinstance(estimator, ReportsPartialEstimates)
    truth_finite = np.isfinite(log.true_poses).all(axis=1)
    start = time.perf_counter()
    estimator.reset(log.initial_pose.copy(), seed=seed)
    for k, obs in enumerate(log.observations()):
        estimator.observe(obs)
        if k in scan_steps:
            if partial:  # the pose is checked where it is asked for (one step before each scan) and in the path
                ids, means = cast(ReportsPartialEstimates, estimator).map_means()
                finite = np.all(np.isfinite(means))
            else:
                est = estimator.estimate()
                ids, means = est.landmark_ids, est.landmark_means
                finite = np.all(np.isfinite(est.pose_mean)) and np.all(np.isfinite(means))
            if not finite:
                raise FloatingPointError(f"the estimate became non-finite at step {k}")
            scan_maps.append((k, np.asarray(ids), np.asarray(means)))
        if k in nees_steps and truth_finite[k]:
            if partial:
                pose_estimates.append((k, *cast(ReportsPartialEstimates, estimator).pose_estimate()))
                if not np.all(np.isfinite(pose_estimates[-1][1])):
                    raise FloatingPointError(f"the estimate became non-finite at step {k}")
            else:
                est = estimator.estimate()
                pose_estimates.append((k, est.pose_mean, est.pose_cov))
    wall = time.perf_counter() - start
    path = np.asarray(estimator.path)[-t:]
    if not np.all(np.isfinite(path)):
        raise FloatingPointError("the estimated path has non-finite values")
    lineage = estimator.lineage_path() if isinstance(estimator, ReportsLineage) else None
    if lineage is not None:
        lineage = np.asarray(lineage)[-t:]
        if lineage.shape != path.shape:
            raise ValueError(f"lineage_path() must have the path's shape {path.shape}, got {lineage.shape}")
        if not np.all(np.isfinite(lineage)):
            raise FloatingPointError("the lineage path has non-finite values")
    diagnostics = estimator.diagnostics() if isinstance(estimator, ReportsDiagnostics) else {}
    final = estimator.estimate()
    return Trace(path, scan_maps, pose_estimates, final, estimator.association_mode, wall, diagnostics, lineage)


def replay(estimator: Estimator, log: EpisodeLog, *, seed: int | None = None) -> RunResult:
    """Run ``estimator`` over ``log`` (:func:`record`) and score it (:func:`agents.evaluation.evaluate`).

    Parameters
    ----------
    estimator : Estimator
        Any object with the protocol; it is reset at ``log.initial_pose``.
    log : EpisodeLog
    seed : int, optional
        Passed to ``estimator.reset``.
    """
    return evaluate(log, record(estimator, log, seed=seed))
