"""Joint compatibility branch and bound: the joint test picks right where the individual test picks wrong."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.fastslam.jcbb import joint_search
from agents.models import BicycleModel, RangeBearingModel

SIGMA_R, SIGMA_B = 0.05, np.radians(0.5)
LANDMARKS = np.array([[10.0, -0.5], [10.0, 0.5]])  # a tight pair, 1 m apart
SHIFT = 0.6  # the pose estimate is 0.6 m off in y: both measurements look 0.6 m lower


def make(association: str, n: int = 3):
    return agents.make(
        "fastslam2",
        motion_model=BicycleModel(4.0),
        control_noise_cov=np.diag([0.1**2, np.radians(1) ** 2]),
        measurement_noise_cov=np.diag([SIGMA_R**2, SIGMA_B**2]),
        dt=0.025,
        association=association,
        n_particles=n,
        seed=0,
        sensor_range=30.0,
        field_of_view=np.pi,
    )


def scan():
    """The two landmarks seen from (0, SHIFT, 0), listed B first: the order that misleads the individual test."""
    z = RangeBearingModel().predict(np.array([0.0, SHIFT, 0.0]), LANDMARKS[::-1])
    return z[:, 0], z[:, 1]


def planted(est):
    est.reset(np.zeros(3))
    ps = est.particles
    ps.landmark_means[:, :2] = LANDMARKS
    ps.landmark_covs[:, :2] = np.eye(2) * 1e-4
    ps.exists[:, :2] = True
    ps.existence[:, :2] = 5
    ps.pose_covs[:] = np.diag([0.01, 0.5**2, 1e-6])  # uncertain sideways: both pairings pass alone
    return ps


@pytest.mark.parametrize(("association", "both_updated"), [("ml", False), ("jcbb", True)])
def test_joint_test_pairs_a_shifted_cluster_right(association, both_updated):
    est = make(association)
    ps = planted(est)
    ranges, bearings = scan()
    before = ps.landmark_means[:, :2].copy()
    est.update(np.array([-1, -1]), ranges, bearings)
    moved = np.linalg.norm(est.particles.landmark_means[:, :2] - before, axis=-1) > 0
    assert bool(moved.all()) == both_updated  # jcbb updates both landmarks; ml gives B's measurement to A
    if both_updated:
        assert est.particles.exists.sum(axis=1).tolist() == [2, 2, 2]  # nothing discarded into a new landmark
        # the pose is pulled to the true side, not further away
        assert np.all(est.particles.poses[:, 1] > 0.3)


def test_joint_search_keeps_the_largest_consistent_set_and_each_landmark_once():
    model = RangeBearingModel()
    pose, cov = np.zeros(3), np.diag([0.01, 0.5**2, 1e-6])
    z = model.predict(np.array([0.0, SHIFT, 0.0]), LANDMARKS[::-1])  # measurement 0 is B, 1 is A
    z_hat = model.predict(pose[None], LANDMARKS)
    hs, hm = model.jacobians(pose[None], LANDMARKS)
    blocks = hm @ (np.eye(2) * 1e-4) @ np.swapaxes(hm, -1, -2) + np.diag([SIGMA_R**2, SIGMA_B**2])
    innovation = z[:, None, :] - z_hat[None, :, :]
    s = blocks + hs @ cov @ np.swapaxes(hs, -1, -2)
    d2 = np.einsum("kci,cij,kcj->kc", innovation, np.linalg.inv(s), innovation)
    compatible = d2 < 9.21
    assert compatible[0].all() and compatible[1, 0]  # alone, B's measurement passes with either landmark
    assert np.argmin(d2[0]) == 0  # and B's measurement is closer to A: the individual choice is wrong
    pairing, complete = joint_search(innovation, compatible, hs, blocks, cov)
    assert complete and pairing.tolist() == [1, 0]
    # with one landmark only, one measurement pairs with it and the other stays unpaired
    pairing, _ = joint_search(innovation[:, :1], compatible[:, :1], hs[:1], blocks[:1], cov)
    assert sorted(pairing.tolist()) == [-1, 0]


def test_the_search_falls_back_when_its_budget_runs_out():
    k = 8
    innovation = np.zeros((k, k, 2))
    hs = np.tile(np.array([[[-1.0, 0.0, 0.0], [0.0, -0.1, -1.0]]]), (k, 1, 1))
    blocks = np.tile(np.eye(2) * 0.01, (k, 1, 1))
    _, complete = joint_search(innovation, np.ones((k, k), bool), hs, blocks, np.eye(3) * 0.01, max_nodes=50)
    assert not complete


def test_jcbb_runs_a_simulated_loop(paper41_log):
    import slam_env

    log = slam_env.simulate("paper41", "low", seed=1, hide_ids=True)
    result = agents.replay(agents.for_log("hybrid", log, n_particles=20, seed=2, association="jcbb"), log)
    assert result.position_error_mean < 3.0 and 35 <= result.landmark_count <= 60
    assert agents.for_log("hybrid", log, association="jcbb").association_mode == "jcbb"
