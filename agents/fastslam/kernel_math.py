"""The compiled building blocks of :mod:`agents.fastslam.kernels`, one particle at a time.

Each mirrors a numpy function with the same operation order where that is
cheap to keep: angle wrapping (:func:`agents.gwi.wrap_angle`), the batched
square root (:func:`agents.gwi.psd_sqrt`), the motion models and their
Jacobians (:mod:`agents.models`), the range-bearing model, the weighted-point
moments (:func:`agents.gwi.rules.point_transform`) and the Kalman update
(:func:`agents.gwi.gaussian.kalman_update`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "BICYCLE",
    "TRUCK",
    "UNICYCLE",
    "all_finite",
    "all_zero",
    "batch_sqrt",
    "block_cholesky",
    "cholesky",
    "deviations",
    "kalman",
    "linear_moments",
    "motion",
    "motion_jacobian",
    "motion_linearised",
    "offsets",
    "point_cross",
    "point_moments",
    "range_bearing",
    "range_bearing_jacobian",
    "wrap",
]

BICYCLE, UNICYCLE, TRUCK = 0, 1, 2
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
def batch_sqrt(mats: np.ndarray, lows: np.ndarray) -> bool:
    """agents.gwi.psd_sqrt's batch rule: the Cholesky factor of every matrix when all are positive definite,
    else V sqrt(Lambda) of every matrix; False when one is indefinite (the numpy code repairs and counts it)."""
    n_batch, n = mats.shape[0], mats.shape[1]
    for i in range(n_batch):
        if not cholesky(mats[i], lows[i]):
            break
    else:
        return True
    sym = np.empty((n, n))
    for i in range(n_batch):
        scale = 0.0
        for r in range(n):
            scale = max(scale, abs(mats[i, r, r]))
            for c in range(n):
                sym[r, c] = 0.5 * (mats[i, r, c] + mats[i, c, r])
        values, vectors = np.linalg.eigh(sym)
        if values[0] / max(scale, _TINY) < -_NEGATIVE_TOL:
            return False
        for c in range(n):
            root = math.sqrt(max(values[c], 0.0))
            for r in range(n):
                lows[i, r, c] = vectors[r, c] * root
    return True


@njit(cache=True)
def block_cholesky(pose_covs: np.ndarray, control_cov: np.ndarray, lows: np.ndarray) -> bool:
    """The Cholesky factors of blockdiag(P_i, Q') (N, n, n) from those of the blocks (the same numbers: the
    factor of a block-diagonal matrix is block-diagonal); False when some block is not positive definite."""
    n_batch, c_dim = pose_covs.shape[0], control_cov.shape[0]
    control_low = np.zeros((c_dim, c_dim))
    if not cholesky(control_cov, control_low):
        return False
    for i in range(n_batch):
        if not cholesky(pose_covs[i], lows[i, :3, :3]):
            return False
        lows[i, 3:, 3:] = control_low
    return True


@njit(cache=True, inline="always")
def motion(model: int, params: np.ndarray, x: float, y: float, phi: float, v: float, g: float, dt: float):
    """One motion step of ``model`` (see the module docstring); the same operation order as agents.models."""
    if model == BICYCLE:
        direction = g + phi
        step = v * dt
        turned = wrap(phi + step * math.sin(g) / params[0])
        return x + step * math.cos(direction), y + step * math.sin(direction), turned
    if model == UNICYCLE:
        return x + v * dt * math.cos(phi), y + v * dt * math.sin(phi), wrap(phi + g * dt)
    wheelbase, offset, a, b = params[0], params[1], params[2], params[3]
    tan_g = math.tan(g)
    vc = v / (1.0 - tan_g * offset / wheelbase)
    c, s = math.cos(phi), math.sin(phi)
    turn = vc / wheelbase * tan_g
    return (
        x + dt * (vc * c - turn * (a * s + b * c)),
        y + dt * (vc * s + turn * (a * c - b * s)),
        wrap(phi + dt * turn),
    )


@njit(cache=True, inline="always")
def _bicycle_jacobian(c: float, s: float, sin_g: float, v: float, g: float, dt: float, wheelbase: float,
                      jac: np.ndarray) -> None:  # fmt: skip
    """The bicycle's entries of d pose' / d [pose; control] from cos and sin of G + phi and sin G."""
    jac[0, 2] = -v * dt * s
    jac[1, 2] = v * dt * c
    jac[0, 3] = dt * c
    jac[0, 4] = -v * dt * s
    jac[1, 3] = dt * s
    jac[1, 4] = v * dt * c
    jac[2, 3] = dt * sin_g / wheelbase
    jac[2, 4] = v * dt * math.cos(g) / wheelbase


@njit(cache=True)
def motion_jacobian(model: int, params: np.ndarray, phi: float, v: float, g: float, dt: float, jac: np.ndarray):
    """d pose' / d [pose; control] (3, 5) into ``jac`` (agents.models' Jacobians)."""
    jac[:, :] = 0.0
    jac[0, 0] = jac[1, 1] = jac[2, 2] = 1.0
    if model == BICYCLE:
        a = g + phi
        _bicycle_jacobian(math.cos(a), math.sin(a), math.sin(g), v, g, dt, params[0], jac)
    elif model == UNICYCLE:
        c, s = math.cos(phi), math.sin(phi)
        jac[0, 2] = -v * dt * s
        jac[1, 2] = v * dt * c
        jac[0, 3] = dt * c
        jac[1, 3] = dt * s
        jac[2, 4] = dt
    else:
        wheelbase, offset, a, b = params[0], params[1], params[2], params[3]
        tan_g = math.tan(g)
        vc = v / (1.0 - tan_g * offset / wheelbase)
        c, s = math.cos(phi), math.sin(phi)
        turn = vc / wheelbase * tan_g
        jac[0, 2] = dt * (-vc * s - turn * (a * c - b * s))
        jac[1, 2] = dt * (vc * c + turn * (-a * s - b * c))
        denom = 1.0 - tan_g * offset / wheelbase
        sec2 = 1.0 + tan_g**2
        dvc = (1.0 / denom, v * (offset / wheelbase) * sec2 / denom**2)
        dturn = (dvc[0] * tan_g / wheelbase, (dvc[1] * tan_g + vc * sec2) / wheelbase)
        for j in range(2):
            jac[0, 3 + j] = dt * (dvc[j] * c - dturn[j] * (a * s + b * c))
            jac[1, 3 + j] = dt * (dvc[j] * s + dturn[j] * (a * c - b * s))
            jac[2, 3 + j] = dt * dturn[j]


@njit(cache=True, inline="always")
def range_bearing(x: float, y: float, phi: float, mx: float, my: float):
    dx = mx - x
    dy = my - y
    return math.sqrt(dx * dx + dy * dy), wrap(math.atan2(dy, dx) - phi)


@njit(cache=True)
def range_bearing_jacobian(x: float, y: float, mx: float, my: float, jac: np.ndarray) -> None:
    """[Hs, Hm] (2, 5) into ``jac``."""
    dx = mx - x
    dy = my - y
    d2 = dx * dx + dy * dy
    d = math.sqrt(d2)
    jac[0, 3], jac[0, 4] = dx / d, dy / d
    jac[1, 3], jac[1, 4] = -dy / d2, dx / d2
    jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1] = -jac[0, 3], -jac[0, 4], -jac[1, 3], -jac[1, 4]
    jac[0, 2], jac[1, 2] = 0.0, -1.0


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
def motion_linearised(model: int, params: np.ndarray, x: float, y: float, phi: float, v: float, g: float, dt: float,
                      jac: np.ndarray):  # fmt: skip
    """:func:`motion` and :func:`motion_jacobian` at one point, the bicycle's shared sines and cosines taken once
    (the same values, so the same bits)."""
    if model != BICYCLE:
        motion_jacobian(model, params, phi, v, g, dt, jac)
        return motion(model, params, x, y, phi, v, g, dt)
    wheelbase = params[0]
    direction = g + phi
    c, s, sin_g = math.cos(direction), math.sin(direction), math.sin(g)
    step = v * dt
    jac[:, :] = 0.0
    jac[0, 0] = jac[1, 1] = jac[2, 2] = 1.0
    _bicycle_jacobian(c, s, sin_g, v, g, dt, wheelbase, jac)
    return x + step * c, y + step * s, wrap(phi + step * sin_g / wheelbase)
