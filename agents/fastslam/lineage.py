"""Each particle's ancestral path: FastSLAM's particles are samples of the whole path, not only of the pose.

A particle's map is conditioned on the path its ancestors took (Montemerlo et al.
2002: the factored posterior p(s^t, Theta | z^t, u^t)). The filter's
``path`` is the weighted mean pose after each step, a causal estimate;
:class:`Lineage` keeps every particle's pose after each step and the indices of
each resampling, so that a final particle's ancestral line can be read back: the
path that the particle's map was built from. Because resampling keeps the
particles whose later measurements agreed with their maps, the line is
conditioned on those later measurements as well (a genealogy smoother,
Kitagawa 1996), and it degenerates into one shared line some scans back.

The cost is 24 bytes per particle and step (100 particles over UTIAS MRCLAM
robot 1's 62,749 steps: about 150 MB), which is why ``FastSLAMSettings.keep_lineage``
is off by default.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Lineage"]


class Lineage:
    """The poses of every particle after each step, and the resamplings between them.

    Parameters
    ----------
    poses : ndarray, shape (N, 3)
        The particles' poses at the start (the first entry of the path).
    """

    def __init__(self, poses: np.ndarray):
        poses = np.asarray(poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3), got {poses.shape}")
        self._poses = np.empty((64, *poses.shape))
        self._poses[0] = poses
        self._length = 1
        #: (first entry after the resampling, ancestor index of each particle) per resampling
        self._resamplings: list[tuple[int, np.ndarray]] = []

    def __len__(self) -> int:
        return self._length

    def record(self, poses: np.ndarray) -> None:
        """Append the particles' poses after a step (after the scan's resampling, if any)."""
        if np.shape(poses) != self._poses.shape[1:]:
            raise ValueError(f"poses must have shape {self._poses.shape[1:]}, got {np.shape(poses)}")
        if self._length == len(self._poses):  # double the store: appends stay amortised O(N)
            self._poses = np.concatenate([self._poses, np.empty_like(self._poses)])
        self._poses[self._length] = poses
        self._length += 1

    def resampled(self, indices: np.ndarray) -> None:
        """Note that the particles were replaced by copies of ``particles[indices]`` since the last record."""
        indices = np.asarray(indices, dtype=np.int64)
        n = self._poses.shape[1]
        if indices.shape != (n,):
            raise ValueError(f"indices must have shape ({n},), got {indices.shape}")
        if indices.min() < 0 or indices.max() >= n:
            raise ValueError(f"indices must be particle indices in [0, {n}), got {indices.min()}..{indices.max()}")
        self._resamplings.append((self._length, indices.copy()))

    def path(self, particle: int) -> np.ndarray:
        """The ancestral path of the current ``particle``, shape (len(self), 3).

        Walks back through the resamplings (not the steps): between two of them
        the line stays with one index.
        """
        n = self._poses.shape[1]
        if not 0 <= particle < n:
            raise ValueError(f"particle must be an index in [0, {n}), got {particle!r}")
        out = np.empty((self._length, 3))
        end, index = self._length, int(particle)
        for start, ancestors in reversed(self._resamplings):
            out[start:end] = self._poses[start:end, index]
            end, index = start, int(ancestors[index])
        out[:end] = self._poses[:end, index]
        return out
