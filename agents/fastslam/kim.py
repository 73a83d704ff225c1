"""UFastSLAM's pose steps as Kim, Sakthivel and Chung published them (IEEE T-RO 24(4), 2008, Sec. III-A, III-C).

The unified form of the seed paper (:class:`agents.fastslam.proposal.GWIProposal` with the UT in
both proposal slots) transforms N([s; u], blockdiag(P, Q)) through the motion model and then the
joint N([s; mu], blockdiag(P, Sigma)) through h, adding R afterwards. Kim et al.'s algorithm differs
in three ways, which :class:`AugmentedUnscentedProposal` follows equation by equation:

- **One augmented sigma set** over the pose, the control noise and the measurement noise (Eq. 2):
  x^a = [s; 0; 0], P^a = blockdiag(P, Q, R), L = 3 + 2 + 2 = 7 dimensions, 2L + 1 = 15 points of the
  scaled UT (alpha = 0.002, beta = 2, kappa = 0, Eq. 7 weights). Each point moves through the motion
  model with its own control noise, chi_i = f(u + chi^u_i, chi^s_i) (Eq. 4); the predicted pose is
  the points' weighted moments (Eqs. 5-6).
- **The update holds the landmark mean fixed** and reuses the propagated points with their own
  measurement-noise components, N_i = h(chi_i, mu_k) + chi^z_i (Eq. 8): R is inside the points, so it
  is not added to S (Eqs. 9-10); the landmark covariance Sigma_k does not enter the proposal. Gain,
  mean and covariance follow Eqs. 11-14. Before the next re-observed landmark of the same scan the
  points are drawn afresh from the updated pose, again over blockdiag(P, Q, R), and not moved
  through the motion model (Eqs. 16-17).
- **The weight is Eqs. 24-25**: w = N(z - z_hat; 0, L_t) with L_t = Sigma_xn^T P^-1 Sigma_xn +
  S_bar, where z_hat and S_bar are the landmark update's predicted measurement and innovation
  covariance (its UT over N(mu_k, Sigma_k), n = 2, with R added, Sec. III-B1). The paper leaves
  open at which pose z_hat and S_bar are taken and which P enters Eq. 25 (the weight is computed
  before the pose is sampled). We follow the published code (``sample_proposaluf.m``), whose weight
  is the predictive density of z under the pose and landmark *before* this landmark's update: z_hat
  and S_bar at the pose mean before the update, and P the pose covariance before it. For linear
  models L_t is then exactly H P H^T + H_m Sigma H_m^T + R (a test). ``P^-1`` is a pseudo-inverse
  through the eigendecomposition, since P can be singular (no control steps since the last scan).

The landmark update (Eqs. 18-21) and initialisation (Eqs. 22-23) are the plan's ``landmark_update``
and ``landmark_init`` slots (the UT with alpha = 0.01, beta = 2, kappa = 0), shared with every plan.
The published code differs again (one sigma set over [pose; landmark], n = 5, with R added and the
measurement dimension in lambda, and a linearised landmark initialisation); this module follows the
paper.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import SlotTransforms
from agents.fastslam.proposal import draw_from_proposal, joint_index
from agents.gwi import PointRule, wrap_angle
from agents.gwi.gaussian import gaussian_loglik_2d, kalman_update, psd_pseudo_inverse, wrapped_difference
from agents.gwi.rules import point_transform
from agents.models import MotionModel, RangeBearingModel, measurement_noise_at

__all__ = ["AugmentedUnscentedProposal"]


class AugmentedUnscentedProposal:
    """Kim et al.'s proposal (module docstring), vectorised over the particles.

    Parameters
    ----------
    rule : PointRule
        The augmented set's rule (the plan's ``proposal_prediction``; the scaled UT for UFastSLAM).
    transforms : SlotTransforms
        The plan's rules and repair counters (the landmark part of the weight uses ``landmark_update``).
    motion_model, measurement_model
    control_noise_cov, measurement_noise_cov : ndarray
        Q (per step of ``nominal_dt``) and R.
    nominal_dt : float
        The period Q is given for [s].
    """

    keeps_pose_covariance = True
    weighs_by_landmark_update = False

    def __init__(
        self,
        rule: PointRule,
        transforms: SlotTransforms,
        motion_model: MotionModel,
        measurement_model: RangeBearingModel,
        control_noise_cov: np.ndarray,
        measurement_noise_cov: np.ndarray,
        nominal_dt: float,
    ) -> None:
        self.rule, self.transforms = rule, transforms
        self.motion_model, self.measurement_model = motion_model, measurement_model
        self.control_noise_cov = np.asarray(control_noise_cov, dtype=np.float64)
        self.measurement_noise_cov = np.asarray(measurement_noise_cov, dtype=np.float64)
        self.nominal_dt = float(nominal_dt)
        self.control_dim = self.control_noise_cov.shape[0]
        self.dim = 3 + self.control_dim + 2  # L of Eq. 2
        #: The propagated points (N, 2L + 1, 3) and their measurement-noise parts (N, 2L + 1, 2), or None
        #: when they must be drawn afresh from the particles' pose Gaussians (after sampling).
        self.points: np.ndarray | None = None
        self.noise_points: np.ndarray | None = None
        self.last_proposal: tuple[np.ndarray, np.ndarray] | None = None

    # -- the augmented set ------------------------------------------------------------------------
    def augmented_points(self, mean: np.ndarray, cov: np.ndarray, control_cov: np.ndarray, slot: str) -> np.ndarray:
        """Eq. 2-3: the points of N([s; 0; 0], blockdiag(P, Q', R)) for poses (N, 3), covs (N, 3, 3): (N, 2L+1, L)."""
        n, c = len(mean), self.control_dim
        mean_a = np.zeros((n, self.dim))
        mean_a[:, :3] = mean
        cov_a = np.zeros((n, self.dim, self.dim))
        cov_a[:, :3, :3] = cov
        cov_a[:, 3 : 3 + c, 3 : 3 + c] = control_cov
        cov_a[:, 3 + c :, 3 + c :] = self.measurement_noise_cov
        points, report = self.rule.sigma_points(mean_a, cov_a, "repair")
        self.transforms.count(slot, report)
        return points

    def _moments(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 5-6 over pose points (N, p, 3), the heading averaged around the centre point."""
        wm, wc = self.rule.weights(self.dim)
        moments = point_transform(lambda p: p, points, wm, wc, angle_dims=(2,))
        return moments.mean, moments.cov

    # -- the pose step ----------------------------------------------------------------------------
    def predict(self, ps: ParticleSet, control: np.ndarray, dt: float, rng: np.random.Generator) -> None:
        """Eqs. 2-6: every augmented point through the motion model with its own control noise."""
        control_cov = self.control_noise_cov * (self.nominal_dt / dt)
        points = self.augmented_points(ps.poses, ps.pose_covs, control_cov, "proposal_prediction")
        c = self.control_dim
        moved = np.asarray(self.motion_model.step(points[..., :3], control + points[..., 3 : 3 + c], dt))
        # headings relative to the centre point, so that points straddling +/- pi stay together
        moved[..., 2] = moved[..., :1, 2] + wrap_angle(moved[..., 2] - moved[..., :1, 2])
        self.points, self.noise_points = moved, points[..., 3 + c :]
        ps.poses, ps.pose_covs = self._moments(moved)

    def _refresh(self, ps: ParticleSet, at: Any) -> None:
        """Eqs. 16-17: new points from the particles' current pose Gaussians (not moved)."""
        points = self.augmented_points(ps.poses[at], ps.pose_covs[at], self.control_noise_cov, "proposal_update")
        if self.points is None or self.noise_points is None:
            self.points = np.zeros((ps.n, *points.shape[1:-1], 3))
            self.noise_points = np.zeros((ps.n, *points.shape[1:-1], 2))
        self.points[at] = points[..., :3]
        self.noise_points[at] = points[..., 3 + self.control_dim :]

    def update(self, ps: ParticleSet, rows: np.ndarray, slots: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Eqs. 8-14 for one re-observed landmark of the particles ``rows``; returns Eq. 24's log-weights."""
        at, lm = joint_index(ps.n, rows, slots)
        if self.points is None:  # sampled since the last prediction: draw the points from the pose Gaussians
            self._refresh(ps, slice(None))
        assert self.points is not None and self.noise_points is not None
        model = self.measurement_model
        prior_mean, prior_cov = ps.poses[at], ps.pose_covs[at]
        mu, sigma = ps.landmark_means[lm], ps.landmark_covs[lm]
        wm, wc = self.rule.weights(self.dim)
        noise = measurement_noise_at(model, self.measurement_noise_cov, z)
        joint = np.concatenate([self.points[at], self._noise_points_for(at, noise)], axis=-1)  # (r, p, 5)

        def measure(points: np.ndarray) -> np.ndarray:  # Eq. 8: the landmark mean held fixed
            return model.predict(points[..., :3], mu[:, None, :]) + points[..., 3:]

        predicted = point_transform(measure, joint, wm, wc, angle_dims=model.angle_dims)  # Eqs. 9-11
        cross = predicted.cross[:, :3, :]
        step = kalman_update(prior_mean, prior_cov, cross, predicted, z, np.zeros((2, 2)), model.angle_dims)
        log_w = self._log_weight(prior_mean, prior_cov, cross, mu, sigma, z, noise)
        ps.poses[at] = step.mean
        ps.poses[at, 2] = wrap_angle(ps.poses[at, 2])
        ps.pose_covs[at] = step.cov
        self._refresh(ps, at)
        return log_w

    def _noise_points_for(self, at: Any, noise: np.ndarray) -> np.ndarray:
        """The measurement-noise part of the points ``at``, for a measurement whose R(z) is ``noise``: drawn with
        the constant R, they are mapped by A = chol(R(z)) chol(R)^-1. The noise block is uncorrelated with the
        pose's, so the mapped points are a point set of N(0, A R A^T) = N(0, R(z)) beside the same pose points."""
        assert self.noise_points is not None
        points = self.noise_points[at]
        if noise is self.measurement_noise_cov:  # R does not grow with the range
            return points
        a_transposed = np.linalg.solve(np.linalg.cholesky(self.measurement_noise_cov).T, np.linalg.cholesky(noise).T)
        return points @ a_transposed

    def _log_weight(
        self,
        prior_mean: np.ndarray,
        prior_cov: np.ndarray,
        cross: np.ndarray,
        mu: np.ndarray,
        sigma: np.ndarray,
        z: np.ndarray,
        noise: np.ndarray,
    ) -> np.ndarray:
        """Eqs. 24-25 at the pose before this landmark's update (module docstring)."""
        model = self.measurement_model

        def h(m: np.ndarray) -> np.ndarray:
            return model.predict(prior_mean.reshape(len(prior_mean), *([1] * (m.ndim - 2)), 3), m)

        def h_jacobian(m: np.ndarray) -> np.ndarray:  # for a linearised landmark rule (upf-fastslam)
            return model.jacobians(prior_mean, m)[1]

        landmark = self.transforms.transform("landmark_update", h, mu, sigma, h_jacobian, model.angle_dims)
        s_bar = landmark.cov + noise
        pose_part = np.swapaxes(cross, -1, -2) @ psd_pseudo_inverse(prior_cov) @ cross
        l_t = pose_part + s_bar
        l_t = 0.5 * (l_t + np.swapaxes(l_t, -1, -2))
        return gaussian_loglik_2d(wrapped_difference(z, landmark.mean, model.angle_dims), l_t)

    def draw(
        self,
        ps: ParticleSet,
        rng: np.random.Generator,
        predicted: tuple[np.ndarray, np.ndarray],
        reobserved: list[tuple[int, np.ndarray]],
        log_w: np.ndarray,
    ) -> np.ndarray:
        """Eq. 15: s_i ~ N(s_i, P_i), then P_i = 0; the weight terms are those of the updates."""
        self.last_proposal = draw_from_proposal(ps, rng, self.transforms)
        self.points = self.noise_points = None
        return log_w
