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

#: Eigenvalues above -this fraction of the matrix scale are rounding (semi-definite), not negative.
_NEGATIVE_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class SqrtReport:
    """What :func:`psd_sqrt` had to repair in one batch.

    Attributes
    ----------
    repaired : int
        Number of matrices of the batch that were indefinite (a negative pivot).
    most_negative : float
        The most negative eigenvalue met, relative to the matrix's largest
        diagonal entry (0.0 when nothing was repaired).
    """

    repaired: int = 0
    most_negative: float = 0.0

    def __add__(self, other: SqrtReport) -> SqrtReport:
        return SqrtReport(self.repaired + other.repaired, min(self.most_negative, other.most_negative))


def psd_sqrt(cov: np.ndarray, policy: SqrtPolicy = "raise", *, name: str = "cov") -> tuple[np.ndarray, SqrtReport]:
    """A square root S with S S^T = cov, for a batch of symmetric matrices.

    Positive definite batches take LAPACK's Cholesky (S lower-triangular).
    When any matrix of the batch is not positive definite, the batch takes the
    symmetric eigendecomposition instead, S = V sqrt(Lambda), which is exact for
    positive semi-definite input (for example a zero pose block): eigenvalues
    above ``-1e-9`` times the largest diagonal entry are rounding and count as
    zero. A clearly negative eigenvalue means the matrix is indefinite; the
    ``policy`` decides:

    - ``"raise"``: ``ValueError`` naming ``name`` and the batch index.
    - ``"repair"``: negative eigenvalues are clipped to zero (S S^T is then the
      nearest positive semi-definite matrix in the Frobenius norm); the report
      counts the repaired matrices and the most negative relative eigenvalue.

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
        Never NaN for finite input.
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
    if not np.isfinite(cov).all():
        raise ValueError(f"{name} has non-finite entries")
    try:
        return np.linalg.cholesky(cov), SqrtReport()
    except np.linalg.LinAlgError:
        pass
    return _eigen_sqrt(cov, policy, name)


def _eigen_sqrt(cov: np.ndarray, policy: SqrtPolicy, name: str) -> tuple[np.ndarray, SqrtReport]:
    a = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    values, vectors = np.linalg.eigh(a)
    scale = np.maximum(np.max(np.abs(np.diagonal(a, axis1=-2, axis2=-1)), axis=-1), np.finfo(float).tiny)
    relative_min = values[..., 0] / scale
    bad = relative_min < -_NEGATIVE_TOL
    count = int(np.count_nonzero(bad))
    if count and policy == "raise":
        index = tuple(int(i) for i in np.argwhere(bad)[0]) if bad.ndim else ()
        raise ValueError(
            f"{name} is not positive semi-definite (matrix {index} of the batch has a relative "
            f"eigenvalue of {float(relative_min.min()):.3g}); pass policy='repair' to repair it"
        )
    # S = V sqrt(max(lambda, 0)): exact for semi-definite input, eigenvalue clipping otherwise
    sqrt_cov = vectors * np.sqrt(np.clip(values, 0.0, None))[..., None, :]
    return sqrt_cov, SqrtReport(count, float(relative_min.min()) if count else 0.0)
