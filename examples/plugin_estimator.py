"""Plug your own estimator into the same loop as the built-in ones.

Any object with ``reset``, ``observe``, ``predict``, ``update``, ``estimate``
and ``path`` is an :class:`agents.Estimator`. Here: dead reckoning, which
integrates the odometry and ignores the landmarks.

Run: ``python examples/plugin_estimator.py``
"""

from __future__ import annotations

import numpy as np

import agents
import slam_env
from agents.models import BicycleModel


class DeadReckoning:
    """Integrate the noisy odometry with the bicycle model; no map."""

    #: how the harness scores the map: by landmark id (this estimator keeps none)
    association_mode = "known"

    def __init__(self, wheelbase: float = 4.0, dt: float = 0.025) -> None:
        self.model, self.dt = BicycleModel(wheelbase), dt
        self._path: list[np.ndarray] = []  # readable before reset, so isinstance(..., agents.Estimator) holds

    def reset(self, initial_pose: np.ndarray, *, seed: int | None = None) -> None:
        self.pose = np.asarray(initial_pose, dtype=float).copy()
        self._path = [self.pose.copy()]

    def observe(self, obs: dict) -> None:
        self.predict(obs["odometry"], obs.get("dt", self.dt))

    def predict(self, control: np.ndarray, dt: float) -> None:
        self.pose = self.model.step(self.pose, np.asarray(control, dtype=float), dt)
        self._path.append(self.pose.copy())

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        pass  # dead reckoning ignores the sensor

    def estimate(self) -> agents.SLAMEstimate:
        return agents.SLAMEstimate(
            pose_mean=self.pose.copy(),
            pose_cov=np.eye(3),  # unknown; a placeholder that keeps NEES defined
            landmark_ids=np.zeros(0, dtype=np.int64),
            landmark_means=np.zeros((0, 2)),
            landmark_covs=np.zeros((0, 2, 2)),
            particle_poses=self.pose[None].copy(),
            weights=np.ones(1),
        )

    @property
    def path(self) -> np.ndarray:
        return np.asarray(self._path).reshape(-1, 3)


def main() -> dict[str, float]:
    log = slam_env.simulate("paper41", "low", seed=0)
    estimators = {
        "dead reckoning": DeadReckoning(),
        "hybrid": agents.make("hybrid", log.config, n_landmarks=41, seed=0),
    }
    errors = {}
    for label, est in estimators.items():
        assert isinstance(est, agents.Estimator)
        result = agents.replay(est, log)
        errors[label] = result.position_error_mean
        print(f"{label:15s} time-averaged position error {result.position_error_mean:6.2f} m")
    return errors


if __name__ == "__main__":
    main()
