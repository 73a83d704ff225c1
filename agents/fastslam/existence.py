"""Landmark existence counters for estimated association: +1 matched, -``miss_penalty`` expected in view but missed."""

from __future__ import annotations

import numpy as np

from agents.fastslam.particles import ParticleSet
from agents.models import RangeBearingModel

__all__ = ["ExistenceCounters"]


class ExistenceCounters:
    """Remove landmarks that keep failing to appear.

    A landmark is removed when its counter falls below zero, and a tentative one
    (seen in a single scan so far) as soon as a scan does not confirm it, in
    view or not: false detections are not seen twice, and one that left the
    field of view would otherwise never be charged. "In view" keeps a 5% margin
    inside the range and the field of view, so that a landmark the pose error
    puts just outside the sensor's reach is not charged.

    Parameters
    ----------
    model : RangeBearingModel
    sensor_range : float
        [m]
    field_of_view : float
        [rad], centred on the heading.

    keep_after : float
        A landmark whose counter has reached this value is established: its
        counter no longer falls and it is never removed (``inf``: none is).
    miss_penalty : float
        What a miss in view takes off the counter (a match adds 1); below 1 for
        a sensor that often misses what is in view
        (:attr:`agents.FastSLAMSettings.miss_penalty`).
    """

    def __init__(
        self,
        model: RangeBearingModel,
        sensor_range: float,
        field_of_view: float,
        keep_after: float = np.inf,
        miss_penalty: float = 1.0,
    ) -> None:
        self.model, self.sensor_range, self.field_of_view = model, float(sensor_range), float(field_of_view)
        self.keep_after, self.miss_penalty = float(keep_after), float(miss_penalty)

    def in_view(self, ranges: np.ndarray, bearings: np.ndarray) -> np.ndarray:
        """Where a landmark at ``ranges`` [m] and ``bearings`` [rad] counts as in view (the 5% margins inside)."""
        return (ranges < 0.95 * self.sensor_range) & (np.abs(bearings) < 0.475 * self.field_of_view)

    def update(
        self, ps: ParticleSet, matched: np.ndarray, ambiguous: np.ndarray, drifting: np.ndarray, scan: int
    ) -> None:
        """Apply one scan's outcome (masks (N, M) over the landmark slots).

        A landmark that was the best match of a discarded measurement
        (``ambiguous``) is neither credited nor charged: the scan saw something
        where it stands. A match restarts the landmark's revisit drift
        (``last_seen`` <- ``scan``) unless it needed that drift to pass the
        gate (``drifting``): the pose has not caught up with the landmark yet.
        The particles' tallies of matched and missed scans count every scan,
        established landmarks' included.
        """
        cols = np.flatnonzero(ps.exists.any(axis=0))
        if not cols.size:
            return
        z_hat = self.model.predict(ps.poses[:, None, :], ps.landmark_means[:, cols])
        in_view = self.in_view(z_hat[..., 0], z_hat[..., 1])
        exists = ps.exists[:, cols]
        hit = matched[:, cols] & exists
        ps.last_seen[:, cols] = np.where(hit & ~drifting[:, cols], scan, ps.last_seen[:, cols])
        unseen = exists & ~matched[:, cols] & ~ambiguous[:, cols]
        miss = in_view & unseen
        ps.matched_scans[:, cols] += hit
        ps.missed_scans[:, cols] += miss
        before = ps.existence[:, cols]
        tentative_unconfirmed = unseen & (before == 1)
        counter = before + hit - self.miss_penalty * miss
        established = before >= self.keep_after
        ps.existence[:, cols] = np.where(established, np.maximum(counter, before), counter)
        ps.exists[:, cols] = exists & (((counter >= 0) & ~tentative_unconfirmed) | established)
