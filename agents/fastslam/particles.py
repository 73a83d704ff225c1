"""The particle state as arrays with the particle axis first, and its weighted summaries."""

from __future__ import annotations

import dataclasses

import numpy as np

from agents.fastslam.resampling import normalise_log_weights
from agents.gwi.angles import wrap_angle
from agents.gwi.gaussian import mahalanobis_2d

__all__ = ["ParticleSet"]

#: the per-landmark int32 tallies (N, M), and every array with a landmark axis (what growing widens)
_LANDMARK_TALLIES = ("last_seen", "matched_scans", "missed_scans", "revisit_pending")
_LANDMARK_ARRAYS = ("landmark_means", "landmark_covs", "exists", "existence", *_LANDMARK_TALLIES)


@dataclasses.dataclass
class ParticleSet:
    """N particles, each a pose Gaussian and a map of M landmark Gaussians.

    Attributes
    ----------
    poses : ndarray, shape (N, 3)
        Pose means s_i (x [m], y [m], heading [rad]).
    pose_covs : ndarray, shape (N, 3, 3)
        Pose covariances P_i; zero right after sampling.
    log_weights : ndarray, shape (N,)
        Unnormalised log-weights.
    landmark_means : ndarray, shape (N, M, 2)
    landmark_covs : ndarray, shape (N, M, 2, 2)
    exists : ndarray of bool, shape (N, M)
        Which landmark slots each particle holds. With known association the
        slot is the landmark id and every row is the same; with estimated
        association particles hold different landmarks.
    existence : ndarray, shape (N, M)
        Existence counter of each landmark (matches minus ``miss_penalty`` per expected-but-missed scan).
    last_seen : ndarray of int32, shape (N, M)
        The scan (counted from 1) in which each landmark was last matched.
    matched_scans, missed_scans : ndarray of int32, shape (N, M)
        The scans in which each landmark was matched, and those that expected it in view but missed it
        (the existence counters' tallies, which keep counting after ``keep_after`` freezes the counter).
    revisit_pending : ndarray of int32, shape (N, M)
        The last scan in which a measurement passed each landmark's gate only thanks to the revisit drift
        (0: none), for ``confirm_revisit``.
    """

    poses: np.ndarray
    pose_covs: np.ndarray
    log_weights: np.ndarray
    landmark_means: np.ndarray
    landmark_covs: np.ndarray
    exists: np.ndarray
    existence: np.ndarray
    last_seen: np.ndarray
    matched_scans: np.ndarray
    missed_scans: np.ndarray
    revisit_pending: np.ndarray

    @classmethod
    def start(cls, n: int, pose: np.ndarray, capacity: int) -> ParticleSet:
        """Every particle at ``pose`` with zero covariance, equal weights and an empty map."""
        shape = (n, capacity)
        per_landmark = {name: np.zeros(shape, dtype=np.int32) for name in _LANDMARK_TALLIES}
        return cls(
            poses=np.tile(np.asarray(pose, dtype=np.float64), (n, 1)),
            pose_covs=np.zeros((n, 3, 3)),
            log_weights=np.zeros(n),
            landmark_means=np.zeros((*shape, 2)),
            landmark_covs=np.zeros((*shape, 2, 2)),
            exists=np.zeros(shape, dtype=bool),
            existence=np.zeros(shape),
            **per_landmark,
        )

    @property
    def n(self) -> int:
        """Number of particles N."""
        return len(self.poses)

    @property
    def capacity(self) -> int:
        """Number of landmark slots M."""
        return self.exists.shape[1]

    def ensure_capacity(self, landmark_id: int) -> None:
        """Grow the landmark arrays (doubling) so that ``landmark_id`` has a slot."""
        if landmark_id < self.capacity:
            return
        new = max(2 * self.capacity, landmark_id + 1, 8)
        grow = new - self.capacity
        for name in _LANDMARK_ARRAYS:
            held = getattr(self, name)
            setattr(self, name, np.concatenate([held, np.zeros((self.n, grow, *held.shape[2:]), held.dtype)], axis=1))

    def free_slots(self, rows: np.ndarray) -> np.ndarray:
        """The first free landmark slot of each particle in ``rows`` (growing the arrays if one has none)."""
        free = ~self.exists[rows]
        if not free.any(axis=1).all():
            self.ensure_capacity(self.capacity)
            free = ~self.exists[rows]
        return np.argmax(free, axis=1)

    def weights(self) -> np.ndarray:
        """Normalised weights, shape (N,)."""
        return normalise_log_weights(self.log_weights)

    def take(self, indices: np.ndarray) -> None:
        """Replace the particles by copies of ``particles[indices]`` and reset the weights.

        Fancy indexing copies every array, so no two particles share memory.
        """
        for name in ("poses", "pose_covs", *_LANDMARK_ARRAYS):
            setattr(self, name, getattr(self, name)[indices])
        self.log_weights = np.zeros(len(indices))

    def pose_mean(self, weights: np.ndarray | None = None) -> np.ndarray:
        """Weighted mean pose (3,): (x, y) and the circular mean heading."""
        w = self.weights() if weights is None else weights
        mean = np.empty(3)
        mean[:2] = w @ self.poses[:, :2]
        heading = self.poses[:, 2]
        mean[2] = np.arctan2(w @ np.sin(heading), w @ np.cos(heading))
        return mean

    def pose_summary(self, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Weighted mean pose (3,) with the circular mean heading, and the mixture covariance (3, 3)."""
        w = self.weights() if weights is None else weights
        mean = self.pose_mean(w)
        dev = self.poses - mean
        dev[:, 2] = wrap_angle(dev[:, 2])
        cov = (w[:, None] * dev).T @ dev + np.tensordot(w, self.pose_covs, axes=1)
        return mean, 0.5 * (cov + cov.T)

    def landmark_summary(self, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ids (K,), weighted means (K, 2) and mixture covariances (K, 2, 2) of the mapped landmarks.

        For known association (every particle holds the same ids)."""
        w = self.weights() if weights is None else weights
        ids, mean = self.landmark_mean_summary(w)
        means = self.landmark_means[:, ids]  # (N, K, 2)
        dev = means - mean
        spread = dev[..., :, None] * dev[..., None, :] + self.landmark_covs[:, ids]  # (N, K, 2, 2)
        cov = np.tensordot(w, spread, axes=1)
        return ids, mean, 0.5 * (cov + np.swapaxes(cov, -1, -2))

    def landmark_mean_summary(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids (K,) and weighted means (K, 2) of :meth:`landmark_summary`, without the covariances."""
        ids = np.flatnonzero(self.exists[0])
        # what np.tensordot(weights, means, axes=1) computes, without its Python-level overhead
        return ids, (weights @ self.landmark_means[:, ids].reshape(self.n, -1)).reshape(-1, 2)

    def map_around(
        self, index: int, weights: np.ndarray | None = None, gate: float = 9.21
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Slots (K,), weighted means (K, 2) and mixture covariances (K, 2, 2) of particle
        ``index``'s landmarks, each averaged over the particles that agree with it.

        For estimated association, where particles hold different maps. A particle
        agrees on a landmark when it holds the same slot (resampled copies share
        the slots of their common ancestor) at a squared Mahalanobis distance
        below ``gate`` under the sum of the two covariances; the reference
        particle always agrees with itself, so its map is returned when no other
        does. This is the known-association summary restricted to the particles
        whose association matches ``index``'s.
        """
        w = self.weights() if weights is None else weights
        slots = np.flatnonzero(self.exists[index])
        means, covs = self.landmark_means[:, slots], self.landmark_covs[:, slots]  # (N, K, 2), (N, K, 2, 2)
        dev = means - means[index]
        with np.errstate(divide="ignore", invalid="ignore"):  # empty slots hold zero covariances
            d2 = mahalanobis_2d(dev, covs + covs[index])[0]
        agree = self.exists[:, slots] & np.isfinite(d2) & (d2 < gate)
        agree[index] = True
        share = w[:, None] * agree  # (N, K)
        share /= share.sum(axis=0)
        mean = np.einsum("nk,nkd->kd", share, means)
        dev = means - mean
        spread = dev[..., :, None] * dev[..., None, :] + covs
        cov = np.einsum("nk,nkij->kij", share, spread)
        return slots, mean, 0.5 * (cov + np.swapaxes(cov, -1, -2))
