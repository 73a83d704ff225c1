"""The ancestral paths: :class:`agents.fastslam.lineage.Lineage`, ``FastSLAM.lineage_path`` and its score."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.evaluation import Trace, evaluate
from agents.fastslam.lineage import Lineage
from agents.fastslam.resampling import maybe_resample, most_probable
from agents.metrics import absolute_trajectory_error
from agents.replay import record, replay


def _carried_paths(steps: list[np.ndarray], resamplings: dict[int, np.ndarray]) -> np.ndarray:
    """Every particle's path kept the slow way: each particle carries its whole history, copied at resampling."""
    paths = steps[0][:, None, :].copy()  # (N, 1, 3)
    for t, poses in enumerate(steps[1:], start=1):
        if t in resamplings:
            paths = paths[resamplings[t]]
        paths = np.concatenate([paths, poses[:, None, :]], axis=1)
    return paths


def test_lineage_equals_paths_carried_by_the_particles(rng):
    n, steps, resamplings = 6, [rng.normal(size=(6, 3))], {}
    lineage = Lineage(steps[0])
    for t in range(1, 40):
        if rng.random() < 0.4:  # a resampling before this step's record
            resamplings[t] = rng.integers(0, n, size=n)
            lineage.resampled(resamplings[t])
        steps.append(rng.normal(size=(n, 3)))
        lineage.record(steps[-1])
    carried = _carried_paths(steps, resamplings)
    assert len(lineage) == 40 and len(resamplings) > 5
    for j in range(n):
        np.testing.assert_array_equal(lineage.path(j), carried[j])


def test_lineage_by_hand():
    lineage = Lineage(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]))
    lineage.resampled(np.array([2, 2, 0]))  # particles 0 and 1 descend from 2, particle 2 from 0
    lineage.record(np.array([[10.0, 0, 0], [11, 0, 0], [12, 0, 0]]))
    np.testing.assert_array_equal(lineage.path(1)[:, 0], [2.0, 11.0])
    np.testing.assert_array_equal(lineage.path(2)[:, 0], [0.0, 12.0])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: Lineage(np.zeros((4, 2))), "poses must have shape"),
        (lambda: Lineage(np.zeros((4, 3))).resampled(np.zeros(3, dtype=int)), r"indices must have shape \(4,\)"),
        (lambda: Lineage(np.zeros((4, 3))).record(np.zeros((5, 3))), r"poses must have shape \(4, 3\)"),
        (lambda: Lineage(np.zeros((4, 3))).resampled(np.array([0, 1, 2, 4])), r"indices in \[0, 4\), got 0..4"),
        (lambda: Lineage(np.zeros((4, 3))).path(4), r"particle must be an index in \[0, 4\)"),
    ],
)
def test_lineage_rejects_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_maybe_resample_returns_none_when_it_keeps_the_particles(paper41_log):
    est = agents.make("fastslam2", paper41_log, n_particles=8, seed=0)
    est.reset(paper41_log.initial_pose)
    ess, indices = maybe_resample(est.particles, np.random.default_rng(0), 0.5)  # equal weights: N_eff = N
    assert indices is None and ess == pytest.approx(8.0)


def test_most_probable_breaks_ties_to_the_lowest_index():
    assert most_probable(np.array([0.1, 0.3, 0.3 * (1 - 1e-12), 0.3])) == 1
    assert most_probable(np.array([0.1, 0.29, 0.31])) == 2


@pytest.mark.parametrize("association", ["known", "ml"])
def test_keeping_the_lineage_changes_no_other_output(association, paper41_high_log):
    def run(keep: bool):
        est = agents.make("hybrid", paper41_high_log, n_particles=20, seed=3, association=association,
                          keep_lineage=keep)  # fmt: skip
        return est, record(est, paper41_high_log)

    (plain, plain_trace), (kept, kept_trace) = run(False), run(True)
    assert plain.lineage_path() is None and plain_trace.lineage_path is None
    np.testing.assert_array_equal(kept_trace.path, plain_trace.path)
    np.testing.assert_array_equal(kept_trace.final.landmark_means, plain_trace.final.landmark_means)
    assert kept.resample_count == plain.resample_count > 0
    lineage = kept.lineage_path()
    assert lineage.shape == kept.path.shape
    np.testing.assert_array_equal(lineage[0], paper41_high_log.initial_pose)
    best = most_probable(kept.particles.weights())
    np.testing.assert_array_equal(lineage[-1], kept.particles.poses[best])  # it ends at the reported particle
    assert not np.array_equal(lineage, kept.path)  # a particle's line, not the weighted mean


def test_the_lineage_is_scored_beside_the_path(paper41_high_log):
    est = agents.make("fastslam2", paper41_high_log, n_particles=20, seed=3, keep_lineage=True)
    result = replay(est, paper41_high_log)
    truth = paper41_high_log.true_poses
    expected = absolute_trajectory_error(est.lineage_path()[1:], truth)  # the log has T steps, the path T + 1
    assert result.metrics()["lineage_ate_m"] == pytest.approx(expected, rel=1e-12)
    assert result.lineage_ate_m != pytest.approx(result.ate_m)
    unaligned = np.linalg.norm(est.lineage_path()[1:, :2] - truth[:, :2], axis=1).mean()  # the table's metric
    assert result.metrics()["lineage_position_error_mean"] == pytest.approx(unaligned, rel=1e-12)
    assert result.lineage_position_error_mean != pytest.approx(result.position_error_mean)
    plain = replay(agents.make("fastslam2", paper41_high_log, n_particles=20, seed=3), paper41_high_log)
    assert np.isnan(plain.metrics()["lineage_ate_m"]) and plain.ate_m == result.ate_m
    assert np.isnan(plain.metrics()["lineage_position_error_mean"])


def test_the_lineage_of_the_path_scores_as_the_path(paper41_log):
    trace = record(agents.make("fastslam2", paper41_log, n_particles=10, seed=1), paper41_log)
    result = evaluate(paper41_log, Trace(**{**trace.__dict__, "lineage_path": trace.path}))
    assert result.lineage_ate_m == result.ate_m


class _BadLineage:
    """An estimator whose lineage_path is two steps short (the replay keeps the last T of T + 1)."""

    def __init__(self, inner):
        self.inner, self.association_mode = inner, inner.association_mode
        self.reset, self.observe, self.predict = inner.reset, inner.observe, inner.predict
        self.update, self.estimate = inner.update, inner.estimate

    @property
    def path(self):
        return self.inner.path

    def lineage_path(self):
        return self.inner.path[2:]


def test_replay_rejects_a_lineage_of_another_shape(paper41_log):
    est = _BadLineage(agents.make("fastslam2", paper41_log, n_particles=5, seed=1))
    with pytest.raises(ValueError, match="lineage_path\\(\\) must have the path's shape"):
        record(est, paper41_log)


def test_check_scan_gives_int64_ids_and_range_bearing_pairs():
    ids, z = agents.check_scan(np.array([3, -1], dtype=np.int32), [1.5, 2.0], [0.1, -0.2])
    assert ids.dtype == np.int64 and ids.tolist() == [3, -1]
    np.testing.assert_array_equal(z, [[1.5, 0.1], [2.0, -0.2]])
