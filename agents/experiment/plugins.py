"""The agents an experiment names: built-in presets, baselines and plug-ins, all built one way.

``--agents`` entries are preset names (``hybrid``, ...), plan codes (``CCUU``: a rule letter per
slot, :func:`agents.fastslam.plan.parse_plan`), the baselines ``deadreckoning``,
``gtsam-isam2`` and ``gtsam-batch`` (the smoothing reference, :mod:`agents.reference`), or
a plug-in ``module:Name`` (a module importable from the current folder) or
``path.py:Name``. A plug-in's module is imported once per process, not once
per task. Built-in agents are built by :func:`agents.for_log`, the one
construction route; a plug-in is called with those of ``config``,
``n_landmarks``, ``n_particles``, ``seed``, ``metadata``, ``association``,
``settings`` (the :class:`agents.FastSLAMSettings` the route makes for the log)
and ``log`` that its signature accepts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.baselines import DeadReckoning
from agents.estimator import Estimator, missing_members
from agents.fastslam import PRESETS, for_log, settings_for
from agents.fastslam.plan import is_plan_code, parse_plan
from agents.models import motion_model_for

__all__ = ["BASELINES", "AgentFactory", "AgentSpecError", "probe_log", "resolve_agent"]

#: Baselines by name: a factory of (log) -> Estimator.
BASELINES: Mapping[str, Callable[[slam_env.EpisodeLog], Estimator]] = {
    "deadreckoning": lambda log: DeadReckoning(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt),
    "gtsam-isam2": lambda log: _smoothing_reference(log, "isam2"),
    "gtsam-batch": lambda log: _smoothing_reference(log, "batch"),
}


def _smoothing_reference(log: slam_env.EpisodeLog, mode: str) -> Estimator:
    """GTSAM's reference (:mod:`agents.reference`) with the models and noise the filters get for ``log``."""
    from agents.reference import SmoothingReference

    s = settings_for(log)
    return SmoothingReference(
        s.motion_model, s.control_noise_cov, s.measurement_noise_cov, s.dt, mode=mode,
        measurement_model=s.measurement_model,
    )  # fmt: skip


_MODULES: dict[str, Any] = {}  # plug-in modules imported by this process, by source


class AgentSpecError(ValueError):
    """An ``--agents`` entry that names no usable estimator."""


@dataclasses.dataclass(frozen=True)
class AgentFactory:
    """Builds the estimator an ``--agents`` entry names, for one log (see :func:`resolve_agent`)."""

    spec: str
    kind: str  # "preset", "plan" (a plan code), "baseline" or "plugin"
    target: Callable[..., Any] | None = None
    accepted: frozenset[str] = frozenset()
    source_sha256: str | None = None

    def __call__(
        self,
        log: slam_env.EpisodeLog,
        n_particles: int,
        seed: int,
        association: str = "known",
        options: Mapping[str, Any] | None = None,
    ) -> Estimator:
        """The estimator for one run on ``log``; ``options`` are settings overrides for presets."""
        if self.kind in ("preset", "plan"):
            preset = parse_plan(self.spec) if self.kind == "plan" else self.spec
            return for_log(
                preset, log, n_particles=n_particles, seed=seed, association=association, **dict(options or {})
            )
        if self.kind == "baseline":
            return BASELINES[self.spec](log)
        offered: dict[str, Any] = {
            "config": log.config,
            "n_landmarks": max(len(log.true_landmarks), 1),
            "n_particles": n_particles,
            "seed": seed,
            "metadata": dict(log.metadata),
            "association": association,
            "log": log,
        }
        if "settings" in self.accepted:
            offered["settings"] = settings_for(log, n_particles=n_particles, association=association)
        assert self.target is not None
        return self.target(**{k: v for k, v in offered.items() if k in self.accepted})


def _load_module(source: str) -> Any:
    if source in _MODULES:
        return _MODULES[source]
    if source.endswith(".py"):
        path = Path(source)
        if not path.is_file():
            raise AgentSpecError(f"plug-in file {path} does not exist")
        name = f"_slam_plugin_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]}"
        module_spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(module_spec)  # type: ignore[arg-type]
        sys.modules[name] = module
        module_spec.loader.exec_module(module)  # type: ignore[union-attr]
    else:
        if os.getcwd() not in sys.path and "" not in sys.path:  # console scripts leave the current folder out
            sys.path.insert(0, os.getcwd())
        module = importlib.import_module(source)
    _MODULES[source] = module
    return module


def _source_hash(module: Any) -> str | None:
    try:
        return hashlib.sha256(Path(inspect.getfile(module)).read_bytes()).hexdigest()[:16]
    except (TypeError, OSError):
        return None


def resolve_agent(spec: str) -> AgentFactory:
    """The :class:`AgentFactory` of an ``--agents`` entry.

    A plug-in is tried once here on a tiny simulated log, so that a spec that
    does not give an :class:`agents.Estimator` fails before any work starts.

    Raises
    ------
    AgentSpecError
    """
    if spec in PRESETS:
        return AgentFactory(spec, "preset")
    if spec in BASELINES:
        return AgentFactory(spec, "baseline")
    if ":" not in spec and is_plan_code(spec):
        return AgentFactory(spec, "plan")
    if ":" not in spec:
        raise AgentSpecError(
            f"unknown agent {spec!r}: use a built-in name {sorted(PRESETS)}, a baseline {sorted(BASELINES)}, "
            "a plan code such as 'CCUU' (a rule letter L, U or C per slot, '--' for motion sampling) "
            "or module:Class / path.py:Class"
        )
    source, _, attr = spec.rpartition(":")
    try:
        module = _load_module(source)
        target = getattr(module, attr)
    except AgentSpecError:
        raise
    except Exception as err:  # any import failure is a bad spec, reported before work starts
        raise AgentSpecError(f"agent {spec!r} could not be loaded: {type(err).__name__}: {err}") from None
    if not callable(target):
        raise AgentSpecError(f"agent {spec!r}: {attr} is not a class or callable")
    try:
        accepted = frozenset(inspect.signature(target).parameters)
    except (TypeError, ValueError):
        accepted = frozenset()
    factory = AgentFactory(spec, "plugin", target, accepted, _source_hash(module))
    try:
        probe = factory(probe_log(), 1, 0)
    except Exception as err:
        raise AgentSpecError(f"agent {spec!r} could not be built: {type(err).__name__}: {err}") from None
    if not isinstance(probe, Estimator):
        raise AgentSpecError(f"agent {spec!r} does not implement agents.Estimator (missing {missing_members(probe)})")
    return factory


def probe_log() -> slam_env.EpisodeLog:
    """A one-step log with the default world, for trying a plug-in's constructor."""
    config = slam_env.EnvConfig()
    return slam_env.EpisodeLog(
        times=np.array([config.dt]),
        true_poses=np.zeros((1, 3)),
        odometry=np.zeros((1, 2)),
        controls=np.zeros((1, 2)),
        initial_pose=np.zeros(3),
        scan_steps=np.zeros(0, dtype=np.int64),
        scan_offsets=np.zeros(1, dtype=np.int64),
        scan_ids=np.zeros(0, dtype=np.int64),
        scan_ranges=np.zeros(0),
        scan_bearings=np.zeros(0),
        true_landmarks=np.zeros((1, 2)),
        config=config,
        scenario="probe",
    )
