"""Map and trajectory metrics against values computed by hand."""

import numpy as np
import pytest

from agents.metrics import absolute_trajectory_error, align_2d, matched_landmark_error, ospa


def test_matched_error_uses_the_best_assignment():
    true = np.array([[0.0, 0.0], [10.0, 0.0]])
    est = np.array([[10.0, 1.0], [0.0, 3.0]])  # listed in the other order
    assert matched_landmark_error(est, true) == pytest.approx((1.0 + 3.0) / 2)
    assert np.isnan(matched_landmark_error(np.zeros((0, 2)), true))


def test_ospa_by_hand():
    true = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    est = np.array([[1.0, 0.0], [10.0, 2.0]])  # one missing landmark
    # (1 + 2 + c) / 3 with c = 5
    assert ospa(est, true, cutoff=5.0) == pytest.approx(8.0 / 3.0)
    assert ospa(true, true) == 0.0
    assert ospa(np.zeros((0, 2)), true, cutoff=4.0) == 4.0
    far = np.array([[100.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    assert ospa(far, true, cutoff=5.0) == pytest.approx(5.0 / 3.0)  # a match is capped at c
    # order 2: sqrt((1 + 4 + 25) / 3)
    assert ospa(est, true, cutoff=5.0, order=2) == pytest.approx(np.sqrt(30 / 3))
    with pytest.raises(ValueError, match="cutoff"):
        ospa(est, true, cutoff=0.0)


def test_align_recovers_a_rigid_motion():
    rng = np.random.default_rng(0)
    path = rng.normal(size=(50, 2)) * 10
    angle, shift = 0.7, np.array([3.0, -2.0])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = path @ rot.T + shift
    r, t = align_2d(path, moved)
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(t, shift, atol=1e-12)
    assert absolute_trajectory_error(path, moved) == pytest.approx(0.0, abs=1e-12)
    assert absolute_trajectory_error(path, moved, align=False) > 1.0


def test_ate_of_a_constant_offset_after_alignment_is_zero_but_noise_remains():
    path = np.c_[np.linspace(0, 10, 11), np.zeros(11)]
    noisy = path + np.c_[np.zeros(11), np.tile([0.5, -0.5], 6)[:11]]
    # the best alignment of a zig-zag about a line leaves about 0.5 m everywhere
    assert absolute_trajectory_error(noisy, path) == pytest.approx(0.5, abs=0.05)
