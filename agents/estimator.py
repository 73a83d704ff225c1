"""The estimator protocol every plug-in implements, and the estimate it reports."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "ASSOCIATION_MODES",
    "ESTIMATOR_MEMBERS",
    "Estimator",
    "ReportsDiagnostics",
    "ReportsLineage",
    "ReportsPartialEstimates",
    "SLAMEstimate",
    "check_control",
    "check_observation",
    "check_scan",
    "missing_members",
]

#: The association modes: "known" maps are scored by landmark id; "ml" and "jcbb" (estimated
#: association: the ids are the estimator's own) as point sets.
ASSOCIATION_MODES = ("known", "ml", "jcbb")


@dataclasses.dataclass(frozen=True)
class SLAMEstimate:
    """A snapshot of an estimator's belief.

    Attributes
    ----------
    pose_mean : ndarray, shape (3,)
        Weighted mean pose (x [m], y [m], circular mean heading [rad]).
    pose_cov : ndarray, shape (3, 3)
        Covariance of the particle cloud (mixture covariance, heading deviations wrapped).
    landmark_ids : ndarray of int64, shape (K,)
        Ids of the landmarks in the map.
    landmark_means : ndarray, shape (K, 2)
        Weighted mean position of each landmark [m].
    landmark_covs : ndarray, shape (K, 2, 2)
        Mixture covariance of each landmark over the particles [m^2].
    particle_poses : ndarray, shape (N, 3)
    weights : ndarray, shape (N,)
        Normalised particle weights (sum 1).
    """

    pose_mean: np.ndarray
    pose_cov: np.ndarray
    landmark_ids: np.ndarray
    landmark_means: np.ndarray
    landmark_covs: np.ndarray
    particle_poses: np.ndarray
    weights: np.ndarray


@runtime_checkable
class Estimator(Protocol):
    """What the project asks of an estimator (built in or a user's plug-in).

    ``observe(obs)`` consumes one observation dict of ``slam_env``: it predicts
    with ``obs["odometry"]`` over ``obs.get("dt")`` (the estimator's own dt when
    absent) and, when ``obs["mask"]`` has a slot set, updates with the masked
    ``landmark_ids``, ``ranges`` and ``bearings``.

    ``association_mode`` tells the harness how to score the map: ``"known"``
    (the estimate's landmark ids are the true ids) or ``"ml"`` (the ids are the
    estimator's own; the map is compared with the truth as a point set). Every
    member, ``path`` included, must be readable before ``reset`` (``path`` is
    then empty), so that ``isinstance(est, agents.Estimator)`` holds for a new
    estimator. An estimator may also report counts through ``diagnostics()``
    (:class:`ReportsDiagnostics`).
    """

    @property
    def association_mode(self) -> str:
        """``"known"``, ``"ml"`` or ``"jcbb"``."""
        ...

    def reset(self, initial_pose: np.ndarray, *, seed: int | None = None) -> None:
        """Start from a known pose with an empty map."""
        ...

    def observe(self, obs: Mapping[str, Any]) -> None:
        """Consume one observation dict (one control step, maybe a scan)."""
        ...

    def predict(self, control: np.ndarray, dt: float) -> None:
        """Move with the odometry ``control`` over ``dt`` [s]."""
        ...

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Incorporate one scan's measurements."""
        ...

    def estimate(self) -> SLAMEstimate:
        """The current belief."""
        ...

    @property
    def path(self) -> np.ndarray:
        """Pose estimates after each observe/predict call, shape (T, 3)."""
        ...


#: The members :class:`Estimator` asks for (Python 3.11 has no public list of a protocol's members).
ESTIMATOR_MEMBERS = ("association_mode", "reset", "observe", "predict", "update", "estimate", "path")


def missing_members(obj: Any) -> list[str]:
    """The :class:`Estimator` members ``obj`` lacks (a property that raises counts as missing)."""
    return [name for name in ESTIMATOR_MEMBERS if not hasattr(obj, name)]


@runtime_checkable
class ReportsDiagnostics(Protocol):
    """An estimator that reports counts (resamplings, repairs, N_eff per scan) for the experiment's records."""

    def diagnostics(self) -> dict[str, Any]:
        """JSON-able counts; ``resample_count``, ``repairs`` (slot -> count) and ``ess`` (list) are read."""
        ...


@runtime_checkable
class ReportsPartialEstimates(Protocol):
    """An estimator that can report the pose and the map apart, each cheaper than the whole
    :meth:`Estimator.estimate` (the replay asks for the pose before each scan and the map after it).

    Each must return the same numbers as the corresponding fields of ``estimate()``.
    """

    def pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().pose_mean`` and ``estimate().pose_cov``."""
        ...

    def map_means(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().landmark_ids`` and ``estimate().landmark_means``."""
        ...


_OBS_KEYS = ("odometry", "ranges", "bearings", "landmark_ids", "mask")


@runtime_checkable
class ReportsLineage(Protocol):
    """An estimator whose path estimate has a second, non-causal form: the path that its final map was built
    from (a particle filter's ancestral line, :mod:`agents.fastslam.lineage`). The replay scores it as
    ``lineage_ate_m`` beside the causal ``path``'s ``ate_m``."""

    def lineage_path(self) -> np.ndarray | None:
        """Shape like :attr:`Estimator.path`, or None when the estimator was not asked to keep it."""
        ...


def check_control(control: Any, dt: float, control_dim: int, name: str = "control") -> np.ndarray:
    """A control of ``control_dim`` finite numbers as float64, for a step of ``dt`` [s].

    Raises
    ------
    ValueError
        For a control of another length or a non-finite value (the message names it ``name``), or a ``dt``
        that is not a finite duration >= 0.
    """
    values = np.asarray(control, dtype=np.float64)
    if values.shape != (control_dim,) or not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be {control_dim} finite numbers, got {control!r}")
    if not (math.isfinite(dt) and dt >= 0):
        raise ValueError(f"dt must be a finite duration >= 0 [s], got {dt!r}")
    return values


def check_scan(landmark_ids: Any, ranges: Any, bearings: Any) -> tuple[np.ndarray, np.ndarray]:
    """A scan's ids as int64 (K,) and its measurements (K, 2) of (range [m], bearing [rad]).

    Raises
    ------
    ValueError
        For ids that are not integers, lengths that differ or a non-finite measurement.
    """
    raw_ids = np.asarray(landmark_ids)
    if raw_ids.size and not np.issubdtype(raw_ids.dtype, np.integer):
        raise ValueError(f"landmark_ids must be integers (-1 for unknown), got dtype {raw_ids.dtype}")
    ids = raw_ids.astype(np.int64).reshape(-1)
    z = np.stack([np.asarray(ranges, float).reshape(-1), np.asarray(bearings, float).reshape(-1)], axis=-1)
    if len(ids) != len(z):
        raise ValueError(f"landmark_ids ({len(ids)}) and ranges/bearings ({len(z)}) differ in length")
    if not np.all(np.isfinite(z)):
        raise ValueError("ranges and bearings must be finite")
    return ids, z


def check_observation(obs: Mapping[str, Any]) -> tuple[np.ndarray, float | None, tuple | None]:
    """Validate an observation dict and split it into (control, dt, scan or None).

    Raises
    ------
    TypeError
        If ``obs`` is not a mapping.
    ValueError
        For a missing key, a wrong shape, or a non-finite value; the message
        names the key.
    """
    if not isinstance(obs, Mapping):
        raise TypeError(f"obs must be a mapping of the env's observation keys, got {type(obs).__name__}")
    missing = [k for k in _OBS_KEYS if k not in obs]
    if missing:
        raise ValueError(f"obs is missing key(s) {missing}; expected {list(_OBS_KEYS)} (and optionally 'dt')")
    control = np.asarray(obs["odometry"], dtype=np.float64)
    if control.shape != (2,) or not (math.isfinite(control[0]) and math.isfinite(control[1])):
        raise ValueError(f"obs['odometry'] must be 2 finite numbers, got {obs['odometry']!r}")
    dt = obs.get("dt")
    if dt is not None:
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"obs['dt'] must be a finite duration >= 0 [s], got {obs['dt']!r}")
    mask = np.asarray(obs["mask"])
    shape = mask.shape
    if (
        mask.ndim != 1
        or np.shape(obs["ranges"]) != shape
        or np.shape(obs["bearings"]) != shape
        or np.shape(obs["landmark_ids"]) != shape
    ):
        shapes = {k: np.shape(obs[k]) for k in ("ranges", "bearings", "landmark_ids", "mask")}
        raise ValueError(f"obs arrays ranges, bearings, landmark_ids and mask must be 1-D of one length: {shapes}")
    if not mask.any():
        return control, dt, None
    sel = mask.astype(bool)
    ranges = np.asarray(obs["ranges"], dtype=np.float64)[sel]
    bearings = np.asarray(obs["bearings"], dtype=np.float64)[sel]
    ids = np.asarray(obs["landmark_ids"])[sel]
    if not (np.all(np.isfinite(ranges)) and np.all(np.isfinite(bearings))):
        raise ValueError("obs['ranges'] and obs['bearings'] must be finite in the masked slots")
    if np.any(ranges < 0):
        raise ValueError("obs['ranges'] must be >= 0 [m] in the masked slots")
    if not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"obs['landmark_ids'] must be integers, got dtype {ids.dtype}")
    return control, dt, (ids.astype(np.int64), ranges, bearings)
