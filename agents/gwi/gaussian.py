"""Gaussian helpers written once: the 2-D density and distance, and the Kalman update after a rule.

Every 2-D innovation covariance here includes R, which is positive definite,
so the closed-form 2 x 2 inverse and determinant never meet a singular matrix.
General covariances go through a Cholesky factor (:func:`gaussian_loglik`), and
ones that may be singular through their eigendecomposition (:func:`psd_eigen`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.gwi.angles import wrap_angle
from agents.gwi.rules import Moments

__all__ = [
    "LOG_2PI",
    "KalmanStep",
    "gaussian_loglik",
    "gaussian_loglik_2d",
    "inverse_2x2",
    "kalman_update",
    "loglik_from_mahalanobis_2d",
    "mahalanobis_2d",
    "psd_eigen",
    "psd_pseudo_inverse",
    "wrapped_difference",
]

LOG_2PI = math.log(2.0 * math.pi)


def inverse_2x2(cov: np.ndarray) -> np.ndarray:
    """Inverse of 2 x 2 matrices (..., 2, 2) in closed form (for covariances that include R)."""
    a, b, c, d = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 0], cov[..., 1, 1]
    det = a * d - b * c
    out = np.empty_like(cov)
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = d / det, -b / det, -c / det, a / det
    return out


def psd_eigen(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues (..., n), eigenvectors (..., n, n) of symmetric positive semi-definite matrices
    (..., n, n), symmetrised first, and where the eigenvalues carry spread (above 1e-12 of the largest):
    the directions a pseudo-inverse keeps, so that a singular covariance is never inverted."""
    values, vectors = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    return values, vectors, values > 1e-12 * np.maximum(values[..., -1:], 1e-300)


def psd_pseudo_inverse(cov: np.ndarray) -> np.ndarray:
    """P^+ of symmetric positive semi-definite matrices (..., n, n): directions without spread left out
    (:func:`psd_eigen`)."""
    values, vectors, keep = psd_eigen(cov)
    inverse = np.where(keep, 1.0 / np.where(keep, values, 1.0), 0.0)
    return (vectors * inverse[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def mahalanobis_2d(innovation: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances d^2 = e^T S^-1 e and determinants det S, for (..., 2) and (..., 2, 2).

    The closed form of a symmetric S = [[a, b], [b, d]]: d^2 = (d x^2 - 2 b x y + a y^2) / (a d - b^2).
    """
    a, b, d = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = a * d - b * b
    x, y = innovation[..., 0], innovation[..., 1]
    return (d * x * x - 2.0 * b * x * y + a * y * y) / det, det


def gaussian_loglik_2d(innovation: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """log N(innovation; 0, cov) for 2-D innovations (..., 2) and positive definite covs (..., 2, 2)."""
    return loglik_from_mahalanobis_2d(*mahalanobis_2d(innovation, cov))


def loglik_from_mahalanobis_2d(d2: np.ndarray, det: np.ndarray) -> np.ndarray:
    """log N from a 2-D squared Mahalanobis distance and the covariance's determinant."""
    return -0.5 * (d2 + np.log(det)) - LOG_2PI


def gaussian_loglik(x: np.ndarray, mean: np.ndarray, cov: np.ndarray, angle_dims: Sequence[int] = ()) -> np.ndarray:
    """log N(x; mean, cov) for batches (N, n), (N, n, n) through a Cholesky factor.

    Raises ``numpy.linalg.LinAlgError`` for a singular covariance (the caller
    names the cause); it is never inverted.
    """
    dev = x - mean
    for d in angle_dims:
        dev[:, d] = wrap_angle(dev[:, d])
    low = np.linalg.cholesky(cov)
    sol = np.linalg.solve(low, dev[..., None])[..., 0]
    logdet = 2.0 * np.sum(np.log(np.diagonal(low, axis1=-2, axis2=-1)), axis=-1)
    return -0.5 * (np.sum(sol * sol, axis=-1) + logdet + x.shape[-1] * LOG_2PI)


def wrapped_difference(z: np.ndarray, z_hat: np.ndarray, angle_dims: Sequence[int]) -> np.ndarray:
    """z - z_hat with the angle components wrapped into [-pi, pi)."""
    innovation = z - z_hat
    for d in angle_dims:
        innovation[..., d] = wrap_angle(innovation[..., d])
    return innovation


class KalmanStep:
    """The result of :func:`kalman_update`: posterior mean and covariance, and log N(z; z_hat, P_zz)."""

    __slots__ = ("cov", "log_likelihood", "mean")

    def __init__(self, mean: np.ndarray, cov: np.ndarray, log_likelihood: np.ndarray) -> None:
        self.mean, self.cov, self.log_likelihood = mean, cov, log_likelihood


def kalman_update(
    mean: np.ndarray,
    cov: np.ndarray,
    cross: np.ndarray,
    predicted: Moments,
    z: np.ndarray,
    measurement_noise_cov: np.ndarray,
    angle_dims: Sequence[int],
) -> KalmanStep:
    """The Kalman gain form after a rule (seed Eqs. 7-8 and 11-12), batched over the leading axis.

    ``P_zz = predicted.cov + R``, ``K = cross P_zz^-1``, ``m' = m + K (z - z_hat)``,
    ``P' = P - K cross^T`` (symmetrised); the prior covariance is never inverted.

    Parameters
    ----------
    mean, cov : ndarray, shapes (N, n) and (N, n, n)
        The prior of the updated state.
    cross : ndarray, shape (N, n, 2)
        Cov[state, z] from the rule (a block of ``predicted.cross`` when the
        rule ran over a larger joint state).
    predicted : Moments
        The rule's measurement moments.
    z : ndarray, shape (2,) or (N, 2)
    measurement_noise_cov : ndarray, shape (2, 2)
    angle_dims : sequence of int
        Angle components of the measurement (wrapped in the innovation).
    """
    p_zz = predicted.cov + measurement_noise_cov
    innovation = wrapped_difference(z, predicted.mean, angle_dims)
    gain = cross @ inverse_2x2(p_zz)
    posterior = mean + np.einsum("nij,nj->ni", gain, innovation)
    p = cov - gain @ np.swapaxes(cross, -1, -2)
    return KalmanStep(posterior, 0.5 * (p + np.swapaxes(p, -1, -2)), gaussian_loglik_2d(innovation, p_zz))
