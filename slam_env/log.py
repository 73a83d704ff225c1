"""Recorded episodes: :class:`EpisodeLog`, :func:`simulate`, ``.npz`` save and load.

An episode of T control steps is stored step by step. Entry ``k`` holds the
control applied during step k (``odometry``, ``controls``), and the time and
true pose at the end of step k. The pose before the first step is
``initial_pose`` at ``start_time``. Scans are stored flat: scan ``s`` was
taken at the end of step ``scan_steps[s]`` and holds the measurements
``scan_offsets[s]:scan_offsets[s + 1]`` of ``scan_ids``, ``scan_ranges`` and
``scan_bearings``. Time stamps may be irregular (real data): the duration of
step k is ``times[k] - times[k - 1]`` (``times[0] - start_time`` for k = 0).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from slam_env.config import EnvConfig, NoiseConfig
from slam_env.scenario import Scenario

__all__ = ["MAX_LOG_BYTES", "EpisodeLog", "simulate"]

#: The largest an ``.npz`` log may inflate to when loaded [bytes] (checked before decompressing); the
#: whole Victoria Park log takes about 14 MB.
MAX_LOG_BYTES = 512 * 1024**2

_ARRAY_FIELDS = (
    "times",
    "true_poses",
    "odometry",
    "controls",
    "initial_pose",
    "scan_steps",
    "scan_offsets",
    "scan_ids",
    "scan_ranges",
    "scan_bearings",
    "true_landmarks",
    "scan_true_ids",
)


@dataclasses.dataclass(eq=False)
class EpisodeLog:
    """One recorded episode (simulated or a real dataset).

    Attributes
    ----------
    times : ndarray, shape (T,)
        Time at the end of each step [s].
    true_poses : ndarray, shape (T, 3)
        True pose at the end of each step [m, m, rad]; NaN rows where a real
        dataset has no ground truth.
    odometry : ndarray, shape (T, 2)
        The noisy controls the estimator receives for each step.
    controls : ndarray, shape (T, 2)
        The executed (true) controls of each step (NaN when unknown).
    initial_pose : ndarray, shape (3,)
        Pose before the first step.
    scan_steps : ndarray of int64, shape (S,)
        Step index of each scan.
    scan_offsets : ndarray of int64, shape (S + 1,)
        Start of each scan's measurements in the flat arrays.
    scan_ids : ndarray of int64, shape (Z,)
        Landmark id of each measurement (-1 when unknown).
    scan_ranges, scan_bearings : ndarray, shape (Z,)
        Measured range [m] and bearing [rad].
    true_landmarks : ndarray, shape (M, 2)
        True landmark positions [m] (row = id); (0, 2) when unknown.
    scan_true_ids : ndarray of int64, shape (Z,)
        The true landmark id behind each measurement (-1: a false detection or
        unknown), for evaluation; equal to ``scan_ids`` unless ids were hidden.
    config : EnvConfig
        World configuration (dt, vehicle, sensor, noise).
    scenario : str
        Scenario or dataset name.
    start_time : float
        Time of ``initial_pose`` [s].
    metadata : dict
        Free-form JSON-serialisable facts (seed, source files, ...).
    """

    times: np.ndarray
    true_poses: np.ndarray
    odometry: np.ndarray
    controls: np.ndarray
    initial_pose: np.ndarray
    scan_steps: np.ndarray
    scan_offsets: np.ndarray
    scan_ids: np.ndarray
    scan_ranges: np.ndarray
    scan_bearings: np.ndarray
    true_landmarks: np.ndarray
    config: EnvConfig
    scan_true_ids: np.ndarray | None = None
    scenario: str = ""
    start_time: float = 0.0
    metadata: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scan_true_ids is None:
            self.scan_true_ids = np.asarray(self.scan_ids).copy()
        for name in _ARRAY_FIELDS:
            value = np.asarray(getattr(self, name))
            if value.ndim == 0 or value.dtype.kind not in "biuf":
                raise ValueError(
                    f"EpisodeLog.{name} must be a numeric array, got {value.dtype} with shape {value.shape}"
                )
            setattr(self, name, value)
        t = len(self.times)
        checks = {
            "times": (t,),
            "true_poses": (t, 3),
            "odometry": (t, 2),
            "controls": (t, 2),
            "initial_pose": (3,),
            "scan_offsets": (len(self.scan_steps) + 1,),
            "scan_ranges": (len(self.scan_ids),),
            "scan_bearings": (len(self.scan_ids),),
            "scan_true_ids": (len(self.scan_ids),),
        }
        for name, shape in checks.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"EpisodeLog.{name} must have shape {shape}, got {np.shape(getattr(self, name))}")
        if len(self.scan_offsets) and (self.scan_offsets[0] != 0 or self.scan_offsets[-1] != len(self.scan_ids)):
            raise ValueError("EpisodeLog.scan_offsets must start at 0 and end at len(scan_ids)")
        if np.any(np.diff(self.scan_offsets) < 0):
            raise ValueError("EpisodeLog.scan_offsets must be non-decreasing")
        if len(self.scan_steps) and (self.scan_steps.min() < 0 or self.scan_steps.max() >= t):
            raise ValueError(f"EpisodeLog.scan_steps must lie in [0, {t})")
        for name in ("scan_steps", "scan_offsets", "scan_ids", "scan_true_ids"):
            if not np.issubdtype(np.asarray(getattr(self, name)).dtype, np.integer):
                raise ValueError(
                    f"EpisodeLog.{name} must be integers, got dtype {np.asarray(getattr(self, name)).dtype}"
                )
        if np.any(np.diff(self.scan_steps) <= 0):
            raise ValueError("EpisodeLog.scan_steps must be strictly increasing (one scan per step at most)")
        for name in ("times", "odometry", "initial_pose", "scan_bearings"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"EpisodeLog.{name} must be finite")
        if not (np.all(np.isfinite(self.scan_ranges)) and np.all(np.asarray(self.scan_ranges) >= 0)):
            raise ValueError("EpisodeLog.scan_ranges must be finite and >= 0 [m]")
        if t and (not np.isfinite(self.start_time) or np.any(np.diff(self.times, prepend=self.start_time) < 0)):
            raise ValueError("EpisodeLog.times must be non-decreasing from start_time")

    # ----------------------------------------------------------------- views
    @property
    def n_steps(self) -> int:
        """Number of control steps T."""
        return len(self.times)

    @property
    def n_scans(self) -> int:
        """Number of scans S."""
        return len(self.scan_steps)

    @property
    def dts(self) -> np.ndarray:
        """Duration of each step [s], shape (T,)."""
        return np.diff(self.times, prepend=self.start_time)

    def scan(self, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ids, ranges, bearings) of scan ``s``."""
        a, b = self.scan_offsets[s], self.scan_offsets[s + 1]
        return self.scan_ids[a:b], self.scan_ranges[a:b], self.scan_bearings[a:b]

    def observations(self, slots: int | None = None) -> Iterator[dict[str, np.ndarray]]:
        """Replay the log as the env's observation dicts, one per step.

        Parameters
        ----------
        slots : int, optional
            Measurement slots per observation (the env uses M); by default the
            largest of M and the largest scan.

        Yields
        ------
        dict
            ``odometry``, ``ranges``, ``bearings``, ``landmark_ids``, ``mask``
            as the env returns them, plus ``dt`` (the step's duration [s]).
        """
        counts = np.diff(self.scan_offsets)
        if slots is None:
            slots = max(len(self.true_landmarks) + self.config.observation_slots_extra, int(counts.max(initial=0)))
        if counts.size and counts.max() > slots:
            raise ValueError(f"slots={slots} is smaller than the largest scan ({counts.max()})")
        scan_at = dict(zip(self.scan_steps.tolist(), range(self.n_scans), strict=True))
        dts = self.dts
        for k in range(self.n_steps):
            obs = {
                "odometry": self.odometry[k].copy(),
                "ranges": np.zeros(slots),
                "bearings": np.zeros(slots),
                "landmark_ids": np.zeros(slots, np.int64),
                "mask": np.zeros(slots, np.int8),
                "dt": float(dts[k]),
            }
            s = scan_at.get(k)
            if s is not None:
                ids, ranges, bearings = self.scan(s)
                n = len(ids)
                obs["landmark_ids"][:n], obs["ranges"][:n], obs["bearings"][:n] = ids, ranges, bearings
                obs["mask"][:n] = 1
            yield obs

    # --------------------------------------------------------------- storage
    def save(self, path: str | Path) -> Path:
        """Write the log to a ``.npz`` file (arrays under their field names,
        ``config``, ``scenario``, ``start_time`` and ``metadata`` as JSON in
        the ``header`` entry). The write is atomic: a temporary file is
        renamed into place."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        header = {
            "config": self.config.to_dict(),
            "scenario": self.scenario,
            "start_time": self.start_time,
            "metadata": self.metadata,
            "format": "slam_env.EpisodeLog/1",
        }
        tmp = path.with_name(path.name + ".tmp.npz")
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAY_FIELDS}
        np.savez_compressed(tmp, header=np.array(json.dumps(header)), **arrays)  # type: ignore[arg-type]
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> EpisodeLog:
        """Read a log written by :meth:`save` (checked: its arrays must inflate to at most
        :data:`MAX_LOG_BYTES` and satisfy the class's invariants)."""
        import zipfile

        path = Path(path)
        try:
            with zipfile.ZipFile(path) as archive:
                inflated = sum(info.file_size for info in archive.infolist())
        except (OSError, zipfile.BadZipFile) as err:
            raise ValueError(f"{path}: not an EpisodeLog file ({err})") from None
        if inflated > MAX_LOG_BYTES:
            raise ValueError(f"{path}: its arrays would inflate to {inflated:,} bytes, over {MAX_LOG_BYTES:,}")
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in (*_ARRAY_FIELDS, "header") if k not in data and k != "scan_true_ids"]
            if missing:
                raise ValueError(f"{path}: not an EpisodeLog file, missing {missing}")
            header = json.loads(str(data["header"]))
            arrays = {name: data[name] for name in _ARRAY_FIELDS if name in data}
        return cls(
            **arrays,
            config=EnvConfig.from_dict(header["config"]),
            scenario=header["scenario"],
            start_time=float(header["start_time"]),
            metadata=header.get("metadata", {}),
        )


def simulate(
    scenario: str | Path | Scenario = "paper41",
    noise: str | NoiseConfig = "low",
    seed: int | None = 0,
    loops: int = 1,
    **env_kwargs: Any,
) -> EpisodeLog:  # env_kwargs: vehicle, sensor, dt, hide_ids, ...
    """Drive one scripted waypoint episode through the env and record it.

    Parameters
    ----------
    scenario, noise, loops
        As for :class:`slam_env.LandmarkSLAMEnv`.
    seed : int or None
        Seed of the env's ``reset``: the same seed gives the same log.
    **env_kwargs
        Further env arguments (``vehicle``, ``sensor``, ``dt``, ...).

    Returns
    -------
    EpisodeLog
    """
    from slam_env.controller import WaypointController
    from slam_env.env import LandmarkSLAMEnv

    env = LandmarkSLAMEnv(scenario=scenario, noise=noise, loops=loops, **env_kwargs)
    controller = WaypointController(env.scenario.waypoints, env.config.vehicle, env.config.dt, loops)
    obs, info = env.reset(seed=seed)
    pose = info["true_pose"]
    initial_pose = pose.copy()
    times, poses, odometry, controls = [], [], [], []
    scan_steps, offsets = [], [0]
    ids, ranges, bearings, true_ids = [], [], [], []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(controller(pose))
        pose = info["true_pose"]
        times.append(info["time"])
        poses.append(pose)
        odometry.append(obs["odometry"])
        controls.append(info["executed_control"])
        k = int(obs["mask"].sum())
        if info["scan"]:
            scan_steps.append(info["step"] - 1)
            ids.append(obs["landmark_ids"][:k])
            ranges.append(obs["ranges"][:k])
            bearings.append(obs["bearings"][:k])
            true_ids.append(info["scan_true_ids"][:k])
            offsets.append(offsets[-1] + k)
        done = terminated or truncated
    env.close()
    flat = lambda parts, dtype: np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)  # noqa: E731
    return EpisodeLog(
        times=np.asarray(times),
        true_poses=np.asarray(poses),
        odometry=np.asarray(odometry),
        controls=np.asarray(controls),
        initial_pose=initial_pose,
        scan_steps=np.asarray(scan_steps, dtype=np.int64),
        scan_offsets=np.asarray(offsets, dtype=np.int64),
        scan_ids=flat(ids, np.int64),
        scan_ranges=flat(ranges, np.float64),
        scan_bearings=flat(bearings, np.float64),
        scan_true_ids=flat(true_ids, np.int64),
        true_landmarks=env.scenario.landmarks.copy(),
        config=env.config,
        scenario=env.scenario.name,
        metadata={
            "seed": seed,
            "loops": loops,
            "truncated": bool(truncated),
            "source": "simulate",
            "hide_ids": env.hide_ids,
        },
    )
