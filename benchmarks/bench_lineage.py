"""The lineage path against the smoothers: how far FastSLAM's path posterior is from the batch optimum.

Runs the README's reference comparison (``slam-compare --agents fastslam1 fastslam2 ufastslam cfastslam
hybrid gtsam-batch gtsam-isam2 --runs 10``, paper41 at low and high noise, 100 particles, the same seeds)
with ``--option keep_lineage=true``, and reads back from its run files each filter's time-averaged
position error (unaligned, the table's metric) for the causal path and for the lineage path
(:meth:`agents.fastslam.FastSLAM.lineage_path`; the metrics ``position_error_mean`` and
``lineage_position_error_mean``), beside the two smoothers'. ``ratio_to_batch`` is run
by run: a filter's error over ``gtsam-batch``'s on the same log.

Needs the ``reference`` extra (GTSAM). Run: ``python benchmarks/bench_lineage.py [--runs 10] [--jobs 2]
[--name lineage_paper41]``; writes benchmarks/results/local/<name>.json.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _results import save_result

from agents.experiment.compare_cli import main as slam_compare
from agents.experiment.store import read_task, task_path

FILTERS = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")
SMOOTHERS = ("gtsam-batch", "gtsam-isam2")
NOISE = ("low", "high")


def summarise(rows: list[dict], agent: str) -> dict:
    """``agent``'s mean errors and mean ratios to the batch smoother over ``rows``, and how often the lineage
    path was the better one."""
    summary = {}
    for kind in ("path", "lineage"):
        if kind not in rows[0][agent]:
            continue
        summary[f"{kind}_mean_m"] = float(np.mean([r[agent][kind] for r in rows]))
        summary[f"{kind}_ratio_to_batch_mean"] = float(np.mean([r[agent]["ratio_to_batch"][kind] for r in rows]))
    if "lineage" in rows[0][agent]:
        summary["lineage_lower_in"] = int(sum(r[agent]["lineage"] < r[agent]["path"] for r in rows))
    return summary


def main(runs: int = 10, jobs: int = 2, name: str = "lineage_paper41") -> dict:
    agents = (*FILTERS, *SMOOTHERS)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "compare"
        code = slam_compare(["--agents", *agents, "--runs", str(runs), "--option", "keep_lineage=true",
                             "--jobs", str(jobs), "--no-progress", "--out", str(out)])  # fmt: skip
        if code != 0:
            raise RuntimeError(f"slam-compare exited with {code}")
        result: dict = {"scenario": "paper41", "particles": 100, "runs": runs, "noise": {}}
        for noise in NOISE:
            rows = []
            for seed in range(runs):
                rec = read_task(task_path(out, noise, seed))
                batch = rec.agents[agents.index("gtsam-batch")]["metrics"]["position_error_mean"]
                row: dict = {"seed": seed}
                for position, agent in enumerate(agents):
                    metrics = rec.agents[position]["metrics"]
                    row[agent] = {"path": metrics["position_error_mean"]}
                    if np.isfinite(metrics.get("lineage_position_error_mean", np.nan)):  # the filters keep one
                        row[agent]["lineage"] = metrics["lineage_position_error_mean"]
                    row[agent]["ratio_to_batch"] = {k: v / batch for k, v in row[agent].items()}
                rows.append(row)
            result["noise"][noise] = {"summary": {agent: summarise(rows, agent) for agent in agents}, "runs": rows}
    save_result(name, result)
    return result


def table(result: dict) -> str:
    """The README's table: each filter's path and lineage errors, and their ratios to the batch smoother."""
    lines = [
        "| noise | agent | position error: path, lineage [m] | ratio to gtsam-batch, run by run: path, lineage "
        "| lineage lower in |",
        "|---|---|---|---|---:|",
    ]
    for noise, part in result["noise"].items():
        for agent, s in part["summary"].items():
            errors = ", ".join(f"{s[f'{k}_mean_m']:.3f}" for k in ("path", "lineage") if f"{k}_mean_m" in s)
            ratios = ", ".join(
                f"{s[f'{k}_ratio_to_batch_mean']:.2f}" for k in ("path", "lineage") if f"{k}_mean_m" in s
            )
            lower = f"{s['lineage_lower_in']} of {result['runs']}" if "lineage_lower_in" in s else "-"
            lines.append(f"| {noise} | {agent} | {errors} | {ratios} | {lower} |")
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--name", default="lineage_paper41")
    args = parser.parse_args()
    print(table(main(args.runs, args.jobs, args.name)))
