"""Baseline estimators: dead reckoning, with a map from the dead-reckoned poses."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.estimator import SLAMEstimate, check_observation
from agents.models import MotionModel, RangeBearingModel

__all__ = ["DeadReckoning"]


class DeadReckoning:
    """Integrate the odometry; map each landmark id by averaging h^-1(z, pose) over its sightings.

    The reference against which SLAM must do better: no correction from the
    landmarks, so the path drifts and the map inherits the drift. With unknown
    ids (-1) the map is empty.

    Parameters
    ----------
    motion_model : MotionModel
    dt : float
        Default step [s] when an observation carries no ``dt``.
    """

    association_mode = "known"

    def __init__(self, motion_model: MotionModel, dt: float) -> None:
        self.motion_model, self.dt = motion_model, float(dt)
        self.measurement_model = RangeBearingModel()
        self._path: list[np.ndarray] = []

    def reset(self, initial_pose: np.ndarray, *, seed: int | None = None) -> None:
        """Start at ``initial_pose`` with an empty map (``seed`` is unused: nothing is random)."""
        self.pose = np.asarray(initial_pose, dtype=np.float64).copy()
        self._path = [self.pose.copy()]
        self._sums: dict[int, np.ndarray] = {}
        self._counts: dict[int, int] = {}

    def observe(self, obs: Mapping[str, Any]) -> None:
        """Predict with the odometry, then map the scan."""
        control, dt, scan = check_observation(obs)
        self.predict(control, self.dt if dt is None else dt, _record=scan is None)
        if scan is not None:
            self.update(*scan)

    def predict(self, control: np.ndarray, dt: float, *, _record: bool = True) -> None:
        """Integrate one odometry sample."""
        self.pose = self.motion_model.step(self.pose, np.asarray(control, dtype=np.float64), dt)
        if _record:
            self._path.append(self.pose.copy())

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Add each measurement's landmark position, seen from the dead-reckoned pose, to its average."""
        z = np.column_stack([ranges, bearings])
        points = self.measurement_model.inverse(z, self.pose)
        for i, p in zip(np.asarray(landmark_ids).tolist(), points, strict=True):
            if i < 0:
                continue
            self._sums[i] = self._sums.get(i, 0.0) + p
            self._counts[i] = self._counts.get(i, 0) + 1
        self._path.append(self.pose.copy())

    def estimate(self) -> SLAMEstimate:
        """The pose (with a nominal unit covariance) and the averaged map."""
        ids = np.array(sorted(self._sums), dtype=np.int64)
        means = np.array([self._sums[i] / self._counts[i] for i in ids]).reshape(-1, 2)
        return SLAMEstimate(
            pose_mean=self.pose.copy(),
            pose_cov=np.eye(3),
            landmark_ids=ids,
            landmark_means=means,
            landmark_covs=np.zeros((len(ids), 2, 2)),
            particle_poses=self.pose[None].copy(),
            weights=np.ones(1),
        )

    @property
    def path(self) -> np.ndarray:
        """Pose after reset and after each predict/update (one entry per observe); (0, 3) before reset."""
        return np.asarray(self._path).reshape(-1, 3)
