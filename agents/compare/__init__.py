"""The experiment runner, statistics, figures and the ``slam-compare`` command."""

from agents.compare.runner import (
    AgentSpecError,
    ConfigMismatchError,
    ExperimentConfig,
    TaskRecord,
    load_records,
    resolve_agent,
    run_experiment,
)
from agents.compare.stats import bootstrap_ci, paired_difference, runs_needed

__all__ = [
    "AgentSpecError",
    "ConfigMismatchError",
    "ExperimentConfig",
    "TaskRecord",
    "bootstrap_ci",
    "load_records",
    "paired_difference",
    "resolve_agent",
    "run_experiment",
    "runs_needed",
]
