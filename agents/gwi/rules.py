"""Gaussian weighted integral (GWI) rules: linearization, the unscented transform, cubature.

For y = g(x), x ~ N(m, P), a rule approximates E[g(x)], Cov[g(x)] and
Cov[x, g(x)] (REFERENCE.md section 2, the seed paper's section 3). The point
rules differ only in their points and weights; all of them go through the one
:func:`point_transform`, so a fix there reaches every rule.

References
----------
Julier and Uhlmann (1997), the unscented transform; Julier (2002), the scaled
unscented transform; Arasaratnam and Haykin (2009), cubature Kalman filters;
the seed paper, Tables 1 and 2.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from agents.gwi.angles import wrap_angle
from agents.gwi.sqrt import SqrtPolicy, SqrtReport, psd_sqrt

__all__ = [
    "CubatureRule",
    "GWIRule",
    "Linearization",
    "Moments",
    "PointRule",
    "UnscentedTransform",
    "point_transform",
]

Function = Callable[[np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Moments:
    """The moments a rule returns.

    Attributes
    ----------
    mean : ndarray, shape (..., m)
    cov : ndarray, shape (..., m, m)
        Symmetric.
    cross : ndarray, shape (..., n, m)
        Input-output cross-covariance Cov[x, g(x)].
    report : SqrtReport
        Repairs the input square root needed (always empty for linearization).
    """

    mean: np.ndarray
    cov: np.ndarray
    cross: np.ndarray
    report: SqrtReport = dataclasses.field(default_factory=SqrtReport)


class GWIRule(Protocol):
    """What every rule offers (the seam the estimators compose)."""

    @property
    def name(self) -> str:
        """The rule's short name."""
        ...

    def transform(
        self,
        fn: Function,
        mean: np.ndarray,
        cov: np.ndarray,
        *,
        jacobian: Function | None = None,
        angle_dims: Sequence[int] = (),
        policy: SqrtPolicy = "raise",
    ) -> Moments:
        """Moments of fn(x) for x ~ N(mean, cov)."""
        ...

    def stability_factor(self, n: int) -> float:
        """Sum of the absolute weights for an n-dimensional input."""
        ...


def _symmetrise(cov: np.ndarray) -> np.ndarray:
    return 0.5 * (cov + np.swapaxes(cov, -1, -2))


def _check_input(mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(mean, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    if mean.ndim < 1 or cov.shape != (*mean.shape, mean.shape[-1]):
        raise ValueError(f"mean (..., n) and cov (..., n, n) do not match: {mean.shape} and {cov.shape}")
    if not np.isfinite(mean).all():
        raise ValueError("mean must be finite")
    return mean, cov  # the covariance's finiteness is checked by psd_sqrt or below


def _angle_mask(m: int, angle_dims: Sequence[int]) -> np.ndarray:
    mask = np.zeros(m, dtype=bool)
    if len(angle_dims):
        mask[list(angle_dims)] = True
    return mask


@dataclasses.dataclass(frozen=True)
class Linearization:
    """First-order Taylor expansion at the mean (FastSLAM 1.0 and 2.0).

    ``y_mean = g(m)``, ``P_y = J P J^T``, ``P_xy = P J^T`` with ``J = dg/dx(m)``.
    Exact for linear maps; matches only the first moment otherwise (seed Table 1).
    """

    name: str = "linearization"

    def transform(
        self,
        fn: Function,
        mean: np.ndarray,
        cov: np.ndarray,
        *,
        jacobian: Function | None = None,
        angle_dims: Sequence[int] = (),
        policy: SqrtPolicy = "raise",
    ) -> Moments:
        """Moments of ``fn(x)``, x ~ N(mean, cov); ``jacobian`` (..., n) -> (..., m, n) is required."""
        if jacobian is None:
            raise TypeError("Linearization.transform needs the jacobian= of fn")
        mean, cov = _check_input(mean, cov)
        if not np.isfinite(cov).all():
            raise ValueError("cov must be finite")
        y = np.asarray(fn(mean), dtype=np.float64)
        jac = np.asarray(jacobian(mean), dtype=np.float64)
        cross = cov @ np.swapaxes(jac, -1, -2)
        out_cov = _symmetrise(jac @ cross)
        mask = _angle_mask(y.shape[-1], angle_dims)
        if mask.any():
            y = np.where(mask, wrap_angle(y), y)
        return Moments(y, out_cov, cross)

    def stability_factor(self, n: int) -> float:
        """1: one point of weight 1 (the mean)."""
        return 1.0


def point_transform(
    fn: Function,
    points: np.ndarray,
    mean_weights: np.ndarray,
    cov_weights: np.ndarray,
    *,
    angle_dims: Sequence[int] = (),
    deviations: np.ndarray | None = None,
    report: SqrtReport | None = None,
) -> Moments:
    """The weighted-point transform shared by every point rule.

    Parameters
    ----------
    fn : callable
        Maps (..., n) to (..., m); called once on all points of all batches.
    points : ndarray, shape (..., p, n)
        The rule's points; ``points[..., 0, :]`` is the reference point for the
        angle outputs (the mean for the UT, the first point for cubature).
    mean_weights, cov_weights : ndarray, shape (p,)
    angle_dims : sequence of int
        Output components that are angles [rad]: their mean is taken relative
        to the reference point and wrapped, and their deviations are wrapped,
        so that points straddling +/- pi average correctly.
    deviations : ndarray, shape (..., p, n), optional
        ``points - x_mean`` when the caller has them (the point rules pass
        ``S xi_j``, which is exact); computed from the weights otherwise.
    report : SqrtReport, optional
        Passed through to the result (the square root's repairs).

    Returns
    -------
    Moments
        With ``cross = sum_i wc_i (x_i - x_mean)(y_i - y_mean)^T``, where
        ``x_mean = sum_i wm_i x_i``.
    """
    y = np.asarray(fn(points), dtype=np.float64)  # (..., p, m)
    if len(angle_dims):
        ref = y[..., 0, :]
        dy = y - ref[..., None, :]
        for d in angle_dims:  # in place on views: one or two angle components
            dy[..., d] = wrap_angle(dy[..., d])
        shift = mean_weights @ dy  # the mean's offset from the reference point
        y_mean = ref + shift
        dy -= shift[..., None, :]
        for d in angle_dims:
            y_mean[..., d] = wrap_angle(y_mean[..., d])
            dy[..., d] = wrap_angle(dy[..., d])
    else:
        y_mean = mean_weights @ y
        dy = y - y_mean[..., None, :]
    if deviations is None:
        deviations = points - (mean_weights @ points)[..., None, :]
    weighted_t = np.swapaxes(cov_weights[:, None] * dy, -1, -2)  # (..., m, p)
    cov = weighted_t @ dy
    cross = np.swapaxes(deviations, -1, -2) @ np.swapaxes(weighted_t, -1, -2)
    return Moments(y_mean, _symmetrise(cov), cross, report or SqrtReport())


class PointRule:
    """A rule given by points ``m + S xi_j`` (S S^T = P) and weights.

    Subclasses define :meth:`unit_points` (the xi_j, shape (p, n)) and
    :meth:`weights`; everything else is shared.
    """

    name = "point rule"
    #: True when sum_j w_j xi_j = 0 (the input mean is the weighted mean of the points).
    symmetric = False

    def unit_points(self, n: int) -> np.ndarray:
        """The points for N(0, I_n), shape (p, n)."""
        raise NotImplementedError

    def weights(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(mean weights, covariance weights), each shape (p,)."""
        raise NotImplementedError

    def points(self, mean: np.ndarray, cov: np.ndarray, policy: SqrtPolicy = "raise") -> np.ndarray:
        """The points for N(mean, cov), shape (..., p, n)."""
        return self.sigma_points(mean, cov, policy)[0]

    def sigma_points(
        self, mean: np.ndarray, cov: np.ndarray, policy: SqrtPolicy = "raise"
    ) -> tuple[np.ndarray, SqrtReport]:
        """The points for N(mean, cov), shape (..., p, n), and the square root's report (its repairs)."""
        mean, cov = _check_input(mean, cov)
        offsets, report = self._offsets(cov, policy)
        return mean[..., None, :] + offsets, report

    def _offsets(self, cov: np.ndarray, policy: SqrtPolicy) -> tuple[np.ndarray, SqrtReport]:
        """S xi_j for every point, shape (..., p, n), and the square root's report."""
        sqrt_cov, report = psd_sqrt(cov, policy, name="input covariance")
        n = cov.shape[-1]
        unit = self._unit_points_cached(n)
        # one 2-D product over the whole batch: rows of S times the unit points, (..., n, p)
        offsets = (sqrt_cov.reshape(-1, n) @ unit.T).reshape((*sqrt_cov.shape[:-1], len(unit)))
        return np.swapaxes(offsets, -1, -2), report

    def _unit_points_cached(self, n: int) -> np.ndarray:
        cache = self.__dict__.setdefault("_cache", {})
        if ("points", n) not in cache:
            cache["points", n] = self.unit_points(n)
        return cache["points", n]

    def _weights_cached(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        cache = self.__dict__.setdefault("_cache", {})
        if ("weights", n) not in cache:
            cache["weights", n] = self.weights(n)
        return cache["weights", n]

    def transform(
        self,
        fn: Function,
        mean: np.ndarray,
        cov: np.ndarray,
        *,
        jacobian: Function | None = None,
        angle_dims: Sequence[int] = (),
        policy: SqrtPolicy = "raise",
    ) -> Moments:
        """Moments of ``fn(x)`` for x ~ N(mean, cov) (``jacobian`` is ignored).

        ``policy`` is the square root's (see :func:`agents.gwi.psd_sqrt`); the
        returned ``Moments.report`` counts the repairs.
        """
        mean, cov = _check_input(mean, cov)
        offsets, report = self._offsets(cov, policy)
        wm, wc = self._weights_cached(mean.shape[-1])
        # the deviations from the input mean are the offsets themselves when the
        # weighted offsets cancel (symmetric rules); otherwise recompute them
        deviations = offsets if self.symmetric else None
        return point_transform(
            fn,
            mean[..., None, :] + offsets,
            wm,
            wc,
            angle_dims=angle_dims,
            deviations=deviations,
            report=report,
        )

    def stability_factor(self, n: int) -> float:
        """Sum of the absolute mean weights (the seed paper's Table 2)."""
        return float(np.sum(np.abs(self.weights(n)[0])))


class UnscentedTransform(PointRule):
    """The (scaled) unscented transform: 2n + 1 points.

    ``lambda = alpha^2 (n + kappa) - n``; points ``m`` and
    ``m +/- (sqrt((n + lambda) P))_i``; mean weights ``lambda / (n + lambda)``
    and ``1 / (2 (n + lambda))``; covariance weight of the centre
    ``lambda / (n + lambda) + 1 - alpha^2 + beta``.

    Parameters
    ----------
    alpha, beta : float
        Scaling parameters (1 and 0 give the Julier form of the seed paper).
    kappa : float or None
        None is Julier's choice ``kappa = 3 - n`` for an n-dimensional input
        (matches the fourth moments of each coordinate; negative centre weight
        for n > 3).
    """

    symmetric = True

    def __init__(self, alpha: float = 1.0, beta: float = 0.0, kappa: float | None = None) -> None:
        for label, value in (("alpha", alpha), ("beta", beta), ("kappa", 0.0 if kappa is None else kappa)):
            if not math.isfinite(value):
                raise ValueError(f"UnscentedTransform: {label} must be finite, got {value!r}")
        if alpha <= 0:
            raise ValueError(f"UnscentedTransform: alpha must be > 0, got {alpha!r}")
        self.alpha, self.beta, self.kappa = float(alpha), float(beta), kappa
        self.name = (
            "unscented"
            if (alpha, beta, kappa) == (1.0, 0.0, None)
            else (f"unscented(alpha={alpha:g}, beta={beta:g}, kappa={'3-n' if kappa is None else f'{kappa:g}'})")
        )

    def __repr__(self) -> str:
        return f"UnscentedTransform(alpha={self.alpha!r}, beta={self.beta!r}, kappa={self.kappa!r})"

    def lam(self, n: int) -> float:
        """lambda for an n-dimensional input."""
        kappa = 3.0 - n if self.kappa is None else float(self.kappa)
        value = self.alpha**2 * (n + kappa) - n
        if n + value <= 0:
            raise ValueError(f"UnscentedTransform: n + lambda must be > 0 (n={n}, lambda={value})")
        return value

    def unit_points(self, n: int) -> np.ndarray:
        """0 and +/- sqrt(n + lambda) e_i, shape (2n + 1, n)."""
        c = math.sqrt(n + self.lam(n))
        eye = np.eye(n)
        return np.vstack([np.zeros((1, n)), c * eye, -c * eye])

    def weights(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance weights, shape (2n + 1,) each."""
        lam = self.lam(n)
        wm = np.full(2 * n + 1, 1.0 / (2.0 * (n + lam)))
        wm[0] = lam / (n + lam)
        wc = wm.copy()
        wc[0] += 1.0 - self.alpha**2 + self.beta
        return wm, wc


class CubatureRule(PointRule):
    """The third-degree spherical-radial cubature rule: 2n equally weighted points.

    Points ``m + S xi_j`` with ``xi_j = sqrt(n) (+/- e_i)``, weights ``1 / (2n)``
    (Arasaratnam and Haykin 2009). Stability factor 1 and a positive
    semi-definite covariance in every dimension (seed Table 2).
    """

    name = "cubature"
    symmetric = True

    def __repr__(self) -> str:
        return "CubatureRule()"

    def unit_points(self, n: int) -> np.ndarray:
        """+/- sqrt(n) e_i, shape (2n, n)."""
        eye = math.sqrt(n) * np.eye(n)
        return np.vstack([eye, -eye])

    def weights(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """1 / (2n) for every point, for the mean and the covariance."""
        w = np.full(2 * n, 1.0 / (2 * n))
        return w, w.copy()
