"""The FastSLAM framework: exactness on a linear-Gaussian world, sampling, resampling, weights, errors."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.fastslam import ParticleSet, effective_sample_size, stratified_resample, systematic_resample
from agents.fastslam.resampling import maybe_resample
from agents.models import BicycleModel
from tests.agents.linear_models import B, LinearMotion, RelativePosition

PROPOSAL_PRESETS = ["fastslam2", "ufastslam", "cfastslam", "hybrid"]
ALL_PRESETS = ["fastslam1", *PROPOSAL_PRESETS]
Q = np.array([[0.04, 0.01], [0.01, 0.09]])  # full rank, not diagonal
R = np.array([[0.05, 0.02], [0.02, 0.08]])


def linear_filter(name, n=4, seed=0, **kw):
    return agents.make(
        name,
        n_particles=n,
        seed=seed,
        motion_model=LinearMotion(),
        measurement_model=RelativePosition(),
        control_noise_cov=Q,
        measurement_noise_cov=R,
        dt=0.5,
        **kw,
    )


def spread_state(est, rng):
    """Give every particle a different pose Gaussian and a known landmark 0."""
    ps = est.particles
    ps.poses = rng.normal(size=(ps.n, 3)) * [1, 1, 0.3]
    a = rng.normal(size=(ps.n, 3, 3)) * 0.3
    ps.pose_covs = a @ np.swapaxes(a, -1, -2) + 0.01 * np.eye(3)
    ps.landmark_means[:, 0] = rng.normal(size=(ps.n, 2)) + [5, 3]
    c = rng.normal(size=(ps.n, 2, 2)) * 0.4
    ps.landmark_covs[:, 0] = c @ np.swapaxes(c, -1, -2) + 0.02 * np.eye(2)
    ps.exists[:, 0] = True


@pytest.mark.parametrize("name", PROPOSAL_PRESETS)
def test_proposal_is_the_exact_kalman_posterior(name, rng):
    est = linear_filter(name)
    est.reset(np.zeros(3))
    spread_state(est, rng)
    ps = est.particles
    s0, p0 = ps.poses.copy(), ps.pose_covs.copy()
    mu, sigma = ps.landmark_means[:, 0].copy(), ps.landmark_covs[:, 0].copy()
    u, dt = np.array([0.7, -0.4]), 0.5
    est.predict(u, dt)
    # Kalman prediction
    s_pred = s0 + dt * u @ B.T
    p_pred = p0 + dt**2 * B @ Q @ B.T
    np.testing.assert_allclose(ps.poses, s_pred, atol=1e-10)
    np.testing.assert_allclose(ps.pose_covs, p_pred, atol=1e-10)
    z = np.array([4.0, 2.5])
    est.update(np.array([0]), z[:1], z[1:])
    # Kalman update of the pose with the landmark uncertain: z = mu + H s, H = -[I 0]
    h = np.zeros((2, 3))
    h[0, 0] = h[1, 1] = -1.0
    p_zz = h @ p_pred @ h.T + sigma + R
    gain = p_pred @ h.T @ np.linalg.inv(p_zz)
    s_post = s_pred + np.einsum("nij,nj->ni", gain, z - (mu - s_pred[:, :2]))
    p_post = p_pred - gain @ p_zz @ np.swapaxes(gain, -1, -2)
    proposal_mean, proposal_cov = est.last_proposal
    np.testing.assert_allclose(proposal_mean, s_post, atol=1e-10)
    np.testing.assert_allclose(proposal_cov, p_post, atol=1e-10)


@pytest.mark.parametrize("name", ALL_PRESETS)
def test_landmark_update_and_init_are_exact_kalman(name, rng):
    est = linear_filter(name, resample_threshold=0.0)
    est.reset(np.zeros(3))
    spread_state(est, rng)
    ps = est.particles
    mu, sigma = ps.landmark_means[:, 0].copy(), ps.landmark_covs[:, 0].copy()
    z_old, z_new = np.array([4.0, 2.5]), np.array([-2.0, 6.0])
    est.update(np.array([0, 1]), np.array([z_old[0], z_new[0]]), np.array([z_old[1], z_new[1]]))
    s = ps.poses  # the sampled poses
    p_zz = sigma + R
    gain = sigma @ np.linalg.inv(p_zz)
    mu_post = mu + np.einsum("nij,nj->ni", gain, z_old - (mu - s[:, :2]))
    sigma_post = sigma - gain @ p_zz @ np.swapaxes(gain, -1, -2)
    np.testing.assert_allclose(ps.landmark_means[:, 0], mu_post, atol=1e-10)
    np.testing.assert_allclose(ps.landmark_covs[:, 0], sigma_post, atol=1e-10)
    # the new landmark: mu = s + z, Sigma = R
    np.testing.assert_allclose(ps.landmark_means[:, 1], s[:, :2] + z_new, atol=1e-10)
    np.testing.assert_allclose(ps.landmark_covs[:, 1], np.broadcast_to(R, (ps.n, 2, 2)), atol=1e-12)


def test_proposal_weight_is_the_predictive_likelihood(rng):
    est = linear_filter("cfastslam", resample_threshold=0.0)
    est.reset(np.zeros(3))
    spread_state(est, rng)
    ps = est.particles
    s, p = ps.poses.copy(), ps.pose_covs.copy()
    mu, sigma = ps.landmark_means[:, 0].copy(), ps.landmark_covs[:, 0].copy()
    z = np.array([4.0, 2.5])
    est.update(np.array([0]), z[:1], z[1:])
    cov = p[:, :2, :2] + sigma + R
    innov = z - (mu - s[:, :2])
    loglik = np.array(
        [
            -0.5 * (e @ np.linalg.solve(c, e) + np.log(np.linalg.det(c))) - np.log(2 * np.pi)
            for e, c in zip(innov, cov, strict=True)
        ]
    )
    np.testing.assert_allclose(ps.log_weights, loglik - loglik.max(), atol=1e-10)


@pytest.mark.parametrize("name", PROPOSAL_PRESETS)
def test_proposal_is_sampled_and_covariance_reset(name):
    n = 20_000
    est = agents.make(
        name,
        n_particles=n,
        seed=3,
        motion_model=BicycleModel(4.0),
        control_noise_cov=np.diag([0.3**2, np.radians(2) ** 2]),
        measurement_noise_cov=np.diag([0.1**2, np.radians(1) ** 2]),
        dt=0.025,
        resample_threshold=0.0,
    )
    est.reset(np.zeros(3))
    est.update(np.array([0]), np.array([10.0]), np.array([0.5]))  # a first landmark
    traces = []
    for _ in range(8):
        est.predict(np.array([3.0, 0.05]), 0.025)
        traces.append(np.trace(est.particles.pose_covs[0]))
    assert np.all(np.diff(traces) > 0)  # the pose covariance grows between scans
    est.update(np.array([0]), np.array([9.5]), np.array([0.52]))
    mean, cov = est.last_proposal
    assert np.trace(cov[0]) > 0
    np.testing.assert_array_equal(est.particles.pose_covs, 0.0)  # reset after sampling
    dev = est.particles.poses - mean
    sample_cov = dev.T @ dev / n
    mean_cov = cov.mean(axis=0)
    np.testing.assert_allclose(np.diag(sample_cov), np.diag(mean_cov), rtol=0.05)
    assert np.all(np.abs(dev.mean(axis=0)) < 5 * np.sqrt(np.diag(mean_cov) / n))


def test_resampled_particles_share_no_arrays():
    est = linear_filter("fastslam2", n=50, resample_threshold=1.0)
    est.reset(np.zeros(3))
    est.particles.log_weights[:] = -50.0
    est.particles.log_weights[7] = 0.0  # particle 7 dominates: every copy descends from it
    est.particles.ensure_capacity(1)
    est.particles.landmark_means[:, 0] = np.arange(50)[:, None]
    est.particles.exists[:, 0] = True
    before = est.particles.landmark_means
    ess, indices = maybe_resample(est.particles, np.random.default_rng(0), 1.0)
    ps = est.particles
    assert ess < 1.01 and np.all(ps.log_weights == 0.0)  # one particle carried the weight; weights reset
    np.testing.assert_array_equal(indices, 7)  # the drawn indices are returned
    np.testing.assert_array_equal(ps.landmark_means[:, 0, 0], 7.0)
    assert not np.shares_memory(ps.landmark_means, before)
    ps.landmark_means[0, 0] = [-1.0, -1.0]
    ps.landmark_covs[0, 0] = 5.0
    ps.poses[0] = 9.0
    assert ps.landmark_means[1, 0, 0] == 7.0 and ps.landmark_covs[1, 0, 0, 0] == 0.0 and ps.poses[1, 0] == 0.0
    np.testing.assert_array_equal(ps.log_weights, 0.0)


@pytest.mark.parametrize("resample", [systematic_resample, stratified_resample])
def test_resamplers_keep_the_expected_counts(resample):
    rng = np.random.default_rng(0)
    w = rng.random(200)
    w /= w.sum()
    counts = np.zeros(200)
    for _ in range(500):
        idx = resample(w, rng)
        assert idx.shape == (200,) and idx.min() >= 0 and idx.max() < 200
        counts += np.bincount(idx, minlength=200)
    # unbiased: the mean count of each particle is N w_i
    assert np.all(np.abs(counts / 500 - 200 * w) <= 0.15 + 0.1 * 200 * w)
    if resample is systematic_resample:  # each count is floor or ceil of N w_i
        c = np.bincount(resample(w, rng), minlength=200)
        assert np.all((c >= np.floor(200 * w)) & (c <= np.ceil(200 * w)))


def test_effective_sample_size():
    assert effective_sample_size(np.full(10, 0.1)) == pytest.approx(10.0)
    assert effective_sample_size(np.r_[1.0, np.zeros(9)]) == pytest.approx(1.0)


def test_weights_stay_finite_with_many_particles_and_landmarks():
    rng = np.random.default_rng(1)
    sigma_r, sigma_b = 0.01, np.radians(0.1)
    est = agents.make(
        "hybrid",
        n_particles=1000,
        seed=4,
        motion_model=BicycleModel(4.0),
        control_noise_cov=np.diag([0.5**2, np.radians(3) ** 2]),
        measurement_noise_cov=np.diag([sigma_r**2, sigma_b**2]),
        dt=0.025,
    )
    landmarks = rng.uniform([5, -15], [25, 15], size=(20, 2))
    est.reset(np.zeros(3))
    pose = np.zeros(3)
    model = agents.models.RangeBearingModel()
    for _scan in range(6):
        for _ in range(8):
            pose = BicycleModel(4.0).step(pose, np.array([3.0, 0.0]), 0.025)
            est.predict(np.array([3.0, 0.0]) + rng.normal(size=2) * [0.5, np.radians(3)], 0.025)
        z = model.predict(np.broadcast_to(pose, (20, 3)), landmarks) + rng.normal(size=(20, 2)) * [
            sigma_r,
            sigma_b,
        ]
        est.update(np.arange(20), z[:, 0], z[:, 1])
        assert np.all(np.isfinite(est.particles.log_weights))
        assert 1.0 <= est.ess_history[-1] <= 1000 + 1e-9
    assert np.linalg.norm(est.estimate().pose_mean[:2] - pose[:2]) < 0.5


def test_same_seed_is_bit_identical(paper41_log):
    short = agents.replay(agents.make("hybrid", paper41_log.config, n_landmarks=41, seed=5), paper41_log)
    again = agents.replay(agents.make("hybrid", paper41_log.config, n_landmarks=41, seed=5), paper41_log)
    other = agents.replay(agents.make("hybrid", paper41_log.config, n_landmarks=41, seed=6), paper41_log)
    np.testing.assert_array_equal(short.path, again.path)
    np.testing.assert_array_equal(short.landmarks, again.landmarks)
    assert not np.array_equal(short.path, other.path)


def test_particle_set_grows_capacity():
    ps = ParticleSet.start(3, np.zeros(3), 2)
    ps.landmark_means[:, 1] = 4.0
    ps.revisit_pending[:, 1] = 7
    ps.ensure_capacity(9)
    assert ps.capacity >= 10 and ps.landmark_means.shape == (3, ps.capacity, 2)
    assert ps.landmark_means[0, 1, 0] == 4.0
    # every array with a landmark axis is widened, keeping its dtype and its values
    widened = ("landmark_covs", "exists", "existence", "last_seen", "matched_scans", "missed_scans", "revisit_pending")
    for name in widened:
        held = getattr(ps, name)
        assert held.shape[:2] == (3, ps.capacity), name
        assert held.dtype == getattr(ParticleSet.start(1, np.zeros(3), 1), name).dtype, name
    assert ps.revisit_pending[:, 1].tolist() == [7, 7, 7] and not ps.revisit_pending[:, 2:].any()


def test_particle_set_take_copies_every_particle_array():
    ps = ParticleSet.start(3, np.zeros(3), 2)
    ps.poses[:, 0] = [0.0, 1.0, 2.0]
    ps.revisit_pending[:, 0] = [10, 11, 12]
    ps.last_seen[:, 1] = [1, 2, 3]
    ps.log_weights[:] = [0.0, -1.0, -2.0]
    ps.take(np.array([2, 2, 0]))
    assert ps.poses[:, 0].tolist() == [2.0, 2.0, 0.0]
    assert ps.revisit_pending[:, 0].tolist() == [12, 12, 10] and ps.last_seen[:, 1].tolist() == [3, 3, 1]
    assert np.all(ps.log_weights == 0)
    ps.revisit_pending[0, 0] = 99  # the copies share no memory
    assert ps.revisit_pending[1, 0] == 12


def test_map_around_averages_only_the_particles_that_agree():
    ps = ParticleSet.start(3, np.zeros(3), 2)
    ps.exists[:, 0] = True
    ps.landmark_covs[:, 0] = np.eye(2) * 0.01
    ps.landmark_means[:, 0] = [[10.0, 0.0], [10.1, 0.0], [15.0, 0.0]]  # the third holds another landmark there
    ps.exists[1, 1] = True  # a landmark only particle 1 holds
    ps.landmark_means[1, 1] = [3.0, 3.0]
    ps.landmark_covs[1, 1] = np.eye(2) * 0.01
    ps.log_weights = np.log([0.5, 0.3, 0.2])
    slots, means, covs = ps.map_around(0)
    assert slots.tolist() == [0]
    # particles 0 and 1 agree (d2 = 0.01 / 0.02 = 0.5): their weighted mean, renormalised over the two
    assert np.allclose(means[0], [(0.5 * 10.0 + 0.3 * 10.1) / 0.8, 0.0])
    spread = 0.5 * 0.3 / 0.8**2 * 0.1**2  # the weighted variance of the two means along x
    assert np.isclose(covs[0, 0, 0], 0.01 + spread)
    assert np.isclose(covs[0, 1, 1], 0.01)
    slots, means, _ = ps.map_around(1)
    assert slots.tolist() == [0, 1] and np.allclose(means[1], [3.0, 3.0])
    assert np.allclose(ps.map_around(2)[1], [[15.0, 0.0]])  # nobody agrees with particle 2: its own map


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ValueError, match="fastslam2") as err:
        agents.make("fastslam3")
    assert "hybrid" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "error", "culprit"),
    [
        ({"n_particles": -5}, ValueError, "n_particles"),
        ({"n_particles": 2.5}, TypeError, "n_particles"),
        ({"particle_count": 5}, ValueError, "particle_count"),
        ({"resampler": "multinomial"}, ValueError, "resampler"),
        ({"resample_threshold": 2.0}, ValueError, "resample_threshold"),
        ({"measurement_noise_cov": np.zeros((2, 2))}, ValueError, "measurement_noise_cov"),
        ({"control_noise_cov": np.eye(3)}, ValueError, "control_noise_cov"),
    ],
)
def test_bad_construction(kwargs, error, culprit):
    settings = {
        "motion_model": BicycleModel(4.0),
        "control_noise_cov": np.eye(2) * 0.01,
        "measurement_noise_cov": np.eye(2) * 0.01,
        "dt": 0.025,
    }
    settings.update(kwargs)
    with pytest.raises(error, match=culprit):
        agents.make("fastslam2", **settings)


def test_missing_models_without_env():
    with pytest.raises(ValueError, match="motion_model"):
        agents.make("hybrid")


def test_make_from_env_reads_the_config():
    import gymnasium as gym

    import slam_env

    env = gym.make(slam_env.ENV_ID, noise="high")
    est = agents.make("ufastslam", env=env, n_particles=7, seed=0)
    np.testing.assert_allclose(est.control_noise_cov, env.unwrapped.config.control_noise_cov)
    np.testing.assert_allclose(est.measurement_noise_cov, env.unwrapped.config.measurement_noise_cov)
    assert est.dt == 0.025 and est.motion_model.wheelbase == 4.0 and est.n_particles == 7
    assert est.plan.describe()["proposal_prediction"] == "unscented"


def test_plans_of_the_presets():
    describe = {name: agents.make(name, **_explicit()).plan.describe() for name in agents.PRESETS}
    assert describe["hybrid"] == {
        "proposal_prediction": "cubature",
        "proposal_update": "cubature",
        "landmark_update": "unscented",
        "landmark_init": "unscented",
    }
    assert set(describe["fastslam2"].values()) == {"linearization"}
    assert set(describe["cfastslam"].values()) == {"cubature"}
    assert describe["fastslam1"]["proposal_prediction"] == "motion sampling"
    kim = agents.make("ufastslam", ut="kim2008", **_explicit()).plan
    assert kim.proposal_prediction.alpha == 0.002 and kim.landmark_update.alpha == 0.01


def _explicit():
    return {
        "motion_model": BicycleModel(4.0),
        "control_noise_cov": np.eye(2) * 0.01,
        "measurement_noise_cov": np.eye(2) * 0.01,
        "dt": 0.025,
    }


class TestObserveErrors:
    @pytest.fixture
    def est(self):
        return agents.make("fastslam2", **_explicit())

    @staticmethod
    def obs(**over):
        o = {
            "odometry": np.array([3.0, 0.0]),
            "ranges": np.array([5.0, 0.0]),
            "bearings": np.array([0.1, 0.0]),
            "landmark_ids": np.array([0, 0]),
            "mask": np.array([1, 0], dtype=np.int8),
        }
        o.update(over)
        return o

    def test_observe_before_reset(self, est):
        with pytest.raises(RuntimeError, match="reset"):
            est.observe(self.obs())

    def test_good_observation(self, est):
        est.reset(np.zeros(3))
        est.observe(self.obs())
        assert est.estimate().landmark_ids.tolist() == [0]
        assert est.path.shape == (2, 3)

    @pytest.mark.parametrize(
        ("over", "culprit"),
        [
            ({"odometry": np.array([3.0])}, "odometry"),
            ({"odometry": np.array([np.nan, 0.0])}, "odometry"),
            ({"ranges": np.array([np.nan, 0.0])}, "ranges"),
            ({"bearings": np.array([0.1, 0.0, 0.0])}, "bearings"),
            ({"dt": -1.0}, "dt"),
            ({"landmark_ids": np.array([0.5, 0.0])}, "landmark_ids"),
        ],
    )
    def test_bad_observation(self, est, over, culprit):
        est.reset(np.zeros(3))
        with pytest.raises(ValueError, match=culprit):
            est.observe(self.obs(**over))

    def test_missing_key(self, est):
        est.reset(np.zeros(3))
        o = self.obs()
        del o["mask"]
        with pytest.raises(ValueError, match="mask"):
            est.observe(o)
        with pytest.raises(TypeError, match="mapping"):
            est.observe([1, 2])

    def test_bad_initial_pose(self, est):
        with pytest.raises(ValueError, match="initial_pose"):
            est.reset(np.zeros(2))


def test_exact_weight_equals_the_predictive_likelihood_when_the_proposal_is_exact(rng):
    """Linear-Gaussian: p(z | s) p(s) / q(s) = p(z) for the exact posterior q, at any sample s."""
    weights = {}
    for exact in (False, True):
        est = linear_filter("fastslam2", n=6, seed=2, resample_threshold=0.0, exact_weight=exact)
        est.reset(np.zeros(3))
        spread_state(est, np.random.default_rng(5))
        for _ in range(3):
            est.predict(np.array([0.4, 0.1]), 0.5)
        est.update(np.array([0]), np.array([4.0]), np.array([2.5]))
        weights[exact] = est.particles.log_weights.copy()
    np.testing.assert_allclose(weights[True], weights[False], atol=1e-9)


def test_exact_weight_is_only_for_proposal_presets():
    with pytest.raises(ValueError, match="exact_weight"):
        linear_filter("fastslam1", exact_weight=True)


def test_known_ids_beyond_the_initial_capacity_grow_the_map():
    est = agents.make("hybrid", landmark_capacity=4, **_explicit())
    est.reset(np.zeros(3))
    est.update(np.array([2, 100]), np.array([5.0, 8.0]), np.array([0.1, -0.2]))
    est.update(np.array([100, 7]), np.array([8.0, 6.0]), np.array([-0.2, 0.3]))
    assert est.estimate().landmark_ids.tolist() == [2, 7, 100]
    assert est.particles.capacity > 100


def test_nis_is_recorded_on_request_and_moves_nothing(paper41_log):
    """record_nis adds one NIS per scan (near 2 for fastslam2 at low noise) and leaves every particle as it was."""
    plain = agents.for_log("fastslam2", paper41_log, n_particles=30, seed=3)
    with_nis = agents.for_log("fastslam2", paper41_log, n_particles=30, seed=3, record_nis=True)
    a, b = agents.replay(plain, paper41_log), agents.replay(with_nis, paper41_log)
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(plain.particles.landmark_means, with_nis.particles.landmark_means)
    assert a.diagnostics["nis"] == []
    nis = np.asarray(b.diagnostics["nis"])
    assert nis.shape == (paper41_log.n_scans,)
    assert np.isnan(nis[0])  # the first scan re-observes nothing
    assert 1.5 < np.nanmean(nis) < 3.5


def test_innovation_nis_matches_the_formula():
    from agents.fastslam.landmarks import innovation_nis
    from agents.models import RangeBearingModel

    model, rng = RangeBearingModel(), np.random.default_rng(0)
    poses = np.array([[0.0, 0.0, 0.3], [1.0, -2.0, -3.0]])
    pose_covs = np.array([np.diag([0.1, 0.2, 0.01]), np.diag([0.0, 0.0, 0.0])])
    mu = np.array([[5.0, 1.0], [-4.0, -2.5]])
    sigma = np.array([[[0.3, 0.1], [0.1, 0.2]], np.eye(2) * 0.05])
    r = np.diag([0.01, 0.001])
    z = model.predict(poses, mu) + rng.normal(0, 0.2, (2, 2))
    z[1, 1] = model.predict(poses[1], mu[1])[1] + np.pi - 0.05 + 2 * np.pi  # the innovation must wrap
    got = innovation_nis(model, r, poses, pose_covs, mu, sigma, z)
    for i in range(2):
        hs, hm = model.jacobians(poses[i], mu[i])
        nu = z[i] - model.predict(poses[i], mu[i])
        nu[1] = (nu[1] + np.pi) % (2 * np.pi) - np.pi
        s = hs @ pose_covs[i] @ hs.T + hm @ sigma[i] @ hm.T + r
        assert got[i] == pytest.approx(nu @ np.linalg.inv(s) @ nu, rel=1e-10)


def test_scan_nis_leaves_out_a_measurement_whose_particles_all_carry_zero_weight():
    import warnings

    from agents.fastslam.landmarks import innovation_nis, scan_nis
    from agents.models import RangeBearingModel

    model, noise = RangeBearingModel(), np.diag([0.1**2, 0.01**2])
    ps = ParticleSet.start(2, np.zeros(3), 2)
    ps.landmark_means[:, 0], ps.landmark_covs[:, 0] = [10.0, 0.0], np.eye(2) * 0.01
    predicted = (ps.poses.copy(), ps.pose_covs.copy())
    z_seen, z_unweighted = np.array([10.2, 0.01]), np.array([9.5, -0.02])
    alone = innovation_nis(model, noise, ps.poses[:1], ps.pose_covs[:1], ps.landmark_means[:1, 0],
                           ps.landmark_covs[:1, 0], z_seen)[0]  # fmt: skip
    rows = (np.array([0]), np.array([0])), (np.array([1]), np.array([0]))
    found = [(rows[0][0], rows[0][1], z_seen), (rows[1][0], rows[1][1], z_unweighted)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 warning either
        assert scan_nis(ps, found, predicted, np.array([1.0, 0.0]), model, noise) == pytest.approx(alone)
        assert np.isnan(scan_nis(ps, found[1:], predicted, np.array([1.0, 0.0]), model, noise))
