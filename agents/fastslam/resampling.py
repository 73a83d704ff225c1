"""Log-weight normalisation, the effective sample size and resampling (indices, never copies)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = [
    "RESAMPLERS",
    "effective_sample_size",
    "maybe_resample",
    "most_probable",
    "normalise_log_weights",
    "stratified_resample",
    "systematic_resample",
]


def normalise_log_weights(log_weights: np.ndarray) -> np.ndarray:
    """exp(log w - logsumexp(log w)): normalised weights without overflow or underflow to all-zero.

    Raises
    ------
    FloatingPointError
        If no log-weight is finite (the filter has diverged).
    """
    top = np.max(log_weights)
    if not np.isfinite(top):
        raise FloatingPointError(f"particle log-weights are not finite (max {top}); the filter diverged")
    w = np.exp(log_weights - top)
    return w / w.sum()


def effective_sample_size(weights: np.ndarray) -> float:
    """N_eff = 1 / sum w_i^2 for normalised weights."""
    return float(1.0 / np.dot(weights, weights))


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices drawn by systematic resampling: one uniform offset, N evenly spaced pointers."""
    n = len(weights)
    positions = (rng.random() + np.arange(n)) / n
    return _indices(weights, positions)


def stratified_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices drawn by stratified resampling: one uniform pointer in each of N strata."""
    n = len(weights)
    positions = (rng.random(n) + np.arange(n)) / n
    return _indices(weights, positions)


def _indices(weights: np.ndarray, positions: np.ndarray) -> np.ndarray:
    cumulative = np.cumsum(weights)
    cumulative[-1] = 1.0  # guard against round-off leaving the last pointer uncovered
    return np.searchsorted(cumulative, positions, side="right").astype(np.int64)


RESAMPLERS: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "systematic": systematic_resample,
    "stratified": stratified_resample,
}


def maybe_resample(
    ps: object, rng: np.random.Generator, threshold: float, resampler: str = "systematic"
) -> tuple[float, np.ndarray | None]:
    """Resample the particle set ``ps`` in place when N_eff < ``threshold`` * N; return N_eff before it and the
    drawn indices (None when it did not resample).

    The resampler draws indices, and ``ps.take`` copies the particles with
    fancy indexing (no two particles share memory) and resets the weights.
    """
    w = ps.weights()  # type: ignore[attr-defined]
    ess = effective_sample_size(w)
    if ess >= threshold * len(w):
        return ess, None
    indices = RESAMPLERS[resampler](w, rng)
    ps.take(indices)  # type: ignore[attr-defined]
    return ess, indices


def most_probable(weights: np.ndarray) -> int:
    """The index of the largest weight; weights that tie with it to a relative 1e-9 (resampled copies, which
    the backends' rounding alone can separate) go to the lowest index."""
    return int(np.flatnonzero(weights >= weights.max() * (1.0 - 1e-9))[0])
