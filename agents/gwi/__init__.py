"""Gaussian weighted integral rules (REFERENCE.md section 2, seed paper section 3).

``Linearization``, ``UnscentedTransform`` and ``CubatureRule`` share one
interface, ``rule.transform(fn, mean, cov, *, jacobian=None, angle_dims=())``
returning :class:`Moments`; the point rules share one :func:`point_transform`.
The Gaussian helpers the filters use after a rule (the 2-D density and
distance, the Kalman update) are in :mod:`agents.gwi.gaussian`. This package
imports nothing from ``slam_env``.
"""

from agents.gwi.angles import wrap_angle
from agents.gwi.rules import (
    CubatureRule,
    GWIRule,
    Linearization,
    Moments,
    PointRule,
    UnscentedTransform,
    point_transform,
)
from agents.gwi.sqrt import SqrtPolicy, SqrtReport, psd_sqrt

__all__ = [
    "CubatureRule",
    "GWIRule",
    "Linearization",
    "Moments",
    "PointRule",
    "SqrtPolicy",
    "SqrtReport",
    "UnscentedTransform",
    "point_transform",
    "psd_sqrt",
    "wrap_angle",
]
