"""Threads for the compiled kernels: numba's TBB layer, a kernel compiled serial and parallel, particle ranges.

The heavy kernels of :mod:`agents.fastslam.kernels` split their particles into
ranges (:func:`chunks`) and run them on numba's threads. They use the TBB
threading layer only: it is both thread-safe (Dask runs tasks in threads) and
fork-safe (the local executor forks workers after the parent ran kernels),
where GNU OpenMP is not fork-safe and numba's workqueue not thread-safe.
Importing this module makes TBB numba's threading layer for the process,
unless ``NUMBA_THREADING_LAYER`` names another. Once the kernels go parallel,
BLAS runs on one thread (:func:`blas_on_one_thread`).
"""

from __future__ import annotations

import ctypes
import functools
import importlib
import os
import sys
import types
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
from numba import njit

__all__ = ["PARALLEL_AVAILABLE", "RANGES_PER_THREAD", "blas_on_one_thread", "chunks", "compiled_twice"]


def _import_tbb_pool() -> None:
    """numba's TBB threading layer; ImportError when its library is not found."""
    importlib.import_module("numba.np.ufunc.tbbpool")


def _load_tbb() -> bool:
    """True when numba's TBB threading layer loads: the one layer that is both thread-safe (Dask runs tasks in
    threads) and fork-safe (the local executor forks workers after the parent ran kernels); GNU OpenMP is not
    fork-safe and the workqueue layer not thread-safe. pip's ``tbb`` wheel puts the library in ``<prefix>/lib``,
    which the loader does not search in a virtual environment (numba issue #6108), so it is loaded from there."""
    try:
        _import_tbb_pool()
    except ImportError:
        libraries = [Path(sys.prefix) / "lib" / name for name in ("libtbb.so.12", "libtbb.12.dylib")]
        library = next((path for path in libraries if path.exists()), None)
        if library is None:
            return False
        try:
            ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
            _import_tbb_pool()
        except (OSError, ImportError) as err:  # installed but unusable: the kernels run on one thread
            warnings.warn(f"{library} is installed but numba cannot use it ({err}); the compiled kernels run on "
                          "one thread", RuntimeWarning, stacklevel=2)  # fmt: skip
            return False
    if "NUMBA_THREADING_LAYER" not in os.environ:  # the user's own choice wins
        numba.config.THREADING_LAYER = "tbb"
    return True


#: True when the ``*_parallel`` kernels may run: numba's TBB threading layer is installed (the ``numba`` extra).
PARALLEL_AVAILABLE = _load_tbb()

#: Ranges per thread in the parallel kernels: more than one, so a thread that the OS holds back
#: (other processes on the cores) leaves its share to the others.
RANGES_PER_THREAD = 4


@functools.cache
def blas_on_one_thread() -> bool:
    """Limit BLAS (numpy's OpenBLAS or MKL) to one thread for the whole process, once; True when it is limited.

    The kernels' threads and BLAS's share the cores, and OpenBLAS's threads keep spinning for a while after
    each call: at 10,000 particles numpy's map summaries are large enough for OpenBLAS to split them, and its
    waiting threads then took the cores from the kernels' (``benchmarks/bench_agents.py``; the README's speed
    section has the figures). The particle arithmetic runs in the kernels, and what is left for BLAS is a few
    matrix-vector products per scan, so one BLAS thread is what the compiled backend wants. The limit goes
    through threadpoolctl (installed with the ``numba`` extra); without it, or when it fails, a ``RuntimeWarning``
    says that BLAS keeps its own threads. It is called at the kernels' first parallel call (in
    ``CompiledSteps._threads``), so a process that never splits particles over threads keeps BLAS as it was.
    """
    try:
        import threadpoolctl
    except ImportError:
        warnings.warn("threadpoolctl is not installed, so BLAS keeps its own threads, which can take the cores "
                      "from the compiled kernels' threads (pip install threadpoolctl)",
                      RuntimeWarning, stacklevel=2)  # fmt: skip
        return False
    try:
        threadpoolctl.threadpool_limits(limits=1, user_api="blas")  # as a call, not a context: the limit stays
    except Exception as err:  # a BLAS that cannot be limited costs speed, not results: say so and go on
        warnings.warn(f"threadpoolctl could not put BLAS on one thread ({err!r}); BLAS keeps its own threads",
                      RuntimeWarning, stacklevel=2)  # fmt: skip
        return False
    return True


def compiled_twice(driver: Callable[..., Any]) -> tuple[Any, Any]:
    """``driver`` compiled as written (its ``prange`` runs as ``range``) and with its ``prange`` loops parallel.

    Only the ``prange`` loops: numba would otherwise also turn every array expression and slice assignment
    into a parallel region of its own, and one such region per particle (a serial loop around a slice
    assignment) costs more than the whole kernel. numba names a function's on-disk cache by its qualified
    name, so each variant is compiled from a copy of the function under its own name (two dispatchers of
    one function would read each other's cache)."""
    name = driver.__name__.removeprefix("_")
    only_prange = dict.fromkeys(("comprehension", "reduction", "inplace_binop", "setitem", "numpy", "stencil",
                                 "fusion"), False)  # fmt: skip
    variants = []
    for suffix, parallel in (("", False), ("_parallel", {**only_prange, "prange": True})):
        copy = types.FunctionType(driver.__code__, driver.__globals__, name + suffix, driver.__defaults__)
        copy.__qualname__ = copy.__name__ = name + suffix
        copy.__doc__ = driver.__doc__
        variants.append(njit(cache=True, parallel=parallel)(copy))
    return variants[0], variants[1]


@njit(cache=True)
def chunks(n_particles: int, threads: int) -> tuple[int, int]:
    """(number of particle ranges, particles per range) for ``threads`` threads (numba's, in the caller's thread:
    asked for by the caller, as a kernel that asks numba itself could not be cached)."""
    ranges = max(1, min(n_particles, RANGES_PER_THREAD * threads))
    return ranges, (n_particles + ranges - 1) // ranges
