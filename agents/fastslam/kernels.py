"""Compiled (numba) kernels for the four FastSLAM slots: the ``backend="numba"`` hot path.

Each kernel is the same arithmetic as the numpy code it replaces, written as
plain loops over particles and rule points inside one compiled function:

- :func:`predict_moments` is the ``proposal_prediction`` slot (seed Eqs. 4-5)
  over the augmented state [s; u] (``agents.fastslam.proposal.GWIProposal.predict``);
- :func:`proposal_update` is the ``proposal_update`` slot with the Kalman gain
  form (Eqs. 6-8) and Eq. 9's term;
- :func:`landmark_update` is the ``landmark_update`` slot (Eqs. 10-12) and the
  predictive likelihood;
- :func:`landmark_init` is the ``landmark_init`` slot (Eq. 13);
- :func:`motion_sample` is FastSLAM 1.0's motion step, and :func:`pose_mean`
  the weighted mean pose with the circular mean heading.

A rule enters as arrays: a point rule as its unit points xi_j (p, n) and mean
and covariance weights (p,), the linearisation as ``linear=True`` (the
Jacobians are written out per model). The numpy helpers square-root a batch by
Cholesky and, when any matrix of the batch is not positive definite, the whole
batch by an eigendecomposition with repair counts (:func:`agents.gwi.psd_sqrt`).
A kernel reproduces that rule but leaves the call to numpy (``ok=False``) when
a matrix needs a repair or an input is not finite, so the repair policy, its
counts and the errors for bad input live in one place. The random numbers are drawn by the caller with the
filter's generator, in the numpy backend's order.

The three kernels that carry the load at many particles (the prediction,
the proposal update and the landmark update) come twice: as written, and as
``*_parallel``, which splits the particles into ranges run on numba's threads.
Each particle's arithmetic is the same in both (no sum runs across particles),
so both give the same bits; :class:`agents.fastslam.backend.CompiledSteps`
picks the parallel one from :data:`agents.fastslam.backend.PARALLEL_MIN_PARTICLES`
particles on, when more than one thread is allowed (:func:`agents.fastslam.backend.set_kernel_threads`)
and numba's TBB threading layer is installed.

The kernels compile once per machine into numba's on-disk cache
(``__pycache__``). That cache does not notice a change in the functions a
kernel calls from :mod:`agents.fastslam.kernel_math`, :mod:`agents.fastslam.kernel_models` or
:mod:`agents.fastslam.kernel_threads`: after editing those, delete ``agents/fastslam/__pycache__``
(a fresh install compiles anew).
Threads: :mod:`agents.fastslam.kernel_threads`; ML association's search window:
:mod:`agents.fastslam.ml_kernels`.
Motion models are numbered as in :mod:`agents.fastslam.kernel_models`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from agents.fastslam.kernel_math import (
    all_finite,
    all_zero,
    batch_sqrt,
    cholesky,
    eigen_sqrt,
    kalman,
    linear_moments,
    offsets,
    point_cross,
    point_moments,
    pose_mean,
    sparse_offsets,
    unit_support,
    wrap,
)
from agents.fastslam.kernel_models import (
    BICYCLE,
    TRUCK,
    UNICYCLE,
    motion,
    motion_linearised,
    motion_terms,
    motion_with,
    range_bearing,
    range_bearing_jacobian,
)
from agents.fastslam.kernel_threads import PARALLEL_AVAILABLE, blas_on_one_thread, chunks, compiled_twice
from agents.fastslam.ml_kernels import candidate_columns

__all__ = [
    "BICYCLE",
    "PARALLEL_AVAILABLE",
    "TRUCK",
    "UNICYCLE",
    "blas_on_one_thread",
    "candidate_columns",
    "landmark_init",
    "landmark_update",
    "landmark_update_parallel",
    "motion_sample",
    "pose_mean",
    "predict_moments",
    "predict_moments_parallel",
    "proposal_update",
    "proposal_update_parallel",
]


#: How a range of particles takes the square roots of its covariances (agents.gwi.psd_sqrt's batch rule):
#: by Cholesky (the first try, for every particle), by eigendecomposition (for every particle, once some
#: matrix had no Cholesky factor), the closed form of a zero pose covariance, or none (the linearisation).
SQRT_CHOLESKY, SQRT_EIGEN, SQRT_ZERO_POSE, SQRT_NONE = 0, 1, 2, 3


@njit(cache=True)
def _predict_range(lo, hi, poses, covs, control, control_cov, dt, model, params, unit, wm, wc, mode, control_low,
                   out_poses, out_covs):  # fmt: skip
    """Particles lo .. hi - 1 of :func:`predict_moments`, with their own scratch arrays (so ranges run at once);
    False when a covariance has no square root in ``mode`` (Cholesky: the caller takes the eigendecomposition;
    eigendecomposition: the matrix is indefinite and numpy repairs it)."""
    c_dim = control.shape[0]
    n = 3 + c_dim
    aug = np.zeros((n, n))
    aug[3:, 3:] = control_cov
    mean = np.empty(n)
    mean[3:] = control
    p = unit.shape[0]
    points = np.empty((p, n))
    dev = np.empty((p, n))
    y = np.empty((p, 3))
    dy = np.empty((p, 3))
    jac = np.empty((3, n))
    cross = np.empty((n, 3))
    low = np.zeros((n, n))  # blockdiag(chol(P_i), chol(Q')): the off-diagonal blocks stay zero
    low[3:, 3:] = control_low
    columns, counts = unit_support(unit)
    # each point's control-only motion terms, recomputed only when its control coordinates change (they are
    # the same for every particle unless the square root mixes the pose and control blocks)
    point_v = np.full(p, np.nan)
    point_g = np.full(p, np.nan)
    terms = np.empty((p, 2))
    for i in range(lo, hi):
        mean[:3] = poses[i]
        aug[:3, :3] = covs[i]
        if mode == SQRT_NONE:
            x, yy, phi = motion_linearised(model, params, mean[0], mean[1], mean[2], control[0], control[1], dt, jac)
            out_poses[i, 0], out_poses[i, 1], out_poses[i, 2] = x, yy, wrap(phi)
            linear_moments(aug, jac, cross, out_covs[i])
            continue
        if mode == SQRT_CHOLESKY:
            if not cholesky(covs[i], low[:3, :3]):
                return False
        elif mode == SQRT_EIGEN:
            if not eigen_sqrt(aug, low):
                return False
        sparse_offsets(low, unit, columns, counts, mean, points, dev)
        for j in range(p):
            v, g = points[j, 3], points[j, 4]
            if v != point_v[j] or g != point_g[j]:
                terms[j, 0], terms[j, 1] = motion_terms(model, params, v, g, dt)
                point_v[j], point_g[j] = v, g
            y[j, 0], y[j, 1], y[j, 2] = motion_with(
                model, params, points[j, 0], points[j, 1], points[j, 2], g, dt, terms[j, 0], terms[j, 1]
            )
        point_moments(y, wm, wc, 2, out_poses[i], dy, out_covs[i])
    return True


@njit(cache=True)
def _control_square_root(covs, control_cov, linear, zero_pose_block):
    """(mode, sqrt(Q') (c, c), ok) of a prediction: Cholesky per particle, or the closed form when every pose
    covariance is zero and the rule allows it (``zero_pose_block``, :func:`predict_moments`)."""
    c_dim = control_cov.shape[0]
    control_low = np.zeros((c_dim, c_dim))
    if linear:
        return SQRT_NONE, control_low, True
    diagonal = True
    for k in range(c_dim):
        for m in range(c_dim):
            if k != m and control_cov[k, m] != 0.0:
                diagonal = False
    if zero_pose_block and diagonal and all_zero(covs):
        # right after sampling every P_i = 0: numpy's eigendecomposition gives S = [0, +-sqrt(Q')] with
        # the columns in another order and sign, the same point set for a rule that treats axes alike
        for k in range(c_dim):
            control_low[k, k] = math.sqrt(control_cov[k, k])
        return SQRT_ZERO_POSE, control_low, True
    return SQRT_CHOLESKY, control_low, cholesky(control_cov, control_low)


def _predict_moments(poses, covs, control, control_cov, dt, model, params, unit, wm, wc, symmetric, linear,
                     zero_pose_block, threads):  # fmt: skip
    """Seed Eqs. 4-5 for every particle: the rule's moments of f([s; u]) over N([s_i; u], blockdiag(P_i, Q')).

    Returns (poses (N, 3), covs (N, 3, 3), ok); ``ok`` is False when some
    augmented covariance is not positive definite (the caller then runs numpy),
    except that with ``zero_pose_block`` (a rule whose point set does not
    change when the square root's columns are permuted or negated, and a
    diagonal Q') a pose covariance that is exactly zero is taken as such.
    ``threads``: how many of numba's threads the parallel variant splits the particles over.
    """
    n_particles = poses.shape[0]
    out_poses = np.empty((n_particles, 3))
    out_covs = np.empty((n_particles, 3, 3))
    if not (all_finite(poses) and all_finite(covs) and all_finite(control) and all_finite(control_cov)):
        return out_poses, out_covs, False
    mode, control_low, ok = _control_square_root(covs, control_cov, linear, zero_pose_block)
    n_ranges, size = chunks(n_particles, threads)
    done = np.zeros(n_ranges, dtype=np.bool_)
    if ok:
        for c in prange(n_ranges):
            done[c] = _predict_range(c * size, min(n_particles, (c + 1) * size), poses, covs, control, control_cov,
                                     dt, model, params, unit, wm, wc, mode, control_low, out_poses,
                                     out_covs)  # fmt: skip
        if done.all():
            return out_poses, out_covs, True
    # some augmented covariance has no Cholesky factor: the batch rule takes every one by eigendecomposition
    for c in prange(n_ranges):
        done[c] = _predict_range(c * size, min(n_particles, (c + 1) * size), poses, covs, control, control_cov, dt,
                                 model, params, unit, wm, wc, SQRT_EIGEN, control_low, out_poses,
                                 out_covs)  # fmt: skip
    return out_poses, out_covs, done.all()


predict_moments, predict_moments_parallel = compiled_twice(_predict_moments)


@njit(cache=True)
def _proposal_update_range(lo, hi, poses, pose_covs, means, covs, z, noise, unit, wm, wc, symmetric, mode, out_poses,
                           out_covs, loglik):  # fmt: skip
    """Particles lo .. hi - 1 of :func:`proposal_update`; False when a joint covariance has no square root in
    ``mode`` (as :func:`_predict_range`)."""
    n = 5
    joint = np.zeros((n, n))
    mean = np.empty(n)
    p = unit.shape[0]
    points = np.empty((p, n))
    dev = np.empty((p, n))
    y = np.empty((p, 2))
    dy = np.empty((p, 2))
    z_mean = np.empty(2)
    z_cov = np.empty((2, 2))
    cross = np.empty((n, 2))
    jac = np.empty((2, n))
    low = np.zeros((n, n))
    columns, counts = unit_support(unit)
    for i in range(lo, hi):
        mean[:3] = poses[i]
        mean[3:] = means[i]
        joint[:3, :3] = pose_covs[i]
        joint[3:, 3:] = covs[i]
        if mode == SQRT_NONE:
            z_mean[0], z_mean[1] = range_bearing(mean[0], mean[1], mean[2], mean[3], mean[4])
            z_mean[1] = wrap(z_mean[1])
            range_bearing_jacobian(mean[0], mean[1], mean[3], mean[4], jac)
            linear_moments(joint, jac, cross, z_cov)
        else:
            if not (cholesky(joint, low) if mode == SQRT_CHOLESKY else eigen_sqrt(joint, low)):
                return False
            sparse_offsets(low, unit, columns, counts, mean, points, dev)
            for j in range(p):
                y[j, 0], y[j, 1] = range_bearing(points[j, 0], points[j, 1], points[j, 2], points[j, 3], points[j, 4])
            point_moments(y, wm, wc, 1, z_mean, dy, z_cov)
            point_cross(points, wm, wc, dev, dy, symmetric, cross)
        loglik[i] = kalman(mean, joint, cross, z_mean, z_cov, z, noise, 3, out_poses[i], out_covs[i])
        out_poses[i, 2] = wrap(out_poses[i, 2])
    return True


def _proposal_update(poses, pose_covs, means, covs, z, noise, unit, wm, wc, symmetric, linear, threads):
    """Seed Eqs. 6-8 over the joint [s; mu] (n = 5) for each particle; returns (poses, pose_covs, Eq. 9 log
    terms, ok). ``threads``: how many of numba's threads the parallel variant splits the particles over."""
    n_particles = poses.shape[0]
    out_poses = np.empty((n_particles, 3))
    out_covs = np.empty((n_particles, 3, 3))
    loglik = np.empty(n_particles)
    if not (all_finite(poses) and all_finite(pose_covs) and all_finite(means) and all_finite(covs)):
        return out_poses, out_covs, loglik, False
    mode = SQRT_NONE if linear else SQRT_CHOLESKY
    n_ranges, size = chunks(n_particles, threads)
    done = np.zeros(n_ranges, dtype=np.bool_)
    for c in prange(n_ranges):
        done[c] = _proposal_update_range(c * size, min(n_particles, (c + 1) * size), poses, pose_covs, means, covs,
                                         z, noise, unit, wm, wc, symmetric, mode, out_poses, out_covs,
                                         loglik)  # fmt: skip
    if done.all():
        return out_poses, out_covs, loglik, True
    for c in prange(n_ranges):  # the batch rule's eigendecomposition of every joint covariance
        done[c] = _proposal_update_range(c * size, min(n_particles, (c + 1) * size), poses, pose_covs, means, covs,
                                         z, noise, unit, wm, wc, symmetric, SQRT_EIGEN, out_poses, out_covs,
                                         loglik)  # fmt: skip
    return out_poses, out_covs, loglik, done.all()


proposal_update, proposal_update_parallel = compiled_twice(_proposal_update)


@njit(cache=True)
def _landmark_update_range(lo, hi, poses, means, covs, z, noise, unit, wm, wc, symmetric, mode, out_means, out_covs,
                           loglik):  # fmt: skip
    """Particles lo .. hi - 1 of :func:`landmark_update`; False when a covariance has no square root in ``mode``
    (as :func:`_predict_range`)."""
    p = unit.shape[0]
    points = np.empty((p, 2))
    dev = np.empty((p, 2))
    y = np.empty((p, 2))
    dy = np.empty((p, 2))
    z_mean = np.empty(2)
    z_cov = np.empty((2, 2))
    cross = np.empty((2, 2))
    jac = np.empty((2, 5))
    low = np.zeros((2, 2))
    columns, counts = unit_support(unit)
    for i in range(lo, hi):
        x, yy, phi = poses[i, 0], poses[i, 1], poses[i, 2]
        mean, sigma = means[i], covs[i]
        if mode == SQRT_NONE:
            z_mean[0], z_mean[1] = range_bearing(x, yy, phi, mean[0], mean[1])
            z_mean[1] = wrap(z_mean[1])
            range_bearing_jacobian(x, yy, mean[0], mean[1], jac)
            for r in range(2):
                for m in range(2):
                    cross[r, m] = sigma[r, 0] * jac[m, 3] + sigma[r, 1] * jac[m, 4]
            for a in range(2):
                for b in range(2):
                    z_cov[a, b] = jac[a, 3] * cross[0, b] + jac[a, 4] * cross[1, b]
            sym = 0.5 * (z_cov[0, 1] + z_cov[1, 0])
            z_cov[0, 1] = z_cov[1, 0] = sym
        else:
            if not (cholesky(sigma, low) if mode == SQRT_CHOLESKY else eigen_sqrt(sigma, low)):
                return False
            sparse_offsets(low, unit, columns, counts, mean, points, dev)
            for j in range(p):
                y[j, 0], y[j, 1] = range_bearing(x, yy, phi, points[j, 0], points[j, 1])
            point_moments(y, wm, wc, 1, z_mean, dy, z_cov)
            point_cross(points, wm, wc, dev, dy, symmetric, cross)
        loglik[i] = kalman(mean, sigma, cross, z_mean, z_cov, z, noise, 2, out_means[i], out_covs[i])
    return True


def _landmark_update(poses, means, covs, z, noise, unit, wm, wc, symmetric, linear, threads):
    """Seed Eqs. 10-12 at each particle's pose; returns (means, covs, log N(z; z_hat, P_zz), ok).
    ``threads``: how many of numba's threads the parallel variant splits the particles over."""
    n_particles = poses.shape[0]
    out_means = np.empty((n_particles, 2))
    out_covs = np.empty((n_particles, 2, 2))
    loglik = np.empty(n_particles)
    if not (all_finite(poses) and all_finite(means) and all_finite(covs)):
        return out_means, out_covs, loglik, False
    mode = SQRT_NONE if linear else SQRT_CHOLESKY
    n_ranges, size = chunks(n_particles, threads)
    done = np.zeros(n_ranges, dtype=np.bool_)
    for c in prange(n_ranges):
        done[c] = _landmark_update_range(c * size, min(n_particles, (c + 1) * size), poses, means, covs, z, noise,
                                         unit, wm, wc, symmetric, mode, out_means, out_covs, loglik)  # fmt: skip
    if done.all():
        return out_means, out_covs, loglik, True
    for c in prange(n_ranges):  # the batch rule's eigendecomposition of every covariance
        done[c] = _landmark_update_range(c * size, min(n_particles, (c + 1) * size), poses, means, covs, z, noise,
                                         unit, wm, wc, symmetric, SQRT_EIGEN, out_means, out_covs, loglik)  # fmt: skip
    return out_means, out_covs, loglik, done.all()


landmark_update, landmark_update_parallel = compiled_twice(_landmark_update)


@njit(cache=True)
def landmark_init(poses, z, noise, unit, wm, wc, linear):
    """Seed Eq. 13: N(z, R) through h^-1 at each pose; returns (means (N, 2), covs (N, 2, 2), ok)."""
    n_particles = poses.shape[0]
    out_means = np.empty((n_particles, 2))
    out_covs = np.empty((n_particles, 2, 2))
    if not (all_finite(poses) and all_finite(z)):
        return out_means, out_covs, False
    p = unit.shape[0]
    points = np.empty((p, 2))
    dev = np.empty((p, 2))
    y = np.empty((p, 2))
    dy = np.empty((p, 2))
    jac = np.empty((2, 2))
    if not linear:
        lows = np.zeros((1, 2, 2))
        if not batch_sqrt(noise.reshape((1, 2, 2)), lows):
            return out_means, out_covs, False
        offsets(lows[0], unit, z, points, dev)
    for i in range(n_particles):
        x, yy, phi = poses[i, 0], poses[i, 1], poses[i, 2]
        if linear:
            a = phi + z[1]
            c, s, r = math.cos(a), math.sin(a), z[0]
            out_means[i, 0] = x + r * c
            out_means[i, 1] = yy + r * s
            jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1] = c, -r * s, s, r * c
            for u in range(2):
                for v in range(2):
                    acc = 0.0
                    for k in range(2):
                        acc += jac[u, k] * (noise[k, 0] * jac[v, 0] + noise[k, 1] * jac[v, 1])
                    out_covs[i, u, v] = acc
            sym = 0.5 * (out_covs[i, 0, 1] + out_covs[i, 1, 0])
            out_covs[i, 0, 1] = out_covs[i, 1, 0] = sym
            continue
        for j in range(p):
            a = phi + points[j, 1]
            y[j, 0] = x + points[j, 0] * math.cos(a)
            y[j, 1] = yy + points[j, 0] * math.sin(a)
        point_moments(y, wm, wc, -1, out_means[i], dy, out_covs[i])
    return out_means, out_covs, True


@njit(cache=True)
def motion_sample(poses, normals, control_sqrt, scale, control, dt, model, params):
    """FastSLAM 1.0: each particle moved with its own control u + scale Q^1/2 w_i (``normals`` w_i, (N, 2))."""
    n_particles = poses.shape[0]
    out = np.empty((n_particles, 3))
    for i in range(n_particles):
        w0, w1 = normals[i, 0], normals[i, 1]
        v = control[0] + scale * (w0 * control_sqrt[0, 0] + w1 * control_sqrt[0, 1])
        g = control[1] + scale * (w0 * control_sqrt[1, 0] + w1 * control_sqrt[1, 1])
        out[i, 0], out[i, 1], out[i, 2] = motion(model, params, poses[i, 0], poses[i, 1], poses[i, 2], v, g, dt)
    return out
