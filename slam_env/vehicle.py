"""The vehicle: the reference motion model and the pymunk car that follows it.

The reference model is the discrete front-wheel bicycle model of the
reference simulator (REFERENCE.md section 1): the speed acts at the steered
front wheel, whose position is the pose (x, y), and the heading turns with
V sin(G) / WB.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from slam_env.config import VehicleConfig
from slam_env.geometry import wrap_angle

__all__ = ["CAR_CATEGORY", "WALL_CATEGORY", "PymunkCar", "bicycle_step"]

#: pymunk collision categories: the car collides with walls; sensor rays see only walls.
CAR_CATEGORY = 0b01
WALL_CATEGORY = 0b10


def bicycle_step(
    pose: np.ndarray, speed: np.ndarray | float, steer: np.ndarray | float, dt: float, wheelbase: float
) -> np.ndarray:
    """One step of the discrete front-wheel bicycle model.

    ``x' = x + V dt cos(G + phi)``, ``y' = y + V dt sin(G + phi)``,
    ``phi' = wrap(phi + V dt sin(G) / WB)``.

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
        (x [m], y [m], heading [rad]).
    speed : float or ndarray, shape (...)
        V [m/s].
    steer : float or ndarray, shape (...)
        Steering angle G [rad].
    dt : float
        Step [s].
    wheelbase : float
        WB [m].

    Returns
    -------
    ndarray, shape (..., 3)
    """
    pose = np.asarray(pose, dtype=np.float64)
    heading = pose[..., 2]
    direction = steer + heading
    step = speed * dt
    return np.stack(
        [
            pose[..., 0] + step * np.cos(direction),
            pose[..., 1] + step * np.sin(direction),
            wrap_angle(heading + step * np.sin(steer) / wheelbase),
        ],
        axis=-1,
    )


class PymunkCar:
    """A car body in a pymunk space, driven so that it follows :func:`bicycle_step`.

    Before each ``space.step(dt)`` :meth:`drive` sets the body's velocity to
    ``V (cos(G + phi), sin(G + phi))`` and its angular velocity to
    ``V sin(G) / WB``; pymunk's integrator then moves the body origin (the
    front axle) exactly as the discrete model does, to about 1e-13 m per
    thousand steps, until a wall stops it. The shape is massless so that the
    centre of gravity stays at the body origin.
    """

    #: Mass [kg] and moment of inertia [kg m^2] of the body (only collisions feel them).
    MASS_KG = 1500.0
    MOMENT_KG_M2 = 2500.0

    def __init__(self, space: pymunk.Space, pose: np.ndarray, config: VehicleConfig) -> None:
        self.config = config
        self.body = pymunk.Body(self.MASS_KG, self.MOMENT_KG_M2)
        self.body.position = (float(pose[0]), float(pose[1]))
        self.body.angle = float(pose[2])
        overhang = 0.5 * (config.length - config.wheelbase)
        rear, front, half_width = -config.wheelbase - overhang, overhang, 0.5 * config.width
        self.outline = np.array([[rear, -half_width], [front, -half_width], [front, half_width], [rear, half_width]])
        self.shape = pymunk.Poly(self.body, [tuple(p) for p in self.outline])
        self.shape.filter = pymunk.ShapeFilter(categories=CAR_CATEGORY, mask=WALL_CATEGORY)
        self.shape.friction = 0.0
        space.add(self.body, self.shape)
        self._contacts: list[tuple[float, float]] = []

    def drive(self, speed: float, steer: float) -> None:
        """Set the velocities for the next ``space.step`` (speed [m/s], steer [rad]).

        pymunk moves bodies before it resolves contacts, so a velocity that
        pushes into a wall the car already touches would sink the car into it
        every step; that component is removed (the car slides or stops).
        """
        heading = self.body.angle
        vx, vy = speed * math.cos(steer + heading), speed * math.sin(steer + heading)
        self._contacts.clear()
        self.body.each_arbiter(self._collect_normal)
        for nx, ny in self._contacts:
            into = vx * nx + vy * ny
            if into > 0.0:
                vx, vy = vx - into * nx, vy - into * ny
        self.body.velocity = (vx, vy)
        self.body.angular_velocity = 0.0 if self._contacts else speed * math.sin(steer) / self.config.wheelbase

    def _collect_normal(self, arbiter: pymunk.Arbiter) -> None:
        # the arbiter's normal points from its first shape to its second
        nx, ny = arbiter.normal
        sign = 1.0 if arbiter.shapes[0] is self.shape else -1.0
        self._contacts.append((sign * nx, sign * ny))

    @property
    def pose(self) -> np.ndarray:
        """The current (x [m], y [m], heading [rad]) with the heading wrapped."""
        x, y = self.body.position
        return np.array([x, y, wrap_angle(self.body.angle)])

    def outline_world(self) -> np.ndarray:
        """Corners of the car outline in world coordinates, shape (4, 2) [m]."""
        x, y, heading = self.pose
        c, s = math.cos(heading), math.sin(heading)
        return self.outline @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def add_walls(space: pymunk.Space, walls: np.ndarray, radius: float = 0.05) -> None:
    """Add static wall segments (W, 2, 2) [m] to ``space``."""
    for (x0, y0), (x1, y1) in np.asarray(walls, dtype=float):
        segment = pymunk.Segment(space.static_body, (x0, y0), (x1, y1), radius)
        segment.filter = pymunk.ShapeFilter(categories=WALL_CATEGORY)
        segment.friction = 0.0
        space.add(segment)
