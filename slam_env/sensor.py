"""The range-bearing sensor: visibility (range, field of view, line of sight) and noise."""

from __future__ import annotations

import numpy as np
import pymunk

from slam_env.config import NoiseConfig, SensorConfig
from slam_env.geometry import wrap_angle
from slam_env.vehicle import WALL_CATEGORY

__all__ = ["BEARING", "RANGE", "observe_landmarks", "visible_landmarks"]

#: Measurement component order used everywhere in the project: range, then bearing.
RANGE, BEARING = 0, 1

_WALL_RAYS = pymunk.ShapeFilter(mask=WALL_CATEGORY)


def visible_landmarks(
    pose: np.ndarray,
    landmarks: np.ndarray,
    config: SensorConfig,
    space: pymunk.Space | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The landmarks the sensor sees from ``pose`` and their true measurements.

    A landmark is visible if it is closer than ``max_range``, its bearing lies
    within half the field of view of the heading (for a 180 deg field of view
    this is the reference simulator's ``dx cos(phi) + dy sin(phi) > 0``), and,
    when a space with walls is given, no wall segment cuts the ray to it.

    Parameters
    ----------
    pose : ndarray, shape (3,)
    landmarks : ndarray, shape (M, 2)
    config : SensorConfig
    space : pymunk.Space, optional
        Walls are looked up in this space (pymunk segment queries).

    Returns
    -------
    ids : ndarray of int64, shape (K,)
        Indices of the visible landmarks, ascending.
    ranges : ndarray, shape (K,)
        True ranges [m].
    bearings : ndarray, shape (K,)
        True bearings relative to the heading [rad], wrapped.
    """
    delta = landmarks - pose[:2]
    dist2 = np.einsum("ij,ij->i", delta, delta)
    bearing = wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - pose[2])
    half_fov = 0.5 * config.field_of_view
    if np.isclose(half_fov, 0.5 * np.pi):
        in_view = delta[:, 0] * np.cos(pose[2]) + delta[:, 1] * np.sin(pose[2]) > 0.0
    else:
        in_view = np.abs(bearing) < half_fov
    ids = np.flatnonzero((dist2 < config.max_range**2) & in_view)
    if space is not None and ids.size and len(space.static_body.shapes):
        start = (float(pose[0]), float(pose[1]))
        clear = [
            space.segment_query_first(start, (float(x), float(y)), 0.0, _WALL_RAYS) is None for x, y in landmarks[ids]
        ]
        ids = ids[np.asarray(clear, dtype=bool)]
    return ids.astype(np.int64), np.sqrt(dist2[ids]), bearing[ids]


def observe_landmarks(
    pose: np.ndarray,
    landmarks: np.ndarray,
    config: SensorConfig,
    noise: NoiseConfig,
    rng: np.random.Generator,
    space: pymunk.Space | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Visible landmarks with N(0, R) noise added to range [m] and bearing [rad].

    Parameters are those of :func:`visible_landmarks`, plus the ``noise``
    (``sigma_r``, ``sigma_b`` and ``sigma_r_per_m``: the range noise grows with the
    true range) and the generator that draws the noise. The
    noisy bearing is wrapped into [-pi, pi). A detection whose noisy range
    falls below zero (a landmark closer than a few sigma_r) is lost: a range
    sensor returns no negative range, and the estimators refuse one.
    """
    ids, ranges, bearings = visible_landmarks(pose, landmarks, config, space)
    draws = _measurement_noise(rng, ranges, noise)
    noisy = ranges + draws[:, RANGE]
    kept = noisy >= 0.0
    return ids[kept], noisy[kept], wrap_angle(bearings[kept] + draws[kept, BEARING])


def _measurement_noise(rng: np.random.Generator, ranges: np.ndarray, noise: NoiseConfig) -> np.ndarray:
    """(K, 2) range [m] and bearing [rad] noise for measurements at the true ``ranges``."""
    draws = rng.standard_normal((ranges.size, 2))
    if noise.sigma_r_per_m == 0.0:  # the constant R, as one product (what the seeded outputs were drawn with)
        return draws * np.array([noise.sigma_r, noise.sigma_b])
    return draws * np.column_stack([noise.range_std(ranges), np.full(ranges.size, noise.sigma_b)])


def corrupt_scan(
    scan: tuple[np.ndarray, np.ndarray, np.ndarray],
    config: SensorConfig,
    noise: NoiseConfig,
    rng: np.random.Generator,
    *,
    hide_ids: bool = False,
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """Missed detections, false detections and hidden ids, for data-association studies.

    Each detection is kept with ``detection_probability``; Poisson(``clutter_rate``)
    false detections (truncated at ``clutter_slots``) are drawn uniformly in area
    over the field of view inside the range, with id -1 and the same noise; when
    anything was added or ``hide_ids`` is set, the order is shuffled (the slot
    order must not give the ids away) and, with ``hide_ids``, every id is -1.

    Returns
    -------
    (ids, ranges, bearings), true_ids
        The corrupted scan and the true id of each of its slots (-1: clutter).
    """
    ids, ranges, bearings = scan
    if config.detection_probability < 1.0:
        keep = rng.random(ids.size) < config.detection_probability
        ids, ranges, bearings = ids[keep], ranges[keep], bearings[keep]
    if config.clutter_rate > 0:
        count = min(int(rng.poisson(config.clutter_rate)), config.clutter_slots)
        r = config.max_range * np.sqrt(rng.random(count))
        b = (rng.random(count) - 0.5) * config.field_of_view
        draws = _measurement_noise(rng, r, noise)
        ids = np.concatenate([ids, np.full(count, -1, dtype=np.int64)])
        ranges = np.concatenate([ranges, r + draws[:, RANGE]])
        bearings = np.concatenate([bearings, wrap_angle(b + draws[:, BEARING])])
    if hide_ids or config.clutter_rate > 0:
        order = rng.permutation(ids.size)
        ids, ranges, bearings = ids[order], ranges[order], bearings[order]
    true_ids = ids.copy()
    if hide_ids:
        ids = np.full(ids.size, -1, dtype=np.int64)
    return (ids, ranges, bearings), true_ids
