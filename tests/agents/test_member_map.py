"""The member map (agents/fastslam/member_map.py): a reported map built along the filter's pose estimate."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.fastslam.member_map import SEED_OFFSET
from agents.replay import replay
from tests.agents.test_association import _planted, make_ml


def _run(log, **options):
    est = agents.for_log("hybrid", log, n_particles=12, seed=4, **{"association": "ml", **options})
    return est, replay(est, log)


@pytest.mark.parametrize("options", [{"mutual_exclusion": False}, {"association": "jcbb"}])
def test_the_member_map_leaves_the_particles_and_their_path_as_they_are(paper41_high_log, options):
    plain, plain_result = _run(paper41_high_log, **options)
    with_map, result = _run(paper41_high_log, member_map=3, **options)
    assert with_map.member_map.filter.association.name == plain.association.name
    np.testing.assert_array_equal(result.path, plain_result.path)
    np.testing.assert_array_equal(with_map.particles.poses, plain.particles.poses)
    np.testing.assert_array_equal(with_map.particles.landmark_means, plain.particles.landmark_means)
    # the map estimate is the member map's, not the particles'
    member = with_map.member_map.filter.estimate()
    np.testing.assert_array_equal(with_map.estimate().landmark_means, member.landmark_means)
    np.testing.assert_array_equal(with_map.map_means()[1], member.landmark_means)
    assert with_map.member_map.filter.n_particles == 3
    assert with_map.diagnostics()["diverged"] == plain.diagnostics()["diverged"]  # the filter's guard speaks
    assert not with_map.member_map.filter.association.watches_nis  # the member map keeps no guard of its own
    assert not np.array_equal(member.landmark_means, plain.estimate().landmark_means)


def test_the_member_map_keeps_apart_two_landmarks_the_particles_merge():
    # one planted landmark at 10 m and a scan with a measurement of it and one 0.35 m behind it: without
    # mutual exclusion every particle puts both on the one landmark; the member map starts the second
    near, far = 10.05, 10.4
    est = make_ml(n=6, mutual_exclusion=False, member_map=2, report_after=0)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    member = _planted(est.member_map.filter, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    est.update(np.array([-1, -1]), np.array([far, near]), np.zeros(2))
    assert np.all(ps.exists.sum(axis=1) == 1)
    assert np.all(member.exists.sum(axis=1) == 2)
    assert len(est.estimate().landmark_means) == 2
    assert len(est.association.map_estimate(ps, ps.weights())[1]) == 1
    # the member particles stand at the filter's pose estimate after the scan
    np.testing.assert_allclose(member.poses, np.broadcast_to(est.pose_estimate()[0], member.poses.shape))


def test_the_member_maps_landmark_steps_take_the_pose_estimates_uncertainty():
    # a new landmark measured from an uncertain pose estimate: Eq. 13 with R + H_s P H_s^T gives FastSLAM 1.0's
    # J R J^T plus the pose's share G_s P G_s^T, G_s = -H_m^-1 H_s
    member = make_ml(n=3, member_map=1, report_after=0).member_map
    pose, pose_cov, z = np.array([1.0, 2.0, 0.3]), np.diag([0.04, 0.09, 0.01]), np.array([[8.0, 0.2]])
    covs = []
    for cov in (np.zeros((3, 3)), pose_cov):
        member.reset(np.zeros(3))
        member.follow(pose, cov, np.array([-1]), z)
        ps = member.filter.particles
        assert ps.exists[0].sum() == 1
        covs.append(ps.landmark_covs[0, np.flatnonzero(ps.exists[0])[0]].copy())
    model = member.filter.measurement_model
    h_pose, h_landmark = model.jacobians(pose, model.inverse(z[0], pose))
    g_pose = -np.linalg.solve(h_landmark, h_pose)
    np.testing.assert_allclose(covs[1] - covs[0], g_pose @ pose_cov @ g_pose.T, rtol=1e-8, atol=1e-12)
    # the heading's variance alone adds to the bearing's and not to the range's (d bearing / d heading = -1)
    member.follow(pose, np.diag([0.0, 0.0, 0.01]), np.zeros(0, dtype=int), np.zeros((0, 2)))
    base = member.filter.measurement_noise_cov
    np.testing.assert_allclose(member.landmark_noise(model, base, z[0]) - base, [[0.0, 0.0], [0.0, 0.01]], atol=1e-15)


def test_the_member_map_draws_from_its_own_seeded_stream(paper41_high_log):
    maps = [_run(paper41_high_log, member_map=4, sample_association=True)[0].estimate() for _ in range(2)]
    np.testing.assert_array_equal(maps[0].landmark_means, maps[1].landmark_means)
    est = _run(paper41_high_log, member_map=4)[0]
    assert est.member_map.filter._seed == 4 + SEED_OFFSET


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"member_map": -1}, ValueError),
        ({"member_map": 2.5}, TypeError),
        ({"member_map": 3, "association": "known"}, ValueError),
    ],
)
def test_bad_member_map_settings_name_it(kwargs, error):
    with pytest.raises(error, match="member_map"):
        make_ml(**kwargs)
