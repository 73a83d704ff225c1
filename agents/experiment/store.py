"""The run store: one file per finished task, written atomically, read back for resume and reports.

``<out>/runs/<group>/seed_<index>.npz`` holds a task's metadata (JSON) and
arrays; ``<out>/config.json`` the experiment's identity. Running the same
experiment again reads the finished files and computes only the missing ones;
an experiment whose identity differs from ``config.json`` is refused.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.spec import ExperimentSpec

__all__ = [
    "ConfigMismatchError",
    "TaskRecord",
    "check_output_folder",
    "load_records",
    "pending_tasks",
    "task_path",
    "write_task",
]


class ConfigMismatchError(ValueError):
    """The output folder holds runs of a different experiment."""


@dataclasses.dataclass(frozen=True)
class TaskRecord:
    """One finished task as read back from disk.

    Attributes
    ----------
    group : str
        The noise preset, or the dataset's name.
    index : int
        The simulator seed, or the robot.
    agents : list of dict
        Per agent: ``agent``, ``status``, ``metrics``, ``diagnostics``.
    arrays : dict
        ``times``, ``true_poses``, ``true_landmarks`` and ``agent<i>.<name>`` arrays.
    """

    group: str
    index: int
    agents: list[dict[str, Any]]
    arrays: dict[str, np.ndarray]

    def array(self, agent_index: int, name: str) -> np.ndarray | None:
        """An array of one agent (``position_error``, ``landmark_error``, ``path``, ...)."""
        return self.arrays.get(f"agent{agent_index}.{name}")


def task_path(out: Path, group: str, index: int) -> Path:
    """Where the (group, index) task is stored."""
    return Path(out) / "runs" / group / f"seed_{index:05d}.npz"


def write_task(
    out: Path, spec: ExperimentSpec, group: str, index: int, agents: list[dict[str, Any]], arrays: dict[str, np.ndarray]
) -> Path:
    """Write one task's file atomically (a temporary file renamed into place)."""
    meta = {"identity": spec.identity(), "group": group, "index": index, "agents": agents}
    path = task_path(out, group, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)
    return path


def read_task(path: Path) -> TaskRecord:
    """A task file back as a :class:`TaskRecord`."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        arrays = {k: data[k] for k in data.files if k != "meta"}
    return TaskRecord(meta["group"], int(meta["index"]), meta["agents"], arrays)


def check_output_folder(spec: ExperimentSpec, out: Path) -> None:
    """Refuse an output folder that holds another experiment; record this one's identity."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker = out / "config.json"
    identity = spec.identity()
    if marker.exists():
        on_disk = json.loads(marker.read_text())
        if on_disk != identity:
            differ = sorted(k for k in set(on_disk) | set(identity) if on_disk.get(k) != identity.get(k))
            raise ConfigMismatchError(
                f"{out} holds runs of a different experiment (differs in {differ}); "
                "use another --out folder or delete it"
            )
    else:
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(identity, indent=1) + "\n")
        os.replace(tmp, marker)


def pending_tasks(spec: ExperimentSpec, out: Path) -> list[tuple[str, int]]:
    """The (group, index) tasks with no finished file yet."""
    return [(g, i) for g, i in spec.tasks() if not task_path(out, g, i).exists()]


def load_records(spec: ExperimentSpec, out: str | Path) -> list[TaskRecord]:
    """Every finished task of ``spec`` in ``out``, in (group, index) order."""
    return [read_task(task_path(Path(out), g, i)) for g, i in spec.tasks() if task_path(Path(out), g, i).exists()]
