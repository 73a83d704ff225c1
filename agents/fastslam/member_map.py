"""The member map: a map estimate built apart from the particles' maps, along the filter's pose estimate.

Where landmarks stand closer together than the measurement noise can tell
apart (UTIAS MRCLAM's clusters, 0.18-0.28 m), what serves the path and what
serves the map pull apart under ML association. Letting a landmark take
several measurements of a scan (``mutual_exclusion=False``) keeps each
particle's measurements on its own cluster and lowers the path error, but the
particles then map a cluster of three as one or two landmarks. The member map
keeps both: a second, small FastSLAM 1.0 particle set that does not sample its
own motion but takes the filter's pose estimate (weighted mean and mixture
covariance) after each scan, associates the scan with mutual exclusion and the
filter's other association settings, and reports its most probable particle's
map as the filter's map estimate. Nothing flows back: the filter's particles,
weights and path are those of the same filter without it. Its particles stand at
the pose estimate, not at a pose drawn from it, so its landmark steps (Eqs.
10-13) take the estimate's uncertainty into R: R(z) + H_s P H_s^T, with H_s the
measurement's Jacobian in the pose at the point z measures
(:meth:`MemberMap.landmark_noise`).

Its particles draw from their own generator, seeded with the filter's seed plus
:data:`SEED_OFFSET` (unseeded when the filter is).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import Plan
from agents.fastslam.settings import FastSLAMSettings
from agents.gwi import Linearization
from agents.models import RangeBearingModel, measurement_noise_at

if TYPE_CHECKING:
    from agents.fastslam.filter import FastSLAM

__all__ = ["SEED_OFFSET", "MemberMap"]

#: Added to the filter's seed for the member map's generator (a prime, so the two streams differ).
SEED_OFFSET = 7919


class MemberMap:
    """The member map of a filter whose settings set ``member_map`` (see the module docstring).

    Parameters
    ----------
    filter_type : type
        The filter class (:class:`agents.fastslam.FastSLAM`), passed in to keep the import one way.
    settings : FastSLAMSettings
        The filter's settings; the member map takes them with ``member_map`` particles, mutual
        exclusion, sampled association only with more than one particle, and without a divergence
        guard, NIS record or lineage of its own.
    seed : int, optional
        The filter's seed.
    """

    def __init__(self, filter_type: type[FastSLAM], settings: FastSLAMSettings, seed: int | None) -> None:
        count = settings.member_map
        own = settings.replace(
            n_particles=count,
            member_map=0,
            mutual_exclusion=True,
            sample_association=settings.sample_association and count > 1,  # one particle takes the most likely
            # the filter's own guard, NIS and lineage speak for the run; the member map's would only repeat them
            divergence_fraction=1.0,
            divergence_nis=math.inf,
            record_nis=False,
            keep_lineage=False,
        )
        linearization = Linearization()
        self.filter = filter_type(
            Plan(None, None, linearization, linearization), own, seed=_offset(seed), name="member map"
        )
        self.filter.landmark_noise = self.landmark_noise
        self._pose_mean, self._pose_cov = np.zeros(3), np.zeros((3, 3))

    def reset(self, initial_pose: np.ndarray, seed: int | None = None) -> None:
        """Start at ``initial_pose`` with an empty map (``seed``: the filter's reset seed)."""
        self.filter.reset(initial_pose, seed=_offset(seed))

    def follow(self, pose_mean: np.ndarray, pose_cov: np.ndarray, ids: np.ndarray, z: np.ndarray) -> None:
        """Move every member particle to the filter's pose estimate (``pose_mean`` (3,), ``pose_cov`` (3, 3))
        and take the scan (``ids`` (K,), ``z`` (K, 2): range [m], bearing [rad])."""
        ps = self.filter.particles
        assert ps is not None  # reset() starts it
        self._pose_mean, self._pose_cov = pose_mean, 0.5 * (pose_cov + pose_cov.T)  # H P H^T needs it symmetric
        ps.poses[:] = self._pose_mean
        ps.pose_covs[:] = self._pose_cov
        self.filter.update(ids, z[:, 0], z[:, 1])

    def landmark_noise(self, model: RangeBearingModel, base: np.ndarray, z: np.ndarray) -> np.ndarray:
        """R(z) + H_s P H_s^T of the member particles' landmark steps: ``model``'s R at ``z`` (range [m],
        bearing [rad]; ``base`` its constant part) and the pose estimate's covariance P through the
        Jacobian H_s (2, 3) at the pose estimate and the point z measures from it."""
        h_pose = model.jacobians(self._pose_mean, model.inverse(z, self._pose_mean))[0]
        return measurement_noise_at(model, base, z) + h_pose @ self._pose_cov @ h_pose.T

    # the association's map reporting, which it stands in for: the filter's particles and weights are not read
    def map_estimate(self, ps: ParticleSet, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ids, means, covariances) of the most probable member particle's reported landmarks."""
        est = self.filter.estimate()
        return est.landmark_ids, est.landmark_means, est.landmark_covs

    def map_means(self, ps: ParticleSet, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``map_estimate()`` without the covariances."""
        return self.filter.map_means()


def _offset(seed: int | None) -> int | None:
    return None if seed is None else int(seed) + SEED_OFFSET
