"""The FastSLAM framework: the plan, the particle state, the steps, association, resampling, the presets.

Modules: :mod:`~agents.fastslam.plan` (a rule per slot), :mod:`~agents.fastslam.particles`,
:mod:`~agents.fastslam.proposal` (the pose steps), :mod:`~agents.fastslam.landmarks`,
:mod:`~agents.fastslam.association` (known and ML), :mod:`~agents.fastslam.jcbb` (joint
compatibility), :mod:`~agents.fastslam.drift`, :mod:`~agents.fastslam.existence`,
:mod:`~agents.fastslam.divergence`, :mod:`~agents.fastslam.member_map` (a map reported apart from the
particles'), :mod:`~agents.fastslam.resampling`, :mod:`~agents.fastslam.lineage`,
:mod:`~agents.fastslam.settings` (the one construction route) with :mod:`~agents.fastslam.dataset_settings`,
:mod:`~agents.fastslam.filter` (the wiring) and :mod:`~agents.fastslam.presets`.
"""

from agents.fastslam.filter import FastSLAM
from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import SLOTS, Plan
from agents.fastslam.presets import PRESETS, build, for_log, make
from agents.fastslam.resampling import (
    RESAMPLERS,
    effective_sample_size,
    normalise_log_weights,
    stratified_resample,
    systematic_resample,
)
from agents.fastslam.settings import DATASET_SETTINGS, FastSLAMSettings, settings_for

__all__ = [
    "DATASET_SETTINGS",
    "PRESETS",
    "RESAMPLERS",
    "SLOTS",
    "FastSLAM",
    "FastSLAMSettings",
    "ParticleSet",
    "Plan",
    "build",
    "effective_sample_size",
    "for_log",
    "make",
    "normalise_log_weights",
    "settings_for",
    "stratified_resample",
    "systematic_resample",
]
