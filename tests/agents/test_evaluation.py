"""The one scorer: unaligned errors in the estimator's frame, aligned ones for truth in another frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import agents
from agents.evaluation import evaluate, truth_in_estimator_frame
from agents.replay import record


def _rigidly_moved(log, angle: float, shift: np.ndarray):
    """The same log with its truth (poses and landmarks) rotated by ``angle`` and shifted: another frame."""
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    poses = log.true_poses.copy()
    poses[:, :2] = poses[:, :2] @ rot.T + shift
    landmarks = log.true_landmarks @ rot.T + shift
    return dataclasses.replace(log, true_poses=poses, true_landmarks=landmarks,
                               metadata={**log.metadata, "truth_frame": "other"})  # fmt: skip


def test_truth_in_another_frame_is_scored_after_alignment_only(paper41_log):
    trace = record(agents.for_log("fastslam2", paper41_log, n_particles=20, seed=2), paper41_log)
    same = evaluate(paper41_log, trace)
    moved_log = _rigidly_moved(paper41_log, 0.7, np.array([120.0, -40.0]))
    moved = evaluate(moved_log, trace)
    assert truth_in_estimator_frame(paper41_log) and not truth_in_estimator_frame(moved_log)
    # unaligned errors are defined in the estimator's frame only
    assert np.isfinite(same.position_error_mean) and np.isnan(moved.position_error_mean)
    assert np.isnan(moved.landmark_error_mean) and moved.nees.size == 0
    # aligned errors do not depend on the truth's frame
    assert np.isclose(moved.ate_m, same.ate_m, rtol=1e-9)
    assert np.isclose(moved.aligned_landmark_rmse_m, same.aligned_landmark_rmse_m, rtol=1e-9)
    assert np.isclose(moved.aligned_map_ospa_m, same.aligned_map_ospa_m, rtol=1e-9)
    assert np.isclose(moved.alignment["rotation_rad"] - same.alignment["rotation_rad"], 0.7)
    # the ATE never exceeds the unaligned RMSE (the identity is one of the alignments)
    assert same.ate_m <= same.position_rmse + 1e-12


def test_metrics_names_both_families(paper41_log):
    result = agents.replay(agents.for_log("fastslam1", paper41_log, n_particles=10, seed=0), paper41_log)
    metrics = result.metrics()
    assert metrics["position_error_mean"] == result.position_error_mean
    assert metrics["ate_m"] == result.ate_m and metrics["aligned_map_ospa_m"] == result.aligned_map_ospa_m
    assert metrics["landmarks"] == 41 and metrics["truth_points"] == paper41_log.n_steps
    assert metrics["real_time_factor"] > 1.0


def test_a_gps_jump_is_rejected_by_the_documented_rule():
    from agents.evaluation import MAX_TRUTH_JUMP_M, truth_jumps

    times = np.arange(10.0)
    track = np.column_stack([3.0 * times, np.zeros(10)])  # 3 m/s along x
    track += np.random.default_rng(0).normal(scale=0.5, size=track.shape)  # GPS jitter
    jumped = track.copy()
    jumped[6] += [0.0, 130.0]  # one fix far off its neighbours
    assert not truth_jumps(times, track).any()
    assert np.flatnonzero(truth_jumps(times, jumped)).tolist() == [6]
    bent = track.copy()
    bent[4] += [0.0, MAX_TRUTH_JUMP_M - 5.0]  # a large but plausible deviation is kept
    assert not truth_jumps(times, bent).any()


def test_aligned_metrics_leave_the_jump_out(paper41_log):
    log = _rigidly_moved(paper41_log, 0.3, np.array([5.0, 5.0]))
    poses = log.true_poses.copy()
    poses[1000, :2] += 500.0
    jumped = dataclasses.replace(log, true_poses=poses)
    trace = record(agents.for_log("fastslam1", log, n_particles=10, seed=0), log)
    clean, dirty = evaluate(log, trace), evaluate(jumped, trace)
    assert dirty.truth_rejected == 1 and clean.truth_rejected == 0
    assert dirty.truth_points == clean.truth_points - 1
    assert abs(dirty.ate_m - clean.ate_m) < 0.01 and dirty.ate_median_m <= dirty.ate_m * 1.5


def test_landmark_nees_is_the_error_in_the_reported_covariance():
    from types import SimpleNamespace

    from agents.evaluation import _landmark_nees

    est = SimpleNamespace(
        landmark_means=np.array([[1.0, 0.0], [0.0, 2.0]]),
        landmark_covs=np.array([np.diag([0.25, 1.0]), np.diag([1.0, 4.0])]),
    )
    truth = np.zeros((2, 2))
    # (1^2 / 0.25 + 0) and (0 + 2^2 / 4): 4 and 1
    assert _landmark_nees(est, np.array([0, 1]), truth) == pytest.approx(2.5)
    assert np.isnan(_landmark_nees(est, np.zeros(0, dtype=int), truth[:0]))


def test_a_run_reports_the_median_and_landmark_nees(paper41_log):
    result = agents.replay(agents.make("fastslam2", paper41_log, n_particles=20, seed=1), paper41_log)
    m = result.metrics()
    assert m["nees_median"] == pytest.approx(float(np.median(result.nees)))
    assert 0 < m["nees_median"] <= m["nees_mean"]  # a few scans dominate the mean
    assert np.isfinite(m["landmark_nees_mean"]) and m["landmark_nees_mean"] > 0
