"""Angle helpers shared by the simulator and the estimators."""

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
    """Map angles [rad] into [-pi, pi).

    Parameters
    ----------
    angle : float or ndarray
        Any shape.

    Returns
    -------
    float or ndarray
        Same shape, ``angle - 2 pi floor((angle + pi) / 2 pi)`` (the same as
        ``(angle + pi) mod 2 pi - pi``; floor is several times faster than mod).
    """
    return angle - TWO_PI * np.floor((angle + np.pi) / TWO_PI)
