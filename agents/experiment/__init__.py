"""The experiment layer: specs, plug-ins, the run store, the runner, statistics, report, figures, commands.

- :mod:`~agents.experiment.spec`: :class:`ExperimentSpec` of :class:`SimulatedLogs` or :class:`DatasetLogs`;
- :mod:`~agents.experiment.plugins`: built-in, baseline and plug-in agents, one way to build each;
- :mod:`~agents.experiment.store`: one atomic file per finished task, resume;
- :mod:`~agents.experiment.runner`: :func:`run_task` and :func:`run_experiment`;
- :mod:`~agents.experiment.stats`, :mod:`~agents.experiment.report`, :mod:`~agents.experiment.figures`,
  :mod:`~agents.experiment.animate`;
- :mod:`~agents.experiment.compare_cli` (``slam-compare``) and :mod:`~agents.experiment.run_cli` (``slam-run``).

The estimator modules (``agents.fastslam``, ``agents.gwi``, ...) import nothing from here.
"""

from agents.experiment.plugins import AgentSpecError, resolve_agent
from agents.experiment.runner import run_experiment, run_task
from agents.experiment.spec import DatasetLogs, ExperimentSpec, SimulatedLogs, estimator_seed
from agents.experiment.stats import bootstrap_ci, paired_difference, runs_needed
from agents.experiment.store import ConfigMismatchError, TaskRecord, load_records

__all__ = [
    "AgentSpecError",
    "ConfigMismatchError",
    "DatasetLogs",
    "ExperimentSpec",
    "SimulatedLogs",
    "TaskRecord",
    "bootstrap_ci",
    "estimator_seed",
    "load_records",
    "paired_difference",
    "resolve_agent",
    "run_experiment",
    "run_task",
    "runs_needed",
]
