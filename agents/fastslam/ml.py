"""Maximum-likelihood data association per particle, with gates, existence counters and the revisit drift."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from agents.fastslam.association import DISCARD, NEW, UPDATE
from agents.fastslam.divergence import DivergenceGuard
from agents.fastslam.drift import RevisitDrift
from agents.fastslam.existence import ExistenceCounters
from agents.fastslam.ml_scan import MLScan
from agents.fastslam.particles import ParticleSet
from agents.fastslam.resampling import most_probable
from agents.gwi.gaussian import LOG_2PI, loglik_from_mahalanobis_2d, mahalanobis_2d, wrapped_difference
from agents.models import RangeBearingModel, measurement_noise_at, noise_grows_with_range

if TYPE_CHECKING:
    from agents.fastslam.backend import CompiledSteps

__all__ = ["Choice", "MaximumLikelihoodAssociation"]


class Choice(NamedTuple):
    """Each particle's choice for one measurement (all arrays shape (N,)).

    ``consistent``: the chosen landmark is within ``gate_accept`` without the
    revisit drift as well (only such a match restarts its drift); ``nearby``:
    the particle holds a landmark near the measurement (the divergence guard
    counts only such measurements); ``weight_correction``: with sampled
    association, log(sum of the hypotheses' likelihoods) - log(the drawn
    one's), added to every particle's log-weight (None: the most likely is taken);
    ``pose_drift`` (N, 3, 3): the revisit drift of each particle's chosen
    landmark, for ``inflate_pose`` (None: the drift or the inflation is off).
    """

    slots: np.ndarray
    status: np.ndarray
    log_likelihood: np.ndarray
    consistent: np.ndarray
    nearby: np.ndarray
    weight_correction: np.ndarray | None = None
    pose_drift: np.ndarray | None = None


class MaximumLikelihoodAssociation:
    """Per particle, the maximum-likelihood landmark among those not matched in this scan; ids are ignored.

    Likelihoods and squared Mahalanobis distances use the linearised
    innovation covariance S = Hs P Hs^T + Hm Sigma Hm^T + R (+ Hs D Hs^T, the
    revisit drift D of :class:`RevisitDrift`, when it is on). They are
    linearised whatever the plan: the search scores every candidate landmark of
    every particle, where a point rule would cost 10-11 times as much. Among the
    landmarks within ``gate_new``, the one with the largest likelihood
    N(z; z_hat, S) is chosen; below ``gate_accept`` the measurement updates it,
    between the gates it is discarded (and weighted by that likelihood, as
    known association would weight it); with no landmark within ``gate_new`` the
    measurement starts a new one, weighted like a measurement at the
    new-landmark gate with covariance R. Each landmark is matched at most once
    per scan (unless ``mutual_exclusion`` is off). :class:`ExistenceCounters` remove landmarks that fail to appear.

    With ``sample=True`` (data association sampling, Montemerlo and Thrun 2003;
    Nieto et al. 2003) each particle draws its hypothesis, a landmark within
    ``gate_new`` or a new one, with probability proportional to its likelihood
    (the new one's is the new-landmark likelihood above), and is weighted by
    the sum of the hypotheses' likelihoods, the measurement's likelihood with
    the association marginalised out, instead of by the chosen one's. The
    gates then only bound the candidates and the discard band; particles that
    disagree on an ambiguous measurement keep both hypotheses alive.

    With ``inflate_pose=True`` (and the drift on), a particle that re-observes
    a landmark also takes that landmark's revisit drift D into its pose
    covariance, P <- P + D, before the proposal update (Eqs. 6-8); D is zero
    for a landmark matched in the previous scan and grows with the time
    since. The update can then move the pose as far as the gate let the match
    be, and Eq. 9 weighs the match with the uncertainty the gate allowed.
    Without it, P is one step's noise (resampling has collapsed the rest),
    which ranks a particle that closes a loop below one that starts a
    duplicate. Within a scan a particle takes the largest drift of its
    re-observed landmarks once: each further landmark adds only the excess of
    its drift's trace over what the scan has added. With ``confirm_revisit``
    a revisit must be seen twice: a match that only the drift lets through the
    gate is discarded unless the same landmark had one in the previous scan. A
    false detection seldom falls in an old landmark's widened gate in two scans
    in a row; a landmark back in view is measured again in the next one.

    Parameters
    ----------
    model : RangeBearingModel
    measurement_noise_cov : ndarray, shape (2, 2)
    gate_accept, gate_new : float
        Chi-square gates (2 degrees of freedom: 9.21 is 99%, 18.4 is 99.99%).
    existence : ExistenceCounters
    drift : RevisitDrift or None
        The revisit drift (None: off; the filter turns it off for FastSLAM
        1.0, whose particles keep no pose covariance to form it from).
    guard : DivergenceGuard, optional
    report_after : int
        The map estimate's threshold on the existence counters.
    report_detection_share : float
        The map estimate leaves out a landmark matched in fewer than this share
        of the scans that matched it or missed it in view (0: none is left out).
    sample : bool
        Draw each particle's association instead of taking the most likely one.
    inflate_pose : bool
        Add the chosen landmark's revisit drift to the pose covariance before the update.
    nearest_first : bool
        Take each scan's measurements in order of increasing range (:meth:`scan_order`).
    confirm_revisit : bool
        With ``inflate_pose``: a match that only the revisit drift lets through ``gate_accept`` is discarded
        unless the same landmark had such a match in the previous scan (:class:`~agents.fastslam.ml_scan.MLScan`).
    mutual_exclusion : bool
        Each landmark takes at most one measurement per scan (False: several; a cluster mapped as one landmark).
    """

    name = "ml"
    supports_exact_weight = False
    #: whether ``inflate_pose`` applies (JCBB pairs a scan jointly and leaves the pose covariance alone)
    inflates_pose = True

    #: the compiled kernels of the filter (None: numpy); set by :meth:`from_settings`
    compiled: CompiledSteps | None = None

    @classmethod
    def from_settings(
        cls, settings: Any, model: RangeBearingModel, keeps_pose_covariance: bool, compiled: CompiledSteps | None = None
    ) -> MaximumLikelihoodAssociation:
        """The gates, existence counters and (with a pose covariance to form it from) the revisit drift;
        ``compiled`` runs the search window's kernel (:mod:`agents.fastslam.backend`)."""
        drift = RevisitDrift(settings.max_revisit_drift) if settings.revisit_drift and keeps_pose_covariance else None
        existence = ExistenceCounters(
            model, settings.sensor_range, settings.field_of_view, settings.keep_after, settings.miss_penalty
        )
        noise = np.asarray(settings.measurement_noise_cov, dtype=np.float64)
        guard = DivergenceGuard(settings.divergence_window, settings.divergence_fraction, settings.divergence_nis)
        made = cls(model, noise, settings.gate_accept, settings.gate_new, existence, drift, guard,
                   settings.report_after, settings.sample_association, settings.revisit_inflation,
                   settings.report_detection_share, settings.nearest_first, settings.confirm_revisit,
                   settings.mutual_exclusion)  # fmt: skip
        made.compiled = compiled
        return made

    def __init__(
        self,
        model: RangeBearingModel,
        measurement_noise_cov: np.ndarray,
        gate_accept: float,
        gate_new: float,
        existence: ExistenceCounters,
        drift: RevisitDrift | None,
        guard: DivergenceGuard | None = None,
        report_after: int = 0,
        sample: bool = False,
        inflate_pose: bool = False,
        report_detection_share: float = 0.0,
        nearest_first: bool = False,
        confirm_revisit: bool = True,
        mutual_exclusion: bool = True,
    ) -> None:
        self.model, self.measurement_noise_cov = model, measurement_noise_cov
        self.gate_accept, self.gate_new = float(gate_accept), float(gate_new)
        self.existence, self.drift = existence, drift
        self.guard = guard or DivergenceGuard()
        self.report_after = int(report_after)
        self.report_detection_share = float(report_detection_share)
        self.sample, self.nearest_first = bool(sample), bool(nearest_first)
        self.inflate_pose = bool(inflate_pose) and drift is not None and self.inflates_pose
        self.confirm_revisit, self.mutual_exclusion = bool(confirm_revisit), bool(mutual_exclusion)
        self.rng: np.random.Generator | None = None
        self._new_constant = self._new_log_likelihood(measurement_noise_cov)  # with a constant R

    def new_landmark_log_likelihood(self, z: np.ndarray) -> float:
        """The weight of a measurement ``z`` that starts (or is discarded from) a landmark: that of one at the
        new-landmark gate with covariance R(z), the likelihood of "this is something new"."""
        if not noise_grows_with_range(self.model):
            return self._new_constant
        return self._new_log_likelihood(measurement_noise_at(self.model, self.measurement_noise_cov, z))

    def _new_log_likelihood(self, noise: np.ndarray) -> float:
        return float(-0.5 * self.gate_new - LOG_2PI - 0.5 * math.log(np.linalg.det(noise)))

    @property
    def watches_nis(self) -> bool:
        """The divergence guard watches the scans' NIS unless its limit is infinite."""
        return math.isfinite(self.guard.nis_limit)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """A new episode: the scan count, the divergence guard and the revisit drift restart; ``rng`` (the
        filter's generator) draws the associations when they are sampled."""
        if self.sample and rng is None:
            raise ValueError("sampled association needs the filter's generator: reset(rng)")
        self.rng = rng
        self.scan = 0
        self.guard.reset()
        if self.drift is not None:
            self.drift.reset()

    def begin_scan(self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray, predicted_covs: np.ndarray) -> MLScan:
        """Open a scan (counted from 1; an empty one is not counted)."""
        if len(z):  # scans are counted from 1; an empty one changes nothing
            self.scan += 1
        return MLScan(self, ps, self.scan_order(z), predicted_covs)

    def scan_order(self, z: np.ndarray) -> np.ndarray:
        """A scan's measurements ``z`` (K, 2) in the order they are associated: nearest first with
        ``nearest_first`` (ties as they came), else as they came."""
        return z[np.argsort(z[:, 0], kind="stable")] if self.nearest_first else z

    def map_estimate(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The most probable particle's map, each landmark averaged over the particles that agree with it
        (those whose existence counter has reached ``report_after`` and that were matched in at least
        ``report_detection_share`` of the scans that matched them or missed them in view). Particles whose weights tie
        with the largest to a relative 1e-9 (resampled copies, which the backends' rounding alone can
        separate) go to the lowest index."""
        best = most_probable(weights)
        slots, means, covs = ps.map_around(best, weights, self.gate_accept)
        keep = np.ones(len(slots), dtype=bool)
        if self.report_after > 0:
            keep &= ps.existence[best, slots] >= self.report_after
        if self.report_detection_share > 0:
            matched, missed = ps.matched_scans[best, slots], ps.missed_scans[best, slots]
            keep &= matched >= self.report_detection_share * (matched + missed)
        return slots[keep], means[keep], covs[keep]

    def map_means(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The slots and means of :meth:`map_estimate`."""
        return self.map_estimate(ps, weights)[:2]

    def diagnostics(self) -> dict[str, Any]:
        """The divergence guard's flag and figures."""
        return {"unassociated_measurements": 0, **self.guard.diagnostics()}

    # the search, for one measurement against every particle's map
    def associate(self, ps: ParticleSet, z: np.ndarray, matched: np.ndarray) -> Choice:
        """Each particle's choice for measurement ``z`` among the landmarks not ``matched`` in this scan (every
        landmark without ``mutual_exclusion``)."""
        n = ps.n
        status = np.full(n, NEW, dtype=np.int8)
        slots = np.zeros(n, dtype=np.int64)
        cols = np.flatnonzero(ps.exists.any(axis=0))
        if cols.size:
            cols = self._candidate_columns(ps, z, cols)
        if not cols.size:
            return Choice(slots, status, np.zeros(n), np.ones(n, dtype=bool), np.zeros(n, dtype=bool))
        nearby = np.asarray(ps.exists[:, cols].any(axis=1))  # a mapped landmark lies near the measurement
        model = self.model
        mu, sigma = ps.landmark_means[:, cols], ps.landmark_covs[:, cols]  # (N, C, 2), (N, C, 2, 2)
        poses = ps.poses[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):  # empty slots may sit on the pose
            z_hat = model.predict(poses, mu)
            hs, hm = model.jacobians(poses, mu)
            s = hm @ sigma @ np.swapaxes(hm, -1, -2) + measurement_noise_at(model, self.measurement_noise_cov, z)
            s = s + hs @ ps.pose_covs[:, None] @ np.swapaxes(hs, -1, -2)  # zero for FastSLAM 1.0
            s_plain = s
            drift = None
            if self.drift is not None:
                drift = self.drift.drift(ps, cols, self.scan)  # (N, C, 3, 3)
                s = s + hs @ drift @ np.swapaxes(hs, -1, -2)
            innovation = wrapped_difference(z, z_hat, model.angle_dims)
            d2, det = mahalanobis_2d(innovation, s)
            log_likelihood = loglik_from_mahalanobis_2d(d2, det)
        available = ps.exists[:, cols] & (d2 <= self.gate_new) & np.isfinite(log_likelihood)
        if self.mutual_exclusion:
            available &= ~matched[:, cols]
        # the largest likelihood, not the smallest distance: a fresh landmark's wide
        # covariance makes every nearby measurement look close to it, and its larger
        # determinant is what keeps it from stealing an established landmark's measurements
        log_likelihood = np.where(available, log_likelihood, -np.inf)
        correction = None
        if self.sample:
            best, correction = self._draw(log_likelihood, self.new_landmark_log_likelihood(z))
        else:
            best = np.argmax(log_likelihood, axis=1)
        rows = np.arange(n)
        drew_new = best == cols.size  # a drawn new landmark (column C when sampling) has no slot
        best = np.minimum(best, cols.size - 1)
        found: np.ndarray = available[rows, best] & ~drew_new
        d2_best = np.where(found, d2[rows, best], np.inf)
        slots = cols[best]
        status[d2_best < self.gate_accept] = UPDATE
        status[(d2_best >= self.gate_accept) & found] = DISCARD
        best_log_likelihood = np.where(found, log_likelihood[rows, best], 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):  # rows without a candidate
            d2_plain = mahalanobis_2d(innovation[rows, best], s_plain[rows, best])[0]
        pose_drift = drift[rows, best] if self.inflate_pose and drift is not None else None
        return Choice(
            slots, status, best_log_likelihood, found & (d2_plain < self.gate_accept), nearby, correction, pose_drift
        )

    def _draw(self, log_likelihood: np.ndarray, new_log_likelihood: float) -> tuple[np.ndarray, np.ndarray]:
        """Each particle's drawn hypothesis among the columns of ``log_likelihood`` (N, C) and a new
        landmark (column C, ``new_log_likelihood``), by the Gumbel-max trick, and the log-weight correction
        log(sum of the likelihoods) - log(the drawn one's), in the search's linearised likelihoods (an update
        keeps its plan's own weight term beside it)."""
        hypotheses = np.concatenate([log_likelihood, np.full((len(log_likelihood), 1), new_log_likelihood)], axis=1)
        assert self.rng is not None  # reset(rng) demands it when sampling
        drawn = np.argmax(hypotheses + self.rng.gumbel(size=hypotheses.shape), axis=1)
        total = np.logaddexp.reduce(hypotheses, axis=1)
        return drawn, total - hypotheses[np.arange(len(drawn)), drawn]

    def _candidate_columns(self, ps: ParticleSet, z: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The landmark slots that some particle holds near the measurement's world position.

        A landmark whose squared Mahalanobis distance is below ``gate_new`` lies
        within sqrt(gate_new * trace(S)) of the measured point in the plane, with
        S bounded by R mapped to the plane (sigma_r^2 + r^2 sigma_b^2), the
        landmark's position covariance and the pose's (position, and heading
        times r^2; plus the revisit drift when it is on); twice that radius is
        searched, so the gate, not this window, decides. It keeps the
        association cost independent of the map's size.
        """
        world = self.model.inverse(z, ps.poses)  # (N, 2)
        r_cov = measurement_noise_at(self.model, self.measurement_noise_cov, z)
        if self.compiled is not None:  # the same window, computed in place (agents.fastslam.kernels)
            drift = self.drift
            window = None if drift is None else drift.spread_window(ps, cols, self.scan)
            base = r_cov[0, 0] + z[0] ** 2 * r_cov[1, 1]
            max_drift_sq = 0.0 if drift is None else drift.max_drift**2
            limit = 4.0 * self.gate_new
            return cols[self.compiled.candidate_columns(world, ps, cols, base, z[0] ** 2, limit, window, max_drift_sq)]
        mu = ps.landmark_means[:, cols]
        d2 = np.sum((mu - world[:, None, :]) ** 2, axis=-1)
        spread = r_cov[0, 0] + z[0] ** 2 * r_cov[1, 1]
        # the traces as the sums of the two diagonal entries (what np.trace adds, without gathering the matrices)
        spread = spread + (ps.landmark_covs[:, cols, 0, 0] + ps.landmark_covs[:, cols, 1, 1])
        pose_covs = ps.pose_covs
        spread = spread + ((pose_covs[:, 0, 0] + pose_covs[:, 1, 1]) + z[0] ** 2 * pose_covs[:, 2, 2])[:, None]
        if self.drift is not None:
            spread = spread + self.drift.spread(ps, cols, z[0], self.scan)
        near = ps.exists[:, cols] & (d2 < 4.0 * self.gate_new * spread)
        return cols[near.any(axis=0)]
