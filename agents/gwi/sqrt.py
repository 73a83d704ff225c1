"""A batched matrix square root for positive (semi-)definite covariances.

The pose covariance is exactly zero right after every sampling step, so the
augmented covariances the rules see are often singular; and the unscented
transform with a negative centre weight (kappa = 3 - n < 0) can itself return
a covariance with a negative eigenvalue (the seed paper's Table 2). The square
root therefore tolerates positive semi-definite input exactly and handles
indefinite input by a declared policy instead of producing NaN.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

__all__ = ["SqrtPolicy", "SqrtReport", "psd_sqrt"]

SqrtPolicy = Literal["raise", "repair"]

#: Pivots below this fraction of the matrix scale count as zero (semi-definite), not negative.
_RELATIVE_TOL = 1e-12


@dataclasses.dataclass(frozen=True)
class SqrtReport:
    """What :func:`psd_sqrt` had to repair in one batch.

    Attributes
    ----------
    repaired : int
        Number of matrices of the batch that were indefinite (a negative pivot).
    most_negative : float
        The most negative pivot met, relative to the matrix's largest diagonal
        entry (0.0 when nothing was repaired).
    """

    repaired: int = 0
    most_negative: float = 0.0

    def __add__(self, other: SqrtReport) -> SqrtReport:
        return SqrtReport(self.repaired + other.repaired, min(self.most_negative, other.most_negative))


def psd_sqrt(
    cov: np.ndarray, policy: SqrtPolicy = "raise", *, name: str = "cov"
) -> tuple[np.ndarray, SqrtReport]:
    """Lower-triangular S with S S^T = cov, for a batch of symmetric matrices.

    Positive definite batches take LAPACK's Cholesky. Otherwise a pivot-tolerant
    Cholesky runs, vectorised over the batch: a pivot that is zero up to
    rounding (``<= 1e-12`` of the largest diagonal entry) gives a zero column,
    which is exact for positive semi-definite input (for example a zero pose
    block). A clearly negative pivot means the matrix is indefinite; the
    ``policy`` decides:

    - ``"raise"``: ``ValueError`` naming ``name`` and the batch index.
    - ``"repair"``: the negative pivot is set to zero, so S S^T is the nearest
      matrix that keeps the factorised leading block and drops the direction of
      negative curvature; the report counts the repaired matrices and the most
      negative relative pivot.

    Parameters
    ----------
    cov : ndarray, shape (..., n, n)
        Symmetric matrices (symmetrised here; only the lower triangle is used).
    policy : {"raise", "repair"}
    name : str
        How error messages call the matrix.

    Returns
    -------
    S : ndarray, shape (..., n, n)
        Lower-triangular factors, never NaN for finite input.
    report : SqrtReport

    Raises
    ------
    ValueError
        For non-finite input, a non-square shape, an unknown policy, or an
        indefinite matrix under ``policy="raise"``.
    """
    if policy not in ("raise", "repair"):
        raise ValueError(f"policy must be 'raise' or 'repair', got {policy!r}")
    cov = np.asarray(cov, dtype=np.float64)
    if cov.ndim < 2 or cov.shape[-1] != cov.shape[-2]:
        raise ValueError(f"{name} must have shape (..., n, n), got {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise ValueError(f"{name} has non-finite entries")
    try:
        return np.linalg.cholesky(cov), SqrtReport()
    except np.linalg.LinAlgError:
        pass
    return _tolerant_cholesky(cov, policy, name)


def _tolerant_cholesky(cov: np.ndarray, policy: SqrtPolicy, name: str) -> tuple[np.ndarray, SqrtReport]:
    n = cov.shape[-1]
    a = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    diag = np.diagonal(a, axis1=-2, axis2=-1)
    scale = np.maximum(np.max(np.abs(diag), axis=-1), np.finfo(float).tiny)  # (...,)
    tol = _RELATIVE_TOL * scale
    low = np.zeros_like(a)
    most_negative = np.zeros(a.shape[:-2])
    for j in range(n):  # loop over the (<= 5) columns; the batch is vectorised
        row_j = low[..., j, :j]
        pivot = a[..., j, j] - np.einsum("...k,...k->...", row_j, row_j)
        negative = pivot < -tol * 1e3
        most_negative = np.minimum(most_negative, np.where(negative, pivot / scale, 0.0))
        positive = pivot > tol
        d = np.sqrt(np.where(positive, pivot, 1.0))
        low[..., j, j] = np.where(positive, d, 0.0)
        if j + 1 < n:
            below = a[..., j + 1 :, j] - np.einsum("...ik,...k->...i", low[..., j + 1 :, :j], row_j)
            low[..., j + 1 :, j] = np.where(positive[..., None], below / d[..., None], 0.0)
    bad = most_negative < 0.0
    count = int(np.count_nonzero(bad))
    if count and policy == "raise":
        index = tuple(int(i) for i in np.argwhere(bad)[0]) if bad.ndim else ()
        raise ValueError(
            f"{name} is not positive semi-definite (matrix {index} of the batch has a relative "
            f"pivot of {float(most_negative.min()):.3g}); pass policy='repair' to repair it"
        )
    return low, SqrtReport(count, float(most_negative.min()) if count else 0.0)
