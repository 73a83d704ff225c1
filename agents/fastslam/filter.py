"""The FastSLAM filter: the unified step of the seed paper (Eqs. 4-13) wired from its parts.

Each particle carries a pose Gaussian N(s_i, P_i), a log-weight and a map of
landmark Gaussians N(mu_ij, Sigma_ij). Per control step and per scan
(REFERENCE.md section 3):

1. pose prediction (:mod:`agents.fastslam.proposal`): the proposal prediction
   rule (Eqs. 4-5), or FastSLAM 1.0's motion sampling;
2. association (:mod:`agents.fastslam.association`): per measurement and
   particle, a landmark slot and what to do with it;
3. proposal update (Eqs. 6-8), sequentially over the re-observed landmarks,
   and the weight (Eq. 9); then s_i ~ N(s_i, P_i) and P_i = 0;
4. landmark update (Eqs. 10-12) and initialisation (Eq. 13)
   (:mod:`agents.fastslam.landmarks`);
5. resampling when N_eff falls below the threshold
   (:mod:`agents.fastslam.resampling`).

Everything is vectorised over the particle axis; the only Python loop in a
scan is over its measurements (the update is sequential).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from agents.estimator import SLAMEstimate, check_control, check_observation, check_scan
from agents.fastslam.association import LATE, NEW, UPDATE, Association, Decision, association_type
from agents.fastslam.backend import compiled_steps
from agents.fastslam.kim import AugmentedUnscentedProposal
from agents.fastslam.landmarks import initialise_landmarks, scan_nis, update_landmarks
from agents.fastslam.lineage import Lineage
from agents.fastslam.member_map import MemberMap
from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import SLOTS, Plan, SlotTransforms
from agents.fastslam.proposal import GWIProposal, MotionSampling, PoseStep
from agents.fastslam.resampling import maybe_resample, most_probable
from agents.fastslam.settings import FastSLAMSettings
from agents.models import measurement_noise_at

__all__ = ["SLOTS", "FastSLAM", "Plan"]


class FastSLAM:
    """The unified FastSLAM filter (implements :class:`agents.Estimator`).

    Parameters
    ----------
    plan : Plan
        The GWI rule of each slot.
    settings : FastSLAMSettings
        Models, noise, particle count, association and gates
        (:func:`agents.fastslam.settings_for` makes them from an env or a log).
    seed : int, optional
        Seed of the filter's own generator (independent of the simulator's).
    name : str
        Label used in reports.
    """

    def __init__(self, plan: Plan, settings: FastSLAMSettings, *, seed: int | None = None, name: str = "fastslam"):
        if not isinstance(plan, Plan):
            raise TypeError(f"plan must be an agents.Plan, got {type(plan).__name__}")
        if not isinstance(settings, FastSLAMSettings):
            raise TypeError(
                f"settings must be FastSLAMSettings (see agents.settings_for), got {type(settings).__name__}"
            )
        if settings.exact_weight and plan.samples_motion:
            raise ValueError("exact_weight needs a proposal (it is FastSLAM 2.0's weight)")
        self.plan, self.settings, self.name, self._seed = plan, settings, name, seed
        self.n_particles = settings.n_particles
        self.dt = settings.dt
        self.motion_model, self.measurement_model = settings.motion_model, settings.measurement_model
        self.control_noise_cov = np.asarray(settings.control_noise_cov, dtype=np.float64)
        self.measurement_noise_cov = np.asarray(settings.measurement_noise_cov, dtype=np.float64)
        self.transforms = SlotTransforms(plan)
        #: the compiled kernels (None: the numpy reference), :mod:`agents.fastslam.backend`
        self.compiled = compiled_steps(settings.backend, plan, self.motion_model, self.measurement_model)
        if settings.exact_weight and plan.augmented:
            raise ValueError("exact_weight is FastSLAM 2.0's weight; an augmented plan has Kim et al.'s own")
        self.pose_step: PoseStep
        if plan.samples_motion:
            self.pose_step = MotionSampling(self.motion_model, self.control_noise_cov, self.dt, self.compiled)
        else:  # the proposal steps share their models and noise
            models = (self.transforms, self.motion_model, self.measurement_model, self.control_noise_cov,
                      self.measurement_noise_cov, self.dt)  # fmt: skip
            if plan.augmented:  # Plan checks that the proposal rule is a point rule
                self.pose_step = AugmentedUnscentedProposal(plan.proposal_prediction, *models)  # type: ignore[arg-type]
            else:
                self.pose_step = GWIProposal(*models, settings.exact_weight, name, self.compiled)
        self.association: Association = association_type(settings.association).from_settings(
            settings, self.measurement_model, self.pose_step.keeps_pose_covariance, self.compiled
        )
        if settings.exact_weight and not self.association.supports_exact_weight:
            raise ValueError(f"exact_weight is implemented for association='known' only, not {settings.association!r}")
        self.particles: ParticleSet | None = None
        self.landmark_noise: Callable[..., np.ndarray] = measurement_noise_at  # landmark steps' R; MemberMap adds P
        self.member_map = MemberMap(type(self), settings, seed) if settings.member_map else None  # the reported map

    @property
    def association_mode(self) -> str:
        """``"known"`` or ``"ml"``: how the harness scores this estimator's map."""
        return self.association.name

    @property
    def last_proposal(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(means (N, 3), covariances (N, 3, 3)) of the last scan's proposal, before sampling."""
        return getattr(self.pose_step, "last_proposal", None)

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
        self.particles = ParticleSet.start(self.n_particles, pose, self.settings.landmark_capacity)
        self._weights: np.ndarray | None = None  # normalised, cached between scans
        self._path = [pose.copy()]
        self._lineage = Lineage(self.particles.poses) if self.settings.keep_lineage else None
        self.resample_count = 0
        self.ess_history: list[float] = []
        self.nis_history: list[float] = []
        self.transforms.reset()
        self.association.reset(self.rng)
        if self.member_map is not None:
            self.member_map.reset(pose, seed)

    def observe(self, obs: Mapping[str, Any]) -> None:
        """One control step with ``obs["odometry"]``, then the scan if the mask has any slot set."""
        ps = self._require_reset()
        control, dt, scan = check_observation(obs)  # finite odometry of 2 numbers, dt >= 0
        dt = self.dt if dt is None else dt
        self._predict(ps, check_control(control, dt, self.motion_model.control_dim, "obs['odometry']"), dt,
                      record=scan is None)  # fmt: skip
        if scan is not None:
            self.update(*scan)

    def predict(self, control: np.ndarray, dt: float) -> None:
        """Propagate every particle with the odometry ``control`` over ``dt`` [s] (Eqs. 4-5).

        ``control_noise_cov`` is the odometry noise over a step of the nominal ``dt``; a step of another
        duration uses it times ``nominal dt / dt`` (white noise in continuous time), so irregular time
        stamps (real logs) add the right amount of uncertainty per second.
        """
        ps = self._require_reset()
        self._predict(ps, check_control(control, dt, self.motion_model.control_dim), dt, record=True)

    def _predict(self, ps: ParticleSet, control: np.ndarray, dt: float, *, record: bool) -> None:
        """:meth:`predict` after its checks; ``record``: append the pose estimate to the path (a scan's update does)."""
        if dt > 0:
            self.pose_step.predict(ps, control, dt, self.rng)
        if record:
            self._record_step(ps)

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Incorporate one scan: association, proposal update, weight, sampling, landmark steps, resampling."""
        ps = self._require_reset()
        ids, z = check_scan(landmark_ids, ranges, bearings)
        self.measurement_model.check_measurements(z)
        predicted = (ps.poses.copy(), ps.pose_covs.copy())
        scan = self.association.begin_scan(ps, ids, z, predicted[1])
        if len(scan.z):
            self._update_scan(ps, scan, predicted)
            self._weights = None
        self._record_step(ps)
        if self.member_map is not None:  # after the resampling, at the pose estimate the path records
            self.member_map.follow(*self.pose_estimate(), ids, z)

    def estimate(self) -> SLAMEstimate:
        """Weighted pose and map summary of the particle set (the map: the member map's with ``member_map``)."""
        ps = self._require_reset()
        w = ps.weights()
        pose_mean, pose_cov = ps.pose_summary(w)
        ids, means, covs = (self.member_map or self.association).map_estimate(ps, w)
        return SLAMEstimate(pose_mean, pose_cov, ids, means, covs, ps.poses.copy(), w)

    def pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().pose_mean`` and ``pose_cov`` without the map summary."""
        ps = self._require_reset()
        return ps.pose_summary(self._normalised_weights(ps))

    def map_means(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().landmark_ids`` and ``landmark_means`` (known association: without the covariances)."""
        ps = self._require_reset()
        return (self.member_map or self.association).map_means(ps, self._normalised_weights(ps))

    @property
    def path(self) -> np.ndarray:
        """Pose estimate after reset and after every control step, shape (T + 1, 3)."""
        if self.particles is None:
            return np.zeros((0, 3))
        return np.asarray(self._path)

    def lineage_path(self) -> np.ndarray | None:
        """The ancestral path of the most probable particle (whose map an ML estimate reports), shape (T + 1, 3)
        like :attr:`path` (:mod:`agents.fastslam.lineage`); None without ``keep_lineage=True`` or before reset."""
        if self.particles is None or self._lineage is None:
            return None
        return self._lineage.path(most_probable(self._normalised_weights(self.particles)))

    def diagnostics(self) -> dict[str, Any]:
        """Resampling count, N_eff and NIS at each scan (:func:`~agents.fastslam.landmarks.scan_nis`), covariance
        repairs per slot."""
        return {
            "resample_count": self.resample_count,
            **self.association.diagnostics(),
            "ess": list(self.ess_history),
            "nis": list(self.nis_history),
            "repairs": dict(self.transforms.repairs),
            "worst_repair": dict(self.transforms.worst_repair),
        }

    # ----------------------------------------------------------- the scan
    def _update_scan(self, ps: ParticleSet, scan: Any, predicted: tuple[np.ndarray, np.ndarray]) -> None:
        """Steps 2-5 for one scan (the module docstring)."""
        z = scan.z
        log_w = np.zeros(ps.n)
        decisions: list[tuple[int, Decision]] = []
        for k in range(len(z)):
            decision = scan.decide(k)
            update = decision.rows[UPDATE]
            if update.size:
                terms = self.pose_step.update(ps, update, decision.slots[update], z[k])
                if terms is not None:
                    log_w[update] += terms
            if decision.weight_rows.size:
                log_w[decision.weight_rows] += decision.weight_terms
            decisions.append((k, decision))
        nis = math.nan
        if self.settings.record_nis or self.association.watches_nis:
            weights = self._normalised_weights(ps)
            found = [(d.rows[UPDATE], d.slots[d.rows[UPDATE]], z[k]) for k, d in decisions if d.rows[UPDATE].size]
            nis = scan_nis(ps, found, predicted, weights, self.measurement_model, self.measurement_noise_cov)
            if self.settings.record_nis:
                self.nis_history.append(nis)
        # the landmarks every particle re-observed, for the exact weight
        reobserved = [(int(d.slots[0]), z[k]) for k, d in decisions if d.rows[UPDATE].size == ps.n]
        log_w = self.pose_step.draw(ps, self.rng, predicted, reobserved, log_w)
        for wanted in (UPDATE, NEW, LATE):
            for k, decision in decisions:
                chosen = decision.rows[wanted]
                if not chosen.size:
                    continue
                slots = decision.slots[chosen]
                noise = self.landmark_noise(self.measurement_model, self.measurement_noise_cov, z[k])
                if wanted == NEW:
                    slots = scan.place_new(chosen, slots)
                    initialise_landmarks(
                        ps, self.transforms, self.measurement_model, noise, chosen, slots, z[k], self.compiled
                    )
                    continue
                loglik = update_landmarks(
                    ps, self.transforms, self.measurement_model, noise, chosen, slots, z[k], self.compiled
                )
                if wanted == UPDATE and self.pose_step.weighs_by_landmark_update:
                    log_w[chosen] += loglik
        ps.log_weights = ps.log_weights + log_w
        if not np.all(np.isfinite(ps.log_weights)):
            raise FloatingPointError(f"{self.name}: non-finite particle log-weights after a scan")
        ps.log_weights -= ps.log_weights.max()  # keep them near 0; only differences matter
        scan.close(nis)
        ess, indices = maybe_resample(ps, self.rng, self.settings.resample_threshold, self.settings.resampler)
        self.ess_history.append(ess)
        self.resample_count += indices is not None
        if indices is not None and self._lineage is not None:
            self._lineage.resampled(indices)

    def _normalised_weights(self, ps: ParticleSet) -> np.ndarray:
        # the weights change only in a scan (or at reset): normalise them once per scan, not per step
        if self._weights is None:
            self._weights = ps.weights()
        return self._weights

    def _record_step(self, ps: ParticleSet) -> None:
        """Append the pose estimate to the path (and the particles' poses to the lineage) after a step."""
        self._path.append(self._pose_mean(ps))
        if self._lineage is not None:
            self._lineage.record(ps.poses)

    def _pose_mean(self, ps: ParticleSet) -> np.ndarray:
        weights = self._normalised_weights(ps)
        if self.compiled is None:
            return ps.pose_mean(weights)
        return self.compiled.pose_mean(ps.poses, weights)

    def _require_reset(self) -> ParticleSet:
        if self.particles is None:
            raise RuntimeError(f"{self.name}: call reset(initial_pose) before observe/predict/update")
        return self.particles

    def __repr__(self) -> str:
        return f"FastSLAM(name={self.name!r}, n_particles={self.n_particles}, plan={self.plan.describe()})"
