"""One FastSLAM framework: the unified step of the seed paper (Eqs. 4-13) with a GWI rule per slot.

Each particle carries a pose Gaussian N(s_i, P_i), a log-weight and a map of
landmark Gaussians N(mu_ij, Sigma_ij). Per control step and per scan
(REFERENCE.md section 3):

1. proposal prediction (Eqs. 4-5): (s_i, P_i) <- GWI of f([s; u]) over
   N([s_i; u], blockdiag(P_i, Q)), n = 5;
2. proposal update (Eqs. 6-8), sequentially over the re-observed landmarks:
   GWI of h([s; mu]) over N([s_i; mu_ij], blockdiag(P_i, Sigma_ij)), n = 5,
   then the Kalman gain form (P_i is never inverted);
3. weight (Eq. 9): the sum of log N(z; z_hat, P_zz) over the stages of step 2;
   then s_i ~ N(s_i, P_i) and P_i = 0;
4. landmark update (Eqs. 10-12): GWI of h(mu, s_i) over N(mu_ij, Sigma_ij), n = 2;
5. landmark initialisation (Eq. 13): GWI of h^-1(z, s_i) over N(z, R), n = 2;
6. resampling when N_eff falls below the threshold.

With no proposal rules (FastSLAM 1.0) each particle samples its pose from the
motion model with noisy controls, and the weight is the predictive likelihood
of the landmark update, N(z; h(s_i, mu_ij), H Sigma H^T + R).

Everything is vectorised over the particle axis; the only Python loop in a
scan is over its measurements (the update is sequential).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.estimator import SLAMEstimate, check_observation
from agents.fastslam.particles import RESAMPLERS, ParticleSet, effective_sample_size
from agents.gwi import GWIRule, Moments, psd_sqrt
from agents.models import MotionModel, RangeBearingModel
from slam_env.geometry import wrap_angle

__all__ = ["SLOTS", "FastSLAM", "Plan"]

#: The four rule slots of the unified step, and the sampling step (for repair counts).
SLOTS = ("proposal_prediction", "proposal_update", "landmark_update", "landmark_init")
#: What a measurement does for a particle (see FastSLAM._update_scan).
UPDATE, NEW, LATE, DISCARD = 0, 1, 2, 3
ASSOCIATIONS = ("known", "ml")
_LOG_2PI = math.log(2.0 * math.pi)


@dataclasses.dataclass(frozen=True)
class Plan:
    """One GWI rule per slot of the unified FastSLAM step.

    ``proposal_prediction`` and ``proposal_update`` are both None for FastSLAM
    1.0 (sampling from the motion model), or both rules.
    """

    proposal_prediction: GWIRule | None
    proposal_update: GWIRule | None
    landmark_update: GWIRule
    landmark_init: GWIRule

    def __post_init__(self) -> None:
        if (self.proposal_prediction is None) != (self.proposal_update is None):
            raise ValueError("Plan: proposal_prediction and proposal_update must both be rules or both None")
        if self.landmark_update is None or self.landmark_init is None:
            raise ValueError("Plan: landmark_update and landmark_init need a rule")

    @property
    def samples_motion(self) -> bool:
        """True for FastSLAM 1.0 (no proposal)."""
        return self.proposal_prediction is None

    def describe(self) -> dict[str, str]:
        """Slot -> rule name."""
        return {
            slot: ("motion sampling" if getattr(self, slot) is None else getattr(self, slot).name) for slot in SLOTS
        }


def gaussian_loglik_2d(innovation: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """log N(innovation; 0, cov) for 2-D innovations (N, 2) and positive definite covs (N, 2, 2)."""
    a, b, d = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    det = a * d - b * b
    x, y = innovation[:, 0], innovation[:, 1]
    quad = (d * x * x - 2.0 * b * x * y + a * y * y) / det
    return -0.5 * (quad + np.log(det)) - _LOG_2PI


def inverse_2x2(cov: np.ndarray) -> np.ndarray:
    """Inverse of innovation covariances (N, 2, 2). They include R, which is
    positive definite, so they are never singular."""
    a, b, c, d = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 0], cov[:, 1, 1]
    det = a * d - b * c
    out = np.empty_like(cov)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = d / det, -b / det, -c / det, a / det
    return out


def gaussian_loglik(x: np.ndarray, mean: np.ndarray, cov: np.ndarray, angle_dims: tuple[int, ...] = ()) -> np.ndarray:
    """log N(x; mean, cov) for batches (N, n), (N, n, n) through a Cholesky factor."""
    dev = x - mean
    for d in angle_dims:
        dev[:, d] = wrap_angle(dev[:, d])
    low = np.linalg.cholesky(cov)
    sol = np.linalg.solve(low, dev[..., None])[..., 0]
    logdet = 2.0 * np.sum(np.log(np.diagonal(low, axis1=-2, axis2=-1)), axis=-1)
    return -0.5 * (np.sum(sol * sol, axis=-1) + logdet + x.shape[-1] * _LOG_2PI)


class FastSLAM:
    """The unified FastSLAM filter (implements :class:`agents.Estimator`).

    Parameters
    ----------
    plan : Plan
        The GWI rule of each slot.
    motion_model : MotionModel
        f(pose, control, dt) with Jacobians (for linearization slots).
    control_noise_cov : ndarray, shape (c, c)
        Q, the odometry noise covariance.
    measurement_noise_cov : ndarray, shape (2, 2)
        R, the (range, bearing) noise covariance; must be positive definite.
    dt : float
        Default control period [s] (an observation's ``dt`` overrides it).
    n_particles : int
        N.
    seed : int, optional
        Seed of the filter's own generator (independent of the simulator's).
    measurement_model : RangeBearingModel, optional
    resampler : {"systematic", "stratified"}
    resample_threshold : float
        Resample when N_eff < resample_threshold * N (0.75; UFastSLAM uses 0.5).
    exact_weight : bool
        FastSLAM 2.0's reference-code weight, likelihood x prior / proposal
        evaluated at the sampled pose, instead of Eq. 9's predictive likelihood.
    landmark_capacity : int
        Initial number of landmark slots (grows by doubling when needed).
    association : {"known", "ml"}
        "known": the measurement's landmark id is its association. "ml": per
        particle, the maximum-likelihood landmark (each matched at most once per
        scan); ids are ignored.
    gate_accept, gate_new : float
        ML association gates on the squared Mahalanobis distance (chi-square,
        2 degrees of freedom: 9.21 is 99%, 18.4 is 99.99%): below
        ``gate_accept`` the measurement updates the landmark, above ``gate_new``
        it starts a new one, in between it is discarded.
    revisit_drift : bool
        ML association only, proposal presets: add to a landmark's innovation
        covariance the dead-reckoning drift of the pose since the landmark was
        last matched (:meth:`_revisit_drift`). A particle's map leaves out the
        drift of its own pose relative to landmarks it saw long ago, so on
        returning to them (a loop closure) every particle's innovation can
        exceed the gates and each would start a duplicate; the drift since the
        last sighting is what the gates must allow. A landmark matched in the
        previous scan is gated as before. FastSLAM 1.0 samples its poses and
        keeps no predicted pose covariance, so it ignores this option.
    max_revisit_drift : float
        Cap [m] on the revisit drift's position standard deviation,
        sqrt(trace D_xy): D is scaled down to it. Over a long log the dead
        reckoning drift since a landmark's last sighting grows to tens of
        metres, and a gate that wide would match a measurement to any old
        landmark nearby; the cap keeps loop closures to the drift a map can
        absorb (2 m).
    sensor_range, field_of_view : float
        Sensor limits [m], [rad] for the existence counters of ML association: a
        landmark expected in view but not matched loses a point, a matched one
        gains one, and it is removed below zero.
    name : str
        Label used in reports.
    """

    def __init__(
        self,
        plan: Plan,
        motion_model: MotionModel,
        control_noise_cov: np.ndarray,
        measurement_noise_cov: np.ndarray,
        dt: float,
        n_particles: int = 100,
        seed: int | None = None,
        *,
        measurement_model: RangeBearingModel | None = None,
        resampler: str = "systematic",
        resample_threshold: float = 0.75,
        exact_weight: bool = False,
        landmark_capacity: int = 64,
        association: str = "known",
        gate_accept: float = 9.21,
        gate_new: float = 18.4,
        revisit_drift: bool = True,
        max_revisit_drift: float = 2.0,
        sensor_range: float = np.inf,
        field_of_view: float = 2 * np.pi,
        name: str = "fastslam",
    ) -> None:
        if isinstance(n_particles, bool) or not isinstance(n_particles, (int, np.integer)):
            raise TypeError(f"n_particles must be an int, got {n_particles!r}")
        if n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {n_particles}")
        if resampler not in RESAMPLERS:
            raise ValueError(f"resampler must be one of {sorted(RESAMPLERS)}, got {resampler!r}")
        if not 0.0 <= resample_threshold <= 1.0:
            raise ValueError(f"resample_threshold must be in [0, 1] (a fraction of N), got {resample_threshold!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive duration [s], got {dt!r}")
        self.control_noise_cov = _check_cov(control_noise_cov, "control_noise_cov", motion_model.control_dim)
        self.measurement_noise_cov = _check_cov(measurement_noise_cov, "measurement_noise_cov", 2)
        if np.linalg.eigvalsh(self.measurement_noise_cov).min() <= 0:
            raise ValueError("measurement_noise_cov must be positive definite (every sigma > 0)")
        if exact_weight and plan.samples_motion:
            raise ValueError("exact_weight needs a proposal (it is FastSLAM 2.0's weight)")
        if association not in ASSOCIATIONS:
            raise ValueError(f"association must be one of {list(ASSOCIATIONS)}, got {association!r}")
        if exact_weight and association != "known":
            raise ValueError("exact_weight is implemented for association='known' only")
        if not 0 < gate_accept <= gate_new:
            raise ValueError(f"gates must satisfy 0 < gate_accept <= gate_new, got {gate_accept!r}, {gate_new!r}")
        self.plan = plan
        self.motion_model = motion_model
        self.measurement_model = measurement_model or RangeBearingModel()
        self.dt = float(dt)
        self.n_particles = int(n_particles)
        self.resampler = resampler
        self.resample_threshold = float(resample_threshold)
        self.exact_weight = bool(exact_weight)
        self.landmark_capacity = int(landmark_capacity)
        self.association = association
        self.gate_accept, self.gate_new = float(gate_accept), float(gate_new)
        self.revisit_drift = bool(revisit_drift)
        if not max_revisit_drift > 0:  # also rejects NaN; np.inf lifts the cap
            raise ValueError(f"max_revisit_drift must be a positive distance [m], got {max_revisit_drift!r}")
        self.max_revisit_drift = float(max_revisit_drift)
        self.sensor_range, self.field_of_view = float(sensor_range), float(field_of_view)
        # a measurement that starts (or is discarded from) a landmark is weighted like one at
        # the new-landmark gate with covariance R: the likelihood of "this is something new"
        self.new_landmark_log_likelihood = float(
            -0.5 * self.gate_new - math.log(2 * math.pi) - 0.5 * math.log(np.linalg.det(self.measurement_noise_cov))
        )
        self.name = name
        self._seed = seed
        self._control_sqrt = psd_sqrt(self.control_noise_cov, name="control_noise_cov")[0]
        self.particles: ParticleSet | None = None
        #: (means (N, 3), covariances (N, 3, 3)) of the last scan's proposal, before sampling.
        self.last_proposal: tuple[np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------ protocol
    def reset(self, initial_pose: np.ndarray, *, seed: int | None = None) -> None:
        """Start all particles at ``initial_pose`` with zero covariance and an empty map.

        ``seed`` reseeds the filter's generator; without it the first reset uses
        the constructor's seed and later resets continue its stream.
        """
        pose = np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"initial_pose must be 3 finite numbers (x, y, heading), got {initial_pose!r}")
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(self._seed if seed is None else seed)
        self.particles = ParticleSet.start(self.n_particles, pose, self.landmark_capacity)
        self._path = [pose.copy()]
        self.resample_count = 0
        self._scan_count = 0
        # prefix sums over scans of a, b, c, Pxy (1 + 2 + 4 + 4 numbers; see _revisit_drift)
        self._drift_sums = np.zeros((64, 11))
        self.unassociated = 0
        self.ess_history: list[float] = []
        self.repairs = dict.fromkeys((*SLOTS, "sampling"), 0)
        self.worst_repair = dict.fromkeys((*SLOTS, "sampling"), 0.0)

    def observe(self, obs: Mapping[str, Any]) -> None:
        """One control step with ``obs["odometry"]``, then the scan if the mask has any slot set."""
        self._require_reset()
        control, dt, scan = check_observation(obs)
        self.predict(control, self.dt if dt is None else dt, _record=scan is None)
        if scan is not None:
            self.update(*scan)

    def predict(self, control: np.ndarray, dt: float, *, _record: bool = True) -> None:
        """Propagate every particle with the odometry ``control`` over ``dt`` [s] (Eqs. 4-5).

        ``control_noise_cov`` is the odometry noise over a step of the nominal
        ``dt``; a step of another duration uses it times ``nominal dt / dt``
        (white noise in continuous time), so irregular time stamps (real logs)
        add the right amount of uncertainty per second.
        """
        ps = self._require_reset()
        control = np.asarray(control, dtype=np.float64)
        if control.shape != (self.motion_model.control_dim,) or not np.all(np.isfinite(control)):
            raise ValueError(f"control must be {self.motion_model.control_dim} finite numbers, got {control!r}")
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be a finite duration >= 0 [s], got {dt!r}")
        if dt > 0:
            scale = self.dt / dt
            if self.plan.samples_motion:
                noise = self.rng.standard_normal((ps.n, control.size)) @ self._control_sqrt.T
                ps.poses = self.motion_model.step(ps.poses, control + math.sqrt(scale) * noise, dt)
            else:
                self._predict_proposal(ps, control, dt, self.control_noise_cov * scale)
        if _record:
            self._path.append(ps.pose_mean())

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Incorporate one scan: proposal update, weight, sampling, landmark updates, resampling."""
        ps = self._require_reset()
        ids = np.asarray(landmark_ids, dtype=np.int64).reshape(-1)
        z = np.stack([np.asarray(ranges, float).reshape(-1), np.asarray(bearings, float).reshape(-1)], axis=-1)
        if len(ids) != len(z):
            raise ValueError(f"landmark_ids ({len(ids)}) and ranges/bearings ({len(z)}) differ in length")
        if not np.all(np.isfinite(z)):
            raise ValueError("ranges and bearings must be finite")
        if self.association == "known":
            if np.any(ids < -1):
                raise ValueError("landmark_ids must be >= 0, or -1 for an unassociated measurement")
            unknown = ids == -1
            if unknown.any():  # a false detection or a hidden id: known association cannot use it
                self.unassociated += int(unknown.sum())
                ids, z = ids[~unknown], z[~unknown]
        if len(ids):
            self._update_scan(ps, ids, z)
        self._path.append(ps.pose_mean())

    def estimate(self) -> SLAMEstimate:
        """Weighted pose and map summary of the particle set."""
        ps = self._require_reset()
        w = ps.weights()
        pose_mean, pose_cov = ps.pose_summary(w)
        if self.association == "known":
            ids, means, covs = ps.landmark_summary(w)
        else:  # particles hold different maps: the most probable one's, averaged where others agree
            ids, means, covs = ps.map_around(int(np.argmax(w)), w, self.gate_accept)
        return SLAMEstimate(pose_mean, pose_cov, ids, means, covs, ps.poses.copy(), w)

    @property
    def path(self) -> np.ndarray:
        """Pose estimate after reset and after every control step, shape (T + 1, 3)."""
        return np.asarray(self._path)

    def diagnostics(self) -> dict[str, Any]:
        """Resampling count, N_eff at each scan, covariance repairs per slot."""
        return {
            "resample_count": self.resample_count,
            "unassociated_measurements": self.unassociated,
            "ess": list(self.ess_history),
            "repairs": dict(self.repairs),
            "worst_repair": dict(self.worst_repair),
        }

    # ----------------------------------------------------------- the steps
    def _predict_proposal(self, ps: ParticleSet, control: np.ndarray, dt: float, control_cov: np.ndarray) -> None:
        n, c = ps.n, control.size
        mean = np.empty((n, 3 + c))
        mean[:, :3] = ps.poses
        mean[:, 3:] = control
        cov = np.zeros((n, 3 + c, 3 + c))
        cov[:, :3, :3] = ps.pose_covs
        cov[:, 3:, 3:] = control_cov
        model = self.motion_model

        def f(a: np.ndarray) -> np.ndarray:
            return model.step(a[..., :3], a[..., 3:], dt)

        def f_jacobian(a: np.ndarray) -> np.ndarray:
            fs, fu = model.jacobians(a[..., :3], a[..., 3:], dt)
            return np.concatenate([fs, fu], axis=-1)

        out = self._transform("proposal_prediction", f, mean, cov, f_jacobian, (2,))
        ps.poses, ps.pose_covs = out.mean, out.cov

    def _update_scan(self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray) -> None:
        """Steps 2-6 for one scan. Each measurement gets, per particle, a landmark slot and a
        status: UPDATE (re-observed: proposal and landmark update), NEW (initialise after
        sampling), LATE (a landmark first seen earlier in this scan: landmark update after its
        initialisation) or DISCARD (between the association gates)."""
        n = ps.n
        ml = self.association == "ml"
        self._scan_count += 1
        log_w = np.zeros(n)
        matched = np.zeros((n, ps.capacity), dtype=bool)  # ML only: each landmark once per scan
        ambiguous = np.zeros((n, ps.capacity), dtype=bool)  # ML only: a discard's best landmark
        drifting = np.zeros((n, ps.capacity), dtype=bool)  # ML only: matched only thanks to the drift
        new_this_scan: set[int] = set()
        predicted = (ps.poses.copy(), ps.pose_covs.copy())
        self._predicted_covs = predicted[1]
        decisions = []
        for k in range(len(z)):
            if ml:
                slots, status, best_log_likelihood, consistent = self._associate_ml(ps, z[k], matched)
                matched = _fit_columns(matched, ps.capacity)
            else:
                slots, status = self._associate_known(ps, int(ids[k]), new_this_scan)
            rows = {wanted: np.flatnonzero(status == wanted) for wanted in (UPDATE, NEW, LATE)}
            update = rows[UPDATE]
            if update.size:
                if ml:
                    matched[update, slots[update]] = True
                    drifting = _fit_columns(drifting, ps.capacity)
                    drifting[update, slots[update]] = ~consistent[update]
                if not self.plan.samples_motion:
                    log_w[update] += self._proposal_update(ps, update, slots[update], z[k])
            if ml:
                log_w[rows[NEW]] += self.new_landmark_log_likelihood
                discard = status == DISCARD
                log_w[discard] += best_log_likelihood[discard]
                ambiguous = _fit_columns(ambiguous, ps.capacity)
                ambiguous[discard, slots[discard]] = True
            decisions.append((k, slots, status, rows))
        if not self.plan.samples_motion:
            proposal = (ps.poses.copy(), ps.pose_covs.copy())
            self.last_proposal = proposal
            self._sample_poses(ps)
            every = [(int(sl[0]), z[k]) for k, sl, _, r in decisions if r[UPDATE].size == n]
            if self.exact_weight and every:
                log_w = self._exact_weight(ps, every, predicted, proposal)
        for wanted in (UPDATE, NEW, LATE):
            for k, slots, _status, rows in decisions:
                chosen = rows[wanted]
                if not chosen.size:
                    continue
                if wanted == NEW:
                    matched = self._landmark_init(ps, chosen, slots[chosen], z[k], matched)
                else:
                    loglik = self._landmark_update(ps, chosen, slots[chosen], z[k])
                    if wanted == UPDATE and self.plan.samples_motion:
                        log_w[chosen] += loglik
        if self.association == "ml":
            capacity = ps.capacity
            self._update_existence(ps, matched, _fit_columns(ambiguous, capacity), _fit_columns(drifting, capacity))
        ps.log_weights = ps.log_weights + log_w
        if not np.all(np.isfinite(ps.log_weights)):
            raise FloatingPointError(f"{self.name}: non-finite particle log-weights after a scan")
        ps.log_weights -= ps.log_weights.max()  # keep them near 0; only differences matter
        if ml and self.revisit_drift and not self.plan.samples_motion:
            self._record_drift(ps)
        self._maybe_resample(ps)

    def _associate_known(self, ps: ParticleSet, landmark_id: int, new_this_scan: set[int]) -> tuple:
        ps.ensure_capacity(landmark_id)
        slots = np.full(ps.n, landmark_id, dtype=np.int64)
        if landmark_id in new_this_scan:
            return slots, np.full(ps.n, LATE, dtype=np.int8)
        if ps.exists[0, landmark_id]:
            return slots, np.full(ps.n, UPDATE, dtype=np.int8)
        new_this_scan.add(landmark_id)
        return slots, np.full(ps.n, NEW, dtype=np.int8)

    def _associate_ml(self, ps: ParticleSet, z: np.ndarray, matched: np.ndarray) -> tuple:
        """Per particle, the maximum-likelihood landmark among those not matched in this scan.

        Likelihoods and squared Mahalanobis distances use the linearised
        innovation covariance S = Hs P Hs^T + Hm Sigma Hm^T + R (+ Hs D Hs^T,
        the revisit drift D of :meth:`_revisit_drift`, with ``revisit_drift``).
        Among the landmarks within ``gate_new``, the one with the largest
        likelihood N(z; z_hat, S) is chosen; below ``gate_accept`` the
        measurement updates it, between the gates it is discarded (and weighted
        by that likelihood, as known association would weight it); with no
        landmark within ``gate_new`` the measurement starts a new one.

        Returns
        -------
        slots (N,), status (N,), best_log_likelihood (N,), consistent (N,)
            ``consistent``: the chosen landmark is within ``gate_accept`` without
            the revisit drift as well; only such a match restarts its drift.
        """
        n = ps.n
        status = np.full(n, NEW, dtype=np.int8)
        slots = np.zeros(n, dtype=np.int64)
        cols = np.flatnonzero(ps.exists.any(axis=0))
        if not cols.size:
            return slots, status, np.zeros(n), np.ones(n, dtype=bool)
        model = self.measurement_model
        cols = self._candidate_columns(ps, z, cols)
        if not cols.size:
            return slots, status, np.zeros(n), np.ones(n, dtype=bool)
        mu, sigma = ps.landmark_means[:, cols], ps.landmark_covs[:, cols]  # (N, C, 2), (N, C, 2, 2)
        poses = ps.poses[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):  # empty slots may sit on the pose
            z_hat = model.predict(poses, mu)
            hs, hm = model.jacobians(poses, mu)
            s = hm @ sigma @ np.swapaxes(hm, -1, -2) + self.measurement_noise_cov
            if not self.plan.samples_motion:
                s = s + hs @ ps.pose_covs[:, None] @ np.swapaxes(hs, -1, -2)
            s_plain = s
            if self.revisit_drift and not self.plan.samples_motion:
                s = s + hs @ self._revisit_drift(ps, cols) @ np.swapaxes(hs, -1, -2)
            innovation = z - z_hat
            for d in model.angle_dims:
                innovation[..., d] = wrap_angle(innovation[..., d])
            s_inv = inverse_2x2(s.reshape(-1, 2, 2)).reshape(s.shape)
            d2 = np.einsum("nci,ncij,ncj->nc", innovation, s_inv, innovation)
            det = s[..., 0, 0] * s[..., 1, 1] - s[..., 0, 1] * s[..., 1, 0]
            log_likelihood = -0.5 * d2 - math.log(2 * math.pi) - 0.5 * np.log(det)
        available = ps.exists[:, cols] & ~matched[:, cols] & (d2 <= self.gate_new) & np.isfinite(log_likelihood)
        # the largest likelihood, not the smallest distance: a fresh landmark's wide
        # covariance makes every nearby measurement look close to it, and its larger
        # determinant is what keeps it from stealing an established landmark's measurements
        log_likelihood = np.where(available, log_likelihood, -np.inf)
        best = np.argmax(log_likelihood, axis=1)
        rows = np.arange(n)
        found = available[rows, best]
        d2_best = np.where(found, d2[rows, best], np.inf)
        slots = cols[best]
        status[d2_best < self.gate_accept] = UPDATE
        discard = (d2_best >= self.gate_accept) & found
        status[discard] = DISCARD
        # the likelihood of the best association, which a discarded measurement is weighted by
        best_log_likelihood = np.where(found, log_likelihood[rows, best], 0.0)
        # consistent: within gate_accept without the revisit drift too (the pose has caught up)
        inn_best = innovation[rows, best]
        with np.errstate(divide="ignore", invalid="ignore"):  # rows without a candidate
            d2_plain = np.einsum("ni,nij,nj->n", inn_best, inverse_2x2(s_plain[rows, best]), inn_best)
        return slots, status, best_log_likelihood, found & (d2_plain < self.gate_accept)

    def _candidate_columns(self, ps: ParticleSet, z: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The landmark slots that some particle holds near the measurement's world position.

        A landmark whose squared Mahalanobis distance is below ``gate_new`` lies
        within sqrt(gate_new * trace(S)) of the measured point in the plane, with
        S bounded by R mapped to the plane (sigma_r^2 + r^2 sigma_b^2), the
        landmark's position covariance and the pose's (position, and heading
        times r^2; plus the revisit drift with ``revisit_drift``); twice that
        radius is searched, so the gate, not this window, decides. It keeps the
        association cost independent of the map's size.
        """
        world = self.measurement_model.inverse(z, ps.poses)  # (N, 2)
        mu = ps.landmark_means[:, cols]
        d2 = np.sum((mu - world[:, None, :]) ** 2, axis=-1)
        r_cov = self.measurement_noise_cov
        spread = r_cov[0, 0] + z[0] ** 2 * r_cov[1, 1]
        spread = spread + np.trace(ps.landmark_covs[:, cols], axis1=-2, axis2=-1)

        def plane(cov: np.ndarray) -> np.ndarray:  # a pose covariance's spread of the measured point
            return np.trace(cov[:, :2, :2], axis1=-2, axis2=-1) + z[0] ** 2 * cov[:, 2, 2]

        spread = spread + plane(ps.pose_covs)[:, None]
        if self.revisit_drift and not self.plan.samples_motion:
            spread = spread + self._drift_spread(ps, cols, z[0])
        near = ps.exists[:, cols] & (d2 < 4.0 * self.gate_new * spread)
        return cols[near.any(axis=0)]

    def _record_drift(self, ps: ParticleSet) -> None:
        """Append this scan's drift increment to the prefix sums that :meth:`_revisit_drift` reads.

        The increment is the weighted mean of the particles' predicted pose
        covariances since the previous scan (before this scan's updates), at
        the mean position p_i: its heading variance v_i, v_i p_i, v_i p_i p_i^T
        and its position covariance are summed over the scans.
        """
        w = ps.weights()
        increment = np.tensordot(w, self._predicted_covs, axes=1)
        p = w @ ps.poses[:, :2]
        v = increment[2, 2]
        k = self._scan_count
        if k >= len(self._drift_sums):  # grow by doubling
            self._drift_sums = np.concatenate([self._drift_sums, np.zeros_like(self._drift_sums)])
        flat = np.concatenate([[v], v * p, (v * np.outer(p, p)).ravel(), increment[:2, :2].ravel()])
        self._drift_sums[k] = self._drift_sums[k - 1] + flat

    def _drift_window(self, ps: ParticleSet, cols: np.ndarray) -> tuple[np.ndarray, ...]:
        """a (N, C), b (N, C, 2), c and Pxy (N, C, 2, 2) over the scans since each landmark's last match."""
        now = self._scan_count - 1  # the prefix up to the previous scan
        window = self._drift_sums[now] - self._drift_sums[np.minimum(ps.last_seen[:, cols], now)]  # (N, C, 11)
        p = ps.poses[:, None, :2]
        window = window * self._drift_cap(_drift_position_trace(window, p))[..., None]
        a = window[..., 0]
        return a, window[..., 1:3], window[..., 3:7].reshape(*a.shape, 2, 2), window[..., 7:11].reshape(*a.shape, 2, 2)

    def _drift_cap(self, position_trace: np.ndarray) -> np.ndarray:
        """The factor that scales a drift down to ``max_revisit_drift`` (position standard deviation).

        Only a trace above the cap is scaled: a window the prefix sums' rounding
        leaves at zero or a hair below it keeps the factor 1 (a ratio there
        would flip the drift's sign)."""
        cap = self.max_revisit_drift**2
        over = position_trace > cap
        return np.where(over, cap / np.where(over, position_trace, 1.0), 1.0)

    def _drift_spread(self, ps: ParticleSet, cols: np.ndarray, distance: float) -> np.ndarray:
        """trace(D_xy) + distance^2 D_hh of :meth:`_revisit_drift`'s D, (N, C), without forming D.

        The rotation keeps the trace of a p p^T - p b^T - b p^T + c. For the
        search window only, so each landmark takes the drift since its oldest
        last match over the particles (the widest; the gate decides), which
        reads the prefix sums once per landmark rather than once per particle.
        """
        now = self._scan_count - 1
        seen = np.minimum(ps.last_seen[:, cols].min(axis=0), now)
        window = self._drift_sums[now] - self._drift_sums[seen]  # (C, 11)
        position_trace = _drift_position_trace(window, ps.poses[:, None, :2])  # (N, C)
        return self._drift_cap(position_trace) * (position_trace + distance**2 * window[:, 0])

    def _revisit_drift(self, ps: ParticleSet, cols: np.ndarray) -> np.ndarray:
        """Dead-reckoning pose drift since each landmark's last match, (N, C, 3, 3).

        Linearised: a heading error v_i made at scan i (position p_i) moves every
        later position by (p - p_i) rotated by 90 degrees times the error, so
        between the last match j and now (pose p), with a = sum v_i, b = sum
        v_i p_i, c = sum v_i p_i p_i^T and Pxy = sum of the position covariances
        over the scans j < i < k,

            D_xy = Pxy + J (a p p^T - p b^T - b p^T + c) J^T,
            D_xh = J (a p - b),  D_hh = a,   J = [[0, -1], [1, 0]].

        The current scan's own increment is the pose covariance already in S,
        so a landmark matched in the previous scan gets no drift.
        """
        a, b, c, pxy = self._drift_window(ps, cols)
        p = ps.poses[:, None, :2]
        outer = a[..., None, None] * (p[..., :, None] * p[..., None, :])
        m = outer - p[..., :, None] * b[..., None, :] - b[..., :, None] * p[..., None, :] + c
        rot = np.array([[0.0, -1.0], [1.0, 0.0]])
        drift = np.empty((*a.shape, 3, 3))
        drift[..., :2, :2] = pxy + rot @ m @ rot.T
        cross = np.einsum("ij,ncj->nci", rot, a[..., None] * p - b)
        drift[..., :2, 2] = cross
        drift[..., 2, :2] = cross
        drift[..., 2, 2] = a
        return drift

    def _update_existence(
        self, ps: ParticleSet, matched: np.ndarray, ambiguous: np.ndarray, drifting: np.ndarray
    ) -> None:
        """Existence counters: +1 when matched, -1 when expected in view but missed.

        A landmark is removed when its counter falls below zero, and a tentative
        one (seen in a single scan so far) as soon as a scan does not confirm it,
        in view or not: false detections are not seen twice, and one that left
        the field of view would otherwise never be charged. "In view" keeps a 5%
        margin inside the range and the field of view, so that a landmark the
        pose error puts just outside the sensor's reach is not charged. A
        landmark that was the best match of a discarded measurement
        (``ambiguous``) is neither credited nor charged: the scan saw something
        where it stands. A match restarts the landmark's revisit drift
        (``last_seen``) unless it needed that drift to pass the gate
        (``drifting``): the pose has not caught up with the landmark yet.
        """
        cols = np.flatnonzero(ps.exists.any(axis=0))
        if not cols.size:
            return
        z_hat = self.measurement_model.predict(ps.poses[:, None, :], ps.landmark_means[:, cols])
        in_view = (z_hat[..., 0] < 0.95 * self.sensor_range) & (np.abs(z_hat[..., 1]) < 0.475 * self.field_of_view)
        exists = ps.exists[:, cols]
        hit = matched[:, cols] & exists
        ps.last_seen[:, cols] = np.where(hit & ~drifting[:, cols], self._scan_count, ps.last_seen[:, cols])
        unseen = exists & ~matched[:, cols] & ~ambiguous[:, cols]
        miss = in_view & unseen
        before = ps.existence[:, cols]
        tentative_unconfirmed = unseen & (before == 1)
        counter = before + hit.astype(np.int32) - miss.astype(np.int32)
        ps.existence[:, cols] = counter
        ps.exists[:, cols] = exists & (counter >= 0) & ~tentative_unconfirmed

    def _proposal_update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Eqs. 6-8 for one re-observed landmark of the particles ``rows``; returns Eq. 9's terms."""
        n = len(rows)
        at, lm = _index(ps.n, rows, slots)
        mean = np.empty((n, 5))
        mean[:, :3] = ps.poses[at]
        mean[:, 3:] = ps.landmark_means[lm]
        cov = np.zeros((n, 5, 5))
        cov[:, :3, :3] = ps.pose_covs[at]
        cov[:, 3:, 3:] = ps.landmark_covs[lm]
        model = self.measurement_model
        out = self._transform("proposal_update", model.predict_joint, mean, cov, model.jacobian_joint, model.angle_dims)
        p_zz = out.cov + self.measurement_noise_cov
        p_sz = out.cross[:, :3, :]  # (n, 3, 2)
        innovation = self._innovation(z, out.mean)
        gain = p_sz @ inverse_2x2(p_zz)
        poses = mean[:, :3] + np.einsum("nij,nj->ni", gain, innovation)
        poses[:, 2] = wrap_angle(poses[:, 2])
        ps.poses[at] = poses
        p = cov[:, :3, :3] - gain @ np.swapaxes(p_sz, -1, -2)
        ps.pose_covs[at] = 0.5 * (p + np.swapaxes(p, -1, -2))
        return gaussian_loglik_2d(innovation, p_zz)

    def _sample_poses(self, ps: ParticleSet) -> None:
        """s_i ~ N(s_i, P_i), then P_i = 0 (step 3)."""
        sqrt_cov, report = psd_sqrt(ps.pose_covs, "repair", name="pose covariance")
        self._count("sampling", report)
        ps.poses = ps.poses + np.einsum("nij,nj->ni", sqrt_cov, self.rng.standard_normal((ps.n, 3)))
        ps.poses[:, 2] = wrap_angle(ps.poses[:, 2])
        ps.pose_covs = np.zeros_like(ps.pose_covs)

    def _exact_weight(
        self,
        ps: ParticleSet,
        reobserved: list[tuple[int, np.ndarray]],
        predicted: tuple[np.ndarray, np.ndarray],
        proposal: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """log [prod_j N(z_j; h(s, mu_j), Hm Sigma_j Hm^T + R) N(s; prior) / N(s; proposal)] at the sample."""
        model = self.measurement_model
        log_w = np.zeros(ps.n)
        for landmark_id, zk in reobserved:
            mu, sigma = ps.landmark_means[:, landmark_id], ps.landmark_covs[:, landmark_id]
            _, hm = model.jacobians(ps.poses, mu)
            p_zz = hm @ sigma @ np.swapaxes(hm, -1, -2) + self.measurement_noise_cov
            log_w += gaussian_loglik_2d(self._innovation(zk, model.predict(ps.poses, mu)), p_zz)
        try:
            log_w += gaussian_loglik(ps.poses, *predicted, angle_dims=(2,))
            log_w -= gaussian_loglik(ps.poses, *proposal, angle_dims=(2,))
        except np.linalg.LinAlgError:
            raise ValueError(
                f"{self.name}: exact_weight needs a non-singular predicted pose covariance; "
                "scans closer than two control steps apart make it singular"
            ) from None
        return log_w

    def _landmark_update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Eqs. 10-12 with the sampled pose known; returns log N(z; z_hat, P_zz) (FastSLAM 1.0's weight)."""
        at, lm = _index(ps.n, rows, slots)
        model, poses = self.measurement_model, ps.poses[at]

        def h(mu: np.ndarray) -> np.ndarray:
            return model.predict(_broadcast_like(poses, mu), mu)

        def h_jacobian(mu: np.ndarray) -> np.ndarray:
            return model.jacobians(poses, mu)[1]

        mu, sigma = ps.landmark_means[lm], ps.landmark_covs[lm]
        out = self._transform("landmark_update", h, mu, sigma, h_jacobian, model.angle_dims)
        p_zz = out.cov + self.measurement_noise_cov
        innovation = self._innovation(z, out.mean)
        gain = out.cross @ inverse_2x2(p_zz)
        ps.landmark_means[lm] = mu + np.einsum("nij,nj->ni", gain, innovation)
        s = sigma - gain @ np.swapaxes(out.cross, -1, -2)
        ps.landmark_covs[lm] = 0.5 * (s + np.swapaxes(s, -1, -2))
        return gaussian_loglik_2d(innovation, p_zz)

    def _landmark_init(
        self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray, matched: np.ndarray
    ) -> np.ndarray:
        """Eq. 13: the landmark Gaussian from N(z, R) through h^-1 at each particle's pose.

        With known association the slot is the landmark id; with ML association
        each particle takes its first free slot (the arrays grow by doubling).
        Returns ``matched`` (grown with the map), with the new slots marked.
        """
        if self.association == "ml":
            slots = ps.free_slots(rows)
            matched = _fit_columns(matched, ps.capacity)
            matched[rows, slots] = True
        model, poses = self.measurement_model, ps.poses[rows]

        def h_inv(zz: np.ndarray) -> np.ndarray:
            return model.inverse(zz, _broadcast_like(poses, zz))

        def h_inv_jacobian(zz: np.ndarray) -> np.ndarray:
            return model.inverse_jacobian(zz, poses)

        mean = np.broadcast_to(z, (len(rows), 2))
        cov = np.broadcast_to(self.measurement_noise_cov, (len(rows), 2, 2))
        out = self._transform("landmark_init", h_inv, mean, cov, h_inv_jacobian, ())
        ps.landmark_means[rows, slots] = out.mean
        ps.landmark_covs[rows, slots] = out.cov
        ps.exists[rows, slots] = True
        ps.existence[rows, slots] = 0  # the scan's own match makes it 1; two misses then remove it
        return matched

    def _maybe_resample(self, ps: ParticleSet) -> None:
        w = ps.weights()
        ess = effective_sample_size(w)
        self.ess_history.append(ess)
        if ess < self.resample_threshold * ps.n:
            ps.take(RESAMPLERS[self.resampler](w, self.rng))
            self.resample_count += 1

    # ------------------------------------------------------------- helpers
    def _transform(
        self,
        slot: str,
        fn: Any,
        mean: np.ndarray,
        cov: np.ndarray,
        jacobian: Any,
        angle_dims: tuple[int, ...],
    ) -> Moments:
        rule = getattr(self.plan, slot)
        out = rule.transform(fn, mean, cov, jacobian=jacobian, angle_dims=angle_dims, policy="repair")
        self._count(slot, out.report)
        return out

    def _count(self, slot: str, report: Any) -> None:
        if report.repaired:
            self.repairs[slot] += report.repaired
            self.worst_repair[slot] = min(self.worst_repair[slot], report.most_negative)

    def _innovation(self, z: np.ndarray, z_hat: np.ndarray) -> np.ndarray:
        innovation = z - z_hat
        for d in self.measurement_model.angle_dims:
            innovation[:, d] = wrap_angle(innovation[:, d])
        return innovation

    def _require_reset(self) -> ParticleSet:
        if self.particles is None:
            raise RuntimeError(f"{self.name}: call reset(initial_pose) before observe/predict/update")
        return self.particles

    def __repr__(self) -> str:
        return f"FastSLAM(name={self.name!r}, n_particles={self.n_particles}, plan={self.plan.describe()})"


def _drift_position_trace(window: np.ndarray, p: np.ndarray) -> np.ndarray:
    """trace(D_xy) of a drift window (..., 11) at positions p (..., 2) (see FastSLAM._revisit_drift):
    trace(Pxy) + a |p|^2 - 2 p.b + trace(c), since the rotation keeps the trace."""
    a, b = window[..., 0], window[..., 1:3]
    trace_c = window[..., 3] + window[..., 6]
    return window[..., 7] + window[..., 10] + a * np.sum(p**2, axis=-1) - 2 * np.sum(p * b, axis=-1) + trace_c


def _index(n: int, rows: np.ndarray, slots: np.ndarray) -> tuple[Any, Any]:
    """Indices of the particles ``rows`` and of their landmark ``slots``: basic slices (views, no
    gather) when every particle takes part with the same slot, as with known association."""
    if len(rows) == n and (slots == slots[0]).all():
        return slice(None), (slice(None), int(slots[0]))
    return rows, (rows, slots)


def _fit_columns(mask: np.ndarray, capacity: int) -> np.ndarray:
    """``mask`` (N, M) widened with False columns to ``capacity`` when the map has grown."""
    if mask.shape[1] >= capacity:
        return mask
    return np.concatenate([mask, np.zeros((mask.shape[0], capacity - mask.shape[1]), dtype=bool)], axis=1)


def _broadcast_like(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Poses (N, 3) shaped to broadcast against points (N, ..., d) of a rule."""
    return poses.reshape(poses.shape[0], *([1] * (points.ndim - 2)), 3)


def _check_cov(cov: np.ndarray, name: str, dim: int) -> np.ndarray:
    arr = np.asarray(cov, dtype=np.float64)
    if arr.shape != (dim, dim):
        raise ValueError(f"{name} must have shape ({dim}, {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T):
        raise ValueError(f"{name} must be finite and symmetric")
    if np.linalg.eigvalsh(arr).min() < -1e-12 * max(1.0, np.abs(arr).max()):
        raise ValueError(f"{name} must be positive semi-definite")
    return arr
