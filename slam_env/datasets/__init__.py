"""Loaders of real datasets into :class:`slam_env.EpisodeLog`."""

from slam_env.datasets.text import DatasetError, read_table
from slam_env.datasets.utias import (
    UTIAS_NOISE,
    UTIAS_SENSOR,
    check_odometry_curvature,
    check_odometry_scale,
    load_utias,
    odometry_curvature_from_truth,
    odometry_scale_from_truth,
)
from slam_env.datasets.victoria import VICTORIA_NOISE, VICTORIA_SENSOR, VICTORIA_TRUCK, load_victoria

__all__ = [
    "UTIAS_NOISE",
    "UTIAS_SENSOR",
    "VICTORIA_NOISE",
    "VICTORIA_SENSOR",
    "VICTORIA_TRUCK",
    "DatasetError",
    "check_odometry_curvature",
    "check_odometry_scale",
    "load_utias",
    "load_victoria",
    "odometry_curvature_from_truth",
    "odometry_scale_from_truth",
    "read_table",
]
