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


def _numpy_blas() -> list[dict[str, Any]] | None:
    """numpy's BLAS as threadpoolctl reports it (None without threadpoolctl).

    Only numpy's: another package's BLAS (scipy ships its own OpenBLAS) shows up
    only once that package is imported, so listing every loaded one would make
    two processes of the same machine look different. Where no library lies in
    numpy's folders (a numpy linked against a system BLAS), every loaded BLAS
    library is listed, each once."""
    try:
        import threadpoolctl
    except ImportError:
        return None
    numpy_dir = Path(np.__file__).resolve().parent
    folders = (numpy_dir, numpy_dir.parent / "numpy.libs")
    found = {
        info["filepath"]: {"library": info.get("internal_api"), "version": info.get("version"),
                           "architecture": info.get("architecture")}
        for info in threadpoolctl.threadpool_info()
        if info.get("user_api") == "blas"
    }  # fmt: skip
    own = [entry for path, entry in found.items() if any(Path(path).resolve().is_relative_to(f) for f in folders)]
    return own or list(found.values())


def numerics() -> dict[str, Any]:
    """The arithmetic this process runs with: machine, numpy and numba versions and numpy's BLAS kernels.

    Returns
    -------
    dict
        ``machine`` (``platform.machine()``), ``numpy``, ``numba`` (None when
        not installed) and ``blas``: numpy's BLAS library, its ``library``,
        ``version`` and ``architecture`` (the kernel set, e.g. OpenBLAS's
        ``Haswell``) as threadpoolctl reports them (:func:`_numpy_blas`); None
        when threadpoolctl is not installed (it comes with the ``numba`` extra).
    """
    return {
        "machine": platform.machine(),
        "numpy": np.__version__,
        "numba": package_version("numba"),
        "blas": _numpy_blas(),
    }


def _describe(entry: dict[str, Any]) -> str:
    blas = entry.get("blas")
    kernels = (
        "BLAS unknown (threadpoolctl not installed)"
        if blas is None
        else ", ".join(f"{b['library']} {b['version']} ({b['architecture']} kernels)" for b in blas) or "no BLAS"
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
