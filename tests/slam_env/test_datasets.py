"""Dataset loaders on small excerpts written here, on the real files, and on broken input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slam_env.datasets import DatasetError, load_utias, load_victoria

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
UTIAS_REAL = SHARED / "utias_mrclam" / "MRCLAM_Dataset6"
VICTORIA_REAL = SHARED / "victoria_park"


def test_utias_excerpt(utias_excerpt):
    log = load_utias(utias_excerpt, 1)
    assert log.metadata["motion_model"] == "unicycle"
    assert log.metadata["dropped_robot_measurements"] == 1 and log.metadata["dropped_unknown_barcodes"] == 1
    np.testing.assert_array_equal(log.true_landmarks, [[1.0, -1.0], [2.0, 1.0]])  # sorted by subject
    assert log.n_scans == 2
    np.testing.assert_array_equal(log.scan_ids, [0, 1])
    np.testing.assert_allclose(log.times[log.scan_steps], [0.25, 0.55], atol=1e-9)  # exact scan times
    assert log.times[-1] == pytest.approx(1.0)
    # the steps split the odometry at the scan times; the control is the command in force
    np.testing.assert_allclose(log.odometry, np.tile([0.5, 0.1], (len(log.times), 1)))
    np.testing.assert_allclose(log.dts.sum(), 1.0)
    # ground truth is interpolated at the step times (x from 0 at 99.9 s to 1.2 at 101.1 s)
    np.testing.assert_allclose(log.true_poses[log.scan_steps[0]], [0.35, 0.0, 0.07], atol=1e-9)
    np.testing.assert_allclose(log.initial_pose, [0.1, 0.0, 0.02], atol=1e-9)


def test_utias_range_cut(utias_excerpt):
    """max_range drops the measurements beyond it (the 2.2 m one of the excerpt), counts them and sets the
    sensor's reach; the default keeps every measurement."""
    assert load_utias(utias_excerpt, 1).n_scans == 2
    log = load_utias(utias_excerpt, 1, max_range=2.0)
    np.testing.assert_array_equal(log.scan_ranges, [1.5])
    assert log.n_scans == 1 and log.config.sensor.max_range == 2.0
    assert log.metadata["measurements_beyond_range"] == 1 and log.metadata["max_range_m"] == 2.0
    # a reach beyond the camera's keeps every measurement and the camera's 9 m reach
    far = load_utias(utias_excerpt, 1, max_range=float("inf"))
    assert far.n_scans == 2 and far.config.sensor.max_range == 9.0
    for bad in (0.0, -1.0, True, "far", float("nan")):
        with pytest.raises(ValueError, match="max_range"):
            load_utias(utias_excerpt, 1, max_range=bad)


def test_utias_odometry_scale(utias_excerpt):
    """odometry_scale multiplies the logged speed and turn rate the filters receive, and is recorded."""
    log = load_utias(utias_excerpt, 1, odometry_scale=(0.9, 1.5))
    np.testing.assert_allclose(log.odometry, np.tile([0.45, 0.15], (len(log.times), 1)))
    assert log.metadata["odometry_scale"] == [0.9, 1.5]
    np.testing.assert_array_equal(log.true_poses, load_utias(utias_excerpt, 1).true_poses)  # the truth stays
    for bad in ((0.0, 1.0), (1.0, -1.0), (1.0,), (1.0, float("nan")), "fast", None, (True, True), (True, 1.0), "ab"):
        with pytest.raises(ValueError, match="odometry_scale"):
            load_utias(utias_excerpt, 1, odometry_scale=bad)


def test_odometry_scale_from_truth_recovers_a_wheel_calibration(tmp_path):
    """A log whose odometry reports 1.25 times the motion capture's speed and turn rate (a wheel radius
    25% too large) gives factors of 0.8 for both, here with a turn rate that changes sign."""
    from slam_env.datasets import odometry_scale_from_truth

    t = np.arange(0.0, 200.0, 0.01)
    speed, turn = np.full_like(t, 0.2), 0.1 * np.sin(2 * np.pi * t / 60.0)  # [m/s], [rad/s]
    heading = np.concatenate([[0.0], np.cumsum(turn[:-1] * 0.01)])
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * np.cos(heading[:-1]) * 0.01)])
    y = np.concatenate([[0.0], np.cumsum(speed[:-1] * np.sin(heading[:-1]) * 0.01)])
    np.savetxt(tmp_path / "Robot1_Odometry.dat", np.column_stack([t, 1.25 * speed, 1.25 * turn])[::5])
    np.savetxt(tmp_path / "Robot1_Groundtruth.dat", np.column_stack([t, x, y, heading])[::2])
    v_scale, w_scale = odometry_scale_from_truth(tmp_path, [1])
    assert v_scale == pytest.approx(0.8, rel=0.01) and w_scale == pytest.approx(0.8, rel=0.01)
    with pytest.raises(ValueError, match="robots"):
        odometry_scale_from_truth(tmp_path, [])
    with pytest.raises(ValueError, match="window_s"):
        odometry_scale_from_truth(tmp_path, [1], window_s=0.0)
    np.savetxt(tmp_path / "Robot1_Odometry.dat", np.column_stack([t, 0 * speed, 0 * turn])[::5])  # standing
    with pytest.raises(ValueError, match="too little motion"):
        odometry_scale_from_truth(tmp_path, [1])


def test_utias_odometry_curvature(utias_excerpt):
    """odometry_curvature adds k [rad/m] per calibrated metre to the turn rate, and is recorded."""
    log = load_utias(utias_excerpt, 1, odometry_scale=(0.9, 1.5), odometry_curvature=-0.2)
    np.testing.assert_allclose(log.odometry, np.tile([0.45, 0.15 - 0.2 * 0.45], (len(log.times), 1)))
    assert log.metadata["odometry_curvature_rad_per_m"] == -0.2
    assert load_utias(utias_excerpt, 1).metadata["odometry_curvature_rad_per_m"] == 0.0
    for bad in (float("nan"), float("inf"), True, "left", None, (0.1,)):
        with pytest.raises(ValueError, match="odometry_curvature"):
            load_utias(utias_excerpt, 1, odometry_curvature=bad)


def test_odometry_curvature_from_truth_recovers_unequal_wheels(tmp_path):
    """A robot that turns 0.05 rad per metre more to the right than its odometry says (and whose
    odometry reports 1.25 times its speed and turn rate) gives a scale of 0.8 and a curvature of
    -0.05 rad/m: the constant speed makes the curvature a constant offset, which the scale's fit
    takes out of the slope."""
    from slam_env.datasets import odometry_curvature_from_truth, odometry_scale_from_truth

    t = np.arange(0.0, 200.0, 0.01)
    speed, commanded = np.full_like(t, 0.2), 0.1 * np.sin(2 * np.pi * t / 60.0)  # [m/s], [rad/s]
    turn = commanded - 0.05 * speed  # the true turn rate [rad/s]
    heading = np.concatenate([[0.0], np.cumsum(turn[:-1] * 0.01)])
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * np.cos(heading[:-1]) * 0.01)])
    y = np.concatenate([[0.0], np.cumsum(speed[:-1] * np.sin(heading[:-1]) * 0.01)])
    np.savetxt(tmp_path / "Robot1_Odometry.dat", np.column_stack([t, 1.25 * speed, 1.25 * commanded])[::5])
    np.savetxt(tmp_path / "Robot1_Groundtruth.dat", np.column_stack([t, x, y, heading])[::2])
    scale = odometry_scale_from_truth(tmp_path, [1])
    assert scale == pytest.approx((0.8, 0.8), rel=0.01)
    assert odometry_curvature_from_truth(tmp_path, [1], scale) == pytest.approx(-0.05, rel=0.02)
    # per logged metre, 1.25 times the true one, without the scale
    assert odometry_curvature_from_truth(tmp_path, [1], (1.0, 1.0)) == pytest.approx(-0.04, abs=0.004)
    with pytest.raises(ValueError, match="odometry_scale"):
        odometry_curvature_from_truth(tmp_path, [1], (0.8, 0.0))
    with pytest.raises(ValueError, match="robots"):
        odometry_curvature_from_truth(tmp_path, [], scale)
    np.savetxt(tmp_path / "Robot1_Odometry.dat", np.column_stack([t, 0 * speed, 0 * turn])[::5])  # standing
    with pytest.raises(ValueError, match="too little motion"):
        odometry_curvature_from_truth(tmp_path, [1], scale)


def test_utias_errors(utias_excerpt):
    with pytest.raises(FileNotFoundError, match="Robot3_Odometry"):
        load_utias(utias_excerpt, 3)
    with pytest.raises(ValueError, match="robot"):
        load_utias(utias_excerpt, 7)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        load_utias(utias_excerpt / "nowhere", 1)
    with pytest.raises(DatasetError, match="not a UTIAS"):
        load_utias(utias_excerpt.parent, 1)
    odometry = utias_excerpt / "Robot1_Odometry.dat"
    good = odometry.read_bytes()
    odometry.write_bytes(good + b"101.2 \t 0.5\r\n")  # a truncated last line
    with pytest.raises(DatasetError, match=r"Robot1_Odometry\.dat, line 15: expected 3 fields"):
        load_utias(utias_excerpt, 1)
    odometry.write_bytes(good + b"101.2 \t fast \t 0.1\r\n")
    with pytest.raises(DatasetError, match=r"Robot1_Odometry\.dat, line 15: a field is not a number"):
        load_utias(utias_excerpt, 1)


def test_victoria_excerpt(victoria_excerpt):
    log = load_victoria(victoria_excerpt)
    assert log.metadata["motion_model"] == "truck" and log.metadata["truck"]["wheelbase"] == 2.83
    assert log.n_scans == 3 and len(log.scan_ids) == 3
    assert np.all(log.scan_ids == -1)  # no ids: association must be estimated
    np.testing.assert_allclose(log.scan_bearings, [0.0, math.pi / 2, -math.pi / 2])
    np.testing.assert_allclose(log.times[log.scan_steps], [0.5, 1.0, 1.5])
    has_fix = np.isfinite(log.true_poses[:, 0])
    np.testing.assert_allclose(log.times[has_fix], [0.1, 0.3, 1.7])
    np.testing.assert_allclose(log.true_poses[has_fix, :2], [[0.2, 0.0], [0.6, 0.1], [3.4, 0.0]])
    assert np.all(np.isnan(log.true_poses[:, 2]))
    assert log.metadata["gps_longest_gap_s"] == pytest.approx(1.4)


def test_victoria_errors(victoria_excerpt, tmp_path):
    with pytest.raises(DatasetError, match="not a Victoria Park"):
        load_victoria(tmp_path / "vp" / "..")
    (victoria_excerpt / "lasersampling.txt").write_text("500\n1000\n")
    with pytest.raises(DatasetError, match="one row per laser scan"):
        load_victoria(victoria_excerpt)
    (victoria_excerpt / "aa3_gpsx.mat").unlink()
    with pytest.raises(FileNotFoundError, match="aa3_gpsx"):
        load_victoria(victoria_excerpt)


needs_real = pytest.mark.skipif(not UTIAS_REAL.exists(), reason="shared/data is not beside the repository")


@needs_real
def test_utias_real_files():
    log = load_utias(UTIAS_REAL, 1)
    kept = len(log.scan_ids)
    dropped = log.metadata["dropped_robot_measurements"] + log.metadata["dropped_unknown_barcodes"]
    assert kept + dropped == 1946 - 4  # every measurement row: kept or dropped
    assert log.metadata["dropped_robot_measurements"] > 0
    assert log.true_landmarks.shape == (15, 2)
    assert 880 < log.times[-1] < 900  # about 15 minutes [s]
    assert 0.2 < log.scan_ranges.min() and log.scan_ranges.max() < 10.0  # metres
    assert np.abs(log.scan_bearings).max() < 0.6  # radians
    assert 0.75 < np.isfinite(log.true_poses).mean() < 0.85  # the motion capture stops before the odometry


@needs_real
def test_utias_odometry_over_reports_the_motion():
    """Dataset 6's wheel odometry reports 5-9% more distance and 4-8% more turning than the motion
    capture measured (factors 0.92-0.95 and 0.93-0.96), on every four robots of five (the factors
    that ``bench_utias.py --odometry-scale held-out`` applies to the fifth)."""
    from slam_env.datasets import odometry_scale_from_truth

    for robot in range(1, 6):
        v_scale, w_scale = odometry_scale_from_truth(UTIAS_REAL, [k for k in range(1, 6) if k != robot])
        assert 0.92 < v_scale < 0.95 and 0.93 < w_scale < 0.96


@needs_real
def test_utias_odometry_turns_right_per_metre():
    """After the scale, Dataset 6's robots turn 0.03-0.05 rad per metre driven more to the right than
    their odometry says, on every four robots of five (the curvature that ``bench_utias.py
    --odometry-curvature held-out`` applies to the fifth)."""
    from slam_env.datasets import odometry_curvature_from_truth, odometry_scale_from_truth

    for robot in range(1, 6):
        others = [k for k in range(1, 6) if k != robot]
        curvature = odometry_curvature_from_truth(UTIAS_REAL, others, odometry_scale_from_truth(UTIAS_REAL, others))
        assert -0.05 < curvature < -0.03


@pytest.mark.skipif(not VICTORIA_REAL.exists(), reason="shared/data is not beside the repository")
def test_victoria_real_files():
    log = load_victoria(VICTORIA_REAL)
    assert log.n_scans + log.metadata["scans_outside_odometry"] == 7249
    assert log.metadata["gps_fixes"] == 4466
    assert 1540 < log.times[-1] < 1560  # about 1,550 s
    assert log.scan_ranges.max() < 80.0  # metres
    assert np.abs(log.scan_bearings).max() <= math.pi / 2 + 1e-9
    assert log.metadata["gps_gaps_over_5s"] > 0  # the GPS has gaps


def test_dataset_log_round_trips_through_npz(utias_excerpt, tmp_path):
    from slam_env import EpisodeLog

    log = load_utias(utias_excerpt, 1)
    back = EpisodeLog.load(log.save(tmp_path / "robot1.npz"))
    assert back.metadata["motion_model"] == "unicycle" and back.metadata["robot"] == 1
    np.testing.assert_array_equal(back.times, log.times)
    np.testing.assert_array_equal(back.scan_true_ids, log.scan_true_ids)
    np.testing.assert_allclose(back.true_poses, log.true_poses, equal_nan=True)
    assert back.config == log.config


def test_victoria_truck_geometry_is_the_drawings():
    from slam_env.datasets import VICTORIA_TRUCK

    # car.bmp measures a = 0.95 m from the front axle: the laser is L + a ahead of the rear (encoder) axle
    assert VICTORIA_TRUCK["laser_x"] == pytest.approx(VICTORIA_TRUCK["wheelbase"] + 0.95) == pytest.approx(3.78)
    assert VICTORIA_TRUCK["laser_y"] == 0.5 and VICTORIA_TRUCK["encoder_offset"] == 0.76


def test_victoria_range_limit_and_duration(victoria_excerpt):
    near = load_victoria(victoria_excerpt, max_range=15.0)  # drops the 20 m detection
    np.testing.assert_allclose(near.scan_ranges, [10.0, 5.0])
    assert near.metadata["detections_beyond_range"] == 1 and near.metadata["max_range_m"] == 15.0
    assert len(load_victoria(victoria_excerpt).scan_ranges) == 3  # 30 m by default keeps all three
    short = load_victoria(victoria_excerpt, duration=1.2)
    assert short.times[-1] <= 1.2 and short.n_scans == 2
    assert load_victoria(victoria_excerpt, truck={"laser_x": 0.95}).metadata["truck"]["laser_x"] == 0.95
    for bad, match in (({"max_range": 0.0}, "max_range"), ({"duration": -1.0}, "duration"),
                       ({"truck": {"laser_z": 1.0}}, "laser_z")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            load_victoria(victoria_excerpt, **bad)


def test_a_dataset_without_overlapping_truth_or_with_an_odometry_gap_is_warned_of(utias_excerpt):
    import warnings

    gt = utias_excerpt / "Robot1_Groundtruth.dat"
    lines = gt.read_text().splitlines()
    gt.write_text("\n".join([*lines[:-2], "5000.0 \t 0.0 \t 0.0 \t 0.0", "5001.0 \t 0.0 \t 0.0 \t 0.0"]) + "\n")
    with pytest.warns(RuntimeWarning, match="no ground truth"):
        load_utias(utias_excerpt, 1)
    odo = utias_excerpt / "Robot1_Odometry.dat"
    odo.write_text(odo.read_text() + "2000.0 \t 0.5 \t 0.1\n")  # a sample 1,900 s after the others
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_utias(utias_excerpt, 1)
    assert any("gap" in str(w.message) for w in caught)
