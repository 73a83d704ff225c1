"""What decides a run's rounding besides its seed, recorded with every task so that a reader can tell runs apart.

The same seed gives the same numbers only under the same arithmetic. Sampled
association and resampling turn a difference in the last bit into another draw,
so on a real log a run with ML association is reproduced exactly only where its
numeric libraries round the same way. On one machine
(``benchmarks/results/utias_cpu_dispatch_spot_numba.json``) the BLAS kernels that
OpenBLAS picks for the CPU made three of a seed's five UTIAS ML runs other runs
(one robot's ATE went from 0.20 to 0.40 m), while numpy's own SIMD loops and
numba's CPU target changed none. OpenBLAS picks its kernels at load time unless ``OPENBLAS_CORETYPE``
names them, so a task file records the kernels its run had.
"""

from __future__ import annotations

import importlib
import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["distinct_numerics", "mixed_numerics_warning", "numerics", "numerics_lines", "package_version"]


def package_version(package: str) -> str | None:
    """The installed version of ``package`` (a distribution name), or None when it is not installed."""
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def _blas() -> list[dict[str, Any]] | None:
    """numpy's and scipy's BLAS libraries as threadpoolctl reports them (None without threadpoolctl).

    numpy's BLAS does the filters' matrix products; scipy's LAPACK is what
    numba's ``np.linalg`` calls in the compiled kernels (its eigendecompositions).
    scipy's wheel ships its own OpenBLAS, which is loaded only once
    ``scipy.linalg`` is imported, so it is imported here: otherwise two
    processes of one machine would list different libraries, and a BLAS that
    another package loaded (a plug-in's) is left out for the same reason. Where
    numpy and scipy use a system BLAS, outside their folders, every loaded BLAS
    is listed, each once, with ``package`` None.
    """
    try:
        import threadpoolctl
    except ImportError:
        return None
    try:
        import scipy.linalg  # noqa: F401  (loads scipy's BLAS)
    except ImportError:
        pass
    folders: dict[str, tuple[Path, ...]] = {}
    for package in ("numpy", "scipy"):
        try:
            init = importlib.import_module(package).__file__
        except ImportError:
            continue
        if init is not None:
            root = Path(init).resolve().parent
            folders[package] = (root, root.parent / f"{package}.libs")

    def owner(path: str) -> str | None:
        resolved = Path(path).resolve()
        return next((name for name, dirs in folders.items() if any(resolved.is_relative_to(d) for d in dirs)), None)

    found = {
        info["filepath"]: {"package": owner(info["filepath"]), "library": info.get("internal_api"),
                           "version": info.get("version"), "architecture": info.get("architecture")}
        for info in threadpoolctl.threadpool_info()
        if info.get("user_api") == "blas"
    }  # fmt: skip
    entries = [entry for entry in found.values() if entry["package"]] or list(found.values())
    return sorted(entries, key=lambda entry: (entry["package"] or "", str(entry["library"])))


def numerics() -> dict[str, Any]:
    """The arithmetic this process runs with: machine, numpy and numba versions and the BLAS kernels.

    Returns
    -------
    dict
        ``machine`` (``platform.machine()``), ``numpy``, ``numba`` (None when
        not installed) and ``blas``: per BLAS library of numpy and scipy, the
        ``package`` whose wheel ships it, its ``library``, ``version`` and
        ``architecture`` (the kernel set, e.g. OpenBLAS's ``Haswell``), as
        threadpoolctl reports them (:func:`_blas`); None when threadpoolctl is
        not installed (it comes with the ``numba`` extra).
    """
    return {
        "machine": platform.machine(),
        "numpy": np.__version__,
        "numba": package_version("numba"),
        "blas": _blas(),
    }


def _describe(entry: dict[str, Any]) -> str:
    blas = entry.get("blas")
    kernels = (
        "BLAS unknown (threadpoolctl not installed)"
        if blas is None
        else ", ".join(
            f"{b.get('package') or 'shared'}'s {b['library']} {b['version']} ({b['architecture']} kernels)"
            for b in blas
        )
        or "no BLAS"
    )
    numba = entry.get("numba") or "not installed"
    return f"{entry.get('machine')}, numpy {entry.get('numpy')}, numba {numba}, {kernels}"


def distinct_numerics(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The distinct :func:`numerics` records among ``entries`` (one per task), in a fixed order.

    An empty dict stands for a task file written before the record existed and is left out."""
    return [json.loads(d) for d in sorted({json.dumps(e, sort_keys=True) for e in entries if e})]


def numerics_lines(distinct: list[dict[str, Any]]) -> list[str]:
    """Markdown lines for a report on its tasks' :func:`distinct_numerics`; a warning when there are several."""
    if not distinct:
        return ["The task files do not record their arithmetic (written before it was recorded)."]
    described = [_describe(entry) for entry in distinct]
    if len(described) == 1:
        return [f"Every task ran with: {described[0]}."]
    return [
        f"**The tasks ran with {len(described)} different sets of numeric libraries**, so a run with sampled "
        "association or resampling may not be reproduced by its seed on another of them:",
        "",
        *(f"- {d}" for d in described),
    ]


def mixed_numerics_warning(distinct: list[dict[str, Any]]) -> str | None:
    """One line for a command's output when its tasks ran with several sets of numeric libraries; else None."""
    if len(distinct) < 2:
        return None
    return (f"warning: the tasks ran with {len(distinct)} different sets of numeric libraries (a resumed experiment "
            "or a mixed cluster); seeds may not reproduce runs across them (report.md, \"Arithmetic\")")  # fmt: skip
