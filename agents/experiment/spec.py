"""What an experiment runs: the logs (simulated or a dataset's), the agents, and their settings.

An experiment is a grid of tasks, one per log, each identified by a ``group``
(the noise preset of a simulated log, or the dataset's name) and an ``index``
(the simulator seed, or the UTIAS robot; 1 for Victoria Park). Every agent
runs on the same log of a task (a paired comparison).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.estimator import ASSOCIATION_MODES

__all__ = ["DEFAULT_AGENTS", "DatasetLogs", "ExperimentSpec", "SimulatedLogs", "estimator_seed"]

DEFAULT_AGENTS = ("fastslam2", "ufastslam", "hybrid")
FORMAT = "agents.experiment/2"
DATASETS = ("utias", "victoria")
#: The fields of a log's noise model that ``--log-noise`` and a sweep's dataset noise may set.
NOISE_FIELDS = tuple(f.name for f in dataclasses.fields(slam_env.NoiseConfig))
#: Bounds on an experiment's size: 10^5 seeds per noise level, 10^3 laps per run.
MAX_RUNS, MAX_LOOPS = 100_000, 1_000


@dataclasses.dataclass(frozen=True)
class SimulatedLogs:
    """Simulated episodes: ``scenario`` at each noise preset, seeds ``first_seed`` .. ``first_seed + runs - 1``.

    Attributes
    ----------
    scenario : str
        Built-in scenario name or JSON path.
    noise : tuple of str
        Noise presets (one group each).
    runs : int
        Seeds per noise preset.
    first_seed : int
    loops : int
        Laps of the route per episode.
    hide_ids : bool
        Hide the landmark ids (and shuffle each scan).
    clutter_rate : float
        False detections per scan.
    """

    scenario: str = "paper41"
    noise: tuple[str, ...] = ("low", "high")
    runs: int = 10
    first_seed: int = 0
    loops: int = 1
    hide_ids: bool = False
    clutter_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("runs", "loops"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.first_seed, bool) or not isinstance(self.first_seed, int) or self.first_seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.first_seed!r}")
        if not self.noise:
            raise ValueError("noise needs at least one preset")
        if len(set(self.noise)) != len(self.noise):
            raise ValueError(f"noise presets are listed twice: {list(self.noise)}")
        for preset in self.noise:
            slam_env.NoiseConfig.preset(preset)
        if not isinstance(self.hide_ids, bool):
            raise TypeError(f"hide_ids must be True or False, got {self.hide_ids!r}")
        if not (np.isfinite(self.clutter_rate) and self.clutter_rate >= 0):
            raise ValueError(f"clutter_rate must be a finite number >= 0, got {self.clutter_rate!r}")
        slam_env.SensorConfig(clutter_rate=self.clutter_rate)  # within the observation's clutter slots
        if self.runs > MAX_RUNS or self.loops > MAX_LOOPS:
            raise ValueError(
                f"runs must be <= {MAX_RUNS:,} and loops <= {MAX_LOOPS:,}, got {self.runs} and {self.loops}"
            )
        slam_env.load_scenario(self.scenario)

    @property
    def groups(self) -> tuple[str, ...]:
        """The task groups: the noise presets, or the dataset's name."""
        return self.noise

    @property
    def indices(self) -> list[int]:
        """The task indices: the seeds, or the robots."""
        return [self.first_seed + r for r in range(self.runs)]

    def load(self, group: str, index: int) -> slam_env.EpisodeLog:
        """The episode of noise preset ``group`` and seed ``index``."""
        sensor = {"clutter_rate": self.clutter_rate} if self.clutter_rate else None
        return slam_env.simulate(
            self.scenario, group, seed=index, loops=self.loops, hide_ids=self.hide_ids, sensor=sensor
        )

    def identity(self) -> dict[str, Any]:
        """What these logs' runs depend on (recorded in config.json and every run file)."""
        scenario = slam_env.load_scenario(self.scenario)
        digest = hashlib.sha256(json.dumps(scenario.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
        return {
            "logs": "simulated",
            "scenario": scenario.name,
            "scenario_sha256": digest,
            "noise": list(self.noise),
            "first_seed": self.first_seed,
            "loops": self.loops,
            "hide_ids": self.hide_ids,
            "clutter_rate": self.clutter_rate,
        }

    @property
    def label(self) -> str:
        """The name reports give the logs."""
        return slam_env.load_scenario(self.scenario).name


@dataclasses.dataclass(frozen=True)
class DatasetLogs:
    """A real dataset's logs: UTIAS MRCLAM robots, or the one Victoria Park log.

    Attributes
    ----------
    dataset : {"utias", "victoria"}
    path : str
        The dataset folder (for UTIAS a ``MRCLAM_DatasetN`` folder), as given.
    robots : tuple of int
        UTIAS robots (1-5); ``(1,)`` for Victoria Park.
    duration : float, optional
        Use the first ``duration`` seconds of each log.
    max_range : float, optional
        Drop detections beyond this range [m] (Victoria Park: default 30 m, as published; UTIAS: 9 m,
        which keeps all).
    truck : tuple of (name, value)
        Victoria Park: overrides of the truck geometry (``slam_env.datasets.VICTORIA_TRUCK``).
    odometry_scale : (float, float), optional
        UTIAS: factors on the logged speed and turn rate, a wheel calibration
        (``slam_env.datasets.load_utias``; ``odometry_scale_from_truth`` measures them).
    odometry_curvature : float, optional
        UTIAS: a curvature bias [rad/m] added to the turn rate per metre driven, unequal wheels
        (``odometry_curvature_from_truth`` measures it).
    noise : tuple of (name, value)
        Overrides of the dataset's noise (``sigma_v``, ``sigma_g``, ``sigma_r``, ``sigma_b``,
        ``sigma_r_per_m``).
    """

    dataset: str
    path: str
    robots: tuple[int, ...] = (1,)
    duration: float | None = None
    max_range: float | None = None
    truck: tuple[tuple[str, float], ...] = ()
    noise: tuple[tuple[str, float], ...] = ()
    odometry_scale: tuple[float, float] | None = None
    odometry_curvature: float | None = None

    def __post_init__(self) -> None:
        if self.dataset not in DATASETS:
            raise ValueError(f"dataset must be one of {list(DATASETS)}, got {self.dataset!r}")
        if not Path(self.path).is_dir():
            raise ValueError(f"dataset {self.dataset!r}: folder {self.path!r} does not exist")
        if not self.robots or len(set(self.robots)) != len(self.robots):
            raise ValueError(f"robots must be distinct and at least one, got {list(self.robots)}")
        from slam_env import datasets

        base = datasets.UTIAS_NOISE if self.dataset == "utias" else datasets.VICTORIA_NOISE
        dataclasses.replace(base, **dict(self.noise))  # a bad noise value fails here, before any work
        if self.dataset != "victoria" and self.truck:
            raise ValueError("truck applies to the victoria dataset only")
        if self.odometry_scale is not None:
            if self.dataset != "utias":
                raise ValueError("odometry_scale applies to the utias dataset only")
            datasets.check_odometry_scale(self.odometry_scale)  # the loader's own rule, before any work
        if self.odometry_curvature is not None:
            if self.dataset != "utias":
                raise ValueError("odometry_curvature applies to the utias dataset only")
            datasets.check_odometry_curvature(self.odometry_curvature)
        valid = range(1, 6) if self.dataset == "utias" else range(1, 2)
        bad = [r for r in self.robots if r not in valid]
        if bad:
            raise ValueError(f"{self.dataset} has logs {list(valid)}; robots {bad} do not exist")

    @property
    def groups(self) -> tuple[str, ...]:
        """The task groups: the noise presets, or the dataset's name."""
        return (self.dataset,)

    @property
    def indices(self) -> list[int]:
        """The task indices: the seeds, or the robots."""
        return list(self.robots)

    def load(self, group: str, index: int) -> slam_env.EpisodeLog:
        """Robot ``index`` of UTIAS, or the Victoria Park log."""
        import dataclasses as dc

        from slam_env import datasets

        base = datasets.UTIAS_NOISE if self.dataset == "utias" else datasets.VICTORIA_NOISE
        noise = dc.replace(base, **dict(self.noise))
        extra: dict[str, Any] = {} if self.max_range is None else {"max_range": self.max_range}
        if self.dataset == "utias":
            if self.odometry_scale is not None:
                extra["odometry_scale"] = tuple(self.odometry_scale)
            if self.odometry_curvature is not None:
                extra["odometry_curvature"] = self.odometry_curvature
            return datasets.load_utias(self.path, index, noise=noise, duration=self.duration, **extra)
        return datasets.load_victoria(self.path, noise=noise, truck=dict(self.truck), duration=self.duration, **extra)

    def identity(self) -> dict[str, Any]:
        """What these logs' runs depend on (recorded in config.json and every run file)."""
        # the options only when set: an experiment without them keeps the identity it had before they entered it
        options = {"duration": self.duration, "max_range": self.max_range, "truck": [list(t) for t in self.truck],
                   "noise": [list(n) for n in self.noise],
                   "odometry_scale": None if self.odometry_scale is None else list(self.odometry_scale),
                   "odometry_curvature": self.odometry_curvature}  # fmt: skip
        return {
            "logs": "dataset",
            "dataset": self.dataset,
            "folder": Path(self.path).resolve().name,
            "robots": list(self.robots),
            **{k: v for k, v in options.items() if v not in (None, [])},
        }

    @property
    def label(self) -> str:
        """The name reports give the logs."""
        return f"{self.dataset}:{Path(self.path).resolve().name}"

    @property
    def aligned(self) -> bool:
        """True when the truth is in another frame (Victoria Park's GPS): scored after alignment only."""
        return self.dataset == "victoria"

    @property
    def has_landmark_ids(self) -> bool:
        """True when the log names the landmark of each measurement (UTIAS's barcodes; not Victoria Park's trees)."""
        return self.dataset != "victoria"


@dataclasses.dataclass(frozen=True)
class ExperimentSpec:
    """An experiment: logs, agents and what every built-in agent is built with.

    Attributes
    ----------
    logs : SimulatedLogs or DatasetLogs
    agents : tuple of str
        Built-in names, ``deadreckoning``, or ``module:Class`` / ``path.py:Class`` plug-ins.
    particles : int
    association : {"known", "ml"}
    options : tuple of (name, value)
        Settings overrides for every built-in FastSLAM agent (fields of
        :class:`agents.FastSLAMSettings`, or a preset's plan option such as ``ut``).
    estimator_seed : int or None
        None: each agent's seed is drawn from (log index, agent position) by
        :func:`estimator_seed`; an int: every agent uses it (``slam-run``).
    """

    logs: SimulatedLogs | DatasetLogs = dataclasses.field(default_factory=SimulatedLogs)
    agents: tuple[str, ...] = DEFAULT_AGENTS
    particles: int = 100
    association: str = "known"
    options: tuple[tuple[str, Any], ...] = ()
    estimator_seed: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.particles, bool) or not isinstance(self.particles, int) or self.particles < 1:
            raise ValueError(f"particles must be an integer >= 1, got {self.particles!r}")
        if self.association not in ASSOCIATION_MODES:
            raise ValueError(f"association must be one of {list(ASSOCIATION_MODES)}, got {self.association!r}")
        if not self.agents:
            raise ValueError("agents needs at least one estimator")
        if len(set(self.agents)) != len(self.agents):
            raise ValueError(f"agents are listed twice: {list(self.agents)}")

    @property
    def groups(self) -> tuple[str, ...]:
        """Noise presets, or the dataset's name."""
        return self.logs.groups

    @property
    def indices(self) -> list[int]:
        """Seeds, or robots."""
        return self.logs.indices

    def tasks(self) -> list[tuple[str, int]]:
        """Every (group, index) of the grid."""
        return [(g, i) for g in self.groups for i in self.indices]

    @property
    def aligned(self) -> bool:
        """True when the logs' truth is in another frame (scored after alignment only: Victoria Park)."""
        return isinstance(self.logs, DatasetLogs) and self.logs.aligned

    def seed_of(self, index: int, agent_position: int) -> int:
        """The estimator seed of one agent in task ``index``."""
        if self.estimator_seed is not None:
            return self.estimator_seed
        return estimator_seed(index, agent_position)

    def identity(self) -> dict[str, Any]:
        """Everything a finished run depends on (more seeds or robots extend an experiment, the rest may not change)."""
        from agents.experiment.numerics import package_version
        from agents.experiment.plugins import resolve_agent
        from agents.fastslam.settings import defaults_digest

        logs = self.logs.identity()
        logs.pop("robots", None)
        code_version = package_version("fastslam-gwi") or "unknown"  # unknown: a source tree not installed
        plugins = {name: resolve_agent(name).source_sha256 for name in self.agents if ":" in name}
        return {
            "format": FORMAT,
            "code_version": code_version,
            # the built-in estimators' defaults: runs written under other recommendations are not resumed
            "estimator_defaults": defaults_digest(),
            "plugin_sources": plugins,
            **logs,
            "particles": self.particles,
            "agents": list(self.agents),
            "association": self.association,
            "options": [[k, v] for k, v in self.options],
            "estimator_seed": self.estimator_seed,
        }


def estimator_seed(index: int, agent_position: int) -> int:
    """An estimator's own seed: a stream independent of the simulator's seed ``index``."""
    return int(np.random.SeedSequence(index, spawn_key=(1, agent_position)).generate_state(1, np.uint64)[0])
