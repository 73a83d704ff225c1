"""``slam-run``: one log (a real dataset or a simulated episode), one or several agents, one task of the runner.

Writes ``metrics.json`` (one entry per agent), ``trajectory.png`` (paths and
maps over the ground truth, each after its rigid alignment) and the task's run
file, and prints a table; with ``--export tum|csv`` also each agent's path and
map and the truth in ``<out>/export/`` (:mod:`agents.export`, for evo), and with ``--option keep_lineage=true``
each FastSLAM agent's lineage path as ``<agent>_lineage``. Takes the same agents (built-in, baselines,
plug-ins) and estimator options as ``slam-compare``. Exit code 0 on success,
1 if an agent failed, 2 for bad options or an unreadable dataset.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.experiment.errors import run_command
from agents.experiment.figures import run_trajectory_figure
from agents.experiment.files import atomic_write, json_text
from agents.experiment.options import add_estimator_arguments, add_log_arguments, agent_names, spec_from_arguments
from agents.experiment.plugins import AgentSpecError
from agents.experiment.runner import run_task
from agents.experiment.store import read_task
from agents.export import FORMATS, export_log_truth, export_run

#: metrics.json keys per agent, from the stored metrics (all after the rigid alignment but the counts).
_METRICS = (
    "wall_time_s",
    "landmarks",
    "truth_points",
    "truth_rejected",
    "real_time_factor",
    "ate_m",
    "ate_median_m",
    "lineage_ate_m",
    "aligned_landmark_rmse_m",
    "aligned_map_ospa_m",
    "landmarks_within_1m",
)


def build_parser() -> argparse.ArgumentParser:
    """The options of ``slam-run``."""
    parser = argparse.ArgumentParser(prog="slam-run", description=__doc__.splitlines()[0])
    add_log_arguments(parser)
    parser.add_argument("--robot", type=int, default=1, help="UTIAS robot 1-5 (1)")
    parser.add_argument("--noise", default="low", help="simulated noise preset (low)")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (0)")
    parser.add_argument("--agent", default="hybrid", help=f"the agent (hybrid): {agent_names()}")
    parser.add_argument("--compare", nargs="+", help="several agents side by side (replaces --agent)")
    add_estimator_arguments(parser)
    parser.add_argument("--estimator-seed", type=int, default=1, help="seed of every agent's generator (1)")
    parser.add_argument("--out", type=Path, default=Path("results_run"), help="output folder (results_run/)")
    parser.add_argument(
        "--export", choices=FORMATS, help="also write each path (TUM or CSV), map (CSV) and the truth in OUT/export/"
    )
    return parser


def _entry(agent: dict[str, Any]) -> dict[str, Any]:
    if agent["status"] != "ok":
        return {"status": agent["status"]}
    m = agent["metrics"]
    out: dict[str, Any] = {"status": "ok"}
    for key in _METRICS:
        value = m.get(key)
        if value is not None and value == value:  # NaN: undefined for this log (no truth, no map)
            out[key] = int(value) if key in ("landmarks", "truth_points", "truth_rejected") else value
    out["diverged"] = bool(m.get("diverged", 0.0))
    if agent.get("alignment"):
        out["alignment"] = agent["alignment"]
    out["diagnostics"] = agent["diagnostics"]
    return out


def _export(record: Any, log: Any, folder: Path, fmt: str) -> None:
    """Each agent's stored path and final map, and the log's truth, in ``folder``."""
    arrays = record.arrays
    for position, agent in enumerate(record.agents):
        if agent["status"] != "ok":
            continue
        key = f"agent{position}."
        landmarks = tuple(arrays[key + part] for part in ("landmark_ids", "landmark_means", "landmark_covs"))
        export_run(folder, agent["agent"], arrays["times"], arrays[key + "path"], landmarks, fmt)
        if key + "lineage_path" in arrays:  # --option keep_lineage=true
            export_run(folder, f"{agent['agent']}_lineage", arrays["times"], arrays[key + "lineage_path"], None, fmt)
    export_log_truth(folder, log, fmt)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slam-run`` with ``argv`` (default: the command line); return the exit code.

    An unexpected internal error prints one line and keeps its traceback in ``<out>/logs/``.
    """
    return run_command(build_parser, _main, argv)


def _main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The command's work, once the options are parsed."""
    names = args.compare or [args.agent]
    first = args.robot if args.dataset == "utias" else args.seed
    try:
        spec = spec_from_arguments(
            args,
            names,
            noise=[args.noise],
            runs=1,
            first=first,
            particles=args.particles if args.particles is not None else 100,
            estimator_seed=args.estimator_seed,
        )
        group, index = spec.tasks()[0]
        start = time.perf_counter()
        path = run_task(spec, group, index, args.out)
    except (OSError, ValueError, TypeError, AgentSpecError) as err:
        parser.error(str(err))
    record = read_task(path)
    for agent in record.agents:
        print(f"{agent['agent']}: {agent['metrics'].get('wall_time_s', float('nan')):.1f} s", file=sys.stderr)
    log = spec.logs.load(group, index)
    estimators = {agent["agent"]: _entry(agent) for agent in record.agents}
    header = {"log": log.scenario, "steps": log.n_steps, "scans": log.n_scans, "association": spec.association,
              "numerics": record.numerics}  # fmt: skip
    atomic_write(args.out / "metrics.json", json_text({**header, "estimators": estimators}))
    if any(a["status"] == "ok" for a in record.agents):
        run_trajectory_figure(record, spec.agents, log.scenario, args.out / "trajectory.png")
    if args.export:
        _export(record, log, args.out / "export", args.export)
    print(
        f"| agent | ATE [m] | ATE median [m] | landmark RMSE [m] | map OSPA [m] | landmarks | wall time [s] | "
        f"({log.scenario}; all after the rigid alignment)"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, m in estimators.items():
        if m["status"] != "ok":
            print(f"| {name} | {m['status']} |")
            continue
        cells = [
            m.get(k, float("nan")) for k in ("ate_m", "ate_median_m", "aligned_landmark_rmse_m", "aligned_map_ospa_m")
        ]
        print(
            f"| {name} | " + " | ".join(f"{c:.3f}" for c in cells) + f" | {m['landmarks']} | {m['wall_time_s']:.1f} |"
        )
    print(f"({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return 1 if any(m["status"] != "ok" for m in estimators.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
