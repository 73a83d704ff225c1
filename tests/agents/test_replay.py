"""The replay's lean path: the pose and the map asked for apart give what ``estimate()`` gives."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.estimator import ReportsPartialEstimates
from agents.replay import record


class WholeEstimatesOnly:
    """An estimator that offers only ``estimate()`` (the partial members hidden)."""

    def __init__(self, inner):
        self.inner = inner
        self.association_mode = inner.association_mode

    def reset(self, initial_pose, *, seed=None):
        self.inner.reset(initial_pose, seed=seed)

    def observe(self, obs):
        self.inner.observe(obs)

    def predict(self, control, dt):
        self.inner.predict(control, dt)

    def update(self, landmark_ids, ranges, bearings):
        self.inner.update(landmark_ids, ranges, bearings)

    def estimate(self):
        return self.inner.estimate()

    @property
    def path(self):
        return self.inner.path


def _estimator(name: str, log):
    if name.startswith("gtsam"):  # the smoothing reference (agents.reference) reports them too
        pytest.importorskip("gtsam")
        from agents.experiment.plugins import resolve_agent

        return resolve_agent(name)(log, 1, 0)
    return agents.make("hybrid", log, n_particles=20, seed=3, association=name)


@pytest.mark.parametrize("name", ["known", "ml", "gtsam-isam2", "gtsam-batch"])
def test_partial_estimates_equal_the_whole_estimate(name, paper41_log):
    est = _estimator(name, paper41_log)
    assert isinstance(est, ReportsPartialEstimates)
    est.reset(paper41_log.initial_pose)
    for k, obs in enumerate(paper41_log.observations()):
        est.observe(obs)
        if k == 900:
            break
    whole = est.estimate()
    mean, cov = est.pose_estimate()
    ids, means = est.map_means()
    np.testing.assert_array_equal(mean, whole.pose_mean)
    np.testing.assert_array_equal(cov, whole.pose_cov)
    np.testing.assert_array_equal(ids, whole.landmark_ids)
    np.testing.assert_array_equal(means, whole.landmark_means)
    assert len(ids) > 5


def test_record_is_the_same_with_and_without_the_partial_estimates(paper41_log):
    def make():
        return agents.make("fastslam2", paper41_log, n_particles=20, seed=3)

    lean, whole = record(make(), paper41_log), record(WholeEstimatesOnly(make()), paper41_log)
    assert not isinstance(WholeEstimatesOnly(make()), ReportsPartialEstimates)
    np.testing.assert_array_equal(lean.path, whole.path)
    assert len(lean.scan_maps) == len(whole.scan_maps) == paper41_log.n_scans
    for (k1, ids1, m1), (k2, ids2, m2) in zip(lean.scan_maps, whole.scan_maps, strict=True):
        assert k1 == k2
        np.testing.assert_array_equal(ids1, ids2)
        np.testing.assert_array_equal(m1, m2)
    assert len(lean.pose_estimates) == len(whole.pose_estimates) > 0
    for (k1, p1, c1), (k2, p2, c2) in zip(lean.pose_estimates, whole.pose_estimates, strict=True):
        assert k1 == k2
        np.testing.assert_array_equal(p1, p2)
        np.testing.assert_array_equal(c1, c2)
