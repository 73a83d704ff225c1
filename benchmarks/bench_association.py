"""Estimated (maximum-likelihood) against known data association on paper41, ids hidden.

For each seed the env hides the ids (and shuffles each scan); the known-association
run gets the true ids of the same shuffled log, so the two are paired. A third run
adds clutter at one false detection per scan. Hybrid, 100 particles, low noise.

Run: ``python benchmarks/bench_association.py [--seeds 10] [--jobs 2]``; writes
benchmarks/results/association.json. tests/agents/test_association.py bounds
three of these seeds by the figures measured here.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _results import save_result

import agents
import slam_env
from agents.metrics import matched_landmark_error


def spurious_landmarks(estimated: np.ndarray, true: np.ndarray, radius: float = 3.0) -> int:
    """Estimated landmarks farther than ``radius`` [m] from every true landmark."""
    if not len(estimated):
        return 0
    d = np.linalg.norm(estimated[:, None] - true[None], axis=-1).min(axis=1)
    return int(np.sum(d > radius))


def one_seed(seed: int) -> dict:
    hidden = slam_env.simulate("paper41", "low", seed=seed, hide_ids=True)
    oracle = dataclasses.replace(hidden, scan_ids=hidden.scan_true_ids.copy())
    cluttered = slam_env.simulate("paper41", "low", seed=seed, hide_ids=True, sensor={"clutter_rate": 1.0})
    row: dict = {"seed": seed}
    for label, log, association in (("known", oracle, "known"), ("ml", hidden, "ml"), ("ml_clutter", cluttered, "ml")):
        est = agents.from_log_config("hybrid", log.config, 41, seed=1000 + seed, association=association)
        result = agents.replay(est, log)
        final = est.estimate().landmark_means
        row[label] = {
            "position_error_mean": result.position_error_mean,
            "landmark_error_final": matched_landmark_error(final, log.true_landmarks),
            "landmarks": result.landmark_count,
            "spurious": spurious_landmarks(final, log.true_landmarks),
            "ospa": result.map_ospa,
            "wall_time_s": result.wall_time_s,
        }
    return row


def main(seeds: int = 10, jobs: int = 2) -> dict:
    with ProcessPoolExecutor(jobs) as pool:
        rows = list(pool.map(one_seed, range(seeds)))
    summary = {}
    for label in ("known", "ml", "ml_clutter"):
        summary[label] = {
            key: float(np.mean([r[label][key] for r in rows]))
            for key in ("position_error_mean", "landmark_error_final", "landmarks", "spurious", "ospa", "wall_time_s")
        }
        summary[label]["spurious_max"] = int(max(r[label]["spurious"] for r in rows))
    save_result("association", {"seeds": seeds, "summary": summary, "runs": rows}, indent=1)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print(json.dumps(main(args.seeds, args.jobs), indent=1))
