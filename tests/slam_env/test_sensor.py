import math

import numpy as np
import pymunk

from slam_env import SensorConfig, visible_landmarks
from slam_env.sensor import observe_landmarks
from slam_env.vehicle import add_walls


def test_range_limit():
    lms = np.array([[29.9, 0.0], [30.1, 0.0], [0.0, 0.0001 + 29.99]])
    ids, ranges, _ = visible_landmarks(np.array([0.0, 0.0, 0.0]), lms, SensorConfig())
    assert ids.tolist() == [0]
    assert ranges[0] == 29.9


def test_front_half_plane():
    pose = np.array([0.0, 0.0, math.pi / 2])  # facing +y
    lms = np.array([[0.0, 5.0], [5.0, 0.01], [5.0, -0.01], [-3.0, 1.0], [0.0, -5.0]])
    ids, _, bearings = visible_landmarks(pose, lms, SensorConfig())
    assert ids.tolist() == [0, 1, 3]
    np.testing.assert_allclose(bearings[0], 0.0, atol=1e-12)


def test_narrow_field_of_view():
    cfg = SensorConfig(field_of_view=math.radians(60))
    lms = np.array([[10.0, 5.0], [10.0, 6.0], [10.0, -5.0]])  # bearings 26.6, 31.0, -26.6 deg
    ids, _, bearings = visible_landmarks(np.zeros(3), lms, cfg)
    assert ids.tolist() == [0, 2]
    np.testing.assert_allclose(np.degrees(bearings), [26.565, -26.565], atol=1e-3)


def test_wall_occludes():
    space = pymunk.Space()
    add_walls(space, np.array([[[5.0, -1.0], [5.0, 1.0]]]))
    lms = np.array([[10.0, 0.0], [10.0, 4.0], [3.0, 0.0]])
    ids, _, _ = visible_landmarks(np.zeros(3), lms, SensorConfig(), space)
    assert ids.tolist() == [1, 2]


def test_bearing_is_wrapped_near_pi():
    pose = np.array([0.0, 0.0, math.pi - 0.01])
    lms = np.array([[-10.0, -0.5]])
    _, _, bearings = visible_landmarks(pose, lms, SensorConfig())
    assert -math.pi <= bearings[0] < math.pi
    assert abs(bearings[0]) < 0.1


def test_measurement_noise_statistics():
    rng = np.random.default_rng(0)
    lm = np.array([[10.0, 0.0]])
    draws = np.array([observe_landmarks(np.zeros(3), lm, SensorConfig(), (0.1, 0.02), rng)[1:] for _ in range(100_000)])
    range_err, bearing_err = draws[:, 0, 0] - 10.0, draws[:, 1, 0]
    assert abs(range_err.std() / 0.1 - 1) < 0.03 and abs(bearing_err.std() / 0.02 - 1) < 0.03
    assert abs(range_err.mean()) < 4 * 0.1 / math.sqrt(1e5)
    assert abs(bearing_err.mean()) < 4 * 0.02 / math.sqrt(1e5)


def test_a_noisy_range_below_zero_loses_the_detection():
    """A landmark 0.05 m ahead with sigma_r = 0.3 m: about 43% of the noisy ranges would be negative; they are
    dropped, the others keep their id, and no range is negative."""
    rng = np.random.default_rng(3)
    lms = np.array([[0.05, 0.0], [10.0, 0.0]])
    kept_near = 0
    for _ in range(400):
        ids, ranges, _ = observe_landmarks(np.zeros(3), lms, SensorConfig(), (0.3, 0.01), rng)
        assert np.all(ranges >= 0) and 1 in ids.tolist()
        kept_near += 0 in ids.tolist()
    assert 0.45 < kept_near / 400 < 0.7  # P(0.05 + N(0, 0.3^2) >= 0) = 0.566
