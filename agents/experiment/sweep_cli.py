"""``slam-sweep``: a grid of plans x scenarios x noise x particles x association x seeds, one command.

    slam-sweep sweep.toml --out results/sweep
    slam-sweep --plans all --noise low high --runs 30 --out results/sweep
    slam-sweep sweep.toml --out results/sweep --executor dask --scheduler tcp://host:8786
    slam-sweep --plans fastslam2 hybrid --datasets utias:../shared/data/utias_mrclam/MRCLAM_Dataset6 --association ml

The flags are the keys of a sweep file (:class:`agents.experiment.sweep.SweepSpec`) and win over
the file's values. Exit codes: 0 when every run finished, 1 when a run failed, 2 for bad options,
130 on Ctrl-C or SIGTERM (finished tasks are kept and the same command resumes).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from agents.experiment.errors import run_command, run_stoppable
from agents.experiment.numerics import mixed_numerics_warning
from agents.experiment.options import add_executor_arguments, add_store_arguments, executor_from_arguments
from agents.experiment.runner import run_tasks
from agents.experiment.sweep import SWEEP_TASKS, SweepSpec, read_sweep_file

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The options of ``slam-sweep``."""
    parser = argparse.ArgumentParser(prog="slam-sweep", description=__doc__.split("\n")[0].split(": ", 1)[1])
    parser.add_argument("spec", nargs="?", type=Path, help="a sweep file (.toml or .json); flags override it")
    parser.add_argument("--plans", nargs="+", help="plan codes ('C C U U', '--LL'), 'all', or agent names")
    parser.add_argument("--scenarios", nargs="+", help="built-in scenario names or JSON files (paper41)")
    parser.add_argument("--datasets", nargs="+",
                        help="real logs: 'utias:FOLDER' (one cell per robot) or 'victoria:FOLDER'; "
                             "without --scenarios, no simulated scenario runs")  # fmt: skip
    parser.add_argument("--noise", nargs="+", help="noise presets or 'sigma_b=0.05,sigma_r=0.2' (low high)")
    parser.add_argument("--dataset-noise", nargs="+",
                        help="the datasets' noise: 'dataset' or 'sigma_r=0.3,...' over it (dataset)")  # fmt: skip
    parser.add_argument("--particles", nargs="+", type=int, help="particle counts (100)")
    parser.add_argument("--association", nargs="+", help="known, ml and/or jcbb (known)")
    parser.add_argument("--runs", type=int, help="seeds per cell (30)")
    parser.add_argument("--seed", type=int, dest="first_seed", help="first simulator seed (0)")
    parser.add_argument("--out", type=Path, default=Path("results_sweep"), help="output folder (results_sweep/)")
    add_executor_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_store_arguments(parser)
    return parser


def spec_from_arguments(args: argparse.Namespace) -> SweepSpec:
    """The sweep file's table (or the defaults) with the flags given on the command line over it."""
    table = read_sweep_file(args.spec) if args.spec is not None else {}
    keys = ("plans", "scenarios", "datasets", "noise", "dataset_noise", "particles", "association", "runs",
            "first_seed")  # fmt: skip
    flags = {k: getattr(args, k) for k in keys if getattr(args, k) is not None}
    return SweepSpec.from_mapping(table | flags, str(args.spec or "the flags"))


def _main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        spec = spec_from_arguments(args)
        executor = executor_from_arguments(args)
    except (ValueError, TypeError, OSError, ImportError) as err:
        parser.error(str(err))  # exit code 2, before any work

    from agents.experiment.sweep_report import write_sweep_outputs

    start = time.perf_counter()
    records = run_stoppable(
        parser,
        lambda: run_tasks(
            SWEEP_TASKS, spec, args.out, executor, progress=not args.no_progress, force_resume=args.force_resume,
            label="slam-sweep", retry_failed=args.retry_failed,
        ),
    )  # fmt: skip
    if records is None:
        return 130
    summary = write_sweep_outputs(spec, records, args.out)
    mixed = mixed_numerics_warning(summary["numerics"])
    if mixed:
        print(mixed, file=sys.stderr)
    print("\n".join(summary["verdict"]))
    failed = sum(e["status"] != "ok" for r in records for e in r.agents)
    runs = sum(len(r.agents) for r in records)
    print(
        f"\n{len(records)} tasks ({runs} runs) in {time.perf_counter() - start:.1f} s; outputs in {args.out}/"
        + (f"; {failed} runs FAILED (see {args.out}/runs.csv and {args.out}/logs/)" if failed else "")
    )
    return 1 if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slam-sweep`` with ``argv`` (default: the command line); return the exit code."""
    return run_command(build_parser, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
