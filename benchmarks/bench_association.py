"""Estimated (maximum-likelihood) against known data association on paper41, ids hidden.

For each scenario seed the env hides the ids (and shuffles each scan); the
known-association run gets the true ids of the same shuffled log, so the two are
paired. A third run adds clutter at one false detection per scan. Hybrid, 100
particles, low noise (``--noise high``: paper41's high noise).

One filter run per scenario seed is not enough to compare the two: the runs'
random streams part at the first measurement that ML association treats
differently (a discard, about 1% of them), and from there the run-to-run spread
of a 10-seed mean (about 0.2 m) is larger than the difference being measured.
Each scenario seed is therefore run with ``--repeats`` filter seeds, and the
ratio of the ML and known means is reported with the standard error of the
paired per-run differences.

Run: ``python benchmarks/bench_association.py [--seeds 10] [--first-seed 0] [--repeats 5] [--jobs 2]
[--noise low|high]``;
writes benchmarks/results/local/association.json. tests/agents/test_association.py
bounds three of these runs by the figures measured here.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from _maps import landmarks_as_reported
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


#: the per-run figures the summary averages
SUMMARY_KEYS = ("position_error_mean", "landmark_error_final", "landmarks", "spurious", "spurious_every_landmark",
                "ospa", "wall_time_s")  # fmt: skip


def every_landmark(est: Any) -> np.ndarray:
    """The most probable particle's landmarks with what ``report_after`` and ``report_detection_share``
    leave out of the map estimate counted in (every landmark it holds; the estimate itself for known
    association)."""
    held = landmarks_as_reported(est, 0, 0.0)
    return est.estimate().landmark_means if held is None else held


def one_seed(seed: int, repeat: int = 0, ml_options: dict | None = None, noise: str = "low") -> dict:
    """The three paired runs of scenario ``seed`` at ``noise`` with filter seed 1000 + 1000 * repeat + seed;
    ``ml_options`` go to the two ML estimators."""
    hidden = slam_env.simulate("paper41", noise, seed=seed, hide_ids=True)
    oracle = dataclasses.replace(hidden, scan_ids=hidden.scan_true_ids.copy())
    cluttered = slam_env.simulate("paper41", noise, seed=seed, hide_ids=True, sensor={"clutter_rate": 1.0})
    filter_seed = 1000 + 1000 * repeat + seed
    row: dict = {"seed": seed, "repeat": repeat}
    for label, log, association in (("known", oracle, "known"), ("ml", hidden, "ml"), ("ml_clutter", cluttered, "ml")):
        options = dict(ml_options or {}) if association == "ml" else {}
        est = agents.make("hybrid", log.config, n_landmarks=41, seed=filter_seed, association=association, **options)
        result = agents.replay(est, log)
        final = est.estimate().landmark_means
        row[label] = {
            "position_error_mean": result.position_error_mean,
            "landmark_error_final": matched_landmark_error(final, log.true_landmarks),
            "landmarks": result.landmark_count,
            "spurious": spurious_landmarks(final, log.true_landmarks),
            "spurious_every_landmark": spurious_landmarks(every_landmark(est), log.true_landmarks),
            "ospa": result.map_ospa,
            "wall_time_s": result.wall_time_s,
            "diverged": bool(result.diagnostics.get("diverged", False)),
            "nis_window_max": result.diagnostics.get("nis_window_max"),
        }
    return row


def _run(job: tuple[int, int, dict, str]) -> dict:
    return one_seed(*job)


def paired_ratio(rows: list[dict], label: str, key: str) -> dict:
    """Mean of ``label`` over the mean of "known" for ``key``, with the paired standard error."""
    ml = np.array([r[label][key] for r in rows])
    known = np.array([r["known"][key] for r in rows])
    diff_se = float(np.std(ml - known, ddof=1) / np.sqrt(len(rows)))
    difference = float(ml.mean() - known.mean())
    return {"ratio": float(ml.mean() / known.mean()), "difference": difference, "difference_se": diff_se}


def main(
    seeds: int = 10,
    repeats: int = 5,
    jobs: int = 2,
    ml_options: dict | None = None,
    name: str = "association",
    first_seed: int = 0,
    noise: str = "low",
) -> dict:
    scenario_seeds = range(first_seed, first_seed + seeds)
    jobs_list = [(seed, repeat, ml_options or {}, noise) for repeat in range(repeats) for seed in scenario_seeds]
    with ProcessPoolExecutor(jobs) as pool:
        rows = list(pool.map(_run, jobs_list))
    summary: dict = {}
    for label in ("known", "ml", "ml_clutter"):
        summary[label] = {key: float(np.mean([r[label][key] for r in rows])) for key in SUMMARY_KEYS}
        summary[label]["spurious_max"] = int(max(r[label]["spurious"] for r in rows))
        if label != "known":
            summary[label]["against_known"] = {
                key: paired_ratio(rows, label, key) for key in ("position_error_mean", "landmark_error_final")
            }
    record = {
        "seeds": seeds,
        "first_seed": first_seed,
        "noise": noise,
        "repeats": repeats,
        "ml_options": ml_options or {},
        "summary": summary,
        "runs": rows,
    }
    save_result(name, record, indent=1)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="the first scenario seed (0)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--ml-options", type=json.loads, default={}, help="ML estimators' options as JSON")
    parser.add_argument("--name", default="association", help="results file name (association)")
    parser.add_argument("--noise", choices=["low", "high"], default="low", help="paper41's noise level (low)")
    args = parser.parse_args()
    summary = main(args.seeds, args.repeats, args.jobs, args.ml_options, args.name, args.first_seed, args.noise)
    print(json.dumps(summary, indent=1))
