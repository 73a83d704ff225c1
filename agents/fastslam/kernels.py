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

The kernels compile once per machine into numba's on-disk cache
(``__pycache__``). That cache does not notice a change in the functions a
kernel calls from :mod:`agents.fastslam.kernel_math`: after editing that module,
delete ``agents/fastslam/__pycache__`` (a fresh install compiles anew).

Motion models are numbered: 0 the bicycle, 1 the unicycle, 2 the Victoria Park
truck; ``params`` holds (wheelbase L, encoder offset H, laser a, laser b) [m]
(only L for the bicycle).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.fastslam.kernel_math import (
    BICYCLE,
    TRUCK,
    UNICYCLE,
    all_finite,
    all_zero,
    batch_sqrt,
    block_cholesky,
    kalman,
    linear_moments,
    motion,
    motion_linearised,
    offsets,
    point_cross,
    point_moments,
    range_bearing,
    range_bearing_jacobian,
    wrap,
)

__all__ = [
    "BICYCLE",
    "TRUCK",
    "UNICYCLE",
    "landmark_init",
    "landmark_update",
    "motion_sample",
    "pose_mean",
    "predict_moments",
    "proposal_update",
]


@njit(cache=True)
def predict_moments(poses, covs, control, control_cov, dt, model, params, unit, wm, wc, symmetric, linear,
                    zero_pose_block):  # fmt: skip
    """Seed Eqs. 4-5 for every particle: the rule's moments of f([s; u]) over N([s_i; u], blockdiag(P_i, Q')).

    Returns (poses (N, 3), covs (N, 3, 3), ok); ``ok`` is False when some
    augmented covariance is not positive definite (the caller then runs numpy),
    except that with ``zero_pose_block`` (a rule whose point set does not
    change when the square root's columns are permuted or negated, and a
    diagonal Q') a pose covariance that is exactly zero is taken as such.
    """
    n_particles = poses.shape[0]
    c_dim = control.shape[0]
    n = 3 + c_dim
    out_poses = np.empty((n_particles, 3))
    out_covs = np.empty((n_particles, 3, 3))
    if not (all_finite(poses) and all_finite(covs) and all_finite(control) and all_finite(control_cov)):
        return out_poses, out_covs, False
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
    lows = np.zeros((0 if linear else n_particles, n, n))
    if not linear:
        for k in range(c_dim):
            for m in range(c_dim):
                if k != m and control_cov[k, m] != 0.0:
                    zero_pose_block = False
        if zero_pose_block and all_zero(covs):
            # right after sampling every P_i = 0: numpy's eigendecomposition gives S = [0, +-sqrt(Q')] with
            # the columns in another order and sign, the same point set for a rule that treats axes alike
            for i in range(n_particles):
                for k in range(c_dim):
                    lows[i, 3 + k, 3 + k] = math.sqrt(control_cov[k, k])
        elif not block_cholesky(covs, control_cov, lows):
            augs = np.zeros((n_particles, n, n))
            for i in range(n_particles):
                augs[i, :3, :3] = covs[i]
                augs[i, 3:, 3:] = control_cov
            if not batch_sqrt(augs, lows):
                return out_poses, out_covs, False
    for i in range(n_particles):
        mean[:3] = poses[i]
        aug[:3, :3] = covs[i]
        if linear:
            x, yy, phi = motion_linearised(model, params, mean[0], mean[1], mean[2], control[0], control[1], dt, jac)
            out_poses[i, 0], out_poses[i, 1], out_poses[i, 2] = x, yy, wrap(phi)
            linear_moments(aug, jac, cross, out_covs[i])
            continue
        offsets(lows[i], unit, mean, points, dev)
        for j in range(p):
            y[j, 0], y[j, 1], y[j, 2] = motion(
                model, params, points[j, 0], points[j, 1], points[j, 2], points[j, 3], points[j, 4], dt
            )
        point_moments(y, wm, wc, 2, out_poses[i], dy, out_covs[i])
    return out_poses, out_covs, True


@njit(cache=True)
def proposal_update(poses, pose_covs, means, covs, z, noise, unit, wm, wc, symmetric, linear):
    """Seed Eqs. 6-8 over the joint [s; mu] (n = 5) for each particle; returns (poses, pose_covs, Eq. 9 log
    terms, ok)."""
    n_particles = poses.shape[0]
    n = 5
    out_poses = np.empty((n_particles, 3))
    out_covs = np.empty((n_particles, 3, 3))
    loglik = np.empty(n_particles)
    if not (all_finite(poses) and all_finite(pose_covs) and all_finite(means) and all_finite(covs)):
        return out_poses, out_covs, loglik, False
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
    lows = np.zeros((0 if linear else n_particles, n, n))
    if not linear:
        joints = np.zeros((n_particles, n, n))
        for i in range(n_particles):
            joints[i, :3, :3] = pose_covs[i]
            joints[i, 3:, 3:] = covs[i]
        if not batch_sqrt(joints, lows):
            return out_poses, out_covs, loglik, False
    for i in range(n_particles):
        mean[:3] = poses[i]
        mean[3:] = means[i]
        joint[:3, :3] = pose_covs[i]
        joint[3:, 3:] = covs[i]
        if linear:
            z_mean[0], z_mean[1] = range_bearing(mean[0], mean[1], mean[2], mean[3], mean[4])
            z_mean[1] = wrap(z_mean[1])
            range_bearing_jacobian(mean[0], mean[1], mean[3], mean[4], jac)
            linear_moments(joint, jac, cross, z_cov)
        else:
            offsets(lows[i], unit, mean, points, dev)
            for j in range(p):
                y[j, 0], y[j, 1] = range_bearing(points[j, 0], points[j, 1], points[j, 2], points[j, 3], points[j, 4])
            point_moments(y, wm, wc, 1, z_mean, dy, z_cov)
            point_cross(points, wm, wc, dev, dy, symmetric, cross)
        loglik[i] = kalman(mean, joint, cross, z_mean, z_cov, z, noise, 3, out_poses[i], out_covs[i])
        out_poses[i, 2] = wrap(out_poses[i, 2])
    return out_poses, out_covs, loglik, True


@njit(cache=True)
def landmark_update(poses, means, covs, z, noise, unit, wm, wc, symmetric, linear):
    """Seed Eqs. 10-12 at each particle's pose; returns (means, covs, log N(z; z_hat, P_zz), ok)."""
    n_particles = poses.shape[0]
    out_means = np.empty((n_particles, 2))
    out_covs = np.empty((n_particles, 2, 2))
    loglik = np.empty(n_particles)
    if not (all_finite(poses) and all_finite(means) and all_finite(covs)):
        return out_means, out_covs, loglik, False
    p = unit.shape[0]
    points = np.empty((p, 2))
    dev = np.empty((p, 2))
    y = np.empty((p, 2))
    dy = np.empty((p, 2))
    z_mean = np.empty(2)
    z_cov = np.empty((2, 2))
    cross = np.empty((2, 2))
    jac = np.empty((2, 5))
    lows = np.zeros((0 if linear else n_particles, 2, 2))
    if not linear and not batch_sqrt(covs, lows):
        return out_means, out_covs, loglik, False
    for i in range(n_particles):
        x, yy, phi = poses[i, 0], poses[i, 1], poses[i, 2]
        mean, sigma = means[i], covs[i]
        if linear:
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
            offsets(lows[i], unit, mean, points, dev)
            for j in range(p):
                y[j, 0], y[j, 1] = range_bearing(x, yy, phi, points[j, 0], points[j, 1])
            point_moments(y, wm, wc, 1, z_mean, dy, z_cov)
            point_cross(points, wm, wc, dev, dy, symmetric, cross)
        loglik[i] = kalman(mean, sigma, cross, z_mean, z_cov, z, noise, 2, out_means[i], out_covs[i])
    return out_means, out_covs, loglik, True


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


@njit(cache=True)
def pose_mean(poses, weights):
    """Weighted mean pose (3,): (x, y) and the circular mean heading."""
    x = y = s = c = 0.0
    for i in range(poses.shape[0]):
        w = weights[i]
        x += w * poses[i, 0]
        y += w * poses[i, 1]
        s += w * math.sin(poses[i, 2])
        c += w * math.cos(poses[i, 2])
    out = np.empty(3)
    out[0], out[1], out[2] = x, y, math.atan2(s, c)
    return out
