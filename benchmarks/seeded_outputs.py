"""Seeded outputs that a change which must not move results has to keep, to the last bit.

Record them before a restructuring or a new backend, and compare after::

    python benchmarks/seeded_outputs.py record  /tmp/before.json
    python benchmarks/seeded_outputs.py compare /tmp/before.json [--tolerance 0]
    python benchmarks/seeded_outputs.py runs OLD/runs.csv NEW/runs.csv [TOL]  # two slam-compare outputs
    python benchmarks/seeded_outputs.py runs OLD/metrics.json NEW/metrics.json  # two slam-run outputs

Each case replays one estimator over one seeded log and keeps its exact
numbers: the time-averaged and final errors, NEES, resampling count, the final
pose and map estimate and a digest of the whole position error series. The
cases cover every preset with known association on simulated logs, every preset
with ML association on a log with hidden ids and clutter, the options that change
the weight or the rule (``exact_weight``, ``ut="kim2008"``, ``revisit_drift``),
and the two real datasets (the first part of each log, built through
``agents.for_log`` so the log's recommended settings are applied). ``compare``
exits 1 and names every case that moved.

The script uses only the public API (``slam_env.simulate``, the dataset
loaders, ``agents.for_log``, ``agents.replay``), so the same file runs on the
code before and after a change.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

import agents
import slam_env

#: The shared datasets (``SLAM_DATA`` overrides the folder beside the checkout).
DATA = Path(os.environ.get("SLAM_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
PRESETS = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")


def head(log: slam_env.EpisodeLog, n_steps: int) -> slam_env.EpisodeLog:
    """The first ``n_steps`` steps of ``log`` with the scans they hold."""
    n_steps = min(n_steps, log.n_steps)
    n_scans = int(np.searchsorted(log.scan_steps, n_steps))
    z = int(log.scan_offsets[n_scans])
    return dataclasses.replace(
        log,
        times=log.times[:n_steps],
        true_poses=log.true_poses[:n_steps],
        odometry=log.odometry[:n_steps],
        controls=log.controls[:n_steps],
        scan_steps=log.scan_steps[:n_scans],
        scan_offsets=log.scan_offsets[: n_scans + 1],
        scan_ids=log.scan_ids[:z],
        scan_ranges=log.scan_ranges[:z],
        scan_bearings=log.scan_bearings[:z],
        scan_true_ids=log.scan_true_ids[:z],
    )


def digest(array: np.ndarray) -> str:
    """SHA-256 (16 hex digits) of an array's float64 bytes."""
    return hashlib.sha256(np.ascontiguousarray(array, dtype=np.float64).tobytes()).hexdigest()[:16]


def outputs(estimator: Any, log: slam_env.EpisodeLog) -> dict[str, Any]:
    """The exact numbers of one replay."""
    result = agents.replay(estimator, log)
    est = estimator.estimate()
    return {
        "position_error_mean": result.position_error_mean,
        "position_error_final": result.final_position_error,
        "landmark_error_mean": result.landmark_error_mean,
        "landmark_error_final": result.final_landmark_error,
        "nees_mean": result.nees_mean,
        "map_ospa": result.map_ospa,
        "landmark_count": result.landmark_count,
        "resample_count": result.diagnostics.get("resample_count"),
        "repairs": result.diagnostics.get("repairs"),
        "pose_mean": est.pose_mean.tolist(),
        "map_sum": float(np.sum(est.landmark_means)),
        "position_error_digest": digest(result.position_error),
        "path_digest": digest(result.path),
    }


def cases(extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """name -> a function returning that case's outputs; ``extra`` options go to every estimator
    (``{"backend": "numpy"}``; empty for code that predates an option)."""
    extra = dict(extra or {})
    out: dict[str, Any] = {}
    logs = {
        "low0": lambda: slam_env.simulate("paper41", "low", seed=0),
        "high1": lambda: slam_env.simulate("paper41", "high", seed=1),
        "hidden2": lambda: slam_env.simulate(
            "paper41", "high", seed=2, hide_ids=True, sensor={"clutter_rate": 1.0, "detection_probability": 0.9}
        ),
    }
    cache: dict[str, slam_env.EpisodeLog] = {}

    def log_of(key: str) -> slam_env.EpisodeLog:
        if key not in cache:
            cache[key] = logs[key]()
        return cache[key]

    def case(log_key: str, name: str, **options: Any):
        return lambda: outputs(
            agents.for_log(name, log_of(log_key), n_particles=50, seed=7, **options, **extra), log_of(log_key)
        )

    for name in PRESETS:
        out[f"sim low0 {name} known"] = case("low0", name)
        out[f"sim high1 {name} known"] = case("high1", name)
        out[f"sim hidden2 {name} ml"] = case("hidden2", name, association="ml")
    out["sim low0 fastslam2 exact_weight"] = case("low0", "fastslam2", exact_weight=True)
    out["sim high1 ufastslam kim2008"] = case("high1", "ufastslam", ut="kim2008")
    out["sim hidden2 hybrid ml no-revisit-drift"] = case("hidden2", "hybrid", association="ml", revisit_drift=False)
    utias = DATA / "utias_mrclam" / "MRCLAM_Dataset6"
    if utias.is_dir():
        from slam_env.datasets import load_utias

        def utias_case(name: str, association: str):
            def run() -> dict[str, Any]:
                log = head(load_utias(utias, 1), 12_000)
                return outputs(agents.for_log(name, log, n_particles=50, seed=3, association=association, **extra), log)

            return run

        for name in ("fastslam2", "hybrid"):
            for association in ("known", "ml"):
                out[f"utias robot1 {name} {association}"] = utias_case(name, association)
    victoria = DATA / "victoria_park"
    if victoria.is_dir():
        from slam_env.datasets import load_victoria

        def victoria_case() -> dict[str, Any]:
            log = head(load_victoria(victoria), 8_000)
            return outputs(agents.for_log("hybrid", log, n_particles=30, seed=5, association="ml", **extra), log)

        out["victoria head hybrid ml"] = victoria_case
    return out


def record(path: Path, extra: dict[str, Any] | None = None) -> None:
    results = {}
    for name, run in cases(extra).items():
        results[name] = run()
        print(f"{name}: {results[name]['position_error_mean']!r}", file=sys.stderr)
    path.write_text(json.dumps(results, indent=1) + "\n")


def _differences(before: Any, after: Any, tolerance: float, key: str = "") -> list[str]:
    if isinstance(before, dict) and isinstance(after, dict):
        found = []
        for k in sorted(set(before) | set(after)):
            if k not in before or k not in after:
                found.append(f"{key}.{k}: only in {'before' if k in before else 'after'}")
            else:
                found += _differences(before[k], after[k], tolerance, f"{key}.{k}")
        return found
    if isinstance(before, list) and isinstance(after, list) and len(before) == len(after):
        return [
            d
            for i, (b, a) in enumerate(zip(before, after, strict=True))
            for d in _differences(b, a, tolerance, f"{key}[{i}]")
        ]
    if isinstance(before, float) and isinstance(after, float):
        if np.isnan(before) and np.isnan(after):
            return []
        if abs(before - after) <= tolerance * max(1.0, abs(before)):
            return []
    elif before == after:
        return []
    return [f"{key}: {before!r} -> {after!r}"]


def compare(path: Path, tolerance: float, extra: dict[str, Any] | None = None) -> int:
    before = json.loads(path.read_text())
    moved = 0
    for name, run in cases(extra).items():
        if name not in before:
            print(f"{name}: not recorded before", file=sys.stderr)
            continue
        diffs = _differences(before[name], json.loads(json.dumps(run())), tolerance)
        if any("digest" in d for d in diffs) and tolerance > 0:
            diffs = [d for d in diffs if "digest" not in d]  # digests are bitwise; the tolerance is for values
        moved += bool(diffs)
        print(f"{name}: {'MOVED ' + '; '.join(diffs) if diffs else 'unchanged'}")
    print(f"{moved} case(s) moved")
    return 1 if moved else 0


#: metrics.json keys renamed since the first release: the aligned map errors are named as such.
RENAMED = {"map_ospa_m": "aligned_map_ospa_m", "landmark_rmse_m": "aligned_landmark_rmse_m"}
#: what a rerun may change: timings.
TIMINGS = {"wall_time_s", "real_time_factor"}


def _same_cell(x: str, y: str, tolerance: float) -> bool:
    """Two CSV cells: equal text, or numbers within the relative ``tolerance``."""
    if x == y:
        return True
    try:
        fx, fy = float(x), float(y)
    except ValueError:
        return False
    return abs(fx - fy) <= tolerance * max(1.0, abs(fx))


def compare_command_outputs(before: Path, after: Path, tolerance: float = 0.0) -> int:
    """Compare two ``runs.csv`` (slam-compare) or ``metrics.json`` (slam-run) files, timings left out
    (``runs.csv`` numbers within the relative ``tolerance``; 0: exact)."""
    if before.suffix == ".csv":
        import csv

        def rows(path: Path) -> dict:
            return {
                (r["noise"], r["seed"], r["agent"]): {k: v for k, v in r.items() if k not in TIMINGS}
                for r in csv.DictReader(path.open())
            }

        a, b = rows(before), rows(after)

        def same(x: dict | None, y: dict | None) -> bool:
            if x is None or y is None or set(x) != set(y):
                return x == y
            return all(_same_cell(x[k], y[k], tolerance) for k in x)

        moved = sorted(str(k) for k in set(a) | set(b) if not same(a.get(k), b.get(k)))
    else:
        a, b = json.loads(before.read_text()), json.loads(after.read_text())
        moved = [k for k in a if k != "estimators" and a[k] != b.get(k)]
        for agent, m in a["estimators"].items():
            n = b["estimators"].get(agent, {})
            moved += [f"{agent}.{k}" for k, v in m.items() if k not in TIMINGS and n.get(RENAMED.get(k, k)) != v]
    print(f"{len(a)} entries compared; moved: {moved or 'none'}")
    return 1 if moved else 0


if __name__ == "__main__":
    if len(sys.argv) in (4, 5) and sys.argv[1] == "runs":
        tolerance = float(sys.argv[4]) if len(sys.argv) == 5 else 0.0
        sys.exit(compare_command_outputs(Path(sys.argv[2]), Path(sys.argv[3]), tolerance))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["record", "compare"], help="(or: runs OLD NEW, see the docstring)")
    parser.add_argument("file", type=Path)
    parser.add_argument("--tolerance", type=float, default=0.0, help="relative tolerance for floats (0: exact)")
    parser.add_argument("--backend", choices=["numpy", "numba"], help="the estimators' backend (default: theirs)")
    args = parser.parse_args()
    extra = {"backend": args.backend} if args.backend else {}
    if args.action == "record":
        record(args.file, extra)
    else:
        sys.exit(compare(args.file, args.tolerance, extra))
