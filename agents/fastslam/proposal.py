"""The pose steps: FastSLAM 1.0's motion sampling, and the GWI proposal of FastSLAM 2.0 and its kin.

A pose step predicts every particle's pose with the odometry, updates the
proposal with each re-observed landmark of a scan and finally draws the pose
(REFERENCE.md section 3):

- :class:`MotionSampling` (no proposal rules): s_i ~ f(s_i, u + noise); the
  weight comes from the landmark update (FastSLAM 1.0).
- :class:`GWIProposal`: prediction by the ``proposal_prediction`` rule (seed
  Eqs. 4-5), the sequential update by the ``proposal_update`` rule with the
  Kalman gain form (Eqs. 6-8), the weight of Eq. 9 (or, with
  ``exact_weight``, likelihood x prior / proposal at the sample), then
  s_i ~ N(s_i, P_i) and P_i = 0.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from agents.fastslam.backend import CompiledSteps
from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import SAMPLING, SlotTransforms
from agents.gwi import psd_sqrt, wrap_angle
from agents.gwi.gaussian import gaussian_loglik, gaussian_loglik_2d, kalman_update, wrapped_difference
from agents.models import MotionModel, RangeBearingModel, measurement_noise_at

__all__ = ["GWIProposal", "MotionSampling", "PoseStep", "draw_from_proposal", "joint_index"]


def joint_index(n: int, rows: np.ndarray, slots: np.ndarray) -> tuple[Any, Any]:
    """Indices of the particles ``rows`` and of their landmark ``slots``: basic slices (views, no
    gather) when every particle takes part with the same slot, as with known association."""
    if len(rows) == n and (slots == slots[0]).all():
        return slice(None), (slice(None), int(slots[0]))
    return rows, (rows, slots)


class PoseStep(Protocol):
    """What the filter asks of a pose step (:class:`MotionSampling`, :class:`GWIProposal`,
    :class:`agents.fastslam.kim.AugmentedUnscentedProposal`): the one interface they each implement."""

    #: True when the particles carry a pose covariance between scans (the association's gates use it).
    keeps_pose_covariance: bool
    #: True when the weight is the landmark update's predictive likelihood (FastSLAM 1.0).
    weighs_by_landmark_update: bool

    def predict(self, ps: ParticleSet, control: np.ndarray, dt: float, rng: np.random.Generator) -> None:
        """Move every particle's pose (Gaussian) with one odometry sample."""
        ...

    def update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """Update the proposal of the particles ``rows`` with one re-observed landmark; its log-weight terms."""
        ...

    def draw(
        self,
        ps: ParticleSet,
        rng: np.random.Generator,
        predicted: tuple[np.ndarray, np.ndarray],
        reobserved: list[tuple[int, np.ndarray]],
        log_w: np.ndarray,
    ) -> np.ndarray:
        """Draw each pose from its proposal at the end of a scan; the scan's log-weight terms."""
        ...


def draw_from_proposal(
    ps: ParticleSet, rng: np.random.Generator, transforms: SlotTransforms
) -> tuple[np.ndarray, np.ndarray]:
    """s_i ~ N(s_i, P_i), then P_i = 0 (seed step 3; Kim et al.'s Eq. 15); returns the proposal sampled from.

    The square root repairs an indefinite P_i (counted in the ``sampling`` slot)."""
    proposal = (ps.poses.copy(), ps.pose_covs.copy())
    sqrt_cov, report = psd_sqrt(ps.pose_covs, "repair", name="pose covariance")
    transforms.count(SAMPLING, report)
    ps.poses = ps.poses + np.einsum("nij,nj->ni", sqrt_cov, rng.standard_normal((ps.n, 3)))
    ps.poses[:, 2] = wrap_angle(ps.poses[:, 2])
    ps.pose_covs = np.zeros_like(ps.pose_covs)
    return proposal


class MotionSampling:
    """FastSLAM 1.0: each particle moves with its own noisy copy of the odometry; no proposal.

    The particles keep no pose covariance (it stays zero), and the weight is the
    landmark update's predictive likelihood.
    """

    keeps_pose_covariance = False
    weighs_by_landmark_update = True

    def __init__(
        self,
        motion_model: MotionModel,
        control_noise_cov: np.ndarray,
        nominal_dt: float,
        compiled: CompiledSteps | None = None,
    ) -> None:
        self.motion_model, self.nominal_dt, self.compiled = motion_model, nominal_dt, compiled
        self._control_sqrt = psd_sqrt(control_noise_cov, name="control_noise_cov")[0]

    def predict(self, ps: ParticleSet, control: np.ndarray, dt: float, rng: np.random.Generator) -> None:
        """s_i <- f(s_i, u + sqrt(dt_nominal / dt) Q^1/2 w_i, dt) (white noise in continuous time)."""
        normals = rng.standard_normal((ps.n, control.size))
        scale = math.sqrt(self.nominal_dt / dt)
        if self.compiled is not None:
            moved = self.compiled.motion_sample(ps.poses, normals, self._control_sqrt, scale, control, dt)
            if moved is not None:
                ps.poses = moved
                return
        ps.poses = self.motion_model.step(ps.poses, control + scale * (normals @ self._control_sqrt.T), dt)

    def update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> None:
        """No proposal: nothing to update, no weight term."""
        return None

    def draw(
        self,
        ps: ParticleSet,
        rng: np.random.Generator,
        predicted: tuple[np.ndarray, np.ndarray],
        reobserved: list[tuple[int, np.ndarray]],
        log_w: np.ndarray,
    ) -> np.ndarray:
        """The poses were drawn in :meth:`predict`; the weight terms are unchanged."""
        return log_w


class GWIProposal:
    """The optimal-proposal pose step with the plan's ``proposal_prediction`` and ``proposal_update`` rules.

    Parameters
    ----------
    transforms : SlotTransforms
        The plan's rules (and the repair counters).
    motion_model, measurement_model
    control_noise_cov, measurement_noise_cov : ndarray
        Q (per step of ``nominal_dt``) and R.
    nominal_dt : float
        The period Q is given for [s]; a step of duration dt uses Q dt_nominal / dt.
    exact_weight : bool
        FastSLAM 2.0's reference-code weight: likelihood x prior / proposal
        evaluated at the sampled pose, instead of Eq. 9's predictive likelihood.
    name : str
        The estimator's label (for error messages).
    compiled : CompiledSteps, optional
        The numba kernels (:mod:`agents.fastslam.backend`); None runs numpy.
    """

    keeps_pose_covariance = True
    weighs_by_landmark_update = False

    def __init__(
        self,
        transforms: SlotTransforms,
        motion_model: MotionModel,
        measurement_model: RangeBearingModel,
        control_noise_cov: np.ndarray,
        measurement_noise_cov: np.ndarray,
        nominal_dt: float,
        exact_weight: bool = False,
        name: str = "fastslam",
        compiled: CompiledSteps | None = None,
    ) -> None:
        self.transforms, self.motion_model, self.measurement_model = transforms, motion_model, measurement_model
        self.control_noise_cov, self.measurement_noise_cov = control_noise_cov, measurement_noise_cov
        self.nominal_dt, self.exact_weight, self.name = nominal_dt, exact_weight, name
        self.compiled = compiled
        #: (means (N, 3), covariances (N, 3, 3)) of the last scan's proposal, before sampling.
        self.last_proposal: tuple[np.ndarray, np.ndarray] | None = None

    def predict(self, ps: ParticleSet, control: np.ndarray, dt: float, rng: np.random.Generator) -> None:
        """Eqs. 4-5: (s_i, P_i) <- the rule's moments of f([s; u]) over N([s_i; u], blockdiag(P_i, Q'))."""
        n, c = ps.n, control.size
        control_cov = self.control_noise_cov * (self.nominal_dt / dt)
        if self.compiled is not None:
            fast = self.compiled.predict(ps.poses, ps.pose_covs, control, control_cov, dt)
            if fast is not None:
                ps.poses, ps.pose_covs = fast
                return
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

        out = self.transforms.transform("proposal_prediction", f, mean, cov, f_jacobian, (2,))
        ps.poses, ps.pose_covs = out.mean, out.cov

    def update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Eqs. 6-8 for one re-observed landmark of the particles ``rows``; returns Eq. 9's terms."""
        n = len(rows)
        at, lm = joint_index(ps.n, rows, slots)
        noise = measurement_noise_at(self.measurement_model, self.measurement_noise_cov, z)
        if self.compiled is not None:
            fast = self.compiled.proposal_update(
                ps.poses[at], ps.pose_covs[at], ps.landmark_means[lm], ps.landmark_covs[lm], z, noise
            )
            if fast is not None:
                ps.poses[at], ps.pose_covs[at] = fast[0], fast[1]
                return fast[2]
        mean = np.empty((n, 5))
        mean[:, :3] = ps.poses[at]
        mean[:, 3:] = ps.landmark_means[lm]
        cov = np.zeros((n, 5, 5))
        cov[:, :3, :3] = ps.pose_covs[at]
        cov[:, 3:, 3:] = ps.landmark_covs[lm]
        model = self.measurement_model
        out = self.transforms.transform(
            "proposal_update", model.predict_joint, mean, cov, model.jacobian_joint, model.angle_dims
        )
        step = kalman_update(mean[:, :3], cov[:, :3, :3], out.cross[:, :3, :], out, z, noise, model.angle_dims)
        step.mean[:, 2] = wrap_angle(step.mean[:, 2])
        ps.poses[at] = step.mean
        ps.pose_covs[at] = step.cov
        return step.log_likelihood

    def draw(
        self,
        ps: ParticleSet,
        rng: np.random.Generator,
        predicted: tuple[np.ndarray, np.ndarray],
        reobserved: list[tuple[int, np.ndarray]],
        log_w: np.ndarray,
    ) -> np.ndarray:
        """s_i ~ N(s_i, P_i), then P_i = 0; returns the scan's log-weight terms.

        ``reobserved`` lists the (landmark slot, z) that every particle
        re-observed; with ``exact_weight`` they replace Eq. 9's terms.
        """
        proposal = draw_from_proposal(ps, rng, self.transforms)
        self.last_proposal = proposal
        if self.exact_weight and reobserved:
            return self._exact_weight(ps, reobserved, predicted, proposal)
        return log_w

    def _exact_weight(
        self,
        ps: ParticleSet,
        reobserved: list[tuple[int, np.ndarray]],
        predicted: tuple[np.ndarray, np.ndarray],
        proposal: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """log [prod_j N(z_j; h(s, mu_j), Hm Sigma_j Hm^T + R) N(s; prior) / N(s; proposal)] at the sample.

        Linearised whatever the plan: it is the reference code's formula."""
        model = self.measurement_model
        log_w = np.zeros(ps.n)
        for landmark_id, zk in reobserved:
            mu, sigma = ps.landmark_means[:, landmark_id], ps.landmark_covs[:, landmark_id]
            _, hm = model.jacobians(ps.poses, mu)
            p_zz = hm @ sigma @ np.swapaxes(hm, -1, -2) + measurement_noise_at(model, self.measurement_noise_cov, zk)
            log_w += gaussian_loglik_2d(wrapped_difference(zk, model.predict(ps.poses, mu), model.angle_dims), p_zz)
        try:
            log_w += gaussian_loglik(ps.poses, *predicted, angle_dims=(2,))
            log_w -= gaussian_loglik(ps.poses, *proposal, angle_dims=(2,))
        except np.linalg.LinAlgError:
            raise ValueError(
                f"{self.name}: exact_weight needs a non-singular predicted pose covariance; "
                "scans closer than two control steps apart make it singular"
            ) from None
        return log_w
