"""Angle wrapping for the rules and the filters (the GWI package imports nothing from ``slam_env``)."""

from __future__ import annotations

from typing import overload

import numpy as np

__all__ = ["wrap_angle"]

TWO_PI = 2.0 * np.pi


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Map angles [rad] into [-pi, pi): ``angle - 2 pi floor((angle + pi) / 2 pi)``.

    The same formula as :func:`slam_env.geometry.wrap_angle` (floor is several
    times faster than mod), so the simulator and the estimators wrap alike.
    """
    return angle - TWO_PI * np.floor((angle + np.pi) / TWO_PI)
