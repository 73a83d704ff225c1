"""The compiled motion and measurement models of :mod:`agents.fastslam.kernels`, one point at a time.

Each is :mod:`agents.models`' function with the same operations in the same order (so the same bits):
the bicycle, unicycle and Victoria Park truck motion models (numbered :data:`BICYCLE`, :data:`UNICYCLE`,
:data:`TRUCK`; ``params`` holds (wheelbase L, encoder offset H, laser a, laser b) [m], only L for the
bicycle), their Jacobians, and the range-bearing model with its Jacobian.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.fastslam.kernel_math import wrap

__all__ = [
    "BICYCLE",
    "TRUCK",
    "UNICYCLE",
    "motion",
    "motion_jacobian",
    "motion_linearised",
    "motion_terms",
    "motion_with",
    "range_bearing",
    "range_bearing_jacobian",
]

BICYCLE, UNICYCLE, TRUCK = 0, 1, 2


@njit(cache=True, inline="always")
def motion_terms(model: int, params: np.ndarray, v: float, g: float, dt: float):
    """The parts of :func:`motion` that depend on the control (v, g) alone: a point rule's points share
    their control coordinates across particles, so a kernel computes these once per point, not per particle."""
    if model == BICYCLE:
        step = v * dt
        return step, step * math.sin(g) / params[0]
    if model == UNICYCLE:
        return v * dt, g * dt
    wheelbase, offset = params[0], params[1]
    tan_g = math.tan(g)
    vc = v / (1.0 - tan_g * offset / wheelbase)
    return vc, vc / wheelbase * tan_g


@njit(cache=True, inline="always")
def motion_with(model: int, params: np.ndarray, x: float, y: float, phi: float, g: float, dt: float,
                first: float, second: float):  # fmt: skip
    """One motion step from the pose and :func:`motion_terms`' (first, second); the same operations, in the
    same order, as agents.models."""
    if model == BICYCLE:
        direction = g + phi
        return x + first * math.cos(direction), y + first * math.sin(direction), wrap(phi + second)
    if model == UNICYCLE:
        return x + first * math.cos(phi), y + first * math.sin(phi), wrap(phi + second)
    a, b = params[2], params[3]
    vc, turn = first, second
    c, s = math.cos(phi), math.sin(phi)
    return (
        x + dt * (vc * c - turn * (a * s + b * c)),
        y + dt * (vc * s + turn * (a * c - b * s)),
        wrap(phi + dt * turn),
    )


@njit(cache=True, inline="always")
def motion(model: int, params: np.ndarray, x: float, y: float, phi: float, v: float, g: float, dt: float):
    """One motion step of ``model`` (see the module docstring); the same operation order as agents.models."""
    first, second = motion_terms(model, params, v, g, dt)
    return motion_with(model, params, x, y, phi, g, dt, first, second)


@njit(cache=True, inline="always")
def _bicycle_jacobian(c: float, s: float, sin_g: float, v: float, g: float, dt: float, wheelbase: float,
                      jac: np.ndarray) -> None:  # fmt: skip
    """The bicycle's entries of d pose' / d [pose; control] from cos and sin of G + phi and sin G."""
    jac[0, 2] = -v * dt * s
    jac[1, 2] = v * dt * c
    jac[0, 3] = dt * c
    jac[0, 4] = -v * dt * s
    jac[1, 3] = dt * s
    jac[1, 4] = v * dt * c
    jac[2, 3] = dt * sin_g / wheelbase
    jac[2, 4] = v * dt * math.cos(g) / wheelbase


@njit(cache=True)
def motion_jacobian(model: int, params: np.ndarray, phi: float, v: float, g: float, dt: float, jac: np.ndarray):
    """d pose' / d [pose; control] (3, 5) into ``jac`` (agents.models' Jacobians)."""
    jac[:, :] = 0.0
    jac[0, 0] = jac[1, 1] = jac[2, 2] = 1.0
    if model == BICYCLE:
        a = g + phi
        _bicycle_jacobian(math.cos(a), math.sin(a), math.sin(g), v, g, dt, params[0], jac)
    elif model == UNICYCLE:
        c, s = math.cos(phi), math.sin(phi)
        jac[0, 2] = -v * dt * s
        jac[1, 2] = v * dt * c
        jac[0, 3] = dt * c
        jac[1, 3] = dt * s
        jac[2, 4] = dt
    else:
        wheelbase, offset, a, b = params[0], params[1], params[2], params[3]
        tan_g = math.tan(g)
        vc = v / (1.0 - tan_g * offset / wheelbase)
        c, s = math.cos(phi), math.sin(phi)
        turn = vc / wheelbase * tan_g
        jac[0, 2] = dt * (-vc * s - turn * (a * c - b * s))
        jac[1, 2] = dt * (vc * c + turn * (-a * s - b * c))
        denom = 1.0 - tan_g * offset / wheelbase
        sec2 = 1.0 + tan_g**2
        dvc = (1.0 / denom, v * (offset / wheelbase) * sec2 / denom**2)
        dturn = (dvc[0] * tan_g / wheelbase, (dvc[1] * tan_g + vc * sec2) / wheelbase)
        for j in range(2):
            jac[0, 3 + j] = dt * (dvc[j] * c - dturn[j] * (a * s + b * c))
            jac[1, 3 + j] = dt * (dvc[j] * s + dturn[j] * (a * c - b * s))
            jac[2, 3 + j] = dt * dturn[j]


@njit(cache=True, inline="always")
def range_bearing(x: float, y: float, phi: float, mx: float, my: float):
    dx = mx - x
    dy = my - y
    return math.sqrt(dx * dx + dy * dy), wrap(math.atan2(dy, dx) - phi)


@njit(cache=True)
def range_bearing_jacobian(x: float, y: float, mx: float, my: float, jac: np.ndarray) -> None:
    """[Hs, Hm] (2, 5) into ``jac``."""
    dx = mx - x
    dy = my - y
    d2 = dx * dx + dy * dy
    d = math.sqrt(d2)
    jac[0, 3], jac[0, 4] = dx / d, dy / d
    jac[1, 3], jac[1, 4] = -dy / d2, dx / d2
    jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1] = -jac[0, 3], -jac[0, 4], -jac[1, 3], -jac[1, 4]
    jac[0, 2], jac[1, 2] = 0.0, -1.0


@njit(cache=True)
def motion_linearised(model: int, params: np.ndarray, x: float, y: float, phi: float, v: float, g: float, dt: float,
                      jac: np.ndarray):  # fmt: skip
    """:func:`motion` and :func:`motion_jacobian` at one point, the bicycle's shared sines and cosines taken once
    (the same values, so the same bits)."""
    if model != BICYCLE:
        motion_jacobian(model, params, phi, v, g, dt, jac)
        return motion(model, params, x, y, phi, v, g, dt)
    wheelbase = params[0]
    direction = g + phi
    c, s, sin_g = math.cos(direction), math.sin(direction), math.sin(g)
    step = v * dt
    jac[:, :] = 0.0
    jac[0, 0] = jac[1, 1] = jac[2, 2] = 1.0
    _bicycle_jacobian(c, s, sin_g, v, g, dt, wheelbase, jac)
    return x + step * c, y + step * s, wrap(phi + step * sin_g / wheelbase)
