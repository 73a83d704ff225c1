import json

import numpy as np
import pytest

import slam_env
from slam_env import BUILTIN_SCENARIOS, Scenario, load_scenario


def test_paper41_is_built_in():
    sc = load_scenario("paper41")
    assert sc.landmarks.shape == (41, 2)
    assert sc.waypoints.shape == (6, 2)
    np.testing.assert_array_equal(sc.start_pose, [0, 0, 0])
    assert sc.walls.shape == (0, 2, 2)
    # the route is a closed square loop of about 400 m
    assert sc.route_length() == pytest.approx(400.0, abs=5.0)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_a_route_too_long_for_floats_has_infinite_length_without_a_warning():
    sc = Scenario.from_dict({"name": "x", "start_pose": [0, 0, 0], "waypoints": [[1e308, 0], [-1e308, 0]],
                             "landmarks": [[0, 1]]})  # fmt: skip
    assert sc.route_length() == np.inf
    with pytest.raises(ValueError, match="waypoints"):
        slam_env.LandmarkSLAMEnv(scenario=sc)


def test_walls_scenario_has_walls():
    sc = load_scenario("walls")
    assert "walls" in BUILTIN_SCENARIOS
    assert sc.walls.shape[0] >= 1 and sc.walls.shape[1:] == (2, 2)


def test_scenario_arrays_are_read_only():
    sc = load_scenario("paper41")
    with pytest.raises(ValueError):
        sc.landmarks[0, 0] = 1.0


def test_json_file_loads(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"start_pose": [0, 0, 0], "waypoints": [[10, 0]], "landmarks": [[5, 5]]}))
    sc = load_scenario(path)
    assert sc.name == "mine" and sc.n_landmarks == 1
    assert load_scenario(str(path)).n_landmarks == 1


def test_round_trip_through_dict():
    sc = load_scenario("walls")
    again = Scenario.from_dict(sc.to_dict())
    np.testing.assert_array_equal(again.walls, sc.walls)
    np.testing.assert_array_equal(again.landmarks, sc.landmarks)


@pytest.mark.parametrize(
    ("content", "culprit"),
    [
        ({"waypoints": [[1, 0]], "landmarks": [[1, 1]]}, "start_pose"),
        ({"start_pose": [0, 0], "waypoints": [[1, 0]], "landmarks": [[1, 1]]}, "start_pose"),
        ({"start_pose": [0, 0, 0], "waypoints": [[1, 0, 3]], "landmarks": [[1, 1]]}, "waypoints"),
        ({"start_pose": [0, 0, 0], "waypoints": [[1, 0]], "landmarks": [["a", 1]]}, "landmarks"),
        ({"start_pose": [0, 0, 0], "waypoints": [[1, 0]], "landmarks": [[1, 1]], "wall": []}, "wall"),
    ],
)
def test_malformed_file_names_file_and_key(tmp_path, content, culprit):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(content))
    with pytest.raises(ValueError, match=culprit) as err:
        load_scenario(path)
    assert "bad.json" in str(err.value)


def test_invalid_json_names_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match=r"broken\.json"):
        load_scenario(path)


def test_unknown_name():
    with pytest.raises(ValueError, match="paper41"):
        load_scenario("paper42")
    with pytest.raises(FileNotFoundError):
        load_scenario("/nonexistent/file.json")


@pytest.mark.parametrize(
    ("name", "speed", "max_range"),
    [("kim-preliminary", 1.0, 20.0), ("kim-noise", 1.0, 20.0), ("kim-consistency", 0.6, 5.0)],
)
def test_kim_scenarios_carry_their_vehicle_and_sensor(name, speed, max_range):
    """Kim et al. 2008's setups: the env takes the scenario's vehicle (wheelbase 0.26 m) and sensor by default."""
    env = slam_env.LandmarkSLAMEnv(scenario=name)
    assert env.config.vehicle.wheelbase == 0.26 and env.config.vehicle.speed == speed
    assert env.config.sensor.max_range == max_range and env.config.sensor.field_of_view == pytest.approx(np.pi)
    assert env.config.dt == 0.025 and env.config.sensor.scan_every == 8  # control at 40 Hz, scans at 5 Hz
    assert env.scenario.to_dict()["env"] == env.scenario.env


def test_arguments_override_the_scenarios_settings_field_by_field():
    env = slam_env.LandmarkSLAMEnv(scenario="kim-consistency", vehicle={"speed": 0.5}, dt=0.05)
    assert env.config.vehicle.speed == 0.5 and env.config.vehicle.wheelbase == 0.26 and env.config.dt == 0.05
    assert slam_env.LandmarkSLAMEnv(scenario="paper41").config.vehicle.wheelbase == 4.0  # no env table: defaults


def test_an_unknown_env_key_is_refused(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"start_pose": [0, 0, 0], "waypoints": [[5, 0]], "landmarks": [[1, 1]],
                                "env": {"vehicle": {}, "robot": {}}}))  # fmt: skip
    with pytest.raises(ValueError, match="env takes the keys"):
        slam_env.load_scenario(path)
