"""A linear-Gaussian world for exactness tests: every GWI rule must reproduce the Kalman filter."""

from __future__ import annotations

import dataclasses

import numpy as np

#: s' = s + dt B u
B = np.array([[1.0, 0.2], [-0.3, 1.0], [0.1, 0.05]])


@dataclasses.dataclass(frozen=True)
class LinearMotion:
    control_dim: int = 2

    def step(self, pose, control, dt):
        return pose + dt * np.einsum("ij,...j->...i", B, control)

    def jacobians(self, pose, control, dt):
        shape = np.broadcast_shapes(np.shape(pose)[:-1], np.shape(control)[:-1])
        return np.broadcast_to(np.eye(3), (*shape, 3, 3)), np.broadcast_to(dt * B, (*shape, 3, 2))


@dataclasses.dataclass(frozen=True)
class RelativePosition:
    """z = mu - (x, y): linear in the pose and the landmark; no angle outputs."""

    angle_dims: tuple[int, ...] = ()

    def check_measurements(self, z):
        pass  # any relative position can be measured

    def predict(self, pose, landmark):
        return landmark - pose[..., :2]

    def jacobians(self, pose, landmark):
        shape = np.broadcast_shapes(pose.shape[:-1], landmark.shape[:-1])
        hs = np.zeros((*shape, 2, 3))
        hs[..., 0, 0] = hs[..., 1, 1] = -1.0
        return hs, np.broadcast_to(np.eye(2), (*shape, 2, 2)).copy()

    def predict_joint(self, b):
        return self.predict(b[..., :3], b[..., 3:5])

    def jacobian_joint(self, b):
        hs, hm = self.jacobians(b[..., :3], b[..., 3:5])
        return np.concatenate([hs, hm], axis=-1)

    def inverse(self, z, pose):
        return pose[..., :2] + z

    def inverse_jacobian(self, z, pose):
        shape = np.broadcast_shapes(z.shape[:-1], pose.shape[:-1])
        return np.broadcast_to(np.eye(2), (*shape, 2, 2)).copy()
