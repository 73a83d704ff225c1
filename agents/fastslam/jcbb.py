"""Joint compatibility branch and bound (JCBB; Neira and Tardos, IEEE T-RA 2001) for one particle's scan.

Individual compatibility tests each (measurement, landmark) pair alone; a pose
error shifts every prediction of a scan together, so two measurements can each
look closest to the wrong landmark of a tight cluster while only the right
pairing is consistent as a whole. JCBB searches the pairings depth first and
keeps the one with the most pairs (the smallest joint distance among those)
whose joint innovation passes a chi-square test with the correlation that the
shared pose brings:

    S_H = A P A^T + blockdiag(Hm_i Sigma_i Hm_i^T + R),   A = [Hs_1; Hs_2; ...],

each landmark at most once. The arithmetic of the candidates (innovations,
Jacobians, individual distances) is batched over particles by the caller; this
module holds the search over a scan's few measurements.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.stats import chi2

from agents.fastslam.association import DISCARD, NEW, UPDATE, Decision
from agents.fastslam.ml import MaximumLikelihoodAssociation
from agents.fastslam.ml_scan import MLScan
from agents.fastslam.particles import ParticleSet
from agents.gwi.gaussian import loglik_from_mahalanobis_2d, mahalanobis_2d, wrapped_difference
from agents.models import measurement_noise_at

__all__ = ["JointCompatibilityAssociation", "JointScanPlan", "joint_search"]

#: chi-square quantiles by degrees of freedom, for the joint test
_QUANTILES: dict[tuple[float, int], float] = {}


def _quantile(probability: float, dof: int) -> float:
    key = (probability, dof)
    if key not in _QUANTILES:
        _QUANTILES[key] = float(chi2.ppf(probability, dof))
    return _QUANTILES[key]


def joint_search(
    innovation: np.ndarray,
    compatible: np.ndarray,
    hs: np.ndarray,
    blocks: np.ndarray,
    pose_cov: np.ndarray,
    probability: float = 0.99,
    max_nodes: int = 5_000,
) -> tuple[np.ndarray, bool]:
    """The jointly compatible pairing of one particle's scan.

    Parameters
    ----------
    innovation : ndarray, shape (K, C, 2)
        z_k - z_hat_c for every measurement k and candidate landmark c (angles wrapped).
    compatible : ndarray of bool, shape (K, C)
        The individually compatible pairs (the only ones searched).
    hs : ndarray, shape (C, 2, 3)
        d h / d pose at each candidate.
    blocks : ndarray, shape (C, 2, 2) or (K, C, 2, 2)
        Hm Sigma Hm^T + R (+ the revisit drift) of each candidate, without the pose term; per
        measurement too where R grows with the range.
    pose_cov : ndarray, shape (3, 3)
        The particle's predicted pose covariance P (correlates the pairs).
    probability : float
        The joint test's level.
    max_nodes : int
        Search budget; past it the search stops with the best pairing found
        (the caller falls back to the individual test).

    Returns
    -------
    pairing : ndarray of int64, shape (K,)
        The candidate of each measurement, -1 for none.
    complete : bool
        False when the budget ran out.
    """
    k_count = innovation.shape[0]
    blocks = np.broadcast_to(blocks, (*innovation.shape[:2], 2, 2))
    options = [np.flatnonzero(compatible[k]) for k in range(k_count)]
    best: list[int] = [-1] * k_count
    best_score: tuple[int, float] = (0, math.inf)  # (pairs, joint distance)
    nodes = 0

    def joint_distance(pairs: list[tuple[int, int]]) -> float:
        ks = [k for k, _ in pairs]
        cs = [c for _, c in pairs]
        a = hs[cs].reshape(-1, 3)
        s = a @ pose_cov @ a.T
        for i, (k, c) in enumerate(pairs):
            s[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] += blocks[k, c]
        nu = innovation[ks, cs].reshape(-1)
        try:
            return float(nu @ np.linalg.solve(s, nu))
        except np.linalg.LinAlgError:
            return np.inf

    def search(k: int, pairs: list[tuple[int, int]], used: set[int], distance: float) -> None:
        nonlocal best, best_score, nodes
        nodes += 1
        if nodes > max_nodes or len(pairs) + (k_count - k) < best_score[0]:  # cannot beat the best: prune
            return
        if k == k_count:
            score = (len(pairs), distance)
            if score[0] > best_score[0] or (score[0] == best_score[0] and score[1] < best_score[1]):
                best_score = score
                best = [-1] * k_count
                for kk, column in pairs:
                    best[kk] = column
            return
        for c in options[k]:
            if c in used:
                continue
            trial = [*pairs, (k, int(c))]
            d = joint_distance(trial)
            if d < _quantile(probability, 2 * len(trial)):
                search(k + 1, trial, used | {int(c)}, d)
        # leave measurement k unpaired, if the rest can still beat the best
        if len(pairs) + (k_count - k - 1) >= best_score[0]:
            search(k + 1, pairs, used, distance)

    search(0, [], set(), 0.0)
    return np.asarray(best, dtype=np.int64), nodes <= max_nodes


@dataclasses.dataclass(frozen=True)
class JointScanPlan:
    """The joint pairing of every particle for one scan, computed before the scan's updates.

    Attributes
    ----------
    cols : ndarray, shape (C,)
        The candidate landmark slots.
    pairing : ndarray of int64, shape (N, K)
        Per particle and measurement: the index into ``cols``, or -1.
    best_slot : ndarray of int64, shape (N, K)
        The paired slot, or for an unpaired measurement the likeliest one within ``gate_new``.
    near : ndarray of bool, shape (N, K)
        A landmark lies within ``gate_new`` (an unpaired measurement is then
        discarded rather than started as a new landmark).
    log_likelihood : ndarray, shape (N, K)
        The individual log-likelihood of the best candidate (weights a discard).
    consistent : ndarray of bool, shape (N, K)
        The pair passes ``gate_accept`` without the revisit drift too.
    fallback : ndarray of bool, shape (N,)
        Particles whose joint search ran out of budget (individual test instead).
    searched : int
        Particles that needed the search (the others had no ambiguity).
    """

    cols: np.ndarray
    pairing: np.ndarray
    best_slot: np.ndarray
    near: np.ndarray
    log_likelihood: np.ndarray
    consistent: np.ndarray
    fallback: np.ndarray
    searched: int


class JointCompatibilityAssociation(MaximumLikelihoodAssociation):
    """JCBB per particle, behind the association interface (``association="jcbb"``).

    The scan's candidate landmarks, innovations and individual distances are
    computed for all particles at once (the linearised S of
    :class:`MaximumLikelihoodAssociation`, revisit drift included). A particle
    whose individually compatible pairs (below ``gate_accept``) are unambiguous
    (each measurement with at most one, each landmark for at most one
    measurement) takes them; the others run :func:`joint_search` with their
    predicted pose covariance, which keeps the largest jointly compatible set
    (chi-square 99% with 2 degrees of freedom per pair). A search that exceeds
    its budget falls back to the individual test for that particle. Unpaired
    measurements are discarded when a landmark lies within ``gate_new`` and
    start a landmark otherwise; existence counters and the divergence guard
    work as for ML association. The pose covariance is not widened by the
    revisit drift (``revisit_inflation`` is ML association's).
    """

    name = "jcbb"
    inflates_pose = False

    def begin_scan(self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray, predicted_covs: np.ndarray) -> _JointScan:
        """Open a scan: the joint pairing of every particle is planned here, before any update."""
        if len(z):
            self.scan += 1
        z = self.scan_order(z)
        return _JointScan(self, ps, z, predicted_covs, self._plan(ps, z) if len(z) else None)

    def _plan(self, ps: ParticleSet, z: np.ndarray) -> JointScanPlan | None:
        n, k_count = ps.n, len(z)
        cols = np.flatnonzero(ps.exists.any(axis=0))
        if cols.size:
            cols = np.unique(np.concatenate([self._candidate_columns(ps, zk, cols) for zk in z]))
        if not cols.size:
            return None
        model = self.model
        mu, sigma = ps.landmark_means[:, cols], ps.landmark_covs[:, cols]
        with np.errstate(divide="ignore", invalid="ignore"):
            z_hat = model.predict(ps.poses[:, None, :], mu)  # (N, C, 2)
            hs, hm = model.jacobians(ps.poses[:, None, :], mu)
            noise = np.broadcast_to(measurement_noise_at(model, self.measurement_noise_cov, z), (k_count, 2, 2))
            blocks = (hm @ sigma @ np.swapaxes(hm, -1, -2))[:, None] + noise[None, :, None]  # (N, K, C, 2, 2)
            pose_term = (hs @ ps.pose_covs[:, None] @ np.swapaxes(hs, -1, -2))[:, None]
            plain = blocks + pose_term
            if self.drift is not None:
                blocks = blocks + (hs @ self.drift.drift(ps, cols, self.scan) @ np.swapaxes(hs, -1, -2))[:, None]
            s = blocks + pose_term
            innovation = wrapped_difference(z[None, :, None, :], z_hat[:, None], model.angle_dims)  # (N, K, C, 2)
            d2, det = mahalanobis_2d(innovation, s)
            d2_plain = mahalanobis_2d(innovation, plain)[0]
            log_likelihood = loglik_from_mahalanobis_2d(d2, det)
        held = ps.exists[:, cols][:, None, :] & np.isfinite(d2)
        compatible = held & (d2 < self.gate_accept)
        near = (held & (d2 <= self.gate_new)).any(axis=2)
        per_measurement, per_landmark = compatible.sum(axis=2), compatible.sum(axis=1)
        pairing = np.where(per_measurement > 0, np.argmax(compatible, axis=2), -1)
        ambiguous = (per_measurement > 1).any(axis=1) | (per_landmark > 1).any(axis=1)
        fallback = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(ambiguous):  # the per-particle search over the scan's few measurements
            pairing[i], complete = joint_search(innovation[i], compatible[i], hs[i], blocks[i], ps.pose_covs[i])
            fallback[i] = not complete
        best = np.argmax(np.where(held & (d2 <= self.gate_new), log_likelihood, -np.inf), axis=2)
        rows = np.arange(n)[:, None]
        measurements = np.arange(k_count)[None, :]
        chosen = np.where(pairing >= 0, pairing, best)
        return JointScanPlan(
            cols,
            pairing,
            cols[chosen],
            near,
            np.where(near, log_likelihood[rows, measurements, chosen], 0.0),
            d2_plain[rows, measurements, chosen] < self.gate_accept,
            fallback,
            int(ambiguous.sum()),
        )


class _JointScan(MLScan):
    """One scan under JCBB: the plan's pairs, with ML association's bookkeeping."""

    def __init__(self, owner, ps, z, predicted_covs, plan: JointScanPlan | None) -> None:
        super().__init__(owner, ps, z, predicted_covs)
        self.plan = plan

    def decide(self, k: int) -> Decision:
        """The planned pairing for measurement ``k`` (the individual test where a search fell back)."""
        plan, ps = self.plan, self.ps
        slots, status, best_log_likelihood, consistent, nearby, *_ = self.owner.associate(ps, self.z[k], self.matched)
        if plan is not None:  # the joint plan replaces the individual decision, except where it fell back
            joint = ~plan.fallback
            paired = plan.pairing[:, k] >= 0
            joint_status = np.where(paired, UPDATE, np.where(plan.near[:, k], DISCARD, NEW))
            status = np.where(joint, joint_status, status).astype(np.int8)
            slots = np.where(joint, plan.best_slot[:, k], slots)
            best_log_likelihood = np.where(joint, plan.log_likelihood[:, k], best_log_likelihood)
            consistent = np.where(joint, plan.consistent[:, k], consistent)
        return self._record(
            slots, status, best_log_likelihood, consistent, nearby, self.owner.new_landmark_log_likelihood(self.z[k])
        )
