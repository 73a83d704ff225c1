"""The reference steering controller for scripted waypoint episodes."""

from __future__ import annotations

import math

import numpy as np

from slam_env.config import VehicleConfig
from slam_env.geometry import wrap_angle

__all__ = ["Route", "WaypointController"]


class Route:
    """Progress along a waypoint route, shared by the env (episode end) and the controller.

    Parameters
    ----------
    waypoints : ndarray, shape (K, 2)
        Route [m].
    loops : int
        Laps of the route.
    switch_distance : float
        A waypoint counts as reached closer than this [m] (1 m).
    """

    def __init__(self, waypoints: np.ndarray, loops: int = 1, switch_distance: float = 1.0) -> None:
        if isinstance(loops, bool) or not isinstance(loops, (int, np.integer)) or loops < 1:
            raise ValueError(f"loops must be an int >= 1, got {loops!r}")
        if not switch_distance > 0:
            raise ValueError(f"switch_distance must be > 0 [m], got {switch_distance!r}")
        self.waypoints = np.asarray(waypoints, dtype=np.float64)
        self.loops = int(loops)
        self.switch_distance = float(switch_distance)
        self.reset()

    def reset(self) -> None:
        """Back to the first waypoint of the first loop."""
        self.index = 0
        self.loop = 0
        self.finished = False

    @property
    def target(self) -> np.ndarray:
        """The waypoint currently driven to, shape (2,) [m]."""
        return self.waypoints[self.index]

    def advance(self, pose: np.ndarray) -> bool:
        """Move to the next waypoint if ``pose`` is close enough; True once the route is done."""
        if self.finished:
            return True
        tx, ty = self.waypoints[self.index]
        if (tx - pose[0]) ** 2 + (ty - pose[1]) ** 2 < self.switch_distance**2:
            self.index += 1
            if self.index == len(self.waypoints):
                self.index = 0
                self.loop += 1
                self.finished = self.loop == self.loops
        return self.finished


class WaypointController:
    """Steer toward the current waypoint at the cruise speed (Bailey's simulator).

    Each call, given the true pose: switch to the next waypoint when closer than
    ``switch_distance``; then ``dG = wrap(atan2(c_y - y, c_x - x) - phi - G)``,
    clipped to ``max_steer_rate * dt``, ``G += dG``, clipped to ``max_steer``.

    Parameters
    ----------
    waypoints : ndarray, shape (K, 2)
        Route [m].
    vehicle : VehicleConfig
        Cruise speed and steering limits.
    dt : float
        Control period [s].
    loops : int
        Laps of the route.
    switch_distance : float
        Waypoint switch radius [m] (1 m).
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        vehicle: VehicleConfig,
        dt: float,
        loops: int = 1,
        switch_distance: float = 1.0,
    ) -> None:
        self.route = Route(waypoints, loops, switch_distance)
        self.vehicle = vehicle
        self.dt = float(dt)
        self.steer = 0.0

    def reset(self) -> None:
        """Start the route again with zero steering."""
        self.route.reset()
        self.steer = 0.0

    @property
    def finished(self) -> bool:
        """True once the last waypoint of the last loop was reached."""
        return self.route.finished

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        """The action (speed [m/s], steering [rad]) for this step from the true ``pose``."""
        self.route.advance(pose)
        tx, ty = self.route.target
        dg = wrap_angle(math.atan2(ty - pose[1], tx - pose[0]) - pose[2] - self.steer)
        max_dg = self.vehicle.max_steer_rate * self.dt
        dg = min(max(dg, -max_dg), max_dg)
        self.steer = min(max(self.steer + dg, -self.vehicle.max_steer), self.vehicle.max_steer)
        return np.array([self.vehicle.speed, self.steer])
