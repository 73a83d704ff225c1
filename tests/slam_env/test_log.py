import numpy as np
import pytest

import slam_env
from slam_env import EpisodeLog


def test_paper41_episode_figures(paper41_log):
    log = paper41_log
    counts = np.diff(log.scan_offsets)
    assert log.n_steps == pytest.approx(5432, abs=30)
    assert log.n_scans == pytest.approx(679, abs=5)
    assert counts.min() >= 2 and counts.max() <= 5
    assert counts.mean() == pytest.approx(2.84, abs=0.05)
    assert len(np.unique(log.scan_ids)) == 41
    # one loop closes at the start
    assert np.linalg.norm(log.true_poses[-1, :2] - log.initial_pose[:2]) < 1.0
    assert not log.metadata["truncated"]
    assert log.times[-1] == pytest.approx(log.n_steps * 0.025)


def test_simulate_is_deterministic():
    a, b = slam_env.simulate(seed=7, loops=1), slam_env.simulate(seed=7, loops=1)
    np.testing.assert_array_equal(a.odometry, b.odometry)
    np.testing.assert_array_equal(a.scan_ranges, b.scan_ranges)
    c = slam_env.simulate(seed=8)
    assert not np.array_equal(a.odometry, c.odometry)
    # the truth does not depend on the noise draws
    np.testing.assert_array_equal(a.true_poses, c.true_poses)


def test_two_loops_take_twice_as_long(paper41_log):
    log2 = slam_env.simulate(seed=0, loops=2)
    assert log2.n_steps == pytest.approx(2 * paper41_log.n_steps, rel=0.01)


def test_save_and_load_round_trip(paper41_log, tmp_path):
    path = paper41_log.save(tmp_path / "episode.npz")
    back = EpisodeLog.load(path)
    for name in ("times", "true_poses", "odometry", "scan_ids", "scan_ranges", "scan_offsets"):
        np.testing.assert_array_equal(getattr(back, name), getattr(paper41_log, name))
    assert back.config == paper41_log.config and back.scenario == "paper41"
    assert back.metadata["seed"] == 0


def test_observations_replay_matches_the_env(paper41_log):
    env = slam_env.LandmarkSLAMEnv()
    obs, info = env.reset(seed=0)
    ctrl = slam_env.WaypointController(env.scenario.waypoints, env.config.vehicle, env.config.dt)
    replay = paper41_log.observations()
    for _ in range(100):
        obs, _, _, _, info = env.step(ctrl(info["true_pose"]))
        rec = next(replay)
        assert rec["dt"] == pytest.approx(0.025)
        for key in obs:
            np.testing.assert_array_equal(rec[key], obs[key])


def test_irregular_time_stamps_are_kept():
    log = EpisodeLog(
        times=np.array([0.1, 0.15, 0.4]),
        true_poses=np.zeros((3, 3)),
        odometry=np.zeros((3, 2)),
        controls=np.zeros((3, 2)),
        initial_pose=np.zeros(3),
        scan_steps=np.array([2]),
        scan_offsets=np.array([0, 1]),
        scan_ids=np.array([0]),
        scan_ranges=np.array([1.0]),
        scan_bearings=np.array([0.0]),
        true_landmarks=np.zeros((1, 2)),
        config=slam_env.EnvConfig(),
    )
    np.testing.assert_allclose(log.dts, [0.1, 0.05, 0.25])
    assert [o["dt"] for o in log.observations()] == pytest.approx([0.1, 0.05, 0.25])


def test_inconsistent_log_is_refused():
    with pytest.raises(ValueError, match="true_poses"):
        EpisodeLog(
            times=np.zeros(3),
            true_poses=np.zeros((2, 3)),
            odometry=np.zeros((3, 2)),
            controls=np.zeros((3, 2)),
            initial_pose=np.zeros(3),
            scan_steps=np.zeros(0, int),
            scan_offsets=np.zeros(1, int),
            scan_ids=np.zeros(0, int),
            scan_ranges=np.zeros(0),
            scan_bearings=np.zeros(0),
            true_landmarks=np.zeros((0, 2)),
            config=slam_env.EnvConfig(),
        )
