"""Gymnasium's vector envs: the observations and infos stack although the sub-envs see different scans."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import slam_env  # noqa: F401  (registers slam_env/LandmarkSLAM-v0)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_steps_four_envs_with_different_scans(mode):
    envs = gym.make_vec("slam_env/LandmarkSLAM-v0", num_envs=4, vectorization_mode=mode, noise="high")
    try:
        obs, info = envs.reset(seed=[0, 1, 2, 3])
        slots = envs.single_observation_space["mask"].shape[0]
        action = np.tile([3.0, 0.0], (4, 1))
        counts = []
        for step in range(1, 17):
            obs, _, _, _, info = envs.step(action)
            assert obs["mask"].shape == info["scan_true_ids"].shape == (4, slots)
            if step % 8 == 0:  # a scan on every 8th step
                counts.append(obs["mask"].sum(axis=1))
                filled = obs["mask"].astype(bool)
                # with ids visible, the truth is the observed id in filled slots and -1 elsewhere
                np.testing.assert_array_equal(info["scan_true_ids"][filled], obs["landmark_ids"][filled])
                assert np.all(info["scan_true_ids"][~filled] == -1)
            else:
                assert np.all(info["scan_true_ids"] == -1)
        assert len({tuple(c) for c in counts}) > 1 or len(set(counts[0])) > 1  # the envs saw different scans
        assert len(set(np.round(obs["ranges"][:, 0], 6))) > 1  # independent noise per sub-env
    finally:
        envs.close()
