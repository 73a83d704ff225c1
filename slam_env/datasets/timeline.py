"""Turning time-stamped odometry and measurements into an :class:`~slam_env.EpisodeLog`."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from slam_env.config import EnvConfig
from slam_env.log import EpisodeLog

__all__ = ["MAX_ODOMETRY_GAP_S", "merge_timeline"]

#: A longer gap between odometry samples [s] is warned of (the command is held across it).
MAX_ODOMETRY_GAP_S = 10.0


def merge_timeline(
    odometry_times: np.ndarray,
    odometry: np.ndarray,
    scan_times: np.ndarray,
    scan_ids: list[np.ndarray],
    scan_ranges: list[np.ndarray],
    scan_bearings: list[np.ndarray],
    *,
    truth: Callable[[np.ndarray], np.ndarray],
    initial_pose: np.ndarray,
    true_landmarks: np.ndarray,
    config: EnvConfig,
    name: str,
    metadata: dict,
    extra_times: np.ndarray | None = None,
) -> EpisodeLog:
    """One step per interval between consecutive events (odometry, scans, ``extra_times``).

    The odometry is a piecewise-constant command: the sample at time t_i holds
    until the next one. Every event time becomes a step boundary, so each scan
    is taken exactly at the end of a step (no rounding of its time stamp), and
    a step's control is the command active at its start. Scans outside the
    odometry's time span are dropped (counted in ``metadata``).

    Parameters
    ----------
    odometry_times : ndarray, shape (K,)
        Increasing time stamps [s].
    odometry : ndarray, shape (K, 2)
    scan_times : ndarray, shape (S,)
        Increasing scan time stamps [s].
    scan_ids, scan_ranges, scan_bearings : lists of S arrays
    truth : callable
        Times (T,) -> true poses (T, 3), NaN where unknown.
    initial_pose : ndarray, shape (3,)
        Pose at ``odometry_times[0]``.
    """
    start, end = float(odometry_times[0]), float(odometry_times[-1])
    inside = (scan_times > start) & (scan_times <= end)
    events = [odometry_times[1:], scan_times[inside]]
    if extra_times is not None:
        events.append(extra_times[(extra_times > start) & (extra_times <= end)])
    times = np.unique(np.concatenate(events))
    step_start = np.concatenate([[start], times[:-1]])
    command = np.searchsorted(odometry_times, step_start, side="right") - 1
    controls = odometry[command]
    kept = np.flatnonzero(inside)
    steps = np.searchsorted(times, scan_times[kept])
    counts = np.array([len(scan_ids[s]) for s in kept], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])

    def flat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
        chosen: list[np.ndarray] = [np.asarray(parts[s], dtype=dtype) for s in kept]
        return np.concatenate(chosen) if chosen else np.zeros(0, dtype)

    metadata = {**metadata, "scans_outside_odometry": int(len(scan_times) - len(kept)), "start_time": start}
    gaps = np.diff(odometry_times)
    if len(gaps) and gaps.max() > MAX_ODOMETRY_GAP_S:
        warnings.warn(
            f"{name}: the odometry has a gap of {gaps.max():.3g} s (at {odometry_times[np.argmax(gaps)]:.6g} s); "
            "the filters dead-reckon through it with the last command",
            RuntimeWarning,
            stacklevel=3,
        )
    true_poses = truth(times)
    if len(times) and not np.isfinite(true_poses[:, :2]).all(axis=1).any():
        warnings.warn(
            f"{name}: no ground truth falls inside the odometry's time span; the errors cannot be scored",
            RuntimeWarning,
            stacklevel=3,
        )
    return EpisodeLog(
        times=times,
        true_poses=true_poses,
        odometry=controls,
        controls=np.full_like(controls, np.nan),
        initial_pose=np.asarray(initial_pose, dtype=np.float64),
        scan_steps=steps.astype(np.int64),
        scan_offsets=offsets,
        scan_ids=flat(scan_ids, np.int64),
        scan_ranges=flat(scan_ranges, np.float64),
        scan_bearings=flat(scan_bearings, np.float64),
        true_landmarks=np.asarray(true_landmarks, dtype=np.float64).reshape(-1, 2),
        config=config,
        scenario=name,
        start_time=start,
        metadata=metadata,
    )
