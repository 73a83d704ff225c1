"""agents: FastSLAM estimators built from Gaussian weighted integral rules.

``agents.make(name, env)`` (or ``agents.for_log(name, log)``) builds one of
``fastslam1``, ``fastslam2``, ``ufastslam``, ``cfastslam``, ``hybrid``, or a
custom :class:`Plan`, through the one construction route
:func:`settings_for`; ``agents.replay(estimator, log)`` runs any
:class:`Estimator` over a :class:`slam_env.EpisodeLog` and scores it
(:mod:`agents.evaluation`).

The names below are imported on first use, so that ``import agents.gwi``
loads the rules alone (not the simulator, pymunk or gymnasium).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# the function, eagerly: the submodule of the same name would otherwise shadow it once imported
from agents.replay import replay

#: public name -> the module that defines it
_EXPORTS = {
    "PRESETS": "agents.fastslam",
    "SLOTS": "agents.fastslam",
    "DeadReckoning": "agents.baselines",
    "Estimator": "agents.estimator",
    "FastSLAM": "agents.fastslam",
    "FastSLAMSettings": "agents.fastslam",
    "Plan": "agents.fastslam",
    "ReportsDiagnostics": "agents.estimator",
    "ReportsLineage": "agents.estimator",
    "ReportsPartialEstimates": "agents.estimator",
    "RunResult": "agents.evaluation",
    "SLAMEstimate": "agents.estimator",
    "build": "agents.fastslam",
    "check_control": "agents.estimator",
    "check_observation": "agents.estimator",
    "check_scan": "agents.estimator",
    "for_log": "agents.fastslam",
    "make": "agents.fastslam",
    "settings_for": "agents.fastslam",
}
_SUBMODULES = ("baselines", "estimator", "evaluation", "experiment", "fastslam", "gwi", "metrics", "models", "replay")

__all__ = [
    "PRESETS",
    "SLOTS",
    "DeadReckoning",
    "Estimator",
    "FastSLAM",
    "FastSLAMSettings",
    "Plan",
    "ReportsDiagnostics",
    "ReportsLineage",
    "ReportsPartialEstimates",
    "RunResult",
    "SLAMEstimate",
    "build",
    "check_control",
    "check_observation",
    "check_scan",
    "for_log",
    "gwi",
    "make",
    "models",
    "replay",
    "settings_for",
]

if TYPE_CHECKING:
    from agents import gwi, models
    from agents.baselines import DeadReckoning
    from agents.estimator import (
        Estimator,
        ReportsDiagnostics,
        ReportsLineage,
        ReportsPartialEstimates,
        SLAMEstimate,
        check_control,
        check_observation,
        check_scan,
    )
    from agents.evaluation import RunResult
    from agents.fastslam import PRESETS, SLOTS, FastSLAM, FastSLAMSettings, Plan, build, for_log, make, settings_for


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"agents.{name}")
    else:
        raise AttributeError(f"module 'agents' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*__all__, *_SUBMODULES])
