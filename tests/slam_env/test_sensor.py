import math

import numpy as np
import pymunk

from slam_env import NoiseConfig, SensorConfig, visible_landmarks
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
    noise = NoiseConfig(sigma_r=0.1, sigma_b=0.02)
    draws = np.array([observe_landmarks(np.zeros(3), lm, SensorConfig(), noise, rng)[1:] for _ in range(100_000)])
    range_err, bearing_err = draws[:, 0, 0] - 10.0, draws[:, 1, 0]
    assert abs(range_err.std() / 0.1 - 1) < 0.03 and abs(bearing_err.std() / 0.02 - 1) < 0.03
    assert abs(range_err.mean()) < 4 * 0.1 / math.sqrt(1e5)
    assert abs(bearing_err.mean()) < 4 * 0.02 / math.sqrt(1e5)


def test_range_noise_grows_with_the_true_range():
    """sigma_r_per_m = 0.02: the range noise's std is sqrt(0.05^2 + (0.02 r)^2), 0.206 m at 10 m and 0.403 m at
    20 m; the bearing noise stays sigma_b."""
    rng = np.random.default_rng(1)
    noise = NoiseConfig(sigma_r=0.05, sigma_b=0.02, sigma_r_per_m=0.02)
    lms = np.array([[10.0, 0.0], [20.0 * math.cos(0.5), 20.0 * math.sin(0.5)]])
    draws = np.array([observe_landmarks(np.zeros(3), lms, SensorConfig(), noise, rng)[1:] for _ in range(40_000)])
    range_err = draws[:, 0] - [10.0, 20.0]
    expected = np.sqrt(0.05**2 + (0.02 * np.array([10.0, 20.0])) ** 2)
    np.testing.assert_allclose(range_err.std(axis=0), expected, rtol=0.03)
    np.testing.assert_allclose(noise.range_std(np.array([0.0, 10.0])), [0.05, np.hypot(0.05, 0.2)])
    bearing_err = draws[:, 1] - [0.0, 0.5]
    np.testing.assert_allclose(bearing_err.std(axis=0), [0.02, 0.02], rtol=0.03)


def test_constant_range_noise_draws_what_it_always_drew():
    """With sigma_r_per_m = 0 the noise is one product of the (K, 2) normal draws with (sigma_r, sigma_b), as before
    the growth existed, so seeded simulations keep their numbers."""
    lms = np.array([[10.0, 0.0], [5.0, 3.0]])
    _, ranges, bearings = observe_landmarks(
        np.zeros(3), lms, SensorConfig(), NoiseConfig(sigma_r=0.1, sigma_b=0.02), np.random.default_rng(5)
    )
    expected = np.random.default_rng(5).standard_normal((2, 2)) * np.array([0.1, 0.02])
    true_ranges = np.hypot(lms[:, 0], lms[:, 1])
    np.testing.assert_array_equal(ranges, true_ranges + expected[:, 0])
    np.testing.assert_array_equal(bearings, np.arctan2(lms[:, 1], lms[:, 0]) + expected[:, 1])


def test_a_noisy_range_below_zero_loses_the_detection():
    """A landmark 0.05 m ahead with sigma_r = 0.3 m: about 43% of the noisy ranges would be negative; they are
    dropped, the others keep their id, and no range is negative."""
    rng = np.random.default_rng(3)
    lms = np.array([[0.05, 0.0], [10.0, 0.0]])
    kept_near, noise = 0, NoiseConfig(sigma_r=0.3, sigma_b=0.01)
    for _ in range(400):
        ids, ranges, _ = observe_landmarks(np.zeros(3), lms, SensorConfig(), noise, rng)
        assert np.all(ranges >= 0) and 1 in ids.tolist()
        kept_near += 0 in ids.tolist()
    assert 0.45 < kept_near / 400 < 0.7  # P(0.05 + N(0, 0.3^2) >= 0) = 0.566
