"""The compiled building blocks of :mod:`agents.fastslam.kernels`, one particle at a time.

Each mirrors a numpy function with the same operation order where that is
cheap to keep: angle wrapping (:func:`agents.gwi.wrap_angle`), the batched
square root (:func:`agents.gwi.psd_sqrt`), the weighted-point moments
(:func:`agents.gwi.rules.point_transform`) and the Kalman update
(:func:`agents.gwi.gaussian.kalman_update`). The models are in
:mod:`agents.fastslam.kernel_models`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "all_finite",
    "all_zero",
    "batch_sqrt",
    "cholesky",
    "deviations",
    "eigen_sqrt",
    "kalman",
    "linear_moments",
    "offsets",
    "point_cross",
    "point_moments",
    "pose_mean",
    "sparse_offsets",
    "unit_support",
    "wrap",
]

_TWO_PI = 2.0 * math.pi
_LOG_2PI = math.log(2.0 * math.pi)
_TINY = float(np.finfo(np.float64).tiny)
#: agents.gwi.sqrt's threshold: eigenvalues above -this fraction of the largest diagonal entry are rounding
_NEGATIVE_TOL = 1e-9


@njit(cache=True, inline="always")
def wrap(angle: float) -> float:
    return angle - _TWO_PI * math.floor((angle + math.pi) / _TWO_PI)


@njit(cache=True)
def cholesky(a: np.ndarray, out: np.ndarray) -> bool:
    """Lower Cholesky factor of the symmetric ``a`` (n, n) into ``out``; False if not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= out[i, k] * out[j, k]
            out[i, j] = t / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit(cache=True)
def all_finite(a: np.ndarray) -> bool:
    """True when every entry of ``a`` is finite (a kernel that meets a NaN leaves the call to numpy, which
    raises the clear error instead of letting the NaN travel on)."""
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def all_zero(a: np.ndarray) -> bool:
    for v in a.ravel():
        if v != 0.0:
            return False
    return True


@njit(cache=True)
def eigen_sqrt(mat: np.ndarray, low: np.ndarray) -> bool:
    """V sqrt(Lambda) of the symmetric part of ``mat`` (n, n) into ``low``: agents.gwi.psd_sqrt's square root
    of a matrix that is not positive definite; False when it is indefinite beyond rounding (numpy repairs it)."""
    n = mat.shape[0]
    sym = np.empty((n, n))
    scale = 0.0
    for r in range(n):
        scale = max(scale, abs(mat[r, r]))
        for c in range(n):
            sym[r, c] = 0.5 * (mat[r, c] + mat[c, r])
    values, vectors = np.linalg.eigh(sym)
    if values[0] / max(scale, _TINY) < -_NEGATIVE_TOL:
        return False
    for c in range(n):
        root = math.sqrt(max(values[c], 0.0))
        for r in range(n):
            low[r, c] = vectors[r, c] * root
    return True


@njit(cache=True)
def batch_sqrt(mats: np.ndarray, lows: np.ndarray) -> bool:
    """agents.gwi.psd_sqrt's batch rule: the Cholesky factor of every matrix when all are positive definite,
    else V sqrt(Lambda) of every matrix; False when one is indefinite (the numpy code repairs and counts it)."""
    n_batch = mats.shape[0]
    for i in range(n_batch):
        if not cholesky(mats[i], lows[i]):
            break
    else:
        return True
    for i in range(n_batch):
        if not eigen_sqrt(mats[i], lows[i]):
            return False
    return True


@njit(cache=True)
def point_moments(y: np.ndarray, wm: np.ndarray, wc: np.ndarray, angle: int, y_mean: np.ndarray, dy: np.ndarray,
                   cov: np.ndarray) -> None:  # fmt: skip
    """agents.gwi.rules.point_transform's mean and covariance of the images ``y`` (p, m); ``angle`` is the
    angle output (-1 for none): its mean is taken relative to the first point and wrapped."""
    p, m = y.shape
    if angle >= 0:
        for d in range(m):
            for j in range(p):
                dy[j, d] = y[j, d] - y[0, d]
        for j in range(p):
            dy[j, angle] = wrap(dy[j, angle])
        for d in range(m):
            shift = 0.0
            for j in range(p):
                shift += wm[j] * dy[j, d]
            y_mean[d] = y[0, d] + shift
            for j in range(p):
                dy[j, d] -= shift
        y_mean[angle] = wrap(y_mean[angle])
        for j in range(p):
            dy[j, angle] = wrap(dy[j, angle])
    else:
        for d in range(m):
            acc = 0.0
            for j in range(p):
                acc += wm[j] * y[j, d]
            y_mean[d] = acc
            for j in range(p):
                dy[j, d] = y[j, d] - acc
    for a in range(m):
        for b in range(m):
            acc = 0.0
            for j in range(p):
                acc += wc[j] * dy[j, a] * dy[j, b]
            cov[a, b] = acc
    for a in range(m):
        for b in range(a + 1, m):
            sym = 0.5 * (cov[a, b] + cov[b, a])
            cov[a, b] = sym
            cov[b, a] = sym


@njit(cache=True)
def offsets(low: np.ndarray, unit: np.ndarray, mean: np.ndarray, points: np.ndarray, dev: np.ndarray) -> None:
    """Points mean + S xi_j (p, n) and their offsets S xi_j."""
    p, n = unit.shape
    for j in range(p):
        for r in range(n):
            acc = 0.0
            for c in range(n):
                acc += low[r, c] * unit[j, c]
            dev[j, r] = acc
            points[j, r] = mean[r] + acc


@njit(cache=True)
def unit_support(unit: np.ndarray):
    """The columns where each unit point xi_j (p, n) is not zero, (p, n) (the first ``counts[j]`` of row j) and
    their counts (p,): the axis-aligned rules (UT, cubature) have one per point."""
    p, n = unit.shape
    columns = np.zeros((p, n), dtype=np.int64)
    counts = np.zeros(p, dtype=np.int64)
    for j in range(p):
        for c in range(n):
            if unit[j, c] != 0.0:
                columns[j, counts[j]] = c
                counts[j] += 1
    return columns, counts


@njit(cache=True)
def sparse_offsets(low: np.ndarray, unit: np.ndarray, columns: np.ndarray, counts: np.ndarray, mean: np.ndarray,
                   points: np.ndarray, dev: np.ndarray) -> None:  # fmt: skip
    """:func:`offsets` over the nonzero entries of each xi_j (:func:`unit_support`): the same sums, as a zero
    entry adds only a signed zero, with n times fewer products for an axis-aligned rule."""
    p, n = unit.shape
    for j in range(p):
        for r in range(n):
            acc = 0.0
            for k in range(counts[j]):
                c = columns[j, k]
                acc += low[r, c] * unit[j, c]
            dev[j, r] = acc
            points[j, r] = mean[r] + acc


@njit(cache=True)
def deviations(points: np.ndarray, wm: np.ndarray, dev: np.ndarray) -> None:
    """points - sum_j wm_j points_j, for rules whose weighted offsets do not cancel."""
    p, n = points.shape
    for r in range(n):
        centre = 0.0
        for j in range(p):
            centre += wm[j] * points[j, r]
        for j in range(p):
            dev[j, r] = points[j, r] - centre


@njit(cache=True)
def kalman(prior_mean, prior_cov, cross, z_mean, z_cov, z, noise, state_dim, out_mean, out_cov) -> float:
    """agents.gwi.gaussian.kalman_update for one particle (bearing = component 1); returns log N(z; z_hat, P_zz)."""
    a = z_cov[0, 0] + noise[0, 0]
    b = z_cov[0, 1] + noise[0, 1]
    c = z_cov[1, 0] + noise[1, 0]
    d = z_cov[1, 1] + noise[1, 1]
    det = a * d - b * c
    inv00, inv01, inv10, inv11 = d / det, -b / det, -c / det, a / det
    e0 = z[0] - z_mean[0]
    e1 = wrap(z[1] - z_mean[1])
    for r in range(state_dim):
        g0 = cross[r, 0] * inv00 + cross[r, 1] * inv10
        g1 = cross[r, 0] * inv01 + cross[r, 1] * inv11
        out_mean[r] = prior_mean[r] + (g0 * e0 + g1 * e1)
        for s in range(state_dim):
            out_cov[r, s] = prior_cov[r, s] - (g0 * cross[s, 0] + g1 * cross[s, 1])
    for r in range(state_dim):
        for s in range(r + 1, state_dim):
            sym = 0.5 * (out_cov[r, s] + out_cov[s, r])
            out_cov[r, s] = sym
            out_cov[s, r] = sym
    det_sym = a * d - b * b
    d2 = (d * e0 * e0 - 2.0 * b * e0 * e1 + a * e1 * e1) / det_sym
    return -0.5 * (d2 + math.log(det_sym)) - _LOG_2PI


@njit(cache=True)
def linear_moments(cov: np.ndarray, jac: np.ndarray, cross: np.ndarray, out_cov: np.ndarray) -> None:
    """agents.gwi.Linearization's moments: cross = P J^T (n, m) and out_cov = sym(J cross) (m, m)."""
    n, m = cov.shape[0], jac.shape[0]
    for a in range(n):
        for b in range(m):
            acc = 0.0
            for k in range(n):
                acc += cov[a, k] * jac[b, k]
            cross[a, b] = acc
    for a in range(m):
        for b in range(m):
            acc = 0.0
            for k in range(n):
                acc += jac[a, k] * cross[k, b]
            out_cov[a, b] = acc
    for a in range(m):
        for b in range(a + 1, m):
            sym = 0.5 * (out_cov[a, b] + out_cov[b, a])
            out_cov[a, b] = sym
            out_cov[b, a] = sym


@njit(cache=True)
def point_cross(
    points: np.ndarray,
    wm: np.ndarray,
    wc: np.ndarray,
    dev: np.ndarray,
    dy: np.ndarray,
    symmetric: bool,
    cross: np.ndarray,
) -> None:
    """cross = sum_j wc_j (x_j - x_mean)(y_j - y_mean)^T (n, m) from the offsets ``dev`` (p, n) of a symmetric
    rule, or from the points' own weighted mean otherwise (point_transform's ``deviations``)."""
    if not symmetric:
        deviations(points, wm, dev)
    p, n = dev.shape
    for r in range(n):
        for m in range(dy.shape[1]):
            acc = 0.0
            for j in range(p):
                acc += dev[j, r] * (wc[j] * dy[j, m])
            cross[r, m] = acc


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
