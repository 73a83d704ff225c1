"""Shared fixtures: simulated paper41 episodes and small constructed worlds."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rendering tests run headless

import slam_env


@pytest.fixture(scope="session")
def paper41_log() -> slam_env.EpisodeLog:
    """One scripted paper41 loop at low noise, seed 0."""
    return slam_env.simulate("paper41", "low", seed=0)


@pytest.fixture(scope="session")
def paper41_high_log() -> slam_env.EpisodeLog:
    """One scripted paper41 loop at high noise, seed 0."""
    return slam_env.simulate("paper41", "high", seed=0)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh seeded generator for a test."""
    return np.random.default_rng(12345)
