"""Long simulated runs with estimated association: no divergence over many laps.

paper41 at high noise with the ids hidden, ``--loops`` laps, the hybrid with
known association (the true ids of the same shuffled log) and with ML
association, paired over ``--seeds``. Reports each run's final and
time-averaged position error, the ratio ML / known of the final error, and the
divergence guard's flag.

Run: ``python benchmarks/bench_long_runs.py [--loops 10] [--seeds 0 1 2 3 4] [--particles 100] [--jobs 2]``;
writes benchmarks/results/local/<name>.json (long_runs).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _results import save_result

import agents
import slam_env


def one_seed(task: tuple[int, int, int]) -> dict:
    seed, loops, particles = task
    hidden = slam_env.simulate("paper41", "high", seed=seed, loops=loops, hide_ids=True)
    known = dataclasses.replace(hidden, scan_ids=hidden.scan_true_ids.copy())
    out: dict = {"seed": seed}
    for name, log, association in (("known", known, "known"), ("ml", hidden, "ml")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            est = agents.for_log("hybrid", log, n_particles=particles, seed=1000 + seed, association=association)
            result = agents.replay(est, log)
        out[name] = {
            "final_position_error_m": result.final_position_error,
            "position_error_mean_m": result.position_error_mean,
            "landmarks": result.landmark_count,
            "diverged": bool(result.diagnostics.get("diverged", False)),
            "gate_failure_share_max": result.diagnostics.get("gate_failure_share_max"),
            "wall_time_s": result.wall_time_s,
        }
    out["final_ratio_ml_known"] = out["ml"]["final_position_error_m"] / out["known"]["final_position_error_m"]
    return out


def main(seeds: list[int], loops: int, particles: int, jobs: int) -> dict:
    with ProcessPoolExecutor(jobs) as pool:
        runs = list(pool.map(one_seed, [(s, loops, particles) for s in seeds]))
    ratios = [r["final_ratio_ml_known"] for r in runs]
    return {"loops": loops, "particles": particles, "seeds": seeds, "max_final_ratio": float(np.max(ratios)),
            "any_diverged": any(r["ml"]["diverged"] or r["known"]["diverged"] for r in runs), "runs": runs}  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--loops", type=int, default=10)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--particles", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--name", default="long_runs", help="results file name (long_runs)")
    args = parser.parse_args()
    result = main(args.seeds, args.loops, args.particles, args.jobs)
    save_result(args.name, result, indent=1)
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=1))
    for r in result["runs"]:
        print(r["seed"], {k: round(r[k]["final_position_error_m"], 2) for k in ("known", "ml")}, r["ml"]["diverged"])
