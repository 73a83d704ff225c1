"""The run store: one file per finished task, written atomically, checked when read back.

``<out>/runs/<group>/seed_<index>.npz`` holds a task's metadata (JSON: the
experiment's identity, the agents' records, the arithmetic the task ran with
(:func:`agents.experiment.numerics.numerics`) and a SHA-256 checksum of
everything in the file) and its arrays; ``<out>/config.json`` the experiment's
identity. Running the same experiment again reads the finished files and
computes only the missing ones. A file that cannot be read, fails its
checksum (edited or truncated) or belongs to another experiment (copied in) is
named in a warning, moved to ``<out>/runs/.quarantine/`` and computed again.
Temporary files a killed run left behind are removed when a run starts. An
experiment whose identity differs from ``config.json`` is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from agents.experiment.files import atomic_write, json_text
from agents.experiment.numerics import numerics

__all__ = [
    "MAX_RUN_FILE_BYTES",
    "ConfigMismatchError",
    "DamagedRunError",
    "StoredExperiment",
    "TaskKind",
    "TaskRecord",
    "TaskResult",
    "check_output_folder",
    "load_records",
    "pending_tasks",
    "quarantine_damaged",
    "read_task",
    "remove_stale_temporaries",
    "store_result",
    "task_path",
    "write_task",
]

#: A run file whose arrays would inflate beyond this [bytes] is refused before it is decompressed.
MAX_RUN_FILE_BYTES = 512 * 1024**2


class StoredExperiment(Protocol):
    """What the store needs of an experiment: an :class:`agents.experiment.ExperimentSpec` or a
    :class:`agents.experiment.sweep.SweepSpec`."""

    def identity(self) -> dict[str, Any]:
        """Everything a finished task depends on (JSON-able; recorded in config.json and every task file)."""
        ...

    def tasks(self) -> list[tuple[str, int]]:
        """Every (group, index) task."""
        ...


@dataclasses.dataclass
class TaskResult:
    """What computing one task produced, before it is stored (it travels back from a Dask worker).

    Attributes
    ----------
    agents : list of dict
        Per agent: ``agent``, ``status``, ``metrics``, ``diagnostics``.
    arrays : dict
        The task's arrays.
    logs : dict
        File name -> text for ``<out>/logs/`` (the tracebacks of failed agents).
    numerics : dict
        The arithmetic of the process that made it (:func:`~agents.experiment.numerics.numerics`; taken where
        the result is made, which for a Dask task is its worker); empty for a task whose worker failed as a
        whole, whose result the parent makes.
    """

    agents: list[dict[str, Any]]
    arrays: dict[str, np.ndarray]
    logs: dict[str, str] = dataclasses.field(default_factory=dict)
    numerics: dict[str, Any] = dataclasses.field(default_factory=numerics)


@dataclasses.dataclass(frozen=True)
class TaskKind:
    """How the tasks of one kind of experiment are computed: ``compute(spec, group, index)`` and, for a task
    whose worker failed as a whole, ``failure(spec, group, index, reason)``; both return a :class:`TaskResult`.
    Both must be importable functions (a Dask worker imports them)."""

    compute: Callable[[Any, str, int], TaskResult]
    failure: Callable[[Any, str, int, str], TaskResult]


class ConfigMismatchError(ValueError):
    """The output folder holds runs of a different experiment, or cannot hold any."""


class DamagedRunError(ValueError):
    """A run file that cannot be trusted: unreadable, edited, truncated or from another experiment."""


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
    numerics : dict
        The arithmetic the task ran with (:func:`~agents.experiment.numerics.numerics`); empty for a file
        written before it was recorded and for a task whose worker failed as a whole.
    """

    group: str
    index: int
    agents: list[dict[str, Any]]
    arrays: dict[str, np.ndarray]
    numerics: dict[str, Any] = dataclasses.field(default_factory=dict)

    def array(self, agent_index: int, name: str) -> np.ndarray | None:
        """An array of one agent (``position_error``, ``landmark_error``, ``path``, ...)."""
        return self.arrays.get(f"agent{agent_index}.{name}")


def task_path(out: Path, group: str, index: int) -> Path:
    """Where the (group, index) task is stored."""
    return Path(out) / "runs" / group / f"seed_{index:05d}.npz"


def _checksum(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
    for key in sorted(arrays):
        value = np.ascontiguousarray(arrays[key])
        digest.update(f"{key}:{value.dtype.str}:{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def write_task(
    out: Path,
    spec: StoredExperiment,
    group: str,
    index: int,
    agents: list[dict[str, Any]],
    arrays: dict[str, np.ndarray],
    task_numerics: dict[str, Any] | None = None,
) -> Path:
    """Write one task's file atomically (a temporary file renamed into place), with its checksum.

    ``task_numerics`` is the arithmetic the task ran with (default: this process's,
    :func:`~agents.experiment.numerics.numerics`)."""
    meta: dict[str, Any] = {"identity": spec.identity(), "group": group, "index": index, "agents": agents,
                            "numerics": numerics() if task_numerics is None else task_numerics}  # fmt: skip
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    meta["checksum"] = _checksum(meta, arrays)
    path = task_path(out, group, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)
    return path


def store_result(out: Path, spec: StoredExperiment, group: str, index: int, result: TaskResult) -> Path:
    """Write a computed task: its logs to ``<out>/logs/``, then its file (:func:`write_task`)."""
    if result.logs:
        log_dir = Path(out) / "logs"
        log_dir.mkdir(parents=True, exist_ok=True)
        for name, text in result.logs.items():
            (log_dir / name).write_text(text)
    return write_task(Path(out), spec, group, index, result.agents, result.arrays, result.numerics)


def read_task(path: Path, spec: StoredExperiment | None = None) -> TaskRecord:
    """A task file back as a :class:`TaskRecord`, checked.

    Raises
    ------
    DamagedRunError
        For a file that is not a readable run file, would inflate beyond
        :data:`MAX_RUN_FILE_BYTES`, fails its checksum, or (with ``spec``)
        belongs to another experiment or task; the message names the file.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            inflated = sum(info.file_size for info in archive.infolist())
        if inflated > MAX_RUN_FILE_BYTES:
            raise DamagedRunError(f"{path}: would inflate to {inflated} bytes (limit {MAX_RUN_FILE_BYTES})")
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in data.files if k != "meta"}
        checksum = meta.pop("checksum")
        record = TaskRecord(meta["group"], int(meta["index"]), meta["agents"], arrays, meta.get("numerics", {}))
    except DamagedRunError:
        raise
    except Exception as err:  # zip, npz, JSON and key errors all mean: not a run file we wrote
        raise DamagedRunError(f"{path}: not a readable run file ({type(err).__name__}: {err})") from None
    if _checksum(meta, arrays) != checksum:
        raise DamagedRunError(f"{path}: its contents do not match their checksum (edited or damaged)")
    if spec is not None:
        if meta["identity"] != spec.identity():
            raise DamagedRunError(f"{path}: belongs to another experiment (its config differs from this one's)")
        if task_path(path.parents[2], record.group, record.index) != path:
            raise DamagedRunError(f"{path}: holds task ({record.group}, {record.index}), not this file's")
    return record


def remove_stale_temporaries(out: Path) -> list[Path]:
    """Delete the temporary files that an interrupted or killed run left in ``<out>/runs``."""
    stale = sorted((Path(out) / "runs").glob("*/.*.tmp.npz"))
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def _move_aside(path: Path, folder: Path, group: str) -> Path:
    """Move a run file into ``folder`` under a name that keeps its task and the time; returns where it went."""
    target = folder / f"{group}_{path.stem}.{time.strftime('%Y%m%d-%H%M%S')}.npz"
    folder.mkdir(parents=True, exist_ok=True)
    os.replace(path, target)
    return target


def quarantine_damaged(spec: StoredExperiment, out: Path) -> list[tuple[Path, str]]:
    """Move every damaged or foreign run file of ``spec``'s tasks to ``<out>/runs/.quarantine/``.

    Each is named in a ``RuntimeWarning``; the task is then computed again.
    Returns (where it went, why).
    """
    moved = []
    for group, index in spec.tasks():
        path = task_path(out, group, index)
        if not path.exists():
            continue
        try:
            read_task(path, spec)
        except DamagedRunError as err:
            target = _move_aside(path, Path(out) / "runs" / ".quarantine", group)
            warnings.warn(f"{err}; moved to {target} and computed again", RuntimeWarning, stacklevel=2)
            moved.append((target, str(err)))
    return moved


def set_aside_failed(spec: StoredExperiment, out: Path) -> list[Path]:
    """Move the run file of every task with a failed agent to ``<out>/runs/.failed/`` (kept, not deleted), so
    that the task is computed again; returns where they went. A run that failed for a reason since fixed (a
    plug-in's bug, a timeout, a killed worker) is otherwise final in a resumed experiment."""
    moved = []
    for group, index in spec.tasks():
        path = task_path(out, group, index)
        if not path.exists() or all(entry["status"] == "ok" for entry in read_task(path, spec).agents):
            continue
        moved.append(_move_aside(path, Path(out) / "runs" / ".failed", group))
    return moved


def check_output_folder(spec: StoredExperiment, out: Path, *, force_resume: bool = False) -> None:
    """Refuse an output folder that holds another experiment or cannot be written; record this one's identity.

    ``force_resume`` takes the folder over: ``config.json`` is rewritten, and
    run files of the old experiment are quarantined when they are read.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigMismatchError(f"--out {out} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        marker = out / "config.json"
        identity = spec.identity()
        if marker.exists() and not force_resume:
            try:
                on_disk = json.loads(marker.read_text())
            except (ValueError, OSError) as err:
                raise ConfigMismatchError(
                    f"{marker} is not readable JSON ({err}); use another --out folder, or --force-resume to take "
                    "this one over (its run files are then checked and recomputed if foreign)"
                ) from None
            if on_disk != identity:
                differ = sorted(k for k in set(on_disk) | set(identity) if on_disk.get(k) != identity.get(k))
                raise ConfigMismatchError(
                    f"{out} holds runs of a different experiment (differs in {differ}); use another --out folder, "
                    "delete it, or --force-resume to take it over"
                )
            return
        atomic_write(marker, json_text(identity))
    except OSError as err:
        raise ConfigMismatchError(f"--out {out}: cannot write there ({err.strerror or err})") from None


def pending_tasks(spec: StoredExperiment, out: Path) -> list[tuple[str, int]]:
    """The (group, index) tasks with no finished file yet."""
    return [(g, i) for g, i in spec.tasks() if not task_path(out, g, i).exists()]


def load_records(spec: StoredExperiment, out: str | Path) -> list[TaskRecord]:
    """Every finished task of ``spec`` in ``out``, in (group, index) order (checked)."""
    return [read_task(task_path(Path(out), g, i), spec) for g, i in spec.tasks() if task_path(Path(out), g, i).exists()]
