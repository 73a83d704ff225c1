"""The one scorer: what a run of an estimator on a log measures (REFERENCE.md section 5).

Both commands, the benchmarks and :func:`agents.replay` score through
:func:`evaluate`. Two families of numbers, named apart so that they are never
confused:

- **unaligned** errors against truth in the estimator's own frame (simulated
  logs, and real logs that start at the true pose): ``position_error`` and
  ``landmark_error`` per step, their time means, NEES;
- **aligned** errors after the best rigid 2-D alignment of the path onto the
  truth (:func:`agents.metrics.align_2d`): ``ate_m`` (the position RMSE),
  ``aligned_landmark_rmse_m`` and ``aligned_map_ospa_m``. For a log whose truth
  is in another frame (``metadata["truth_frame"] == "other"``, Victoria Park's
  GPS) only these are defined; the unaligned ones are NaN.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from agents.gwi import wrap_angle
from agents.gwi.gaussian import psd_eigen
from agents.metrics import absolute_trajectory_error, align_2d, matched_landmark_error, ospa

__all__ = [
    "MAX_TRUTH_JUMP_M",
    "RunResult",
    "Trace",
    "evaluate",
    "finite_mean",
    "scored_truth",
    "truth_in_estimator_frame",
    "truth_jumps",
]

#: A fix of truth in another frame (GPS) this far [m] from the position interpolated in time between
#: its two neighbouring fixes is a jump and is left out of the aligned metrics. On Victoria Park the
#: GPS jitter leaves 99% of the fixes within 2 m of that interpolation and all but one within 12 m;
#: the one beyond (136 m) is the jump the dataset's notes warn of.
MAX_TRUTH_JUMP_M = 20.0


def finite_mean(values: np.ndarray) -> float:
    """Mean of the finite values; NaN (without a warning) when there are none."""
    values = np.asarray(values, dtype=np.float64)
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else float("nan")


def truth_jumps(times: np.ndarray, positions: np.ndarray, max_jump: float = MAX_TRUTH_JUMP_M) -> np.ndarray:
    """Which true positions (T, 2) at ``times`` (T,) jump from the track of their neighbours (bool, T).

    A point is a jump when it lies more than ``max_jump`` [m] from the
    position interpolated linearly in time between its previous and next
    kept points. The worst such point is rejected first and the test repeated,
    so that a jump does not also condemn the neighbours it pulls; the first
    and last points are never rejected.
    """
    jumps = np.zeros(len(times), dtype=bool)
    kept = np.arange(len(times))
    while len(kept) >= 3:
        t, p = times[kept], positions[kept]
        w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
        residual = np.linalg.norm(p[1:-1] - (p[:-2] + w[:, None] * (p[2:] - p[:-2])), axis=1)
        worst = int(np.argmax(residual))
        if residual[worst] <= max_jump:
            break
        jumps[kept[worst + 1]] = True
        kept = np.delete(kept, worst + 1)
    return jumps


def truth_in_estimator_frame(log: Any) -> bool:
    """True when the log's truth shares the estimator's frame (everything but GPS-like truth)."""
    return log.metadata.get("truth_frame", "same") != "other"


@dataclasses.dataclass
class Trace:
    """What :func:`agents.replay` recorded of one run, for :func:`evaluate`.

    Attributes
    ----------
    path : ndarray, shape (T, 3)
    scan_maps : list of (step, ids, means)
        The map estimate right after each scan.
    pose_estimates : list of (step, mean (3,), cov (3, 3))
        The pose estimate one step before each scan (for NEES).
    final : SLAMEstimate
    association_mode : str
    wall_time_s : float
    diagnostics : dict
    lineage_path : ndarray, shape (T, 3), optional
        The path the final map was built from (:class:`agents.estimator.ReportsLineage`), when kept.
    """

    path: np.ndarray
    scan_maps: list[tuple[int, np.ndarray, np.ndarray]]
    pose_estimates: list[tuple[int, np.ndarray, np.ndarray]]
    final: Any
    association_mode: str
    wall_time_s: float
    diagnostics: dict[str, Any]
    lineage_path: np.ndarray | None = None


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
        Final estimated landmark positions by true id; NaN for landmarks never
        seen. For ``association_mode == "ml"`` each true landmark's estimate
        under the optimal one-to-one assignment.
    position_error : ndarray, shape (T,)
        Unaligned ||(x, y)_est - (x, y)_true|| at each step [m] (NaN where there
        is no truth, and everywhere when the truth is in another frame).
    landmark_error : ndarray, shape (T,)
        Unaligned mean over the landmarks mapped so far of ||mu_est - mu_true||
        [m] (for ML association: under the optimal assignment to the true
        landmarks observed so far); NaN before the first scan; held between scans.
    nees : ndarray, shape (S,)
        Pose NEES e^T P^+ e one step before each scan (P: the estimate's pose
        covariance; the heading error wrapped). Taken before rather than right
        after a scan because sampling zeroes the particles' own pose
        covariances, and a depleted cloud is then degenerate.
    nees_times : ndarray, shape (S,)
    wall_time_s : float
    diagnostics : dict
        The estimator's ``diagnostics()`` when it reports them.
    landmark_count : int
        Landmarks in the final map.
    map_ospa : float
        Unaligned OSPA distance (cutoff 5 m, order 1) between the final map and
        the true landmarks [m].
    ate_m : float
        Position RMSE after the best rigid 2-D alignment over the steps with truth [m].
    aligned_landmark_rmse_m, aligned_map_ospa_m : float
        The final map in the truth's frame after that alignment: RMSE of
        ``landmarks`` [m], and OSPA (cutoff 5 m) [m].
    ate_median_m : float
        Median position error after that alignment [m].
    lineage_ate_m : float
        ``ate_m`` of the lineage path (:class:`agents.estimator.ReportsLineage`), under its own alignment
        (NaN when the estimator kept none).
    lineage_position_error_mean : float
        ``position_error_mean`` of the lineage path: its unaligned time-mean position error [m] (NaN when
        the estimator kept none, or the truth is in another frame).
    lineage_path : ndarray, shape (T, 3), optional
        That path (None when the estimator kept none).
    alignment : dict
        ``rotation_rad`` and ``shift_m`` of the alignment (empty without truth).
    truth_points : int
        Steps with a true position used by the aligned metrics.
    truth_rejected : int
        True positions left out as jumps (:func:`truth_jumps`; truth in another frame only).
    landmarks_within_1m : float
        Fraction of the final map's landmarks within 1 m of a true landmark after the alignment
        (NaN without true landmarks).
    real_time_factor : float
        Log duration / wall time.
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
    ate_m: float = float("nan")
    aligned_landmark_rmse_m: float = float("nan")
    aligned_map_ospa_m: float = float("nan")
    ate_median_m: float = float("nan")
    alignment: dict[str, Any] = dataclasses.field(default_factory=dict)
    truth_points: int = 0
    truth_rejected: int = 0
    landmarks_within_1m: float = float("nan")
    real_time_factor: float = float("nan")
    landmark_nees_mean: float = float("nan")
    lineage_ate_m: float = float("nan")
    lineage_position_error_mean: float = float("nan")
    lineage_path: np.ndarray | None = None

    @property
    def position_error_mean(self) -> float:
        """Time-averaged unaligned position error norm [m]."""
        return finite_mean(self.position_error)

    @property
    def position_rmse(self) -> float:
        """Time-averaged unaligned position RMSE sqrt(mean ||e||^2) [m]."""
        return float(np.sqrt(finite_mean(self.position_error**2)))

    @property
    def final_position_error(self) -> float:
        """Unaligned position error at the last step [m]."""
        return float(self.position_error[-1])

    @property
    def landmark_error_mean(self) -> float:
        """Time-averaged unaligned landmark error norm (from the first scan on) [m]."""
        return finite_mean(self.landmark_error)

    @property
    def final_landmark_error(self) -> float:
        """Unaligned landmark error at the last step [m]."""
        return float(self.landmark_error[-1])

    @property
    def nees_mean(self) -> float:
        """Mean pose NEES over the scans (3 for a consistent filter)."""
        return finite_mean(self.nees)

    @property
    def nees_median(self) -> float:
        """Median pose NEES over the scans (a few huge values dominate the mean)."""
        finite = self.nees[np.isfinite(self.nees)]
        return float(np.median(finite)) if finite.size else float("nan")

    def metrics(self) -> dict[str, float]:
        """The scalar scores an experiment stores for this run (JSON-able; NaN where undefined)."""
        return {
            "position_error_mean": self.position_error_mean,
            "position_error_final": self.final_position_error,
            "position_rmse": self.position_rmse,
            "landmark_error_mean": self.landmark_error_mean,
            "landmark_error_final": self.final_landmark_error,
            "nees_mean": self.nees_mean,
            "nees_median": self.nees_median,
            "landmark_nees_mean": self.landmark_nees_mean,
            "wall_time_s": self.wall_time_s,
            "ate_m": self.ate_m,
            "ate_median_m": self.ate_median_m,
            "lineage_ate_m": self.lineage_ate_m,
            "lineage_position_error_mean": self.lineage_position_error_mean,
            "aligned_landmark_rmse_m": self.aligned_landmark_rmse_m,
            "aligned_map_ospa_m": self.aligned_map_ospa_m,
            "map_ospa_m": self.map_ospa,
            "landmarks": float(self.landmark_count),
            "truth_points": float(self.truth_points),
            "truth_rejected": float(self.truth_rejected),
            "landmarks_within_1m": self.landmarks_within_1m,
            "diverged": float(bool(self.diagnostics.get("diverged", False))),
            "real_time_factor": self.real_time_factor,
        }


def _pose_nees(error: np.ndarray, cov: np.ndarray) -> float:
    """e^T P^+ e through the eigendecomposition (P may be singular: directions
    with no spread are left out, as a pseudo-inverse does)."""
    values, vectors, keep = psd_eigen(cov)
    projected = vectors.T @ error
    return float(np.sum(projected[keep] ** 2 / values[keep]))


def _landmark_nees(est: Any, rows: np.ndarray, truth: np.ndarray) -> float:
    """Mean over the final map's landmarks of e^T Sigma^-1 e (2 for a consistent filter), e the error of the
    estimate ``rows`` against ``truth``; Sigma is the reported mixture covariance, solved, not inverted
    (NaN without covariances or landmarks)."""
    covs = np.asarray(getattr(est, "landmark_covs", np.zeros((0, 2, 2))))
    if not len(rows) or covs.shape != (len(est.landmark_means), 2, 2):
        return float("nan")
    error = est.landmark_means[rows] - truth
    try:
        solved = np.linalg.solve(covs[rows], error[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a degenerate covariance: no consistency figure rather than a huge one
        return float("nan")
    return float(np.mean(np.sum(error * solved, axis=1)))


def _landmark_error_series(log: Any, trace: Trace, by_id: bool) -> np.ndarray:
    true_lms = log.true_landmarks
    landmark_error = np.full(log.n_steps, np.nan)
    scan_index = {int(k): s for s, k in enumerate(log.scan_steps)}
    true_ids_seen: set[int] = set()
    current, previous = np.nan, 0
    for step, ids, means in trace.scan_maps:
        landmark_error[previous:step] = current
        if by_id:
            sel = ids < len(true_lms)
            if sel.any():
                current = float(np.mean(np.linalg.norm(means[sel] - true_lms[ids[sel]], axis=1)))
        else:
            a, b = log.scan_offsets[scan_index[step]], log.scan_offsets[scan_index[step] + 1]
            true_ids_seen.update(int(i) for i in log.scan_true_ids[a:b] if 0 <= i < len(true_lms))
            current = matched_landmark_error(means, true_lms[sorted(true_ids_seen)])
        previous = step
    landmark_error[previous:] = current
    return landmark_error


def scored_truth(log: Any) -> tuple[np.ndarray, int]:
    """The steps whose truth the scorer uses (T,) and how many fixes it rejected as jumps.

    A step counts when its true position is finite; for truth in another frame
    (GPS) a fix more than :data:`MAX_TRUTH_JUMP_M` from its neighbours'
    interpolation is left out as well (:func:`truth_jumps`).
    """
    truth = log.true_poses[:, :2]
    has_truth = np.isfinite(truth).all(axis=1)
    if truth_in_estimator_frame(log):
        return has_truth, 0
    steps = np.flatnonzero(has_truth)
    jumps = truth_jumps(log.times[steps], truth[steps])
    has_truth[steps[jumps]] = False
    return has_truth, int(jumps.sum())


def evaluate(log: Any, trace: Trace) -> RunResult:
    """Score one recorded run against the log's truth (the module docstring says which numbers)."""
    true_lms = log.true_landmarks
    by_id = trace.association_mode == "known"
    same_frame = truth_in_estimator_frame(log)
    est = trace.final
    path = trace.path
    nees, nees_times = [], []
    for step, mean, cov in trace.pose_estimates:
        if np.all(np.isfinite(log.true_poses[step])):
            e = mean - log.true_poses[step]
            e[2] = wrap_angle(e[2])
            nees.append(_pose_nees(e, cov))
            nees_times.append(log.times[step])
    landmarks = np.full((len(true_lms), 2), np.nan)
    ids = np.asarray(est.landmark_ids)
    rows, cols = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)  # estimate k <-> true landmark
    if by_id:
        rows = np.flatnonzero(ids < len(true_lms))
        cols = ids[rows]
    elif len(est.landmark_means) and len(true_lms):  # each true landmark's optimally assigned estimate
        from scipy.optimize import linear_sum_assignment

        cost = np.linalg.norm(est.landmark_means[:, None] - true_lms[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
    landmarks[cols] = est.landmark_means[rows]
    landmark_nees = _landmark_nees(est, rows, true_lms[cols]) if same_frame else float("nan")
    truth = log.true_poses[:, :2]
    has_truth, rejected = scored_truth(log)
    aligned: dict[str, Any] = {"truth_rejected": rejected}
    rot, shift = np.eye(2), np.zeros(2)
    if has_truth.sum() >= 2:
        rot, shift = align_2d(path[has_truth], truth[has_truth])
        errors = np.linalg.norm(path[has_truth, :2] @ rot.T + shift - truth[has_truth], axis=1)
        aligned["ate_m"] = absolute_trajectory_error(path[has_truth], truth[has_truth])
        aligned["ate_median_m"] = float(np.median(errors))
        aligned["alignment"] = {"rotation_rad": float(math.atan2(rot[1, 0], rot[0, 0])), "shift_m": shift.tolist()}
        if trace.lineage_path is not None:
            aligned["lineage_ate_m"] = absolute_trajectory_error(trace.lineage_path[has_truth], truth[has_truth])
    if len(true_lms) and len(est.landmark_means):
        moved = est.landmark_means @ rot.T + shift
        aligned["aligned_map_ospa_m"] = ospa(moved, true_lms)
        nearest = np.linalg.norm(moved[:, None] - true_lms[None], axis=-1).min(axis=1)
        aligned["landmarks_within_1m"] = float(np.mean(nearest <= 1.0))
        mapped = np.isfinite(landmarks).all(axis=1)
        if mapped.any():
            error = landmarks[mapped] @ rot.T + shift - true_lms[mapped]
            aligned["aligned_landmark_rmse_m"] = float(np.sqrt(np.mean(np.sum(error**2, axis=1))))
    lineage_error_mean = float("nan")
    if same_frame:
        position_error = np.linalg.norm(path[:, :2] - log.true_poses[:, :2], axis=1)
        landmark_error = _landmark_error_series(log, trace, by_id)
        map_ospa = ospa(est.landmark_means, true_lms) if len(true_lms) else float("nan")
        if trace.lineage_path is not None:
            lineage_error = np.linalg.norm(trace.lineage_path[:, :2] - log.true_poses[:, :2], axis=1)
            lineage_error_mean = finite_mean(lineage_error)
    else:
        position_error = np.full(log.n_steps, np.nan)
        landmark_error = np.full(log.n_steps, np.nan)
        map_ospa = float("nan")
    return RunResult(
        times=log.times.copy(),
        path=path,
        landmarks=landmarks,
        position_error=position_error,
        landmark_error=landmark_error,
        nees=np.asarray(nees) if same_frame else np.zeros(0),
        nees_times=np.asarray(nees_times) if same_frame else np.zeros(0),
        wall_time_s=trace.wall_time_s,
        diagnostics=trace.diagnostics,
        landmark_count=len(ids),
        map_ospa=map_ospa,
        truth_points=int(has_truth.sum()),
        real_time_factor=float((log.times[-1] - log.start_time) / max(trace.wall_time_s, 1e-9)),
        landmark_nees_mean=landmark_nees,
        lineage_path=trace.lineage_path,
        lineage_position_error_mean=lineage_error_mean,
        **aligned,
    )
