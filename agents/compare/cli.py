"""``slam-compare``: the seed paper's comparison (or your own) as one command.

Exit codes: 0 when every run finished, 1 when a run failed (recorded in
runs.csv and logs/), 2 for bad options (before any work), 130 on Ctrl-C
(finished runs are kept and a rerun resumes).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from agents.compare.runner import (
    DEFAULT_AGENTS,
    ConfigMismatchError,
    ExperimentConfig,
    resolve_agent,
    run_experiment,
)

QUICK = {"runs": 2, "particles": 30}


def build_parser() -> argparse.ArgumentParser:
    """The options of ``slam-compare`` (README: "What slam-compare writes")."""
    parser = argparse.ArgumentParser(
        prog="slam-compare",
        description="Paired comparison of FastSLAM estimators on simulated episodes "
        "(defaults: the seed paper's study, paper41 at low and high noise, 10 runs, 100 particles).",
    )
    parser.add_argument("--scenario", default="paper41", help="built-in scenario name or JSON file (paper41)")
    parser.add_argument(
        "--dataset",
        choices=["sim", "utias", "victoria"],
        default="sim",
        help="sim (default) simulates --scenario; utias runs robots --seed.. (1-5), victoria its one log",
    )
    parser.add_argument("--path", help="dataset folder for --dataset utias / victoria")
    parser.add_argument("--association", choices=["known", "ml"], default=None, help="known (ml for victoria)")
    parser.add_argument("--noise", nargs="+", default=["low", "high"], help="noise presets (low high)")
    parser.add_argument("--runs", type=int, default=None, help="runs per noise level (10)")
    parser.add_argument("--particles", type=int, default=None, help="particles per estimator (100)")
    parser.add_argument(
        "--agents",
        nargs="+",
        default=list(DEFAULT_AGENTS),
        help="built-in names (fastslam1 fastslam2 ufastslam cfastslam hybrid) or module:Class / path.py:Class",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="first simulator seed (0); with --dataset utias the first robot (1)"
    )
    parser.add_argument("--loops", type=int, default=1, help="laps of the route per run (1)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes (all cores)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (results/)")
    parser.add_argument("--quick", action="store_true", help="smoke configuration: 2 runs, 30 particles")
    parser.add_argument("--animate", action="store_true", help="also write a GIF of the first run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slam-compare`` with ``argv`` (default: the command line); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    dataset_runs = {"utias": 5, "victoria": 1}
    default_runs = dataset_runs.get(args.dataset, QUICK["runs"] if args.quick else 10)
    runs = args.runs if args.runs is not None else default_runs
    particles = args.particles if args.particles is not None else (QUICK["particles"] if args.quick else 100)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    try:
        dataset = args.dataset != "sim"
        association = args.association or ("ml" if args.dataset == "victoria" else "known")
        config = ExperimentConfig(
            scenario=args.scenario,
            noise=(args.dataset,) if dataset else tuple(args.noise),
            runs=runs,
            particles=particles,
            agents=tuple(args.agents),
            seed=(args.seed if args.seed != 0 else 1) if args.dataset == "utias" else args.seed,
            loops=args.loops,
            dataset=args.dataset,
            path=args.path,
            association=association,
        )
        for spec in config.agents:
            resolve_agent(spec)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))  # exit code 2, before any work

    from agents.compare.report import summary_table, write_outputs

    start = time.perf_counter()
    try:
        records = run_experiment(config, args.out, jobs=args.jobs, progress=not args.no_progress)
    except ConfigMismatchError as err:
        parser.error(str(err))
    except KeyboardInterrupt:
        print("\ninterrupted: finished runs are kept; run the same command again to resume", file=sys.stderr)
        return 130
    summary = write_outputs(config, records, args.out)
    if args.animate:
        from agents.compare.animate import animate_run

        print(f"animation: {animate_run(config, args.out)}")
    print("\n".join(summary_table(config, summary)))
    failed = sum(e["status"] != "ok" for r in records for e in r.agents)
    print(
        f"\n{len(records)} runs in {time.perf_counter() - start:.1f} s; outputs in {args.out}/"
        + (f"; {failed} agent runs FAILED (see runs.csv and {args.out}/logs/)" if failed else "")
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
