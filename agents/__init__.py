"""agents: FastSLAM estimators built from Gaussian weighted integral rules.

``agents.make(name, env=env)`` builds one of ``fastslam1``, ``fastslam2``,
``ufastslam``, ``cfastslam``, ``hybrid``; ``agents.replay(estimator, log)``
runs any :class:`Estimator` over a :class:`slam_env.EpisodeLog`.
"""

from agents import gwi, models
from agents.estimator import Estimator, SLAMEstimate, check_observation
from agents.fastslam import PRESETS, SLOTS, FastSLAM, Plan, for_log, from_log_config, make
from agents.replay import RunResult, replay

__all__ = [
    "PRESETS",
    "SLOTS",
    "Estimator",
    "FastSLAM",
    "Plan",
    "RunResult",
    "SLAMEstimate",
    "check_observation",
    "for_log",
    "from_log_config",
    "gwi",
    "make",
    "models",
    "replay",
]
