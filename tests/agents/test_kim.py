"""UFastSLAM as Kim et al. (2008) published it: the augmented sigma set, exactness on a linear model, the weight."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.fastslam import ParticleSet
from agents.fastslam.kim import AugmentedUnscentedProposal
from agents.fastslam.plan import Plan, SlotTransforms, plan_code
from agents.fastslam.presets import PRESETS
from agents.gwi import Linearization, UnscentedTransform
from tests.agents.linear_models import B, LinearMotion, RelativePosition

Q = np.diag([0.09, 0.002])
R = np.array([[0.04, 0.01], [0.01, 0.09]])
DT = 0.025


def _step(model=None) -> AugmentedUnscentedProposal:
    plan = PRESETS["ufastslam-kim"]()
    return AugmentedUnscentedProposal(plan.proposal_prediction, SlotTransforms(plan), LinearMotion(),
                                      model or RelativePosition(), Q, R, DT)  # fmt: skip


def _particles(n: int = 4) -> ParticleSet:
    rng = np.random.default_rng(1)
    ps = ParticleSet.start(n, np.zeros(3), 4)
    ps.poses = rng.normal(0, 1, (n, 3)) * [2.0, 2.0, 0.3]
    a = rng.normal(0, 0.2, (n, 3, 3))
    ps.pose_covs = a @ np.swapaxes(a, -1, -2) + 0.01 * np.eye(3)
    ps.landmark_means[:, 1] = [6.0, -2.0] + rng.normal(0, 0.5, (n, 2))
    c = rng.normal(0, 0.3, (n, 2, 2))
    ps.landmark_covs[:, 1] = c @ np.swapaxes(c, -1, -2) + 0.05 * np.eye(2)
    ps.exists[:, 1] = True
    return ps


def test_the_preset_is_the_papers_plan():
    plan = PRESETS["ufastslam-kim"]()
    assert plan.augmented
    assert repr(plan.proposal_prediction) == "UnscentedTransform(alpha=0.002, beta=2.0, kappa=0.0)"
    landmark_rule = "UnscentedTransform(alpha=0.01, beta=2.0, kappa=0.0)"
    assert repr(plan.landmark_update) == repr(plan.landmark_init) == landmark_rule
    with pytest.raises(ValueError, match="no code"):
        plan_code(plan)
    with pytest.raises(ValueError, match="augmented=True needs one point rule"):
        Plan(Linearization(), Linearization(), UnscentedTransform(), UnscentedTransform(), augmented=True)


def test_the_augmented_set_has_15_points_with_the_papers_weights():
    step, ps = _step(), _particles()
    points = step.augmented_points(ps.poses, ps.pose_covs, Q, "proposal_prediction")
    assert step.dim == 7 and points.shape == (4, 15, 7)
    alpha, beta, kappa, L = 0.002, 2.0, 0.0, 7
    lam = alpha**2 * (L + kappa) - L
    wm, wc = step.rule.weights(L)
    np.testing.assert_allclose(wm[0], lam / (L + lam))  # Eq. 7
    np.testing.assert_allclose(wc[0], lam / (L + lam) + 1 - alpha**2 + beta)
    np.testing.assert_allclose(wm[1:], 1 / (2 * (L + lam)))
    np.testing.assert_allclose(wc[1:], wm[1:])
    np.testing.assert_allclose(points[:, 0, :3], ps.poses)  # the centre point is the mean, noise parts 0
    np.testing.assert_array_equal(points[:, 0, 3:], 0.0)
    deviations = points - points[:, :1]
    spread = np.einsum("p,npi,npj->nij", wm, deviations, deviations)  # sum w_i (chi_i - x)(chi_i - x)^T
    expected = np.zeros((4, 7, 7))
    expected[:, :3, :3], expected[:, 3:5, 3:5], expected[:, 5:, 5:] = ps.pose_covs, Q, R
    np.testing.assert_allclose(spread, expected, atol=1e-9)  # Eq. 2: blockdiag(P, Q, R)


def test_on_a_linear_gaussian_model_the_steps_are_the_kalman_filter():
    """Prediction: s + dt B u, P + dt^2 B Q B^T. Update with the landmark mean fixed (Eq. 8): the Kalman
    update with S = Hs P Hs^T + R. Weight (Eqs. 24-25): N(z; h, Hs P Hs^T + Hm Sigma Hm^T + R), exact."""
    step, ps = _step(), _particles()
    prior, prior_cov = ps.poses.copy(), ps.pose_covs.copy()
    u = np.array([2.0, -0.4])
    step.predict(ps, u, DT, np.random.default_rng(0))
    predicted = prior + DT * u @ B.T
    predicted_cov = prior_cov + DT**2 * B @ Q @ B.T
    np.testing.assert_allclose(ps.poses, predicted, atol=1e-9)
    np.testing.assert_allclose(ps.pose_covs, predicted_cov, atol=1e-9)

    z = np.array([5.5, -1.0])
    mu, sigma = ps.landmark_means[:, 1].copy(), ps.landmark_covs[:, 1].copy()
    log_w = step.update(ps, np.arange(4), np.full(4, 1), z)
    hs = np.zeros((2, 3))
    hs[0, 0] = hs[1, 1] = -1.0
    s = hs @ predicted_cov @ hs.T + R
    gain = predicted_cov @ hs.T @ np.linalg.inv(s)
    innovation = z - (mu - predicted[:, :2])
    np.testing.assert_allclose(ps.poses, predicted + np.einsum("nij,nj->ni", gain, innovation), atol=1e-8)
    np.testing.assert_allclose(ps.pose_covs, predicted_cov - gain @ s @ np.swapaxes(gain, -1, -2), atol=1e-8)
    total = s + sigma
    expected = -0.5 * np.einsum("ni,nij,nj->n", innovation, np.linalg.inv(total), innovation) - 0.5 * np.log(
        np.linalg.det(2 * np.pi * total)
    )
    np.testing.assert_allclose(log_w, expected, atol=1e-7)


def test_the_next_landmark_uses_points_drawn_afresh_from_the_updated_pose():
    """Eqs. 16-17: after an update the points are those of N(updated pose, blockdiag(P, Q, R)), not moved."""
    step, ps = _step(), _particles()
    step.predict(ps, np.array([1.0, 0.1]), DT, np.random.default_rng(0))
    step.update(ps, np.arange(4), np.full(4, 1), np.array([5.0, -2.0]))
    fresh = step.augmented_points(ps.poses, ps.pose_covs, Q, "proposal_update")
    np.testing.assert_allclose(step.points, fresh[..., :3])
    np.testing.assert_allclose(step.noise_points, fresh[..., 5:])


def test_a_singular_pose_covariance_gives_a_finite_weight():
    """No control step since sampling: P = 0, and Eq. 25's P^-1 is a pseudo-inverse."""
    step, ps = _step(), _particles()
    ps.pose_covs[:] = 0.0
    log_w = step.update(ps, np.arange(4), np.full(4, 1), np.array([5.0, -2.0]))
    assert np.all(np.isfinite(log_w)) and np.all(np.isfinite(ps.poses))


def test_the_filter_maps_a_paper41_loop_better_than_dead_reckoning(paper41_log):
    est = agents.for_log("ufastslam-kim", paper41_log, n_particles=20, seed=2)
    result = agents.replay(est, paper41_log)
    s = agents.settings_for(paper41_log)
    dead = agents.replay(agents.DeadReckoning(s.motion_model, s.dt), paper41_log)
    assert result.aligned_landmark_rmse_m < dead.aligned_landmark_rmse_m
    assert result.landmark_count == 41 and result.landmarks_within_1m == 1.0
    with pytest.raises(ValueError, match="exact_weight"):
        agents.for_log("ufastslam-kim", paper41_log, n_particles=5, exact_weight=True)


def test_its_ill_conditioned_weights_run_the_numpy_code_in_both_backends():
    """The scaled UT's weights (about -2 10^4 at alpha = 0.01) would amplify another summation order's
    rounding: the compiled backend leaves those slots to numpy, so the backends stay in lockstep."""
    pytest.importorskip("numba")
    from agents.fastslam.backend import MAX_COMPILED_STABILITY, CompiledSteps, compiled_steps
    from agents.models import BicycleModel, RangeBearingModel

    plan = PRESETS["ufastslam-kim"]()
    assert plan.landmark_update.stability_factor(2) > MAX_COMPILED_STABILITY
    steps = CompiledSteps(plan, BicycleModel(), RangeBearingModel())
    assert steps.rules["landmark_update"] is None and steps.rules["landmark_init"] is None
    assert CompiledSteps(PRESETS["hybrid"](), BicycleModel(), RangeBearingModel()).rules["landmark_update"] is not None
    # a plan with one such rule runs numpy in every slot: the rule would amplify a compiled slot's last bits too
    for name in ("ufastslam-kim", "upf-fastslam", "ukf-fastslam2"):
        assert compiled_steps("numba", PRESETS[name](), BicycleModel(), RangeBearingModel()) is None
    assert compiled_steps("numba", PRESETS["hybrid"](), BicycleModel(), RangeBearingModel()) is not None
