"""What summary.json holds: each agent's means and intervals over runs, and the paired differences.

:func:`summarise` reads the stored runs (:class:`agents.experiment.store.TaskRecord`); ``report.md`` renders
from it (:mod:`agents.experiment.report`), and the sweeps' intervals share its bootstrap seed.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from agents.evaluation import finite_mean
from agents.experiment.numerics import distinct_numerics
from agents.experiment.spec import ExperimentSpec
from agents.experiment.stats import bootstrap_ci, paired_difference
from agents.experiment.store import TaskRecord

__all__ = ["BOOTSTRAP_SEED", "REFERENCE", "per_agent_values", "position_metric", "summarise"]

#: The bootstrap's seed: the same runs give the same intervals.
BOOTSTRAP_SEED = 20_240_601
#: The causal smoothing reference (:mod:`agents.reference`): with it among the agents, every agent's path
#: error is also given as a ratio to its error on the same log.
REFERENCE = "gtsam-isam2"


def per_agent_values(records: list[TaskRecord], noise: str, index: int, metric: str) -> np.ndarray:
    """One value per run of ``noise`` (NaN for failed runs), in seed order."""
    values = []
    for rec in records:
        if rec.group != noise:
            continue
        entry = rec.agents[index]
        values.append(entry["metrics"].get(metric, math.nan) if entry["status"] == "ok" else math.nan)
    return np.asarray(values, dtype=np.float64)


def _median(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else math.nan


def position_metric(spec: ExperimentSpec) -> tuple[str, str, str]:
    """(stored metric, summary key stem, label) of the path error this experiment is summarised by.

    Unaligned time-mean error for logs whose truth is in the estimator's frame;
    the ATE after a rigid alignment for logs whose truth is not (Victoria Park's GPS)."""
    if spec.aligned:
        return "ate_m", "ate", "ATE after alignment"
    return "position_error_mean", "position_error", "position error"


def summarise(spec: ExperimentSpec, records: list[TaskRecord]) -> dict[str, Any]:
    """The ``summary.json`` document (README: "What slam-compare writes")."""
    ci = {"seed": BOOTSTRAP_SEED}
    runs_done = {n: sum(r.group == n for r in records) for n in spec.groups}
    summary: dict[str, Any] = {
        "scenario": spec.logs.label,
        "position_metric": position_metric(spec)[0],
        "particles": spec.particles,
        "runs": min(runs_done.values()) if runs_done else 0,
        "noise": {},
        "numerics": distinct_numerics([r.numerics for r in records]),
    }
    metric, stem, _ = position_metric(spec)
    for noise in spec.groups:
        per_agent = {}
        for i, name in enumerate(spec.agents):
            pos = per_agent_values(records, noise, i, metric)
            lm = per_agent_values(records, noise, i, "landmark_error_mean")
            per_agent[name] = {
                f"{stem}_mean": finite_mean(pos),
                f"{stem}_ci95": list(bootstrap_ci(pos, **ci)),
                "landmark_error_mean": finite_mean(lm),
                "landmark_error_ci95": list(bootstrap_ci(lm, **ci)),
                "nees_mean": finite_mean(per_agent_values(records, noise, i, "nees_mean")),
                "nees_median": _median(per_agent_values(records, noise, i, "nees_median")),
                "landmark_nees_mean": finite_mean(per_agent_values(records, noise, i, "landmark_nees_mean")),
                "nis_mean": finite_mean(per_agent_values(records, noise, i, "nis_mean")),
                "nis_median": _median(per_agent_values(records, noise, i, "nis_median")),
                "wall_time_s_mean": finite_mean(per_agent_values(records, noise, i, "wall_time_s")),
            }
            lineage = per_agent_values(records, noise, i, f"lineage_{metric}")
            if np.isfinite(lineage).any():  # keep_lineage: the path the final map was built from, run by run
                diff = paired_difference(lineage, pos, **ci)
                per_agent[name]["lineage"] = {
                    f"{stem}_mean": finite_mean(lineage),
                    f"{stem}_ci95": list(bootstrap_ci(lineage, **ci)),
                    "diff_mean": diff["diff_mean"],
                    "diff_ci95": diff["diff_ci95"],
                    "lower_runs": diff["a_better_runs"],
                }
        if REFERENCE in spec.agents:  # each run's error over the causal smoother's on the same log
            reference_error = per_agent_values(records, noise, spec.agents.index(REFERENCE), metric)
            for i, name in enumerate(spec.agents):
                ratio = per_agent_values(records, noise, i, metric) / reference_error
                per_agent[name]["ratio_to_reference_mean"] = finite_mean(ratio)
                per_agent[name]["ratio_to_reference_ci95"] = list(bootstrap_ci(ratio, **ci))
        paired = {}
        for (i, a), (j, b) in itertools.combinations(enumerate(spec.agents), 2):
            pos_diff = paired_difference(
                per_agent_values(records, noise, i, metric),
                per_agent_values(records, noise, j, metric),
                **ci,
            )
            lm_diff = paired_difference(
                per_agent_values(records, noise, i, "landmark_error_mean"),
                per_agent_values(records, noise, j, "landmark_error_mean"),
                **ci,
            )
            paired[f"{a}-{b}"] = {
                f"{stem}_diff_mean": pos_diff["diff_mean"],
                f"{stem}_diff_ci95": pos_diff["diff_ci95"],
                "landmark_error_diff_mean": lm_diff["diff_mean"],
                "landmark_error_diff_ci95": lm_diff["diff_ci95"],
                "a_better_runs": pos_diff["a_better_runs"],
            }
        summary["noise"][noise] = {"agents": per_agent, "paired": paired}
    return summary
