"""Victoria Park, the whole log: ATE after rigid alignment at the gated GPS fixes, and map size.

Each (agent, filter seed) replays the log (truck geometry of
``slam_env.datasets.VICTORIA_TRUCK``, detections within 30 m, ML association,
100 particles) through the runner's agent factory, so the settings are those
``slam-run`` and ``slam-compare`` use. Reports per run the ATE (RMSE after the
best rigid alignment at the GPS fixes, jumps rejected by
:func:`agents.evaluation.truth_jumps`), its median, the map's landmark count
and the wall time, and per agent the mean and worst ATE.

Run: ``python benchmarks/bench_victoria.py [--agents hybrid fastslam2 ufastslam] [--seeds 1 2 3]
[--option KEY=VALUE ...] [--duration S] [--jobs 2] [--name victoria_park]``; writes
benchmarks/results/local/<name>.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _results import save_result

from agents.experiment.options import parse_option
from agents.experiment.plugins import resolve_agent
from agents.replay import replay
from slam_env.datasets import VICTORIA_NOISE, load_victoria

DEFAULT_PATH = Path(__file__).resolve().parents[2] / "shared" / "data" / "victoria_park"


def one_run(task: tuple) -> dict:
    path, agent, seed, particles, options, duration, loader = task
    log = load_victoria(path, duration=duration, **loader)
    result = replay(resolve_agent(agent)(log, particles, seed, "ml", options), log)
    m = result.metrics()
    return {
        "agent": agent,
        "seed": seed,
        "options": options,
        **{k: m[k] for k in ("ate_m", "ate_median_m", "truth_points", "truth_rejected", "landmarks", "wall_time_s")},
        "log_duration_s": float(log.times[-1] - log.start_time),
        "scans": log.n_scans,
        "diverged": bool(result.diagnostics.get("diverged", False)),
        "gate_failure_share_max": result.diagnostics.get("gate_failure_share_max"),
        "nis_window_max": result.diagnostics.get("nis_window_max"),
    }


def main(agents: list[str], seeds: list[int], options: dict, particles: int, duration: float | None, jobs: int,
         path: Path = DEFAULT_PATH, loader: dict | None = None) -> dict:  # fmt: skip
    """``loader``: keyword arguments of :func:`slam_env.datasets.load_victoria` (max_range, truck, noise)."""
    tasks = [(str(path), a, s, particles, options, duration, loader or {}) for a in agents for s in seeds]
    with ProcessPoolExecutor(jobs) as pool:
        runs = list(pool.map(one_run, tasks))
    summary = {}
    for agent in agents:
        ate = [r["ate_m"] for r in runs if r["agent"] == agent]
        summary[agent] = {
            "ate_mean_m": float(np.mean(ate)),
            "ate_max_m": float(np.max(ate)),
            "ate_median_mean_m": float(np.mean([r["ate_median_m"] for r in runs if r["agent"] == agent])),
            "landmarks_mean": float(np.mean([r["landmarks"] for r in runs if r["agent"] == agent])),
            "wall_time_s_mean": float(np.mean([r["wall_time_s"] for r in runs if r["agent"] == agent])),
        }
    loader_record = {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in (loader or {}).items()}
    return {"particles": particles, "seeds": seeds, "options": options, "loader": loader_record, "summary": summary,
            "runs": runs}  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", nargs="+", default=["hybrid", "fastslam2", "ufastslam"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--particles", type=int, default=100)
    parser.add_argument("--duration", type=float, default=None, help="use the first S seconds only")
    parser.add_argument("--max-range", type=float, default=None, help="drop detections beyond M m (30)")
    parser.add_argument("--log-noise", action="append", default=[], metavar="KEY=VALUE", help="sigma_v/g/r/b")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--path", type=Path, default=DEFAULT_PATH)
    parser.add_argument("--name", default="victoria_park")
    args = parser.parse_args()
    loader: dict = {} if args.max_range is None else {"max_range": args.max_range}
    if args.log_noise:
        loader["noise"] = dataclasses.replace(VICTORIA_NOISE, **dict(parse_option(o) for o in args.log_noise))
    result = main(args.agents, args.seeds, dict(parse_option(o) for o in args.option), args.particles,
                  args.duration, args.jobs, args.path, loader)  # fmt: skip
    save_result(args.name, result, indent=1)
    print(json.dumps(result["summary"], indent=1))
