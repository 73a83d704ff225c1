"""The FastSLAM framework: particle state, the unified step, resampling and the five presets."""

from agents.fastslam.filter import SLOTS, FastSLAM, Plan
from agents.fastslam.particles import (
    RESAMPLERS,
    ParticleSet,
    effective_sample_size,
    normalise_log_weights,
    stratified_resample,
    systematic_resample,
)
from agents.fastslam.presets import PRESETS, for_log, from_log_config, make

__all__ = [
    "PRESETS",
    "RESAMPLERS",
    "SLOTS",
    "FastSLAM",
    "ParticleSet",
    "Plan",
    "effective_sample_size",
    "for_log",
    "from_log_config",
    "make",
    "normalise_log_weights",
    "stratified_resample",
    "systematic_resample",
]
