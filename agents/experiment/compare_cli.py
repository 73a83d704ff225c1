"""``slam-compare``: the seed paper's comparison (or your own) as one command.

Exit codes: 0 when every run finished, 1 when a run failed (recorded in
runs.csv and logs/), 2 for bad options (before any work), 130 on Ctrl-C
(finished runs are kept and a rerun resumes).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from agents.experiment.errors import run_command, run_stoppable
from agents.experiment.numerics import mixed_numerics_warning
from agents.experiment.options import (
    add_estimator_arguments,
    add_executor_arguments,
    add_log_arguments,
    add_store_arguments,
    agent_names,
    executor_from_arguments,
    spec_from_arguments,
)
from agents.experiment.plugins import AgentSpecError
from agents.experiment.runner import run_experiment
from agents.experiment.spec import DEFAULT_AGENTS, DatasetLogs

QUICK = {"runs": 2, "particles": 30}


def build_parser() -> argparse.ArgumentParser:
    """The options of ``slam-compare`` (README: "What slam-compare writes")."""
    parser = argparse.ArgumentParser(
        prog="slam-compare",
        description="Paired comparison of FastSLAM estimators on simulated episodes or a dataset "
        "(defaults: the seed paper's study, paper41 at low and high noise, 10 runs, 100 particles).",
    )
    add_log_arguments(parser)
    parser.add_argument("--noise", nargs="+", default=["low", "high"], help="noise presets (low high)")
    parser.add_argument("--runs", type=int, default=None, help="runs per noise level (10; utias: 5 robots)")
    parser.add_argument("--agents", nargs="+", default=list(DEFAULT_AGENTS), help=agent_names())
    parser.add_argument(
        "--seed", type=int, default=None, help="first simulator seed (0); with --dataset utias the first robot (1)"
    )
    add_estimator_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (results/)")
    parser.add_argument("--quick", action="store_true", help="smoke configuration: 2 runs, 30 particles")
    parser.add_argument("--animate", action="store_true", help="also write a GIF of the first run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_arguments(parser)
    add_store_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slam-compare`` with ``argv`` (default: the command line); return the exit code.

    An unexpected internal error prints one line and keeps its traceback in ``<out>/logs/``.
    """
    return run_command(build_parser, _main, argv)


def _main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The command's work, once the options are parsed."""
    # runs are robots for UTIAS (all five, or the first two with --quick) and the one log for Victoria Park
    dataset_runs = {"utias": QUICK["runs"] if args.quick else 5, "victoria": 1}
    default_runs = dataset_runs.get(args.dataset, QUICK["runs"] if args.quick else 10)
    runs = args.runs if args.runs is not None else default_runs
    particles = args.particles if args.particles is not None else (QUICK["particles"] if args.quick else 100)
    first = args.seed if args.seed is not None else (1 if args.dataset == "utias" else 0)
    try:
        executor = executor_from_arguments(args)
        spec = spec_from_arguments(args, args.agents, noise=args.noise, runs=runs, first=first, particles=particles)
        if isinstance(spec.logs, DatasetLogs):  # a dataset that cannot be read is the user's to fix: say so now
            spec.logs.load(*spec.tasks()[0])
    except (ValueError, TypeError, OSError, ImportError, AgentSpecError) as err:
        parser.error(str(err))  # exit code 2, before any work

    from agents.experiment.report import summary_table, write_outputs

    start = time.perf_counter()
    records = run_stoppable(  # SIGTERM stops the experiment as Ctrl-C does
        parser,
        lambda: run_experiment(
            spec,
            args.out,
            progress=not args.no_progress,
            force_resume=args.force_resume,
            executor=executor,
            retry_failed=args.retry_failed,
        ),
    )
    if records is None:
        return 130
    summary = write_outputs(spec, records, args.out)
    mixed = mixed_numerics_warning(summary["numerics"])
    if mixed:
        print(mixed, file=sys.stderr)
    if args.animate:
        from agents.experiment.animate import animate_run

        print(f"animation: {animate_run(spec, args.out)}")
    print("\n".join(summary_table(spec, summary)))
    failed = sum(e["status"] != "ok" for r in records for e in r.agents)
    print(
        f"\n{len(records)} runs in {time.perf_counter() - start:.1f} s; outputs in {args.out}/"
        + (f"; {failed} agent runs FAILED (see runs.csv and {args.out}/logs/)" if failed else "")
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
