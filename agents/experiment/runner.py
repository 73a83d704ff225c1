"""The runner: every agent of an experiment on each task's log, one stored file per finished task.

:func:`run_task` loads one log, builds and replays every agent on it (a
paired comparison) and stores the result; :func:`run_experiment` runs the
missing tasks, in this process or in worker processes, and returns every
finished one. ``slam-compare`` runs a grid, ``slam-run`` a single task.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.evaluation import finite_mean
from agents.experiment.executor import DEFAULT_RUN_TIMEOUT_S, Executor, LocalProcesses
from agents.experiment.plugins import resolve_agent
from agents.experiment.spec import ExperimentSpec, SimulatedLogs
from agents.experiment.store import (
    StoredExperiment,
    TaskKind,
    TaskRecord,
    TaskResult,
    check_output_folder,
    load_records,
    pending_tasks,
    quarantine_damaged,
    remove_stale_temporaries,
    set_aside_failed,
    store_result,
)
from agents.fastslam.backend import warm_up
from agents.replay import replay

__all__ = [
    "COMPARISON_TASKS",
    "compute_task",
    "failed_task",
    "record_failure",
    "run_experiment",
    "run_task",
    "run_tasks",
]


def _diagnostics(diag: dict[str, Any]) -> dict[str, Any]:
    """The estimator's diagnostics without the per-scan N_eff and NIS lists (the N_eff mean instead; the NIS
    series is stored as an array); {} when it reports none."""
    if not diag:
        return {}
    out = {k: v for k, v in diag.items() if k not in ("ess", "nis")}
    out["ess_mean"] = float(np.mean(diag["ess"])) if diag.get("ess") else None
    return out


def compute_task(spec: ExperimentSpec, group: str, index: int) -> TaskResult:
    """Load one log and replay every agent on it (nothing is written: :func:`run_task` stores it).

    An agent that fails is recorded with its error (its traceback is kept for
    ``<out>/logs/``) and the others go on.
    """
    log = spec.logs.load(group, index)
    arrays: dict[str, np.ndarray] = {
        "times": log.times,
        "true_poses": log.true_poses,
        "true_landmarks": log.true_landmarks,
    }
    if isinstance(spec.logs, SimulatedLogs):  # the figures draw the scenario's walls
        arrays["walls"] = slam_env.load_scenario(spec.logs.scenario).walls
    options = {"record_nis": True, **dict(spec.options)}  # NIS is a diagnostic: it moves no result
    records = []
    logs: dict[str, str] = {}
    for position, name in enumerate(spec.agents):
        record: dict[str, Any] = {"agent": name, "status": "ok", "metrics": {}, "diagnostics": {}}
        try:
            estimator = resolve_agent(name)(
                log, spec.particles, spec.seed_of(index, position), spec.association, options
            )
            result = replay(estimator, log)
            metrics = result.metrics()
            position_key = "ate_m" if spec.aligned else "position_error_mean"
            if not np.isfinite(metrics[position_key]):
                raise FloatingPointError("the position error is not finite (the estimator diverged)")
            # a NaN landmark error only means the estimator keeps no map (dead reckoning, say)
            record["metrics"] = metrics
            record["diagnostics"] = _diagnostics(result.diagnostics)
            record["alignment"] = result.alignment
            est = estimator.estimate()
            arrays.update(
                {
                    f"agent{position}.position_error": result.position_error,
                    f"agent{position}.landmark_error": result.landmark_error,
                    f"agent{position}.path": result.path,
                    f"agent{position}.landmarks": result.landmarks,
                    f"agent{position}.landmark_ids": np.asarray(est.landmark_ids),
                    f"agent{position}.landmark_means": np.asarray(est.landmark_means),
                    f"agent{position}.landmark_covs": np.asarray(est.landmark_covs),
                    f"agent{position}.particles": np.asarray(est.particle_poses),
                    f"agent{position}.nees": result.nees,
                    f"agent{position}.nees_times": result.nees_times,
                }
            )
            if result.lineage_path is not None:  # keep_lineage: the path the final map was built from
                arrays[f"agent{position}.lineage_path"] = result.lineage_path
            nis = np.asarray(result.diagnostics.get("nis", []), dtype=np.float64)
            if nis.size and nis.size == log.n_scans:  # one value per scan: the NIS over time
                arrays[f"agent{position}.nis"] = nis
                arrays[f"agent{position}.nis_times"] = log.times[log.scan_steps]
                metrics["nis_mean"] = finite_mean(nis)
                metrics["nis_median"] = float(np.nanmedian(nis)) if np.isfinite(nis).any() else float("nan")
        except Exception as err:  # one agent failing must not stop the others
            record["status"] = f"error: {type(err).__name__}: {err}"
            logs[f"{group}_seed{index:05d}_agent{position}.log"] = (
                f"agent {name!r}, {group!r}, index {index}\n\n{traceback.format_exc()}"
            )
        records.append(record)
    return TaskResult(records, arrays, logs)


def failed_task(spec: ExperimentSpec, group: str, index: int, reason: str) -> TaskResult:
    """A task whose worker failed as a whole: every agent's status is the reason."""
    try:
        log = spec.logs.load(group, index)
        arrays = {"times": log.times, "true_poses": log.true_poses, "true_landmarks": log.true_landmarks}
    except Exception:  # the log itself was the trouble: keep the record, without arrays
        arrays = {"times": np.zeros(0), "true_poses": np.zeros((0, 3)), "true_landmarks": np.zeros((0, 2))}
    records = [{"agent": name, "status": f"error: {reason}", "metrics": {}, "diagnostics": {}} for name in spec.agents]
    return TaskResult(records, arrays, numerics={})  # made here, not where it failed: no arithmetic to record


#: The tasks of a comparison, for the executors.
COMPARISON_TASKS = TaskKind(compute_task, failed_task)


def run_task(spec: ExperimentSpec, group: str, index: int, out: Path) -> Path:
    """Compute one task (:func:`compute_task`) and write its file atomically; return its path."""
    return store_result(Path(out), spec, group, index, compute_task(spec, group, index))


def record_failure(spec: ExperimentSpec, group: str, index: int, out: Path, reason: str) -> Path:
    """Store a task whose worker failed as a whole (:func:`failed_task`)."""
    return store_result(Path(out), spec, group, index, failed_task(spec, group, index, reason))


def run_experiment(
    spec: ExperimentSpec,
    out: str | Path,
    *,
    jobs: int = 1,
    progress: bool = True,
    on_finished: Callable[[Path], None] | None = None,
    force_resume: bool = False,
    run_timeout: float = DEFAULT_RUN_TIMEOUT_S,
    executor: Executor | None = None,
    retry_failed: bool = False,
) -> list[TaskRecord]:
    """Run the missing tasks of ``spec`` into ``out`` and return every finished task.

    Parameters
    ----------
    spec : ExperimentSpec
    out : path
        Output folder.
    jobs : int
        Tasks at once, each in its own worker process (:class:`LocalProcesses`).
    progress : bool
        Show a progress bar with elapsed and remaining time (tqdm, on stderr).
    on_finished : callable, optional
        Called with the path of each task file as it is written.
    force_resume : bool
        Take over a folder whose ``config.json`` is unreadable or differs
        (:func:`agents.experiment.store.check_output_folder`).
    run_timeout : float
        Seconds one task may take; a task past it is stopped and recorded as failed.
    executor : Executor, optional
        Where the tasks run; default ``LocalProcesses(jobs, run_timeout)``
        (:class:`agents.experiment.executor.DaskExecutor` runs them on a Dask cluster).
    retry_failed : bool
        Compute again the finished tasks with a failed agent (their files are kept in
        ``<out>/runs/.failed/``).

    Raises
    ------
    ConfigMismatchError
        If ``out`` holds another experiment.
    AgentSpecError
        If an agent cannot be built (before any work).
    """
    for name in spec.agents:
        resolve_agent(name)  # fail before any work
    executor = executor or LocalProcesses(jobs, run_timeout)
    return run_tasks(COMPARISON_TASKS, spec, out, executor, progress=progress, on_finished=on_finished,
                     force_resume=force_resume, label="slam-compare", retry_failed=retry_failed)  # fmt: skip


def run_tasks(
    kind: TaskKind,
    spec: StoredExperiment,
    out: str | Path,
    executor: Executor,
    *,
    progress: bool = True,
    on_finished: Callable[[Path], None] | None = None,
    force_resume: bool = False,
    label: str = "tasks",
    retry_failed: bool = False,
) -> list[TaskRecord]:
    """Run the missing tasks of any stored experiment (a comparison, a sweep) and return every finished one.

    The folder is checked and claimed, stale temporaries removed, damaged or foreign task files
    quarantined (and, with ``retry_failed``, the tasks with a failed agent set aside); then only the
    tasks without a file are computed, each stored as it finishes.
    """
    out = Path(out)
    check_output_folder(spec, out, force_resume=force_resume)
    remove_stale_temporaries(out)
    quarantine_damaged(spec, out)  # damaged or foreign run files are named, moved aside and computed again
    if retry_failed:
        set_aside_failed(spec, out)
    todo = pending_tasks(spec, out)
    bar = _progress(len(todo), progress, label)
    try:
        warm_up()  # compile or load the numba kernels once, before the workers are forked
        for path in executor.run(kind, spec, out, todo):
            bar.update(1)
            if on_finished is not None:
                on_finished(path)
    finally:
        bar.close()
    return load_records(spec, out)


class _NoBar:
    def update(self, n: int) -> None:
        """Count finished runs (no bar)."""
        pass

    def close(self) -> None:
        """Nothing to close."""
        pass


def _progress(total: int, enabled: bool, label: str) -> Any:
    if not enabled or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="task", desc=label, file=sys.stderr)
