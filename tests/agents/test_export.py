"""Exported paths and maps: their formats, and evo's APE on them equals the project's ATE."""

from __future__ import annotations

import numpy as np
import pytest

import agents
import slam_env
from agents.export import export_log_truth, export_run, write_map_csv, write_tum
from agents.replay import replay


@pytest.fixture(scope="module")
def short_run():
    log = slam_env.simulate("paper41", "high", seed=4)
    est = agents.make("fastslam2", log, n_particles=30, seed=2)
    result = replay(est, log)
    return log, est, result


def test_tum_lines_hold_time_position_and_the_heading_quaternion(tmp_path):
    poses = np.array([[1.0, 2.0, np.pi / 2], [3.0, 4.0, np.nan], [np.nan, 0.0, 0.0]])
    assert write_tum(tmp_path / "p.tum", np.array([0.0, 0.5, 1.0]), poses) == 2  # the NaN position is left out
    rows = np.loadtxt(tmp_path / "p.tum")
    np.testing.assert_allclose(rows[0], [0.0, 1.0, 2.0, 0, 0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)], atol=1e-9)
    np.testing.assert_allclose(rows[1, -4:], [0, 0, 0, 1])  # no heading: the identity orientation


def test_map_csv_has_the_covariances(tmp_path):
    covs = np.array([[[0.5, 0.1], [0.1, 0.2]]])
    write_map_csv(tmp_path / "m.csv", [7], [[1.5, -2.0]], covs)
    lines = (tmp_path / "m.csv").read_text().splitlines()
    assert lines == ["id,x,y,cov_xx,cov_xy,cov_yy", "7,1.500000000,-2.000000000,0.5,0.1,0.2"]
    with pytest.raises(ValueError, match="must agree"):
        write_map_csv(tmp_path / "m.csv", [1, 2], [[0.0, 0.0]])


def test_export_refuses_an_unknown_format(tmp_path):
    with pytest.raises(ValueError, match="fmt must be one of"):
        export_run(tmp_path, "x", np.zeros(1), np.zeros((1, 3)), None, fmt="kitti")


def test_evo_ape_on_the_exported_files_equals_the_project_ate(short_run, tmp_path):
    evo = pytest.importorskip("evo")  # noqa: F841  (a test dependency)
    from evo.core import metrics, sync
    from evo.tools import file_interface

    log, est, result = short_run
    final = est.estimate()
    export_run(
        tmp_path, "fastslam2", log.times, result.path, (final.landmark_ids, final.landmark_means, final.landmark_covs)
    )
    export_log_truth(tmp_path, log)
    truth = file_interface.read_tum_trajectory_file(str(tmp_path / "truth.tum"))
    estimate = file_interface.read_tum_trajectory_file(str(tmp_path / "fastslam2.tum"))
    truth, estimate = sync.associate_trajectories(truth, estimate)
    estimate.align(truth, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((truth, estimate))
    assert truth.num_poses == log.n_steps
    assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(result.ate_m, rel=1e-7)
    exported = np.loadtxt(tmp_path / "fastslam2_map.csv", delimiter=",", skiprows=1)
    assert len(exported) == len(final.landmark_ids) > 10
    np.testing.assert_allclose(exported[:, 1:3], final.landmark_means, atol=1e-9)
