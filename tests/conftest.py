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


@pytest.fixture(scope="session")
def tiny_scenario(tmp_path_factory) -> str:
    """A small square loop (about 80 m) with 8 landmarks: a fast scenario for CLI tests."""
    import json

    path = tmp_path_factory.mktemp("scenario") / "tiny.json"
    path.write_text(
        json.dumps(
            {
                "name": "tiny",
                "start_pose": [0.0, 0.0, 0.0],
                "waypoints": [[20.1, 0.2], [20.2, 20.1], [-0.1, 19.9], [0.0, 0.0]],
                "landmarks": [
                    [-6, -5.5],
                    [10.2, -6.1],
                    [26.3, -5.8],
                    [26.1, 10.3],
                    [25.7, 26.2],
                    [10.1, 25.8],
                    [-5.9, 26.1],
                    [-6.2, 9.8],
                ],
            }
        )
    )
    return str(path)
