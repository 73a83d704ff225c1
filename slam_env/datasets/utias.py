"""UTIAS Multi-Robot Cooperative Localization and Mapping (MRCLAM) datasets (Leung et al., IJRR 2011).

Five robots in an indoor area with 15 barcoded landmarks and motion-capture
ground truth. Each robot's unicycle odometry (v [m/s], w [rad/s]) and its
range-bearing measurements of barcodes load into an :class:`~slam_env.EpisodeLog`:
barcodes are mapped through ``Barcodes.dat`` to landmark ids 0-14 (subjects
6-20), measurements of other robots (subjects 1-5) and of unknown barcodes are
dropped (and counted), and the ground-truth poses and landmarks are attached.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from slam_env.config import EnvConfig, NoiseConfig, SensorConfig
from slam_env.datasets.text import DatasetError, read_table
from slam_env.datasets.timeline import merge_timeline
from slam_env.geometry import wrap_angle
from slam_env.log import EpisodeLog

__all__ = [
    "UTIAS_NOISE",
    "UTIAS_SENSOR",
    "check_odometry_curvature",
    "check_odometry_scale",
    "load_utias",
    "odometry_curvature_from_truth",
    "odometry_scale_from_truth",
]

FIRST_LANDMARK_SUBJECT = 6
ROBOT_SUBJECTS = range(1, 6)

#: Default noise of the filters on MRCLAM, from Dataset 6 against its ground truth: 1-s averages
#: of robot 1's odometry differ from the motion capture by 0.0125 m/s and 0.035 rad/s (0.1 m/s and
#: 0.29 rad/s per sample at the ~67 Hz odometry rate, rounded up here). The camera's range error
#: grows with the range: over robots 1-5 its robust standard deviation is 0.07 m at 1-2 m, 0.18 m
#: at 3-4 m and 0.21-0.26 m beyond 4 m (``benchmarks/bench_utias.py --range-residuals``), roughly
#: 0.045 m per m of range; the filters take sqrt(0.05^2 + (0.07 r)^2) [m], inflated for the bias
#: and the outliers as the bearing's 0.03 rad is against its robust 0.007-0.013 rad. With a
#: constant sigma_r = 0.1 m (the default before) far measurements misassociated with the
#: neighbours that stand 0.18-0.28 m apart. ``sigma_g`` is the angular-velocity noise [rad/s] of
#: the unicycle model.
UTIAS_NOISE = NoiseConfig(sigma_v=0.1, sigma_g=0.3, sigma_r=0.05, sigma_b=0.03, sigma_r_per_m=0.07)
#: The robots' camera: measurements reach 8.6 m and +/- 33 deg in Dataset 6.
UTIAS_SENSOR = SensorConfig(max_range=9.0, field_of_view=math.radians(66.0), scan_every=1)


def _interpolate_poses(gt: np.ndarray, times: np.ndarray) -> np.ndarray:
    order = np.argsort(gt[:, 0], kind="stable")
    gt = gt[order]
    heading = np.unwrap(gt[:, 3])
    out = np.column_stack(
        [
            np.interp(times, gt[:, 0], gt[:, 1]),
            np.interp(times, gt[:, 0], gt[:, 2]),
            wrap_angle(np.interp(times, gt[:, 0], heading)),
        ]
    )
    out[(times < gt[0, 0]) | (times > gt[-1, 0])] = np.nan
    return out


def load_utias(
    path: str | Path,
    robot: int = 1,
    *,
    noise: NoiseConfig = UTIAS_NOISE,
    max_range: float = UTIAS_SENSOR.max_range,
    duration: float | None = None,
    odometry_scale: tuple[float, float] = (1.0, 1.0),
    odometry_curvature: float = 0.0,
) -> EpisodeLog:
    """Load one robot of a MRCLAM dataset folder.

    Parameters
    ----------
    path : path
        A ``MRCLAM_DatasetN`` folder (``Barcodes.dat``, ``Landmark_Groundtruth.dat``,
        ``RobotN_Odometry.dat``, ``RobotN_Measurement.dat``, ``RobotN_Groundtruth.dat``).
    robot : int
        1 to 5.
    noise : NoiseConfig
        The filters' noise (the log's ``config.noise``); see :data:`UTIAS_NOISE`.
    max_range : float
        Measurements beyond this range [m] are dropped, and the sensor's reach (where the existence
        counters expect a landmark) is the shorter of it and the camera's 9 m. The default keeps
        all of Dataset 6. A shorter reach drops the noisiest measurements but loses more than it
        gains: FastSLAM 2.0 with ML association ended 1.18 m (4 m) and 1.44 m (3 m) off against
        0.69 m with every measurement (``benchmarks/results/utias_max_range_*_numba.json``, with
        the constant range noise of before).
    duration : float, optional
        Use only the first ``duration`` seconds of the log.
    odometry_scale : (float, float)
        Factors on the logged forward speed and turn rate, a wheel calibration: the filters receive
        (s_v v, s_w w). :func:`odometry_scale_from_truth` measures them against the motion capture.
    odometry_curvature : float
        A curvature bias k [rad/m] added to the turn rate per metre driven: the filters receive the
        turn rate s_w w + k s_v v (unequal wheel diameters; :func:`odometry_curvature_from_truth`).

    Returns
    -------
    EpisodeLog
        Times in seconds from the first odometry sample; ``metadata`` holds
        ``motion_model="unicycle"``, the dataset, the robot and the counts of
        dropped measurements.

    Raises
    ------
    FileNotFoundError, DatasetError
        For a missing file, a truncated line or a non-numeric field (naming the
        file and line), or a folder that is not a MRCLAM dataset.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"UTIAS dataset folder {folder} does not exist")
    if not (folder / "Barcodes.dat").exists() or not (folder / "Landmark_Groundtruth.dat").exists():
        raise DatasetError(
            f"{folder} is not a UTIAS MRCLAM dataset folder (no Barcodes.dat / Landmark_Groundtruth.dat)"
        )
    if robot not in ROBOT_SUBJECTS:
        raise ValueError(f"robot must be 1 to 5, got {robot!r}")
    if isinstance(max_range, bool) or not (isinstance(max_range, (int, float)) and max_range > 0):
        raise ValueError(f"max_range must be a positive distance [m] (inf keeps all), got {max_range!r}")
    scale = check_odometry_scale(odometry_scale)
    curvature = check_odometry_curvature(odometry_curvature)
    barcodes = read_table(folder / "Barcodes.dat", 2).astype(np.int64)
    landmarks = read_table(folder / "Landmark_Groundtruth.dat", 5)
    odometry = read_table(folder / f"Robot{robot}_Odometry.dat", 3)
    measurements = read_table(folder / f"Robot{robot}_Measurement.dat", 4)
    groundtruth = read_table(folder / f"Robot{robot}_Groundtruth.dat", 4)

    subject_of_barcode = {int(b): int(s) for s, b in barcodes}
    order = np.argsort(landmarks[:, 0], kind="stable")
    landmarks = landmarks[order]
    subjects = landmarks[:, 0].astype(np.int64)
    landmark_id = {int(s): i for i, s in enumerate(subjects)}

    t0 = float(odometry[0, 0])
    odometry = odometry[np.argsort(odometry[:, 0], kind="stable")]
    measurements = measurements[np.argsort(measurements[:, 0], kind="stable")]
    subject = np.array([subject_of_barcode.get(int(b), -1) for b in measurements[:, 1]])
    is_robot = np.isin(subject, list(ROBOT_SUBJECTS))
    is_landmark = np.isin(subject, subjects)
    in_reach = measurements[:, 2] <= max_range
    kept = measurements[is_landmark & in_reach]
    ids = np.array([landmark_id[int(s)] for s in subject[is_landmark & in_reach]], dtype=np.int64)
    scan_times, first = np.unique(kept[:, 0], return_index=True)
    bounds = np.append(first, len(kept))
    scans = [slice(bounds[i], bounds[i + 1]) for i in range(len(scan_times))]
    groundtruth[:, 0] -= t0

    def truth(times: np.ndarray) -> np.ndarray:
        return _interpolate_poses(groundtruth, times)

    if duration is not None:
        if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        odometry = odometry[odometry[:, 0] - t0 <= duration]
    odo_times = odometry[:, 0] - t0
    controls = odometry[:, 1:3] * scale
    if curvature != 0.0:
        controls[:, 1] += curvature * controls[:, 0]
    initial = truth(np.array([0.0]))[0]
    if not np.all(np.isfinite(initial)):
        initial = groundtruth[np.argmin(np.abs(groundtruth[:, 0])), 1:4]
    return merge_timeline(
        odo_times,
        controls,
        scan_times - t0,
        [ids[s] for s in scans],
        [kept[s, 2] for s in scans],
        [kept[s, 3] for s in scans],
        truth=truth,
        initial_pose=initial,
        true_landmarks=landmarks[:, 1:3],
        # the nominal step is the odometry period: the filters scale Q by nominal / actual duration
        config=EnvConfig(
            dt=float(np.median(np.diff(odo_times))),
            sensor=dataclasses.replace(UTIAS_SENSOR, max_range=min(float(max_range), UTIAS_SENSOR.max_range)),
            noise=noise,
        ),
        name=f"utias/{folder.name}/robot{robot}",
        metadata={
            "source": "utias",
            "dataset": folder.name,
            "robot": robot,
            "motion_model": "unicycle",
            "time_offset_s": t0,
            "dropped_robot_measurements": int(is_robot.sum()),
            "dropped_unknown_barcodes": int((~is_robot & ~is_landmark).sum()),
            "max_range_m": float(max_range),
            "odometry_scale": scale.tolist(),
            "odometry_curvature_rad_per_m": curvature,
            "measurements_beyond_range": int((is_landmark & ~in_reach).sum()),
            "landmark_subjects": subjects.tolist(),
        },
    )


def check_odometry_scale(value: Any) -> np.ndarray:
    """``value`` as the two factors (speed, turn rate) of :func:`load_utias`'s ``odometry_scale``.

    Raises
    ------
    ValueError
        Unless ``value`` is two finite positive numbers (booleans are not factors).
    """
    try:
        items = list(value)
    except TypeError:
        items = []
    if len(items) == 2 and not any(isinstance(v, (bool, np.bool_)) for v in items):
        try:
            pair = np.asarray(items, dtype=np.float64)
        except (TypeError, ValueError):
            pair = np.empty(0)
        if pair.shape == (2,) and np.all(np.isfinite(pair)) and np.all(pair > 0):
            return pair
    raise ValueError(f"odometry_scale must be two positive finite factors (speed, turn rate), got {value!r}")


def _odometry_against_truth(folder: Path, robot: int, window_s: float) -> tuple[float, float, np.ndarray]:
    """One robot's logged odometry beside its motion capture.

    Returns the logged and the true distance over the 1-s steps in which the robot moves, and a
    (K, 3) array of ``window_s``-second windows: logged turn [rad], logged distance [m], true turn
    [rad]. Steps and windows across a gap in the motion capture (a jump of 0.5 m in a second, or a
    heading change that differs by more than 0.5 rad/s from the logged) are left out.
    """
    odometry = read_table(folder / f"Robot{robot}_Odometry.dat", 3)
    groundtruth = read_table(folder / f"Robot{robot}_Groundtruth.dat", 4)
    odometry = odometry[np.argsort(odometry[:, 0], kind="stable")]
    groundtruth = groundtruth[np.argsort(groundtruth[:, 0], kind="stable")]
    start, end = max(odometry[0, 0], groundtruth[0, 0]), min(odometry[-1, 0], groundtruth[-1, 0])
    steps = np.diff(odometry[:, 0])
    travelled = np.concatenate([np.zeros((1, 2)), np.cumsum(odometry[:-1, 1:3] * steps[:, None], axis=0)])  # (T, 2)
    seconds = np.arange(start, end, 1.0)
    logged = np.diff(np.interp(seconds, odometry[:, 0], travelled[:, 0]))
    moved = np.hypot(*(np.diff(np.interp(seconds, groundtruth[:, 0], groundtruth[:, k])) for k in (1, 2)))
    forward = (logged > 0.05) & (moved < 0.5)  # moving, and no gap in the motion capture
    windows = np.arange(start, end, window_s)
    logged_turn = np.diff(np.interp(windows, odometry[:, 0], travelled[:, 1]))
    logged_distance = np.diff(np.interp(windows, odometry[:, 0], travelled[:, 0]))
    true_turn = np.diff(np.interp(windows, groundtruth[:, 0], np.unwrap(groundtruth[:, 3])))
    ok = np.abs(true_turn - logged_turn) < 0.5 * window_s
    table = np.column_stack([logged_turn, logged_distance, true_turn])[ok]
    return float(logged[forward].sum()), float(moved[forward].sum()), table


def _robots_to_fit(robots: Iterable[int], window_s: float) -> list[int]:
    robots = list(robots)
    if not (isinstance(window_s, (int, float)) and math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s must be a positive number of seconds, got {window_s!r}")
    if not robots:
        raise ValueError("robots must name at least one robot of the dataset")
    return robots


def check_odometry_curvature(value: Any) -> float:
    """``value`` as :func:`load_utias`'s ``odometry_curvature`` [rad/m].

    Raises
    ------
    ValueError
        Unless ``value`` is a finite real number (a boolean is not a curvature).
    """
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        if math.isfinite(value):
            return float(value)
    raise ValueError(f"odometry_curvature must be a finite curvature bias [rad/m], got {value!r}")


def odometry_scale_from_truth(path: str | Path, robots: Iterable[int], window_s: float = 20.0) -> tuple[float, float]:
    """The odometry's scale factors (speed, turn rate) against the motion capture of ``robots``.

    The speed's factor is the motion capture's displacement, summed over the
    1-s steps in which a robot moves, against the logged distance of those
    steps. The turn rate's is the least-squares slope (with an offset) of the
    motion capture's heading change against the logged one over windows of
    ``window_s`` seconds: long windows keep the logged rate's noise from
    flattening the slope (on Dataset 6 it is 0.90 over 1-s windows and 0.95
    over 5-s and 20-s ones). Steps and windows across a gap in the motion
    capture (a jump of 0.5 m in a second, or a heading change that differs by
    more than 0.5 rad/s from the logged) are left out. On Dataset 6 the five
    robots give (0.937, 0.946), and any four of them 0.930-0.942 and
    0.935-0.951: the wheel odometry reports about 7% more distance and 6%
    more turning than the robots made. The factors come from the session's
    own motion capture, so a benchmark should take a robot's factors from the
    other robots (``benchmarks/bench_utias.py --odometry-scale held-out``).

    Returns
    -------
    (float, float)
        The factors for :func:`load_utias`'s ``odometry_scale``.

    Raises
    ------
    ValueError
        If ``robots`` is empty, ``window_s`` is not positive, or the logs hold too little motion to
        measure (under 1 m driven, or fewer than three windows).
    """
    robots = _robots_to_fit(robots, window_s)
    distance_logged = distance_true = 0.0
    tables = []
    for robot in robots:
        logged, moved, table = _odometry_against_truth(Path(path), robot, window_s)
        distance_logged += logged
        distance_true += moved
        tables.append(table)
    windows = np.concatenate(tables)
    x, y = windows[:, 0], windows[:, 2]
    if distance_logged < 1.0 or len(x) < 3:
        raise ValueError(f"robots {robots}: too little motion to measure the odometry's scale")
    slope = np.linalg.lstsq(np.column_stack([x, np.ones_like(x)]), y, rcond=None)[0][0]
    return distance_true / distance_logged, float(slope)


def odometry_curvature_from_truth(
    path: str | Path, robots: Iterable[int], odometry_scale: Any, window_s: float = 20.0
) -> float:
    """The odometry's curvature bias [rad/m] against the motion capture of ``robots``.

    Wheels of unequal diameter turn a differential-drive robot that its
    odometry reports as driving straight, by an angle proportional to the
    distance driven (the type-A systematic error of Borenstein and Feng's
    UMBmark, 1996). With ``odometry_scale`` (s_v, s_w) applied, the bias is the
    least-squares slope, through the origin, of the turn left over
    (true - s_w * logged) against the calibrated distance (s_v * logged) over
    windows of ``window_s`` seconds. On Dataset 6 any four robots give -0.034
    to -0.047 rad/m: the robots turn about 2 deg per metre more to the right
    than their odometry says. With it dead reckoning ends closer to the truth
    on four robots of five, but the ML runs did worse (README, UTIAS section;
    ``benchmarks/results/utias_odometry_curvature_held_out_numba.json``).

    Returns
    -------
    float
        The curvature for :func:`load_utias`'s ``odometry_curvature`` [rad/m].

    Raises
    ------
    ValueError
        As :func:`odometry_scale_from_truth`, and for a bad ``odometry_scale``.
    """
    robots = _robots_to_fit(robots, window_s)
    s_v, s_w = check_odometry_scale(odometry_scale)
    windows = np.concatenate([_odometry_against_truth(Path(path), robot, window_s)[2] for robot in robots])
    distance = s_v * windows[:, 1]
    if len(windows) < 3 or float(np.abs(distance).sum()) < 1.0:
        raise ValueError(f"robots {robots}: too little motion to measure the odometry's curvature")
    left_over = windows[:, 2] - s_w * windows[:, 0]
    return float(distance @ left_over / (distance @ distance))
