"""``slam-run``: one or several estimators on one log (a real dataset or a simulated episode).

Writes ``metrics.json`` (one entry per estimator), ``trajectory.png`` (paths and
maps over the ground truth) and prints a table. Exit code 0 on success, 1 if an
estimator failed, 2 for bad options or an unreadable dataset.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.baselines import DeadReckoning
from agents.fastslam import PRESETS, for_log
from agents.metrics import absolute_trajectory_error, align_2d, ospa
from agents.models import motion_model_for
from agents.replay import RunResult, replay

BASELINE = "deadreckoning"


def load_log(args: argparse.Namespace) -> slam_env.EpisodeLog:
    """The log the options name."""
    if args.dataset == "utias":
        from slam_env.datasets import load_utias

        return load_utias(_need_path(args), args.robot)
    if args.dataset == "victoria":
        from slam_env.datasets import load_victoria

        return load_victoria(_need_path(args))
    sensor = {"clutter_rate": args.clutter} if args.clutter else None
    return slam_env.simulate(args.scenario, args.noise, seed=args.seed, hide_ids=args.hide_ids, sensor=sensor)


def _need_path(args: argparse.Namespace) -> Path:
    if args.path is None:
        raise ValueError(f"--dataset {args.dataset} needs --path DIR")
    return Path(args.path)


def build(name: str, log: slam_env.EpisodeLog, args: argparse.Namespace) -> Any:
    """The estimator ``name`` configured for ``log``."""
    if name == BASELINE:
        return DeadReckoning(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)
    return for_log(name, log, n_particles=args.particles, seed=args.estimator_seed, association=args.association)


def evaluate(log: slam_env.EpisodeLog, result: RunResult, estimate: Any) -> dict[str, Any]:
    """ATE (rigid 2-D alignment over the steps with ground truth), map errors and counts.

    The map is compared in the ground truth's frame after the trajectory's
    alignment: ``landmark_rmse_m`` by id for known association (for ML
    association, under the optimal assignment of :func:`agents.replay`), and
    ``map_ospa_m`` as point sets (cutoff 5 m).
    """
    truth = log.true_poses[:, :2]
    has_truth = np.isfinite(truth).all(axis=1)
    metrics: dict[str, Any] = {
        "wall_time_s": result.wall_time_s,
        "landmarks": len(estimate.landmark_ids),
        "truth_points": int(has_truth.sum()),
        "real_time_factor": float((log.times[-1] - log.start_time) / max(result.wall_time_s, 1e-9)),
    }
    rot, shift = np.eye(2), np.zeros(2)
    if has_truth.sum() >= 2:
        metrics["ate_m"] = absolute_trajectory_error(result.path[has_truth], truth[has_truth])
        rot, shift = align_2d(result.path[has_truth], truth[has_truth])
        metrics["alignment"] = {"rotation_rad": float(math.atan2(rot[1, 0], rot[0, 0])), "shift_m": shift.tolist()}
    if len(log.true_landmarks) and len(estimate.landmark_means):
        metrics["map_ospa_m"] = ospa(estimate.landmark_means @ rot.T + shift, log.true_landmarks)
        mapped = np.isfinite(result.landmarks).all(axis=1)
        if mapped.any():
            error = result.landmarks[mapped] @ rot.T + shift - log.true_landmarks[mapped]
            metrics["landmark_rmse_m"] = float(np.sqrt(np.mean(np.sum(error**2, axis=1))))
    return metrics


def trajectory_figure(log: slam_env.EpisodeLog, runs: dict[str, tuple[RunResult, Any, dict]], path: Path) -> None:
    """Paths and maps over the ground truth (in the ground truth's frame, after alignment)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    truth = log.true_poses[:, :2]
    has_truth = np.isfinite(truth).all(axis=1)
    style = "k-" if has_truth.mean() > 0.5 else "k."
    ax.plot(truth[has_truth, 0], truth[has_truth, 1], style, ms=1.5, lw=1, label="ground truth")
    if len(log.true_landmarks):
        ax.plot(log.true_landmarks[:, 0], log.true_landmarks[:, 1], "k*", ms=9, label="true landmarks")
    for name, (result, estimate, metrics) in runs.items():
        p, m = result.path[:, :2], estimate.landmark_means
        if "alignment" in metrics:
            a = metrics["alignment"]["rotation_rad"]
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            shift = np.asarray(metrics["alignment"]["shift_m"])
            p, m = p @ rot.T + shift, (m @ rot.T + shift if len(m) else m)
        (line,) = ax.plot(p[:, 0], p[:, 1], lw=0.8, label=f"{name} path")
        if len(m):
            ax.plot(m[:, 0], m[:, 1], "+", color=line.get_color(), ms=5, label=f"{name} map ({len(m)})")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{log.scenario}: estimates aligned to the ground truth")
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def build_parser() -> argparse.ArgumentParser:
    """The options of ``slam-run``."""
    parser = argparse.ArgumentParser(prog="slam-run", description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", choices=["sim", "utias", "victoria"], default="sim")
    parser.add_argument("--path", help="dataset folder (utias: a MRCLAM_DatasetN folder)")
    parser.add_argument("--robot", type=int, default=1, help="UTIAS robot 1-5 (1)")
    parser.add_argument("--scenario", default="paper41", help="simulated scenario (paper41)")
    parser.add_argument("--noise", default="low", help="simulated noise preset (low)")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (0)")
    parser.add_argument("--hide-ids", action="store_true", help="simulate without landmark ids")
    parser.add_argument("--clutter", type=float, default=0.0, help="simulated false detections per scan (0)")
    parser.add_argument("--agent", default="hybrid", help=f"estimator: {sorted(PRESETS)} or {BASELINE} (hybrid)")
    parser.add_argument("--compare", nargs="+", help="several estimators side by side (replaces --agent)")
    parser.add_argument("--association", choices=["known", "ml"], default=None, help="default: ml for victoria")
    parser.add_argument("--particles", type=int, default=100)
    parser.add_argument("--estimator-seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("results_run"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slam-run`` with ``argv`` (default: the command line); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    names = args.compare or [args.agent]
    unknown = [n for n in names if n not in PRESETS and n != BASELINE]
    if unknown:
        parser.error(f"unknown estimator(s) {unknown}; valid: {sorted(PRESETS)} and {BASELINE}")
    if args.particles < 1:
        parser.error(f"--particles must be >= 1, got {args.particles}")
    if args.association is None:
        args.association = "ml" if (args.dataset == "victoria" or args.hide_ids) else "known"
    try:
        log = load_log(args)
    except (OSError, ValueError) as err:
        parser.error(str(err))
    args.out.mkdir(parents=True, exist_ok=True)
    runs, metrics_out, failed = {}, {}, 0
    for name in names:
        start = time.perf_counter()
        try:
            estimator = build(name, log, args)
            result = replay(estimator, log)
            estimate = estimator.estimate()
            metrics = evaluate(log, result, estimate)
            runs[name] = (result, estimate, metrics)
            metrics_out[name] = {"status": "ok", **metrics, "diagnostics": _small(result.diagnostics)}
        except Exception as err:  # report and go on with the others
            failed += 1
            metrics_out[name] = {"status": f"error: {type(err).__name__}: {err}", "traceback": traceback.format_exc()}
        print(f"{name}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    header = {"log": log.scenario, "steps": log.n_steps, "scans": log.n_scans, "association": args.association}
    (args.out / "metrics.json").write_text(json.dumps({**header, "estimators": metrics_out}, indent=1) + "\n")
    if runs:
        trajectory_figure(log, runs, args.out / "trajectory.png")
    print(f"| estimator | ATE [m] | landmark RMSE [m] | map OSPA [m] | landmarks | wall time [s] | ({log.scenario})")
    print("|---|---:|---:|---:|---:|---:|")
    for name, m in metrics_out.items():
        if m["status"] != "ok":
            print(f"| {name} | {m['status']} |")
            continue
        cells = [m.get(k, float("nan")) for k in ("ate_m", "landmark_rmse_m", "map_ospa_m")]
        print(
            f"| {name} | " + " | ".join(f"{c:.3f}" for c in cells) + f" | {m['landmarks']} | {m['wall_time_s']:.1f} |"
        )
    return 1 if failed else 0


def _small(diagnostics: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in diagnostics.items() if k != "ess"}
    if diagnostics.get("ess"):
        out["ess_mean"] = float(np.mean(diagnostics["ess"]))
    return out


if __name__ == "__main__":
    sys.exit(main())
