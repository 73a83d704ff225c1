"""The seed paper's figures: error norm against time (Figs. 2 and 3) and one run's map (Fig. 1)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from agents.compare.runner import ExperimentConfig, TaskRecord
from slam_env.render import ellipse_points

__all__ = ["write_figures"]


def _save(fig: plt.Figure, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _error_figure(config: ExperimentConfig, records: list[TaskRecord], noise: str, key: str, label: str) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    runs = [r for r in records if r.noise == noise]
    for i, name in enumerate(config.agents):
        series = [r.array(i, key) for r in runs if r.array(i, key) is not None]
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
    ax.set_title(f"{label}, {noise} noise: mean over runs with 95% band")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def _trajectory_figure(config: ExperimentConfig, record: TaskRecord) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 7))
    truth = record.arrays["true_poses"]
    lms = record.arrays["true_landmarks"]
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1.2, label="true path")
    ax.plot(lms[:, 0], lms[:, 1], "k*", ms=8, label="true landmarks")
    for i, name in enumerate(config.agents):
        path = record.array(i, "path")
        if path is None:
            continue
        (line,) = ax.plot(path[:, 0], path[:, 1], lw=1, label=f"{name} path")
        ids = record.array(i, "landmark_ids")
        covs = record.array(i, "landmark_covs")
        means = record.array(i, "landmarks")
        if ids is not None and covs is not None and len(ids):
            sel = ids < len(means)
            m = means[ids[sel]]
            ax.plot(m[:, 0], m[:, 1], "+", color=line.get_color(), ms=7)
            for ring in ellipse_points(m, covs[sel], n_sigma=2.0, n=36):
                ax.plot(*np.vstack([ring, ring[:1]]).T, color=line.get_color(), lw=0.6)
        particles = record.array(i, "particles")
        if particles is not None:
            ax.plot(particles[:, 0], particles[:, 1], ".", color=line.get_color(), ms=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{record.noise} noise, seed {record.seed}: estimates with 2-sigma landmark ellipses")
    ax.legend(loc="center", fontsize=8)
    fig.tight_layout()
    return fig


def write_figures(config: ExperimentConfig, records: list[TaskRecord], out: Path) -> list[str]:
    """Write path_error_<noise>.png, landmark_error_<noise>.png, trajectory_<noise>.png; return the names."""
    names = []
    for noise in config.noise:
        runs = [r for r in records if r.noise == noise]
        if not runs:
            continue
        for key, stem, label in (
            ("position_error", "path_error", "vehicle position error norm"),
            ("landmark_error", "landmark_error", "landmark position error norm"),
        ):
            _save(_error_figure(config, records, noise, key, label), out / f"{stem}_{noise}.png")
            names.append(f"{stem}_{noise}.png")
        _save(_trajectory_figure(config, runs[0]), out / f"trajectory_{noise}.png")
        names.append(f"trajectory_{noise}.png")
    return names
