"""Every preset stays converged on paper41 at both noise levels (slow; runs in CI).

The bounds are 1.5 times the largest value measured over 10 seeds by
``benchmarks/bench_accuracy.py`` (benchmarks/results/accuracy.json); the test
replays 3 of those seeds with the same estimator seeds (1000 + seed).
"""

from __future__ import annotations

import numpy as np
import pytest

import agents
import slam_env

# (time-averaged position error [m], final landmark error [m]): 1.5 x the 10-seed maximum
BOUNDS = {
    "low": {
        "fastslam1": (2.2, 2.3),
        "fastslam2": (1.6, 1.4),
        "ufastslam": (1.9, 2.2),
        "cfastslam": (3.0, 3.4),
        "hybrid": (2.7, 3.1),
        "ufastslam-kim": (1.2, 1.3),
        "ukf-fastslam2": (1.1, 1.4),
        "upf-fastslam": (2.7, 3.1),
    },
    "high": {
        "fastslam1": (8.5, 9.0),
        "fastslam2": (6.3, 6.7),
        "ufastslam": (5.8, 6.1),
        "cfastslam": (5.5, 6.1),
        "hybrid": (3.8, 3.9),
        "ufastslam-kim": (5.9, 6.3),
        "ukf-fastslam2": (7.4, 8.3),
        "upf-fastslam": (6.7, 7.2),
    },
}


@pytest.fixture(scope="module")
def logs():
    return {(noise, seed): slam_env.simulate("paper41", noise, seed=seed) for noise in BOUNDS for seed in range(3)}


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["low", "high"])
@pytest.mark.parametrize("name", sorted(agents.PRESETS))
def test_preset_stays_converged(logs, noise, name):
    pos_bound, lm_bound = BOUNDS[noise][name]
    for seed in range(3):
        log = logs[noise, seed]
        est = agents.make(name, log.config, n_landmarks=41, seed=1000 + seed)
        result = agents.replay(est, log)
        assert result.position_error_mean < pos_bound, (seed, result.position_error_mean)
        assert result.final_landmark_error < lm_bound, (seed, result.final_landmark_error)
        assert np.isfinite(result.landmarks).all()  # all 41 landmarks mapped
        assert result.diagnostics["resample_count"] > 0
        assert len(result.diagnostics["ess"]) == log.n_scans


@pytest.mark.slow
def test_slam_beats_dead_reckoning_at_low_noise(logs):
    from examples.plugin_estimator import DeadReckoning

    for seed in range(3):
        log = logs["low", seed]
        dead = agents.replay(DeadReckoning(), log)
        hybrid = agents.replay(agents.make("hybrid", log.config, n_landmarks=41, seed=1000 + seed), log)
        assert hybrid.position_error_mean < dead.position_error_mean


@pytest.mark.slow
def test_accurate_sensor_makes_slam_far_better_than_dead_reckoning():
    import math

    from examples.plugin_estimator import DeadReckoning

    noise = slam_env.NoiseConfig(0.3, math.radians(1.0), 0.01, math.radians(0.1))
    log = slam_env.simulate("paper41", noise, seed=0)
    dead = agents.replay(DeadReckoning(), log)
    fastslam2 = agents.replay(agents.make("fastslam2", log.config, n_landmarks=41, seed=1), log)
    # measured: 0.08 m against 0.97 m
    assert fastslam2.position_error_mean < 0.2 * dead.position_error_mean
