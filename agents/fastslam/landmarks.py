"""The landmark steps at the sampled pose: the update (seed Eqs. 10-12) and the initialisation (Eq. 13)."""

from __future__ import annotations

import math

import numpy as np

from agents.fastslam.backend import CompiledSteps
from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import SlotTransforms
from agents.fastslam.proposal import joint_index
from agents.gwi.angles import wrap_angle
from agents.gwi.gaussian import kalman_update
from agents.models import RangeBearingModel, measurement_noise_at

__all__ = ["initialise_landmarks", "innovation_nis", "scan_nis", "update_landmarks"]


def _broadcast_like(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Poses (N, 3) shaped to broadcast against points (N, ..., d) of a rule."""
    return poses.reshape(poses.shape[0], *([1] * (points.ndim - 2)), 3)


def innovation_nis(
    model: RangeBearingModel,
    measurement_noise_cov: np.ndarray,
    poses: np.ndarray,
    pose_covs: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    z: np.ndarray,
) -> np.ndarray:
    """NIS nu^T S^-1 nu of measurement ``z`` (2,) against each particle's prediction, before the scan (N,).

    ``nu = z - h(s_i, mu_ij)`` (bearing wrapped) and
    ``S = Hs P_i Hs^T + Hm Sigma_ij Hm^T + R``, linearised (REFERENCE.md section 3): the
    innovation of the predicted pose N(s_i, P_i) and landmark N(mu_ij, Sigma_ij). For a
    consistent filter it follows chi-square with 2 degrees of freedom (mean 2). ``S`` is solved,
    not inverted; it is positive definite since R is.
    """
    hs, hm = model.jacobians(poses, mu)
    innovation = z - model.predict(poses, mu)
    for dim in model.angle_dims:
        innovation[..., dim] = wrap_angle(innovation[..., dim])
    s = hs @ pose_covs @ np.swapaxes(hs, -1, -2) + hm @ sigma @ np.swapaxes(hm, -1, -2) + measurement_noise_cov
    solved = np.linalg.solve(s, innovation[..., None])[..., 0]
    return np.sum(innovation * solved, axis=-1)


def scan_nis(
    ps: ParticleSet,
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    predicted: tuple[np.ndarray, np.ndarray],
    weights: np.ndarray,
    model: RangeBearingModel,
    measurement_noise_cov: np.ndarray,
) -> float:
    """A scan's NIS (R at each measurement's range, :meth:`RangeBearingModel.noise_cov`): per re-observed
    measurement, the weighted mean over the particles that re-observed it of
    :func:`innovation_nis` (the pre-scan ``weights`` and ``predicted`` poses); then the mean over the scan's
    re-observed measurements (2 for a consistent filter), leaving out those whose particles all carry zero
    weight. NaN for a scan that re-observes nothing.

    ``found`` lists (particle rows, their landmark slots, z) per re-observed measurement; one batched call
    covers every (measurement, particle) pair of the scan.
    """
    if not found:
        return math.nan
    rows = np.concatenate([r for r, _, _ in found])
    slots = np.concatenate([s for _, s, _ in found])
    measured = np.repeat(np.array([z for _, _, z in found]), [len(r) for r, _, _ in found], axis=0)
    nis = innovation_nis(
        model, measurement_noise_at(model, measurement_noise_cov, measured), predicted[0][rows], predicted[1][rows],
        ps.landmark_means[rows, slots], ps.landmark_covs[rows, slots], measured,
    )  # fmt: skip
    w = weights[rows]
    starts = np.cumsum([0] + [len(r) for r, _, _ in found[:-1]])
    total = np.add.reduceat(w, starts)
    # a measurement whose particles' weights all underflowed to 0 has no weighted mean: it is left out
    held = total > 0
    if not held.any():
        return math.nan
    return float(np.mean(np.add.reduceat(w * nis, starts)[held] / total[held]))


def update_landmarks(
    ps: ParticleSet,
    transforms: SlotTransforms,
    model: RangeBearingModel,
    measurement_noise_cov: np.ndarray,
    rows: np.ndarray,
    slots: np.ndarray,
    z: np.ndarray,
    compiled: CompiledSteps | None = None,
) -> np.ndarray:
    """Eqs. 10-12 with the pose known: the ``landmark_update`` rule over N(mu_ij, Sigma_ij), n = 2.

    Returns log N(z; z_hat, P_zz) per particle of ``rows`` (FastSLAM 1.0's weight).
    ``compiled`` runs the numba kernel where it applies (:mod:`agents.fastslam.backend`).
    """
    at, lm = joint_index(ps.n, rows, slots)
    poses = ps.poses[at]
    if compiled is not None:
        fast = compiled.landmark_update(poses, ps.landmark_means[lm], ps.landmark_covs[lm], z, measurement_noise_cov)
        if fast is not None:
            ps.landmark_means[lm], ps.landmark_covs[lm] = fast[0], fast[1]
            return fast[2]

    def h(mu: np.ndarray) -> np.ndarray:
        return model.predict(_broadcast_like(poses, mu), mu)

    def h_jacobian(mu: np.ndarray) -> np.ndarray:
        return model.jacobians(poses, mu)[1]

    mu, sigma = ps.landmark_means[lm], ps.landmark_covs[lm]
    out = transforms.transform("landmark_update", h, mu, sigma, h_jacobian, model.angle_dims)
    step = kalman_update(mu, sigma, out.cross, out, z, measurement_noise_cov, model.angle_dims)
    ps.landmark_means[lm] = step.mean
    ps.landmark_covs[lm] = step.cov
    return step.log_likelihood


def initialise_landmarks(
    ps: ParticleSet,
    transforms: SlotTransforms,
    model: RangeBearingModel,
    measurement_noise_cov: np.ndarray,
    rows: np.ndarray,
    slots: np.ndarray,
    z: np.ndarray,
    compiled: CompiledSteps | None = None,
) -> None:
    """Eq. 13: the landmark Gaussian of slot ``slots`` from N(z, R) through h^-1 at each pose of ``rows``.

    The ``landmark_init`` rule over N(z, R), n = 2. The new landmark's existence
    counter and its tallies of matched and missed scans start at 0: the scan's own match makes the
    counter and the matches 1.
    """
    poses = ps.poses[rows]
    out = None if compiled is None else compiled.landmark_init(poses, z, measurement_noise_cov)
    if out is None:

        def h_inv(zz: np.ndarray) -> np.ndarray:
            return model.inverse(zz, _broadcast_like(poses, zz))

        def h_inv_jacobian(zz: np.ndarray) -> np.ndarray:
            return model.inverse_jacobian(zz, poses)

        mean = np.broadcast_to(z, (len(rows), 2))
        cov = np.broadcast_to(measurement_noise_cov, (len(rows), 2, 2))
        moments = transforms.transform("landmark_init", h_inv, mean, cov, h_inv_jacobian, ())
        out = moments.mean, moments.cov
    ps.landmark_means[rows, slots], ps.landmark_covs[rows, slots] = out
    ps.exists[rows, slots] = True
    ps.existence[rows, slots] = 0
    ps.matched_scans[rows, slots] = 0
    ps.missed_scans[rows, slots] = 0
    ps.revisit_pending[rows, slots] = 0
