"""One scan under ML association: which landmarks it matched, found ambiguous or matched thanks to the revisit drift.

:class:`MLScan` keeps a scan's bookkeeping for
:class:`~agents.fastslam.ml.MaximumLikelihoodAssociation` (and JCBB's scan, which
pairs the measurements jointly but keeps the same books): each measurement's
decision, the pose inflation of a revisit, and at the scan's close the existence
counters, the revisit drift's prefix sums and the divergence guard.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from agents.fastslam.association import DISCARD, NEW, UPDATE, Decision
from agents.fastslam.particles import ParticleSet

if TYPE_CHECKING:
    from agents.fastslam.ml import Choice, MaximumLikelihoodAssociation

__all__ = ["MLScan"]


def _fit_columns(mask: np.ndarray, capacity: int) -> np.ndarray:
    """``mask`` (N, M) widened with False columns to ``capacity`` when the map has grown."""
    if mask.shape[1] >= capacity:
        return mask
    return np.concatenate([mask, np.zeros((mask.shape[0], capacity - mask.shape[1]), dtype=bool)], axis=1)


class MLScan:
    """One scan under ML association: which landmarks are matched, ambiguous or matched thanks to the drift."""

    def __init__(self, owner: MaximumLikelihoodAssociation, ps: ParticleSet, z: np.ndarray, predicted_covs: np.ndarray):
        self.owner, self.ps, self.z, self.predicted_covs = owner, ps, z, predicted_covs
        shape = (ps.n, ps.capacity)
        self.matched = np.zeros(shape, dtype=bool)  # each landmark once per scan
        self.ambiguous = np.zeros(shape, dtype=bool)  # a discard's best landmark
        self.drifting = np.zeros(shape, dtype=bool)  # matched only thanks to the drift
        self.nearby = np.zeros(ps.n)  # per particle: measurements with a mapped landmark nearby
        self.failed = np.zeros(ps.n)  # ... of which failed the gates
        self.inflated = np.zeros(ps.n)  # per particle: trace of the drift added to P in this scan

    def decide(self, k: int) -> Decision:
        """The maximum-likelihood decision for measurement ``k`` with the particles as they are now (and, with
        ``inflate_pose``, the updating particles' pose covariances widened by their landmarks' drift, once
        ``confirm_revisit`` has held back a revisit seen in one scan only)."""
        choice = self.owner.associate(self.ps, self.z[k], self.matched)
        if choice.pose_drift is not None and self.owner.confirm_revisit:
            self._hold_first_revisit(choice)
        if choice.pose_drift is not None:
            self._inflate(np.flatnonzero(choice.status == UPDATE), choice.pose_drift)
        return self._record(
            choice.slots, choice.status, choice.log_likelihood, choice.consistent, choice.nearby,
            self.owner.new_landmark_log_likelihood(self.z[k]), choice.weight_correction,
        )  # fmt: skip

    def _hold_first_revisit(self, choice: Choice) -> None:
        """``confirm_revisit``: a match that only the revisit drift let through the gate becomes a discard
        unless the particle's landmark had such a match in the previous scan as well; either way the landmark
        is stamped with this scan (``ParticleSet.revisit_pending``)."""
        rows = np.flatnonzero((choice.status == UPDATE) & ~choice.consistent)
        slots, scan, pending = choice.slots[rows], self.owner.scan, self.ps.revisit_pending
        held = pending[rows, slots] != scan - 1
        pending[rows, slots] = scan
        choice.status[rows[held]] = DISCARD

    def _inflate(self, rows: np.ndarray, pose_drift: np.ndarray) -> None:
        """P <- P + D (1 - t0 / t) for the particles ``rows`` whose drift trace t (position block) exceeds the
        t0 already added in this scan: each particle takes its scan's largest drift once."""
        drift = pose_drift[rows]
        trace = drift[:, 0, 0] + drift[:, 1, 1]
        before = self.inflated[rows]
        grow = trace > before
        if not grow.any():
            return
        rows, drift, trace, before = rows[grow], drift[grow], trace[grow], before[grow]
        self.ps.pose_covs[rows] += drift * (1.0 - before / trace)[:, None, None]
        self.inflated[rows] = trace

    def _record(
        self,
        slots: np.ndarray,
        status: np.ndarray,
        best_log_likelihood: np.ndarray,
        consistent: np.ndarray,
        nearby: np.ndarray,
        new_log_likelihood: float,
        weight_correction: np.ndarray | None = None,
    ) -> Decision:
        """The bookkeeping of one measurement's decision: matched, drifting and ambiguous landmarks, the
        divergence guard's counts, weights."""
        ps = self.ps
        self.nearby += nearby
        self.failed += nearby & (status != UPDATE)
        self.matched = _fit_columns(self.matched, ps.capacity)
        update = np.flatnonzero(status == UPDATE)
        if update.size:
            self.matched[update, slots[update]] = True
            self.drifting = _fit_columns(self.drifting, ps.capacity)
            self.drifting[update, slots[update]] = ~consistent[update]
        new = np.flatnonzero(status == NEW)
        discard = np.flatnonzero(status == DISCARD)
        self.ambiguous = _fit_columns(self.ambiguous, ps.capacity)
        self.ambiguous[discard, slots[discard]] = True
        weight_rows = np.concatenate([new, discard])
        terms = np.concatenate([np.full(new.size, new_log_likelihood), best_log_likelihood[discard]])
        if weight_correction is not None:  # sampled: every particle is weighted by the sum of the likelihoods
            terms = np.concatenate([terms + weight_correction[weight_rows], weight_correction[update]])
            weight_rows = np.concatenate([weight_rows, update])
        return Decision.of(slots, status, weight_rows, terms)

    def place_new(self, rows: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """Each particle's first free slot (the arrays grow by doubling), marked as matched."""
        slots = self.ps.free_slots(rows)
        self.matched = _fit_columns(self.matched, self.ps.capacity)
        self.matched[rows, slots] = True
        return slots

    def close(self, nis: float) -> None:
        """Existence counters, the revisit drift's prefix sums and the divergence guard (with the scan's
        ``nis``), after the weights."""
        ps, owner = self.ps, self.owner
        capacity = ps.capacity
        owner.existence.update(
            ps,
            _fit_columns(self.matched, capacity),
            _fit_columns(self.ambiguous, capacity),
            _fit_columns(self.drifting, capacity),
            owner.scan,
        )
        if owner.drift is not None:
            owner.drift.record(ps, self.predicted_covs, owner.scan)
        w = ps.weights()
        owner.guard.observe(float(w @ self.failed), float(w @ self.nearby), owner.scan, nis)
