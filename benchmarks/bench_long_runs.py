"""Long simulated runs with estimated association: no divergence over many laps.

paper41 at high noise with the ids hidden, ``--loops`` laps, the hybrid with
known association (the true ids of the same shuffled log) and with ML
association, paired over ``--seeds``. Reports each run's final and
time-averaged position error, its error at the end of every lap, the ratio ML /
known of the final error, and the divergence guard's flag. ``--option KEY=VALUE``
sets an estimator setting of both runs (as ``slam-run --option``; the gates only
matter to ML); ``--option association=jcbb`` runs the estimated-association run
(the results' ``"ml"`` entries) with JCBB instead of ML.

Run: ``python benchmarks/bench_long_runs.py [--loops 10] [--seeds 0 1 2 3 4] [--particles 100] [--jobs 2]
[--option gate_new=40 ...] [--first-filter-seed 1000] [--name long_runs]``; writes benchmarks/results/local/<name>.json.
``--summarise FILE [--seeds ...]`` prints :func:`summarise` of a results file's runs instead.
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
from agents.experiment.options import parse_option


def one_seed(task: tuple[int, int, int, dict, int]) -> dict:
    """Scenario ``seed``'s known and estimated-association runs, both with filter seed ``first_filter_seed`` +
    ``seed``; ``task`` = (seed, loops, particles, options, first_filter_seed)."""
    seed, loops, particles, options, first_filter_seed = task
    options = dict(options)
    estimated = options.pop("association", "ml")  # the known run keeps the true ids
    hidden = slam_env.simulate("paper41", "high", seed=seed, loops=loops, hide_ids=True)
    known = dataclasses.replace(hidden, scan_ids=hidden.scan_true_ids.copy())
    out: dict = {"seed": seed, "filter_seed": first_filter_seed + seed, "association": estimated}
    lap_ends = [(lap + 1) * (hidden.n_steps // loops) - 1 for lap in range(loops)]
    for name, log, association in (("known", known, "known"), ("ml", hidden, estimated)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            est = agents.for_log(
                "hybrid", log, n_particles=particles, seed=first_filter_seed + seed, association=association, **options
            )
            result = agents.replay(est, log)
        out[name] = {
            "final_position_error_m": result.final_position_error,
            "position_error_mean_m": result.position_error_mean,
            "lap_errors_m": [float(result.position_error[k]) for k in lap_ends],
            "landmarks": result.landmark_count,
            "diverged": bool(result.diagnostics.get("diverged", False)),
            "gate_failure_share_max": result.diagnostics.get("gate_failure_share_max"),
            "nis_window_max": result.diagnostics.get("nis_window_max"),
            "wall_time_s": result.wall_time_s,
        }
    out["final_ratio_ml_known"] = out["ml"]["final_position_error_m"] / out["known"]["final_position_error_m"]
    return out


def summarise(runs: list[dict]) -> dict:
    """The runs' divergence measures, ML against known association.

    ``max_final_ratio`` is the largest per-run ratio of the final errors (the issue's bound: at most 2 over
    seeds 0-4). A ratio of two final errors is a ratio of two draws, and known association's can be 0.1 m,
    so the summary also gives the ratio of the mean final errors (``mean_final_ratio``), the largest
    per-run ratio of the time-averaged errors (``max_time_averaged_ratio``) and the ratio of their means
    (``mean_time_averaged_ratio``); and whether the divergence guard flagged any run.
    """
    if not runs:
        raise ValueError("runs must hold at least one run")
    final = np.array([[r[k]["final_position_error_m"] for k in ("ml", "known")] for r in runs])
    averaged = np.array([[r[k]["position_error_mean_m"] for k in ("ml", "known")] for r in runs])
    return {
        "max_final_ratio": float(np.max(final[:, 0] / final[:, 1])),
        "mean_final_ratio": float(final[:, 0].mean() / final[:, 1].mean()),
        "max_time_averaged_ratio": float(np.max(averaged[:, 0] / averaged[:, 1])),
        "mean_time_averaged_ratio": float(averaged[:, 0].mean() / averaged[:, 1].mean()),
        "any_diverged": any(r["ml"]["diverged"] or r["known"]["diverged"] for r in runs),
    }


def main(seeds: list[int], loops: int, particles: int, jobs: int, options: dict | None = None,
         first_filter_seed: int = 1000) -> dict:  # fmt: skip
    with ProcessPoolExecutor(jobs) as pool:
        tasks = [(s, loops, particles, dict(options or {}), first_filter_seed) for s in seeds]
        runs = list(pool.map(one_seed, tasks))
    return {"loops": loops, "particles": particles, "seeds": seeds, "first_filter_seed": first_filter_seed,
            "options": dict(options or {}), **summarise(runs), "runs": runs}  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--loops", type=int, default=10)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--particles", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="an estimator setting of both runs, repeatable")  # fmt: skip
    parser.add_argument("--name", default="long_runs", help="results file name (long_runs)")
    parser.add_argument("--first-filter-seed", type=int, default=1000,
                        help="scenario seed s runs the filters with seed FIRST + s (1000)")  # fmt: skip
    parser.add_argument("--summarise", metavar="FILE",
                        help="print the summary of a results file's runs of --seeds (those it holds) "
                        "and stop")  # fmt: skip
    args = parser.parse_args()
    if args.summarise:
        with open(args.summarise) as handle:
            held = {r["seed"]: r for r in json.load(handle)["runs"]}
        chosen = [s for s in args.seeds if s in held]
        if not chosen:
            parser.error(f"--summarise: {args.summarise} holds none of the seeds {args.seeds} (it has {sorted(held)})")
        print(json.dumps({"seeds": chosen, **summarise([held[s] for s in chosen])}, indent=1))
        raise SystemExit(0)
    options = dict(parse_option(t) for t in args.option)
    result = main(args.seeds, args.loops, args.particles, args.jobs, options, args.first_filter_seed)
    save_result(args.name, result, indent=1)
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=1))
    for r in result["runs"]:
        print(r["seed"], {k: round(r[k]["final_position_error_m"], 2) for k in ("known", "ml")}, r["ml"]["diverged"],
              "laps:", {k: [round(e, 2) for e in r[k]["lap_errors_m"]] for k in ("known", "ml")})  # fmt: skip
