import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import slam_env
from slam_env import LandmarkSLAMEnv, NoiseConfig, WaypointController


def make(**kwargs):
    return gym.make(slam_env.ENV_ID, **kwargs)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("noise", ["low", "high", "bailey"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array", "human"])
def test_check_env(noise, render_mode):
    env = make(noise=noise, render_mode=render_mode)
    check_env(env.unwrapped)
    env.close()


def test_registration_is_idempotent():
    import importlib

    importlib.reload(slam_env)
    assert slam_env.ENV_ID in gym.registry


def test_config_is_exposed():
    env = make(scenario="paper41", noise="high")
    cfg = env.unwrapped.config
    assert cfg.dt == 0.025 and cfg.wheelbase == 4.0 and cfg.max_range == 30.0
    np.testing.assert_allclose(cfg.control_noise_cov, NoiseConfig.preset("high").control_noise_cov)
    assert cfg.measurement_noise_cov.shape == (2, 2)
    assert cfg.field_of_view == pytest.approx(math.pi)


def run_scripted(env, seed, steps=200):
    obs, info = env.reset(seed=seed)
    ctrl = WaypointController(env.unwrapped.scenario.waypoints, env.unwrapped.config.vehicle, 0.025)
    out = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(ctrl(info["true_pose"]))
        out.append(np.concatenate([obs["odometry"], obs["ranges"], info["true_pose"]]))
    return np.array(out)


def test_same_seed_same_episode_and_different_seeds_differ():
    env = make()
    a, b, c = run_scripted(env, 3), run_scripted(env, 3), run_scripted(env, 4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_observation_layout_and_scans():
    env = make()
    obs, info = env.reset(seed=0)
    assert set(obs) == {"odometry", "ranges", "bearings", "landmark_ids", "mask"}
    assert obs["mask"].sum() == 0
    np.testing.assert_array_equal(info["true_landmarks"], env.unwrapped.scenario.landmarks)
    for k in range(1, 17):
        obs, reward, *_, info = env.step(np.array([3.0, 0.0]))
        assert reward == 0.0
        assert info["scan"] == (k % 8 == 0)
        n = int(obs["mask"].sum())
        assert (n > 0) == (k % 8 == 0)
        assert np.all(obs["ranges"][n:] == 0) and np.all(np.isfinite(obs["ranges"]))
        assert obs["mask"][:n].all() and not obs["mask"][n:].any()


def test_info_holds_copies():
    env = make()
    _, info = env.reset(seed=0)
    info["true_landmarks"][:] = 0.0
    _, _, _, _, info = env.step(np.array([3.0, 0.0]))
    info["true_pose"][:] = 99.0
    info["executed_control"][:] = 99.0
    _, _, _, _, info2 = env.step(np.array([3.0, 0.0]))
    assert info2["true_pose"][0] < 1.0
    assert env.unwrapped.scenario.landmarks[0, 0] != 0.0


def test_steering_actuator_is_rate_limited():
    env = make()
    env.reset(seed=0)
    max_step = math.radians(20) * 0.025
    _, _, _, _, info = env.step(np.array([3.0, math.radians(30)]))
    assert info["executed_control"][1] == pytest.approx(max_step)
    for _ in range(100):
        _, _, _, _, info = env.step(np.array([3.0, math.radians(30)]))
    assert info["executed_control"][1] == pytest.approx(math.radians(30))


def test_odometry_noise_statistics():
    env = LandmarkSLAMEnv(noise="high", max_episode_steps=200_000)
    env.reset(seed=1)
    odo = np.array([env.step(np.array([1.0, 0.0]))[0]["odometry"] for _ in range(100_000)])
    err = odo - np.array([1.0, 0.0])
    sigma = np.array([0.5, math.radians(2)])
    np.testing.assert_allclose(err.std(axis=0) / sigma, 1.0, atol=0.03)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / math.sqrt(1e5))


@pytest.mark.parametrize(
    ("action", "culprit"),
    [
        (np.array([3.0, 1.0]), "outside the action space"),
        (np.array([9.0, 0.0]), "outside the action space"),
        (np.array([3.0]), "shape"),
        (np.array([[3.0, 0.0]]), "shape"),
        (np.array([np.nan, 0.0]), "finite"),
        (np.array([3.0, np.inf]), "finite"),
        ("fast", "numeric"),
    ],
)
def test_bad_action_is_refused(action, culprit):
    env = LandmarkSLAMEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action") as err:
        env.step(action)
    assert culprit in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "culprit"),
    [
        ({"noise": "medium"}, "medium"),
        ({"noise": {"sigma_v": -1.0}}, "sigma_v"),
        ({"noise": {"sigma_x": 1.0}}, "sigma_x"),
        ({"vehicle": {"wheelbase": float("nan")}}, "wheelbase"),
        ({"sensor": {"range": 3.0}}, "range"),
        ({"loops": 0}, "loops"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
    ],
)
def test_bad_arguments_name_the_culprit(kwargs, culprit):
    with pytest.raises(ValueError, match=culprit):
        LandmarkSLAMEnv(**kwargs)


def test_truncation_when_route_is_never_finished():
    env = LandmarkSLAMEnv(max_episode_steps=50)
    env.reset(seed=0)
    for k in range(50):
        _, _, terminated, truncated, _ = env.step(np.array([0.0, 0.0]))
        assert not terminated
        assert truncated == (k == 49)


def test_default_step_budget_is_generous():
    env = LandmarkSLAMEnv(loops=2)
    assert env.max_episode_steps > 2 * 2 * 5432


def test_pickle_continues_identically():
    env = LandmarkSLAMEnv()
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.array([3.0, 0.1]))
    clone = pickle.loads(pickle.dumps(env))
    a = [env.step(np.array([3.0, 0.1]))[0]["odometry"] for _ in range(20)]
    b = [clone.step(np.array([3.0, 0.1]))[0]["odometry"] for _ in range(20)]
    np.testing.assert_array_equal(a, b)


def test_sync_vector_env_steps():
    venv = gym.vector.SyncVectorEnv([lambda: make() for _ in range(2)])
    obs, _ = venv.reset(seed=0)
    assert obs["ranges"].shape == (2, 41)
    for _ in range(8):
        obs, rewards, *_ = venv.step(np.array([[3.0, 0.0], [3.0, 0.05]]))
    assert obs["mask"].shape == (2, 41) and obs["mask"].sum() > 0
    np.testing.assert_array_equal(rewards, [0.0, 0.0])
    flat = gym.spaces.flatten(venv.single_observation_space, {k: v[0] for k, v in obs.items()})
    assert flat.shape == (2 + 4 * 41,)


def test_walls_block_the_car_in_the_env():
    env = LandmarkSLAMEnv(scenario="walls")
    env.reset(seed=0)
    # drive straight ahead (+x) for 30 s: the yard's east wall at x = 52 m stops the car
    for _ in range(1200):
        env.step(np.array([3.0, 0.0]))
    front = env._car.outline_world()[:, 0].max()
    assert 51.5 < front < 52.01  # the wall is at 52 m (a 5 cm thick segment)


def test_scripted_walls_episode_sees_occlusion():
    log = slam_env.simulate("walls", "low", seed=0)
    assert log.n_steps > 0 and not log.metadata["truncated"]
    sc = slam_env.load_scenario("walls")
    cfg = log.config.sensor
    blocked = 0
    for s in range(log.n_scans):
        pose = log.true_poses[log.scan_steps[s]]
        unblocked, _, _ = slam_env.visible_landmarks(pose, sc.landmarks, cfg)
        blocked += len(unblocked) - len(log.scan(s)[0])
    assert blocked > 0


def scans_of(env, seed, steps):
    env.reset(seed=seed)
    ctrl = WaypointController(env.scenario.waypoints, env.config.vehicle, env.config.dt)
    pose = env.scenario.start_pose
    out = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(ctrl(pose))
        pose = info["true_pose"]
        if info["scan"]:
            out.append((obs, info))
    return out


def test_hidden_ids_keep_the_truth_in_info():
    plain = scans_of(LandmarkSLAMEnv(), 0, 400)
    hidden = scans_of(LandmarkSLAMEnv(hide_ids=True), 0, 400)
    for (obs_p, info_p), (obs_h, info_h) in zip(plain, hidden, strict=True):
        n = int(obs_h["mask"].sum())
        assert n == int(obs_p["mask"].sum())
        assert np.all(obs_h["landmark_ids"][:n] == -1)
        assert sorted(info_h["scan_true_ids"][:n]) == sorted(obs_p["landmark_ids"][:n])
        np.testing.assert_array_equal(info_p["scan_true_ids"][:n], obs_p["landmark_ids"][:n])
        assert np.all(info_p["scan_true_ids"][n:] == -1)


def test_clutter_rate_and_slots():
    env = LandmarkSLAMEnv(sensor={"clutter_rate": 1.5, "clutter_slots": 12})
    assert env.observation_space["ranges"].shape == (41 + 12,)
    scans = scans_of(env, 3, 8 * 600)
    clutter = np.array([np.sum(info["scan_true_ids"][: int(obs["mask"].sum())] == -1) for obs, info in scans])
    assert clutter.mean() == pytest.approx(1.5, abs=4 * np.sqrt(1.5 / len(scans)))
    for obs, info in scans:
        n = int(obs["mask"].sum())
        false = info["scan_true_ids"][:n] == -1
        assert np.all(obs["landmark_ids"][:n][false] == -1)
        assert np.all(obs["ranges"][:n][false] < 30.0 + 0.5)
        assert np.all(np.abs(obs["bearings"][:n][false]) <= np.pi / 2 + 0.05)


def test_detection_probability():
    full = scans_of(LandmarkSLAMEnv(), 0, 8 * 400)
    half = scans_of(LandmarkSLAMEnv(sensor={"detection_probability": 0.5}), 0, 8 * 400)
    n_full = sum(int(o["mask"].sum()) for o, _ in full)
    n_half = sum(int(o["mask"].sum()) for o, _ in half)
    assert n_half / n_full == pytest.approx(0.5, abs=4 * np.sqrt(0.25 / n_full))


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_check_env_with_clutter_and_hidden_ids():
    check_env(LandmarkSLAMEnv(hide_ids=True, sensor={"clutter_rate": 1.0, "detection_probability": 0.9}))


@pytest.mark.parametrize(
    ("sensor", "culprit"),
    [({"detection_probability": 1.5}, "detection_probability"), ({"clutter_rate": -1.0}, "clutter_rate")],
)
def test_bad_sensor_options(sensor, culprit):
    with pytest.raises(ValueError, match=culprit):
        LandmarkSLAMEnv(sensor=sensor)
