"""The figures: error norm against time (the seed paper's Figs. 2 and 3), one run's map (Fig. 1), and
``slam-run``'s paths and maps over the ground truth.

Figures are :class:`matplotlib.figure.Figure` objects drawn without pyplot, so
nothing here changes matplotlib's process-wide state (backend, open figures).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from agents.experiment.spec import ExperimentSpec
from agents.experiment.store import TaskRecord
from slam_env.render import ellipse_points

#: The trajectory figure draws each landmark's 2-sigma ellipse this many times larger.
ELLIPSE_MAGNIFICATION = 10.0

__all__ = ["nees_band", "run_trajectory_figure", "write_figures"]


def _save(fig: Figure, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def _error_figure(spec: ExperimentSpec, records: list[TaskRecord], noise: str, key: str, label: str) -> Figure:
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.subplots()
    runs = [r for r in records if r.group == noise]
    for i, name in enumerate(spec.agents):
        series = [s for r in runs if (s := r.array(i, key)) is not None]
        if not series:
            continue
        length = min(len(s) for s in series)
        stack = np.vstack([s[:length] for s in series])
        times = runs[0].arrays["times"][:length]
        with warnings.catch_warnings():  # the landmark error is NaN before the first scan
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(stack, axis=0)
            if len(series) > 1:
                half = 1.96 * np.nanstd(stack, axis=0, ddof=1) / np.sqrt(len(series))
                ax.fill_between(times, mean - half, mean + half, alpha=0.2)
        ax.plot(times, mean, label=f"{name} ({len(series)} runs)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{label} [m]")
    ax.set_title(f"{label}, {noise} noise: mean over runs, band mean +/- 1.96 SE")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:  # nothing to label when every run of this noise failed
        ax.legend()
    fig.tight_layout()
    return fig


def _trajectory_figure(spec: ExperimentSpec, record: TaskRecord) -> Figure:
    fig = Figure(figsize=(7, 7))
    ax = fig.subplots()
    truth = record.arrays["true_poses"]
    lms = record.arrays["true_landmarks"]
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1.2, label="true path")
    ax.plot(lms[:, 0], lms[:, 1], "k*", ms=8, label="true landmarks")
    for k, wall in enumerate(record.arrays.get("walls", np.zeros((0, 2, 2)))):
        ax.plot(wall[:, 0], wall[:, 1], color="0.35", lw=3, solid_capstyle="butt", label="walls" if k == 0 else None)
    for i, name in enumerate(spec.agents):
        path = record.array(i, "path")
        if path is None:
            continue
        (line,) = ax.plot(path[:, 0], path[:, 1], lw=1, label=f"{name} path")
        lineage = record.array(i, "lineage_path")
        if lineage is not None:  # keep_lineage: the path the final map was built from
            ax.plot(lineage[:, 0], lineage[:, 1], "--", color=line.get_color(), lw=1, label=f"{name} lineage")
        ids = record.array(i, "landmark_ids")
        covs = record.array(i, "landmark_covs")
        means = record.array(i, "landmarks")
        if ids is not None and covs is not None and means is not None and len(ids):
            sel = ids < len(means)
            m = means[ids[sel]]
            ax.plot(m[:, 0], m[:, 1], "+", color=line.get_color(), ms=7)
            # 2-sigma ellipses are a few centimetres: drawn magnified so that they show, and labelled so
            for ring in ellipse_points(m, covs[sel], n_sigma=2.0 * ELLIPSE_MAGNIFICATION, n=36):
                ax.plot(*np.vstack([ring, ring[:1]]).T, color=line.get_color(), lw=0.6)
        particles = record.array(i, "particles")
        if particles is not None:
            ax.plot(particles[:, 0], particles[:, 1], ".", color=line.get_color(), ms=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"{record.group} noise, seed {record.index}: estimates; landmark 2-sigma ellipses "
        f"magnified {ELLIPSE_MAGNIFICATION:g}x"
    )
    ax.legend(loc="center", fontsize=8)
    fig.tight_layout()
    return fig


def nees_band(dof: int, runs: int, probability: float = 0.95) -> tuple[float, float]:
    """The interval that the mean over ``runs`` of a consistent filter's NEES (``dof`` degrees of freedom)
    falls in with ``probability``: the chi-square quantiles of runs * dof degrees of freedom, over runs."""
    from scipy.stats import chi2

    tail = (1.0 - probability) / 2.0
    return float(chi2.ppf(tail, dof * runs) / runs), float(chi2.ppf(1.0 - tail, dof * runs) / runs)


def _consistency_panel(ax: Any, spec: ExperimentSpec, runs: list[TaskRecord], key: str, dof: int) -> bool:
    """Mean and median over runs of one per-scan statistic (``nees`` or ``nis``) with the 95% band of a
    consistent filter's mean; False when no agent stored it."""
    counts = []
    for i, name in enumerate(spec.agents):
        series = [s for r in runs if (s := r.array(i, key)) is not None and len(s)]
        if not series:
            continue
        length = min(len(s) for s in series)
        stack = np.vstack([s[:length] for s in series])
        times = next(t for r in runs if (t := r.array(i, f"{key}_times")) is not None)[:length]
        with warnings.catch_warnings():  # a scan with nothing re-observed is NaN in every run (NIS)
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, median = np.nanmean(stack, axis=0), np.nanmedian(stack, axis=0)
        (line,) = ax.plot(times, mean, lw=1, label=f"{name}: mean of {len(series)} runs")
        ax.plot(times, median, lw=1, ls="--", color=line.get_color(), label=f"{name}: median")
        counts.append(len(series))
    if not counts:
        return False
    low, high = nees_band(dof, min(counts))
    ax.axhspan(low, high, color="k", alpha=0.12, label=f"95% band of a consistent mean ({low:.2f}-{high:.2f})")
    ax.axhline(float(dof), color="k", lw=0.8)
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    return True


def _nees_figure(spec: ExperimentSpec, records: list[TaskRecord], noise: str) -> Figure | None:
    """Pose NEES one step before each scan and, where the agents record it, the scan's NIS: mean and median
    over runs, log scale, each with the chi-square 95% band of a consistent filter's mean."""
    runs = [r for r in records if r.group == noise]
    has_nis = any(r.array(i, "nis") is not None for r in runs for i in range(len(spec.agents)))
    fig = Figure(figsize=(7.5, 7.4 if has_nis else 4.2))
    axes = fig.subplots(2 if has_nis else 1, 1, sharex=True, squeeze=False)[:, 0]
    if not _consistency_panel(axes[0], spec, runs, "nees", 3):
        return None
    axes[0].set_ylabel("pose NEES (3 dof)")
    axes[0].set_title(f"pose NEES before each scan, {noise} noise")
    if has_nis and _consistency_panel(axes[1], spec, runs, "nis", 2):
        axes[1].set_ylabel("NIS (2 dof, mean over the scan)")
        axes[1].set_title("NIS of each scan's re-observed landmarks (predicted pose and map)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def write_figures(spec: ExperimentSpec, records: list[TaskRecord], out: Path) -> list[str]:
    """Write path_error_<noise>.png, landmark_error_<noise>.png, nees_<noise>.png (where the truth gives a
    NEES) and trajectory_<noise>.png; return the names."""
    names = []
    for noise in spec.groups:
        runs = [r for r in records if r.group == noise]
        if not runs:
            continue
        for key, stem, label in (
            ("position_error", "path_error", "vehicle position error norm"),
            ("landmark_error", "landmark_error", "landmark position error norm"),
        ):
            _save(_error_figure(spec, records, noise, key, label), out / f"{stem}_{noise}.png")
            names.append(f"{stem}_{noise}.png")
        nees = _nees_figure(spec, records, noise)
        if nees is not None:
            _save(nees, out / f"nees_{noise}.png")
            names.append(f"nees_{noise}.png")
        _save(_trajectory_figure(spec, runs[0]), out / f"trajectory_{noise}.png")
        names.append(f"trajectory_{noise}.png")
    return names


def run_trajectory_figure(record: TaskRecord, agents: tuple[str, ...], title: str, path: Path) -> None:
    """Paths and maps of one task over its ground truth, in the truth's frame after each run's alignment."""
    _save(_aligned_trajectory_figure(record, agents, title), path)


def _aligned_trajectory_figure(record: TaskRecord, agents: tuple[str, ...], title: str) -> Figure:
    fig = Figure(figsize=(8, 8))
    ax = fig.subplots()
    truth = record.arrays["true_poses"][:, :2]
    lms = record.arrays["true_landmarks"]
    has_truth = np.isfinite(truth).all(axis=1)
    style = "k-" if has_truth.mean() > 0.5 else "k."
    ax.plot(truth[has_truth, 0], truth[has_truth, 1], style, ms=1.5, lw=1, label="ground truth")
    if len(lms):
        ax.plot(lms[:, 0], lms[:, 1], "k*", ms=9, label="true landmarks")
    for i, name in enumerate(agents):
        entry = record.agents[i]
        p, m = record.array(i, "path"), record.array(i, "landmark_means")
        if entry["status"] != "ok" or p is None:
            continue
        lineage = record.array(i, "lineage_path")
        p, lineage = p[:, :2], (lineage[:, :2] if lineage is not None else None)
        alignment = entry.get("alignment")
        if alignment:  # the path's alignment for the lineage too: the two stay as the estimator related them
            a = alignment["rotation_rad"]
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            shift = np.asarray(alignment["shift_m"])
            p, m = p @ rot.T + shift, (m @ rot.T + shift if m is not None and len(m) else m)
            lineage = lineage @ rot.T + shift if lineage is not None else None
        (line,) = ax.plot(p[:, 0], p[:, 1], lw=0.8, label=f"{name} path")
        if lineage is not None:
            ax.plot(lineage[:, 0], lineage[:, 1], "--", color=line.get_color(), lw=0.8, label=f"{name} lineage")
        if m is not None and len(m):
            ax.plot(m[:, 0], m[:, 1], "+", color=line.get_color(), ms=5, label=f"{name} map ({len(m)})")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{title}: estimates aligned to the ground truth")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
