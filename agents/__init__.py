"""agents: FastSLAM estimators built from Gaussian weighted integral rules.

``agents.make(name, env)`` (or ``agents.for_log(name, log)``) builds one of
``fastslam1``, ``fastslam2``, ``ufastslam``, ``cfastslam``, ``hybrid``, or a
custom :class:`Plan`, through the one construction route
:func:`settings_for`; ``agents.replay(estimator, log)`` runs any
:class:`Estimator` over a :class:`slam_env.EpisodeLog` and scores it
(:mod:`agents.evaluation`).
"""

from agents import gwi, models
from agents.baselines import DeadReckoning
from agents.estimator import Estimator, ReportsDiagnostics, SLAMEstimate, check_observation
from agents.fastslam import (
    PRESETS,
    SLOTS,
    FastSLAM,
    FastSLAMSettings,
    Plan,
    build,
    for_log,
    make,
    settings_for,
)
from agents.replay import RunResult, replay

__all__ = [
    "PRESETS",
    "SLOTS",
    "DeadReckoning",
    "Estimator",
    "FastSLAM",
    "FastSLAMSettings",
    "Plan",
    "ReportsDiagnostics",
    "RunResult",
    "SLAMEstimate",
    "build",
    "check_observation",
    "for_log",
    "gwi",
    "make",
    "models",
    "replay",
    "settings_for",
]
