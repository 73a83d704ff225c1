"""Sweeps: every rule plan (or estimator) over scenarios, noise levels, particle counts, association modes and seeds.

A :class:`SweepSpec` is a grid. Its cells are the (scenario, noise, particles, association)
combinations; each (cell, seed) is one task of the run store (:mod:`agents.experiment.store`):
the cell's log is simulated once for the seed and every plan of the sweep is replayed on it, so
the plans are compared on the same episodes, and with the same estimator seed (common random
numbers), which makes the paired differences of :mod:`agents.experiment.sweep_report` sharper.
The store makes a sweep resumable and growing (more seeds extend it) and checks every file.

Plans are given in the notation of :func:`agents.fastslam.plan.parse_plan` (``"C C U U"``; ``-``
for FastSLAM 1.0's motion sampling), as ``all`` (every plan of the notation: 81 proposal plans and
9 FastSLAM 1.0 plans), or by the name of any agent ``slam-compare`` accepts (``hybrid``,
``gtsam-isam2``, a plug-in ``module:Class``).

A sweep is written as a TOML or JSON file with the keys of :class:`SweepSpec` (the same as the
flags of ``slam-sweep``)::

    plans = ["all"]
    scenarios = ["paper41"]
    noise = ["low", "high"]          # presets, or explicit values: "sigma_b=0.05,sigma_r=0.2"
    particles = [100]
    association = ["known"]
    runs = 30
    first_seed = 0
    options = {resample_threshold = 0.5}   # settings of every built-in agent (as --option)

Real logs are one more axis, beside the simulated scenarios::

    datasets = ["utias:../shared/data/utias_mrclam/MRCLAM_Dataset6",   # every robot: one cell each
                {dataset = "victoria", path = "../shared/data/victoria_park", duration = 600.0}]
    dataset_noise = ["dataset"]      # the dataset's own noise, or "sigma_r=0.3,..." over it
    association = ["ml"]

A dataset entry is ``"utias:PATH"`` / ``"victoria:PATH"`` (a folder, relative to the current
folder as for ``slam-compare``; on a remote Dask cluster, a path that is valid on the workers), or a
table with the fields of
:class:`agents.experiment.spec.DatasetLogs` (``dataset``, ``path``, ``robots``, ``duration``,
``max_range``, ``truck``, ``odometry_scale``). Each UTIAS robot is a cell of its own (a log of its
own). A real log has one realisation, so a dataset cell's seeds are the estimators' seeds: seed ``s`` replays the same
log with estimator seed ``estimator_seed(s, 0)``, as the simulated cells do. ``dataset_noise`` is
the filter's noise model for the datasets (the ``noise`` axis is the simulated scenarios': its
presets describe the simulator). Victoria Park's truth is GPS in another frame, so its path error
is the ATE after alignment (``ate_m``) and it has no landmark error; it needs estimated association.
When ``datasets`` is given without ``scenarios``, the sweep has no simulated scenario.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import traceback
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.estimator import ASSOCIATION_MODES
from agents.experiment.plugins import resolve_agent
from agents.experiment.spec import FORMAT, DatasetLogs, estimator_seed
from agents.experiment.store import TaskKind, TaskResult
from agents.experiment.sweep_axes import (
    DATASET_FIELDS,
    DATASET_NOISE,
    Cell,
    canonical_dataset_noise,
    canonical_noise,
    canonical_plan,
    dataset_entry,
    noise_config,
)
from agents.fastslam import FastSLAMSettings
from agents.fastslam.plan import all_plan_codes, is_plan_code
from agents.fastslam.settings import defaults_digest
from agents.replay import replay

__all__ = [
    "SWEEP_TASKS",
    "Cell",
    "SweepSpec",
    "canonical_plan",
    "compute_sweep_task",
    "dataset_entry",
    "failed_sweep_task",
    "is_plan_code",
    "noise_config",
    "read_sweep_file",
]

#: Every field of :class:`SweepSpec`, the keys a sweep file may use.
_KEYS = (
    "plans", "scenarios", "datasets", "noise", "dataset_noise", "particles", "association", "runs", "first_seed",
    "options",
)  # fmt: skip


def read_sweep_file(path: str | Path) -> dict[str, Any]:
    """The table of a ``.toml`` or ``.json`` sweep file, not yet checked (:meth:`SweepSpec.from_mapping` checks it).

    Raises
    ------
    ValueError
        For a file that does not parse (the message names the file).
    """
    path = Path(path)
    text = path.read_text()
    try:
        if path.suffix == ".toml":
            import tomllib

            return tomllib.loads(text)
        data = json.loads(text)
    except ValueError as err:
        raise ValueError(f"{path}: not valid {path.suffix.lstrip('.') or 'JSON'} ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a table of {list(_KEYS)}, got {type(data).__name__}")
    return data


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A grid of runs (module docstring).

    Attributes
    ----------
    plans : tuple of str
        Plan codes (kept in compact form) and agent names; ``"all"`` expands to every plan code.
    scenarios : tuple of str
        Built-in scenario names or JSON files; ``("paper41",)`` when not given, none when only
        ``datasets`` are.
    noise : tuple of str
        The simulated scenarios' noise: presets, or explicit values ``"sigma_b=0.05,sigma_r=0.2"``
        (the other fields at their defaults, which are the ``low`` preset's).
    particles : tuple of int
    association : tuple of str
        ``known``, ``ml`` or ``jcbb``.
    runs : int
        Seeds per cell: ``first_seed`` .. ``first_seed + runs - 1``.
    first_seed : int
    options : tuple of (name, value)
        Settings overrides for every built-in agent (fields of :class:`agents.FastSLAMSettings`, as
        ``slam-compare --option``); a TOML table or JSON object in a file.
    datasets : tuple of DatasetLogs
        Real logs (entries as :func:`dataset_entry` reads them); one cell per UTIAS robot.
    dataset_noise : tuple of str
        The datasets' noise models: ``"dataset"`` (the dataset's own) or explicit values over it.
    """

    plans: tuple[str, ...] = ("all",)
    scenarios: tuple[str, ...] = None  # type: ignore[assignment]  # resolved in __post_init__
    noise: tuple[str, ...] = ("low", "high")
    particles: tuple[int, ...] = (100,)
    association: tuple[str, ...] = ("known",)
    runs: int = 30
    first_seed: int = 0
    options: tuple[tuple[str, Any], ...] = ()
    datasets: tuple[DatasetLogs, ...] = ()
    dataset_noise: tuple[str, ...] = (DATASET_NOISE,)

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        if self.scenarios is None:
            put("scenarios", () if self.datasets else ("paper41",))
        for name in ("plans", "scenarios", "noise", "particles", "association", "datasets", "dataset_noise"):
            value = getattr(self, name)
            if isinstance(value, (str, int)) or not hasattr(value, "__iter__"):
                raise TypeError(f"{name} must be a list, got {value!r}")
            put(name, tuple(value))
            if not getattr(self, name) and name not in ("scenarios", "datasets"):
                raise ValueError(f"{name} needs at least one entry")
        if not self.scenarios and not self.datasets:
            raise ValueError("a sweep needs at least one scenario or dataset")
        put("datasets", tuple(dataset_entry(d) for d in self.datasets))
        put("dataset_noise", tuple(canonical_dataset_noise(n) for n in self.dataset_noise))
        unnamed = [d.dataset for d in self.datasets if not d.has_landmark_ids]
        if unnamed and "known" in self.association:
            raise ValueError(f"{unnamed[0]} has no landmark ids: its association must be ml or jcbb, not known")
        plans: list[str] = []
        for plan in self.plans:
            plans += all_plan_codes() if plan == "all" else [canonical_plan(plan)]
        put("plans", tuple(dict.fromkeys(plans)))  # "all" and a code in it count once
        put("noise", tuple(canonical_noise(n) for n in self.noise))
        for scenario in self.scenarios:
            slam_env.load_scenario(scenario)
        for n in self.particles:
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ValueError(f"particles must be integers >= 1, got {n!r}")
        for mode in self.association:
            if mode not in ASSOCIATION_MODES:
                raise ValueError(f"association must be some of {list(ASSOCIATION_MODES)}, got {mode!r}")
        for name in ("runs", "first_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "runs" else 0):
                raise ValueError(f"{name} must be an integer >= {1 if name == 'runs' else 0}, got {value!r}")
        for name in ("scenarios", "noise", "particles", "association", "datasets", "dataset_noise"):
            if len(set(getattr(self, name))) != len(getattr(self, name)):
                raise ValueError(f"{name} lists an entry twice: {list(getattr(self, name))}")
        options = dict(self.options) if not isinstance(self.options, dict) else self.options
        unknown = sorted(set(options) - set(FastSLAMSettings.field_names()) - {"ut"})
        if unknown:
            valid = sorted(FastSLAMSettings.field_names())
            raise ValueError(f"options: unknown setting(s) {unknown}; valid are {valid}")
        put("options", tuple(sorted(options.items())))
        groups = [c.group for c in self.cells()]
        if len(set(groups)) != len(groups):
            raise ValueError("two scenarios or datasets share a name; rename one (the store names cells by it)")

    @classmethod
    def from_mapping(cls, data: dict[str, Any], source: str = "the sweep") -> SweepSpec:
        """A spec from a parsed TOML or JSON document; an unknown key is a ``ValueError`` naming the valid ones."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a table of {list(_KEYS)}, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_KEYS))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; valid keys are {list(_KEYS)}")
        values: dict[str, Any] = {
            k: (v if k in ("runs", "first_seed", "options") or not isinstance(v, (str, int, dict)) else [v])
            for k, v in data.items()
        }
        return cls(**values)

    @classmethod
    def load(cls, path: str | Path) -> SweepSpec:
        """A spec from a ``.toml`` or ``.json`` file (:func:`read_sweep_file`)."""
        return cls.from_mapping(read_sweep_file(path), str(path))

    def cells(self) -> list[Cell]:
        """Every combination of scenario, noise, particle count and association mode; then every
        dataset log (each UTIAS robot) with every dataset noise, particle count and association mode."""
        axes = itertools.product(self.scenarios, self.noise, self.particles, self.association)
        cells = [Cell(*combination) for combination in axes]
        for logs in self.datasets:
            for robot in logs.indices:
                label = f"{logs.label}:r{robot}" if logs.dataset == "utias" else logs.label
                for noise, n, mode in itertools.product(self.dataset_noise, self.particles, self.association):
                    cells.append(Cell(label, noise, n, mode, dataset=logs, robot=robot))
        return cells

    def cell(self, group: str) -> Cell:
        """The cell a store group names."""
        for cell in self.cells():
            if cell.group == group:
                return cell
        raise KeyError(f"no cell of this sweep is named {group!r}")

    @property
    def seeds(self) -> list[int]:
        """The simulator seeds of every cell."""
        return list(range(self.first_seed, self.first_seed + self.runs))

    def tasks(self) -> list[tuple[str, int]]:
        """Every (cell, seed) task."""
        return [(c.group, s) for c in self.cells() for s in self.seeds]

    def identity(self) -> dict[str, Any]:
        """What a finished task depends on: everything but the seeds (more seeds extend a sweep)."""
        from agents.experiment.numerics import package_version

        code_version = package_version("fastslam-gwi") or "unknown"
        plugins = {name: resolve_agent(name).source_sha256 for name in self.plans if ":" in name}
        return {
            "format": FORMAT,
            "kind": "sweep",
            "code_version": code_version,
            "estimator_defaults": defaults_digest(),  # as the experiment's identity (agents.experiment.spec)
            "plugin_sources": plugins,
            "plans": list(self.plans),
            "scenarios": list(self.scenarios),
            "noise": list(self.noise),
            "particles": list(self.particles),
            "association": list(self.association),
            # only when given: a sweep without options keeps the identity it had before they existed
            **({"options": [[k, v] for k, v in self.options]} if self.options else {}),
            **(
                {"datasets": [d.identity() for d in self.datasets], "dataset_noise": list(self.dataset_noise)}
                if self.datasets
                else {}
            ),
        }

    def to_mapping(self) -> dict[str, Any]:
        """The spec as a sweep file's table (plans in compact codes)."""
        table = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
        table["options"] = dict(self.options)
        table["datasets"] = [
            {k: v for k, v in dataclasses.asdict(d).items() if k in DATASET_FIELDS and v not in (None, ())}
            | {"robots": list(d.robots), "truck": dict(d.truck)}
            | ({} if d.odometry_scale is None else {"odometry_scale": list(d.odometry_scale)})
            for d in self.datasets
        ]
        return table


def _build(plan: str, log: slam_env.EpisodeLog, cell: Cell, seed: int, spec_options: tuple) -> Any:
    return resolve_agent(plan)(log, cell.particles, seed, cell.association, dict(spec_options))


def compute_sweep_task(spec: SweepSpec, group: str, index: int) -> TaskResult:
    """Simulate the cell's log for seed ``index`` and replay every plan of the sweep on it.

    Every plan uses the same estimator seed (common random numbers). A plan that fails is recorded
    with its error and the others go on. Only the scalar metrics are kept: a sweep is thousands of runs.
    """
    cell = spec.cell(group)
    # the same log for every association mode (estimated association ignores the ids), so modes pair too
    log = cell.load(index)
    seed = estimator_seed(index, 0)
    records: list[dict[str, Any]] = []
    logs: dict[str, str] = {}
    for position, plan in enumerate(spec.plans):
        record: dict[str, Any] = {"agent": plan, "status": "ok", "metrics": {}, "diagnostics": {}}
        try:
            result = replay(_build(plan, log, cell, seed, spec.options), log)
            metrics = result.metrics()
            if not math.isfinite(metrics[cell.path_metric]):
                raise FloatingPointError("the position error is not finite (the estimator diverged)")
            record["metrics"] = metrics
            record["diagnostics"] = {"resample_count": result.diagnostics.get("resample_count")}
        except Exception as err:  # one plan failing must not stop the others
            record["status"] = f"error: {type(err).__name__}: {err}"
            logs[f"{group}_seed{index:05d}_plan{position}.log"] = (
                f"plan {plan!r}, cell {group!r}, seed {index}\n\n{traceback.format_exc()}"
            )
        records.append(record)
    return TaskResult(records, {"duration_s": np.array(log.times[-1] - log.start_time)}, logs)


def failed_sweep_task(spec: SweepSpec, group: str, index: int, reason: str) -> TaskResult:
    """A task whose worker failed as a whole: every plan's status is the reason."""
    records = [{"agent": p, "status": f"error: {reason}", "metrics": {}, "diagnostics": {}} for p in spec.plans]
    return TaskResult(records, {"duration_s": np.array(math.nan)}, numerics={})  # made here: nothing computed


#: The tasks of a sweep, for the executors.
SWEEP_TASKS = TaskKind(compute_sweep_task, failed_sweep_task)
