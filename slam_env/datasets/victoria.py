"""Sydney Victoria Park (ACFR, E. Nebot): a utility truck, tree trunks seen by a laser, GPS.

The dead-reckoning inputs (speed, steering; ``aa3_dr.mat``), the tree
detections extracted from the laser (``ObservationDistance.txt``,
``ObservationAngle.txt`` at the times of ``lasersampling.txt``) and the GPS
fixes (``aa3_gpsx.mat``) load into an :class:`~slam_env.EpisodeLog`. There are
no landmark ids (every id is -1): data association must be estimated. The GPS
fixes are the only ground truth: each becomes a step boundary whose true pose
is (longitude [m], latitude [m], NaN); every other step's truth is NaN, and the
GPS gaps stay gaps. The GPS frame is not the estimator's, so errors are taken
after a rigid alignment (:func:`agents.metrics.absolute_trajectory_error`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slam_env.config import EnvConfig, NoiseConfig, SensorConfig, VehicleConfig
from slam_env.datasets.text import DatasetError, read_table
from slam_env.datasets.timeline import merge_timeline
from slam_env.log import EpisodeLog

__all__ = ["VICTORIA_MAX_RANGE", "VICTORIA_NOISE", "VICTORIA_SENSOR", "VICTORIA_TRUCK", "load_victoria"]

#: Filter noise for Victoria Park, tuned against the GPS with the laser 3.78 m ahead of the rear axle
#: and detections within 30 m (whole-log hybrid runs, ML association; benchmarks/bench_victoria.py):
#: per 25 ms dead-reckoning sample, speed 0.5 m/s and steering 0.02 rad; range 0.5 m and bearing
#: 1 deg for the tree detections. (With range 1 m and bearing 3 deg, tuned for the wrong laser
#: position, the whole log ended 19.5 m off; with speed 1 m/s, 12.1 m.)
VICTORIA_NOISE = NoiseConfig(sigma_v=0.5, sigma_g=0.02, sigma_r=0.5, sigma_b=math.radians(1.0))
#: Trees are expected to be detected within 30 m in the front half plane (the laser sees 180 deg
#: and detections reach about 75 m, but far trees are mostly occluded); used by the existence
#: counters of estimated association, not to drop detections.
VICTORIA_SENSOR = SensorConfig(max_range=30.0, field_of_view=math.pi, scan_every=1)
#: The truck's geometry [m]: wheelbase L = 2.83, encoder offset H = 0.76 (info.txt), and the laser at
#: L + a = 2.83 + 0.95 = 3.78 ahead of the rear (encoder) axle and b = 0.5 to the side. The dataset's
#: drawing (car.bmp, which info.txt points to) measures a = 0.95 m from the *front* axle and marks
#: that point "laser and gps position"; Kim's UFastSLAM code uses 3.78 m too.
VICTORIA_TRUCK = {"wheelbase": 2.83, "encoder_offset": 0.76, "laser_x": 3.78, "laser_y": 0.5}
#: The range limit of every published FastSLAM setup on this log [m] (Kim et al. 2008, 2011):
#: about 29% of the detections lie beyond it (up to 75 m), mostly on far, poorly seen trees.
VICTORIA_MAX_RANGE = 30.0

_FILES = ("aa3_dr.mat", "aa3_gpsx.mat", "ObservationDistance.txt", "ObservationAngle.txt", "lasersampling.txt")


def _load_mat(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    from scipy.io import loadmat

    if not path.is_file():
        raise FileNotFoundError(f"dataset file {path} does not exist")
    try:
        data = loadmat(path)
    except Exception as err:  # scipy raises several types for a corrupt file
        raise DatasetError(f"{path}: not a readable MATLAB file ({type(err).__name__}: {err})") from None
    missing = [k for k in keys if k not in data]
    if missing:
        raise DatasetError(f"{path}: missing variable(s) {missing}")
    out = {k: np.asarray(data[k], dtype=np.float64).ravel() for k in keys}
    lengths = {len(v) for v in out.values()}
    if len(lengths) != 1:
        raise DatasetError(f"{path}: variables {list(keys)} have different lengths")
    return out


def load_victoria(
    path: str | Path,
    *,
    noise: NoiseConfig = VICTORIA_NOISE,
    truck: dict[str, float] | None = None,
    initial_heading: float = 0.0,
    max_range: float = VICTORIA_MAX_RANGE,
    duration: float | None = None,
) -> EpisodeLog:
    """Load the Victoria Park log.

    Parameters
    ----------
    path : path
        The dataset folder (``aa3_dr.mat``, ``aa3_gpsx.mat``,
        ``ObservationDistance.txt``, ``ObservationAngle.txt``, ``lasersampling.txt``).
    noise : NoiseConfig
        The filters' noise (see :data:`VICTORIA_NOISE`).
    truck : dict, optional
        Overrides of :data:`VICTORIA_TRUCK` (``wheelbase``, ``encoder_offset``,
        ``laser_x``, ``laser_y`` [m]).
    initial_heading : float
        Heading of the start pose [rad]; the start is (0, 0) in the estimator's frame.
    max_range : float
        Detections beyond this range [m] are dropped (30 m, as published; ``np.inf`` keeps all).
    duration : float, optional
        Use only the first ``duration`` seconds of the log.

    Returns
    -------
    EpisodeLog
        Times in seconds from the first dead-reckoning sample; ``metadata`` holds
        ``motion_model="truck"`` with its parameters and the GPS gaps.

    Raises
    ------
    FileNotFoundError, DatasetError
    """
    if not (isinstance(max_range, (int, float)) and max_range > 0):
        raise ValueError(f"max_range must be a positive distance [m], got {max_range!r}")
    if duration is not None and not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    unknown = sorted(set(truck or {}) - set(VICTORIA_TRUCK))
    if unknown:
        raise ValueError(f"truck: unknown parameter(s) {unknown}; expected {sorted(VICTORIA_TRUCK)}")
    folder = Path(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"Victoria Park folder {folder} does not exist")
    if not (folder / "aa3_dr.mat").exists() and not (folder / "ObservationDistance.txt").exists():
        raise DatasetError(f"{folder} is not a Victoria Park folder (expected {list(_FILES)})")
    dr = _load_mat(folder / "aa3_dr.mat", ("time", "speed", "steering"))
    gps = _load_mat(folder / "aa3_gpsx.mat", ("timeGps", "La_m", "Lo_m"))
    distance = read_table(folder / "ObservationDistance.txt", 18)
    angle = read_table(folder / "ObservationAngle.txt", 18)
    laser_times = read_table(folder / "lasersampling.txt", 1)[:, 0]
    if not (distance.shape == angle.shape and len(laser_times) == len(distance)):
        raise DatasetError(
            f"{folder}: ObservationDistance ({len(distance)} rows), ObservationAngle ({len(angle)}) and "
            f"lasersampling ({len(laser_times)}) must have one row per laser scan"
        )
    t0_ms = float(dr["time"][0])
    order = np.argsort(dr["time"], kind="stable")
    odo_times = (dr["time"][order] - t0_ms) / 1000.0
    controls = np.column_stack([dr["speed"][order], dr["steering"][order]])
    scan_times = (laser_times - t0_ms) / 1000.0
    if duration is not None:
        keep = odo_times <= duration
        odo_times, controls = odo_times[keep], controls[keep]
    detected = (distance > 0) & (distance <= max_range)
    ids = [np.full(int(row.sum()), -1, dtype=np.int64) for row in detected]
    ranges = [distance[i, detected[i]] for i in range(len(distance))]
    bearings = [angle[i, detected[i]] - math.pi / 2 for i in range(len(angle))]  # from the laser's right side
    gps_times = (gps["timeGps"] - t0_ms) / 1000.0
    gps_xy = np.column_stack([gps["Lo_m"], gps["La_m"]])
    gps_order = np.argsort(gps_times, kind="stable")
    gps_times, gps_xy = gps_times[gps_order], gps_xy[gps_order]

    def truth(times: np.ndarray) -> np.ndarray:
        out = np.full((len(times), 3), np.nan)
        idx = np.searchsorted(gps_times, times)
        hit = (idx < len(gps_times)) & (gps_times[np.minimum(idx, len(gps_times) - 1)] == times)
        out[hit, :2] = gps_xy[idx[hit]]
        return out

    gaps = np.diff(gps_times)
    params = {**VICTORIA_TRUCK, **(truck or {})}
    return merge_timeline(
        odo_times,
        controls,
        scan_times,
        ids,
        ranges,
        bearings,
        truth=truth,
        initial_pose=np.array([0.0, 0.0, float(initial_heading)]),
        true_landmarks=np.zeros((0, 2)),
        config=EnvConfig(
            dt=float(np.median(np.diff(odo_times))),
            vehicle=VehicleConfig(wheelbase=params["wheelbase"], length=4.0, width=2.0),
            sensor=VICTORIA_SENSOR,
            noise=noise,
        ),
        name="victoria_park",
        metadata={
            "source": "victoria_park",
            "truth_frame": "other",  # GPS: scored after a rigid alignment only
            "motion_model": "truck",
            "truck": params,
            "max_range_m": float(max_range),
            "detections_beyond_range": int(np.sum(distance > max_range)),
            "time_offset_ms": t0_ms,
            "gps_fixes": len(gps_times),
            "gps_gaps_over_5s": int(np.sum(gaps > 5.0)),
            "gps_longest_gap_s": float(gaps.max()) if len(gaps) else 0.0,
        },
        extra_times=gps_times,
    )
