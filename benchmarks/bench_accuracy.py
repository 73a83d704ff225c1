"""Accuracy of every preset on paper41: 10 seeds x {low, high} noise, 100 particles.

Run: ``python benchmarks/bench_accuracy.py [--seeds 10] [--jobs 2]``; writes
benchmarks/results/local/accuracy.json and prints a table. The slow end-to-end test
(tests/agents/test_end_to_end.py) bounds three of these seeds by the figures
measured here, with a margin.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _results import save_result

import agents
import slam_env

PRESETS = tuple(sorted(agents.PRESETS))  # the five of the seed paper and Kim et al.'s three


def one_run(task: tuple[str, int]) -> dict:
    noise, seed = task
    log = slam_env.simulate("paper41", noise, seed=seed)
    rows = []
    for name in PRESETS:
        est = agents.make(name, log.config, n_landmarks=log.true_landmarks.shape[0], seed=1000 + seed)
        result = agents.replay(est, log)
        rows.append(
            {
                "noise": noise,
                "seed": seed,
                "agent": name,
                "position_error_mean": result.position_error_mean,
                "final_landmark_error": result.final_landmark_error,
                "wall_time_s": result.wall_time_s,
            }
        )
    return rows


def main(seeds: int = 10, jobs: int = 2) -> dict:
    tasks = [(noise, seed) for noise in ("low", "high") for seed in range(seeds)]
    with ProcessPoolExecutor(jobs) as pool:
        rows = [row for part in pool.map(one_run, tasks) for row in part]
    summary: dict = {}
    for noise in ("low", "high"):
        for name in PRESETS:
            sel = [r for r in rows if r["noise"] == noise and r["agent"] == name]
            pos = np.array([r["position_error_mean"] for r in sel])
            lm = np.array([r["final_landmark_error"] for r in sel])
            summary.setdefault(noise, {})[name] = {
                "position_error_mean": float(pos.mean()),
                "position_error_max": float(pos.max()),
                "final_landmark_error_mean": float(lm.mean()),
                "final_landmark_error_max": float(lm.max()),
                "wall_time_s_mean": float(np.mean([r["wall_time_s"] for r in sel])),
            }
    save_result("accuracy", {"seeds": seeds, "summary": summary, "runs": rows}, indent=1)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    summary = main(args.seeds, args.jobs)
    print(f"{'noise':6s} {'agent':10s} {'pos mean':>9s} {'pos max':>8s} {'lm mean':>8s} {'lm max':>7s} {'wall s':>7s}")
    for noise, per in summary.items():
        for name, s in per.items():
            print(
                f"{noise:6s} {name:10s} {s['position_error_mean']:9.3f} {s['position_error_max']:8.3f} "
                f"{s['final_landmark_error_mean']:8.3f} {s['final_landmark_error_max']:7.3f} "
                f"{s['wall_time_s_mean']:7.2f}"
            )
