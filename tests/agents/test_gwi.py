"""The GWI rules: exactness on linear maps, the seed's Tables 1 and 2, angles, square roots."""

import math

import numpy as np
import pytest

from agents.gwi import CubatureRule, Linearization, UnscentedTransform, point_transform, psd_sqrt
from agents.gwi.gaussian import psd_eigen, psd_pseudo_inverse
from agents.models import RangeBearingModel

RULES = [Linearization(), UnscentedTransform(), CubatureRule(), UnscentedTransform(0.9, 2.0, 0.0)]
RULE_IDS = ["linearization", "ut", "cubature", "scaled-ut"]
BATCHES = [(), (7,), (3, 5)]


def random_gaussian(rng, batch, n):
    mean = rng.normal(size=(*batch, n))
    a = rng.normal(size=(*batch, n, n))
    cov = a @ np.swapaxes(a, -1, -2) + 0.1 * np.eye(n)  # full rank, not diagonal
    return mean, cov


@pytest.mark.parametrize("rule", RULES, ids=RULE_IDS)
@pytest.mark.parametrize("batch", BATCHES, ids=str)
def test_linear_maps_are_exact(rule, batch, rng):
    n, m = 4, 3
    mean, cov = random_gaussian(rng, batch, n)
    a, b = rng.normal(size=(m, n)), rng.normal(size=m)
    calls = []

    def fn(x):
        calls.append(x.shape)
        return x @ a.T + b

    out = rule.transform(fn, mean, cov, jacobian=lambda x: np.broadcast_to(a, (*x.shape[:-1], m, n)))
    np.testing.assert_allclose(out.mean, mean @ a.T + b, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out.cov, a @ cov @ a.T, atol=1e-12 * np.abs(a @ cov @ a.T).max(), rtol=0)
    np.testing.assert_allclose(out.cross, cov @ a.T, atol=1e-12 * np.abs(cov @ a.T).max(), rtol=0)
    assert len(calls) == 1  # one call on every point of every batch


def test_linearization_needs_the_jacobian():
    with pytest.raises(TypeError, match="jacobian"):
        Linearization().transform(lambda x: x, np.zeros(2), np.eye(2))


def gaussian_raw_moment(mu, sigma, k):
    """E[x^k] for x ~ N(mu, sigma^2) (binomial sum over the central moments)."""
    central = [1, 0, sigma**2, 0, 3 * sigma**4, 0]
    return sum(math.comb(k, j) * mu ** (k - j) * central[j] for j in range(k + 1))


@pytest.mark.parametrize(
    ("rule", "exact_up_to"),
    [(UnscentedTransform(), 5), (CubatureRule(), 3), (Linearization(), 1)],
    ids=["ut", "cubature", "linearization"],
)
def test_table1_one_dimension(rule, exact_up_to):
    mu, sigma = 0.7, 1.3
    for k in range(1, 6):
        out = rule.transform(
            lambda x, k=k: x**k,
            np.array([mu]),
            np.array([[sigma**2]]),
            jacobian=lambda x, k=k: (k * x ** (k - 1))[..., None],
        )
        exact = gaussian_raw_moment(mu, sigma, k)
        if k <= exact_up_to:
            assert out.mean[0] == pytest.approx(exact, rel=1e-12)
        else:
            assert abs(out.mean[0] - exact) > 1e-3 * abs(exact)


@pytest.mark.parametrize("rule", [UnscentedTransform(), CubatureRule()], ids=["ut", "cubature"])
def test_table1_polynomials_up_to_degree_three_in_three_dimensions(rule, rng):
    n = 3
    mean, cov = random_gaussian(rng, (), n)
    # E of every monomial of degree <= 3, checked against 2e6 Monte Carlo samples is noisy;
    # use Isserlis' theorem instead: E[x_i x_j x_k] = m_i m_j m_k + m_i C_jk + m_j C_ik + m_k C_ij.
    for i in range(n):
        for j in range(n):
            for k in range(n):
                exact = mean[i] * mean[j] * mean[k] + mean[i] * cov[j, k] + mean[j] * cov[i, k] + mean[k] * cov[i, j]
                got = rule.transform(lambda x, i=i, j=j, k=k: (x[..., i] * x[..., j] * x[..., k])[..., None], mean, cov)
                assert got.mean[0] == pytest.approx(exact, rel=1e-10, abs=1e-10)


def test_table1_degree_four_separates_the_rules():
    n = 2
    mean, cov = np.zeros(n), np.eye(n)
    quartic = lambda x: x[..., :1] ** 4  # noqa: E731  E[x1^4] = 3
    cross = lambda x: x[..., :1] ** 2 * x[..., 1:2] ** 2  # noqa: E731  E[x1^2 x2^2] = 1
    ut, cub = UnscentedTransform(), CubatureRule()
    # the UT keeps the fourth moment of each coordinate, the cubature rule does not
    assert ut.transform(quartic, mean, cov).mean[0] == pytest.approx(3.0, rel=1e-12)
    assert cub.transform(quartic, mean, cov).mean[0] == pytest.approx(2.0, rel=1e-12)
    # but the UT's error is visible at degree 4 in the mixed moment
    assert abs(ut.transform(cross, mean, cov).mean[0] - 1.0) > 0.5


@pytest.mark.parametrize("n", range(1, 9))
def test_table2_stability_factors(n):
    assert CubatureRule().stability_factor(n) == pytest.approx(1.0)
    expected = 1.0 if n <= 3 else 2 * n / 3 - 1
    assert UnscentedTransform().stability_factor(n) == pytest.approx(expected)
    assert Linearization().stability_factor(n) == 1.0


def test_table2_stability_factor_at_five():
    assert UnscentedTransform().stability_factor(5) == pytest.approx(2.3333333333)


def test_table2_ut_covariance_can_be_indefinite_while_cubature_stays_psd():
    # y = |x|^2 of a 5-D standard Gaussian: the UT's negative centre weight (-2/3)
    # makes the covariance negative; the cubature points all map to 5.
    mean, cov = np.zeros(5), np.eye(5)
    fn = lambda x: np.sum(x**2, axis=-1, keepdims=True)  # noqa: E731
    ut = UnscentedTransform().transform(fn, mean, cov)
    cub = CubatureRule().transform(fn, mean, cov)
    assert ut.cov[0, 0] == pytest.approx(-10.0)
    assert np.linalg.eigvalsh(ut.cov).min() < 0
    assert np.linalg.eigvalsh(cub.cov).min() >= 0


def test_ut_with_kappa_zero_equals_cubature_in_three_dimensions(rng):
    mean, cov = random_gaussian(rng, (4,), 3)
    cov = 0.01 * cov  # bearings spread well inside (-pi, pi) around the mean
    model = RangeBearingModel()

    def fn(x):  # x = (landmark x, landmark y, heading) seen from the origin
        pose = np.concatenate([np.zeros((*x.shape[:-1], 2)), x[..., 2:]], axis=-1)
        return model.predict(pose, 5 * x[..., :2] + 10)

    a = UnscentedTransform(kappa=0.0).transform(fn, mean, cov, angle_dims=(1,))
    b = CubatureRule().transform(fn, mean, cov, angle_dims=(1,))
    for field in ("mean", "cov", "cross"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=1e-12)
    # the Julier choice kappa = 3 - n is kappa = 0 at n = 3 too
    c = UnscentedTransform().transform(fn, mean, cov, angle_dims=(1,))
    np.testing.assert_allclose(c.cov, b.cov, atol=1e-12)


@pytest.mark.parametrize(("alpha", "beta", "kappa"), [(1e-3, 2.0, 0.0), (0.9, 2.0, 0.0)])
def test_scaled_ut_weights_and_linear_exactness(alpha, beta, kappa, rng):
    n = 3
    ut = UnscentedTransform(alpha, beta, kappa)
    lam = alpha**2 * (n + kappa) - n
    wm, wc = ut.weights(n)
    assert wm[0] == pytest.approx(lam / (n + lam))
    np.testing.assert_allclose(wm[1:], 1 / (2 * (n + lam)))
    assert wc[0] == pytest.approx(lam / (n + lam) + 1 - alpha**2 + beta)
    np.testing.assert_allclose(wc[1:], wm[1:])
    assert wm.sum() == pytest.approx(1.0)
    pts = ut.points(np.zeros(n), np.eye(n))
    np.testing.assert_allclose(np.abs(pts[1:]).max(axis=1), math.sqrt(n + lam))
    mean, cov = random_gaussian(rng, (), n)
    a = rng.normal(size=(2, n))
    out = ut.transform(lambda x: x @ a.T, mean, cov)
    np.testing.assert_allclose(out.mean, a @ mean, atol=1e-9)
    np.testing.assert_allclose(out.cov, a @ cov @ a.T, rtol=1e-6)


def test_cubature_points_and_weights():
    pts = CubatureRule().points(np.array([1.0, 2.0]), np.diag([4.0, 9.0]))
    np.testing.assert_allclose(
        pts,
        [
            [1 + 2 * math.sqrt(2), 2],
            [1, 2 + 3 * math.sqrt(2)],
            [1 - 2 * math.sqrt(2), 2],
            [1, 2 - 3 * math.sqrt(2)],
        ],
    )
    wm, wc = CubatureRule().weights(2)
    np.testing.assert_allclose(wm, 0.25)
    np.testing.assert_allclose(wc, 0.25)


@pytest.mark.parametrize("rule", [UnscentedTransform(), CubatureRule()], ids=["ut", "cubature"])
def test_angle_outputs_straddling_pi(rule):
    # a landmark straight behind a pose facing +x: bearings near +/- pi
    model = RangeBearingModel()
    mean = np.array([10.0, 0.0, 0.0, 0.0, 0.0])  # pose (10, 0, 0), landmark (0, 0)
    cov = np.diag([0.0, 0.04, 0.0, 0.0, 0.04])
    out = rule.transform(model.predict_joint, mean, cov, angle_dims=model.angle_dims)
    assert abs(abs(out.mean[1]) - math.pi) < 1e-9  # the mean bearing is pi, not 0
    assert out.cov[1, 1] < 0.01  # deviations were wrapped, not ~pi^2
    lin = Linearization().transform(model.predict_joint, mean, cov, jacobian=model.jacobian_joint, angle_dims=(1,))
    assert out.cov[1, 1] == pytest.approx(lin.cov[1, 1], rel=1e-2)


def test_point_transform_reference_point_is_used_for_angles():
    pts = np.array([[math.pi - 0.1], [-math.pi + 0.1]])
    out = point_transform(lambda x: x, pts, np.array([0.5, 0.5]), np.array([0.5, 0.5]), angle_dims=(0,))
    assert abs(out.mean[0]) == pytest.approx(math.pi)
    assert out.cov[0, 0] == pytest.approx(0.01)


MC_GAUSSIANS = {
    # a pose and a landmark 13 m apart, metre-level uncertainty: clearly nonlinear
    "moderate": (np.array([1.0, 2.0, 0.3, 12.0, 8.0]), np.diag([0.3, 0.3, 0.02, 0.4, 0.4])),
    # decimetre-level uncertainty, as in a converged filter
    "small": (np.array([1.0, 2.0, 0.3, 12.0, 8.0]), np.diag([0.01, 0.01, 0.0004, 0.01, 0.01])),
}
N_MC = 1_000_000


def monte_carlo(fn, mean, cov, seed):
    samples = fn(np.random.default_rng(seed).multivariate_normal(mean, cov, size=N_MC))
    mc_mean, mc_cov = samples.mean(axis=0), np.cov(samples.T)
    return mc_mean, mc_cov, np.sqrt(np.diag(mc_cov) / N_MC)


def normalised_cov_error(cov, mc_cov):
    """|cov_ij - mc_ij| / sqrt(mc_ii mc_jj); its Monte Carlo standard error is about sqrt(2 / N)."""
    d = np.sqrt(np.diag(mc_cov))
    return np.abs(cov - mc_cov) / np.outer(d, d)


MEAN_SE_BOUND = 4.0  # standard errors of the Monte Carlo mean
COV_BOUND = 5 * math.sqrt(2 / N_MC)


@pytest.mark.parametrize("gaussian", ["moderate", "small"])
@pytest.mark.parametrize("rule", [UnscentedTransform(), CubatureRule()], ids=["ut", "cubature"])
def test_range_bearing_moments_match_monte_carlo(rule, gaussian):
    model = RangeBearingModel()
    mean, cov = MC_GAUSSIANS[gaussian]
    cov = cov.copy()
    cov[0, 1] = cov[1, 0] = 0.3 * cov[0, 0]
    mc_mean, mc_cov, se = monte_carlo(model.predict_joint, mean, cov, seed=7)
    out = rule.transform(model.predict_joint, mean, cov, angle_dims=model.angle_dims)
    assert np.all(np.abs(out.mean - mc_mean) < MEAN_SE_BOUND * se)
    assert normalised_cov_error(out.cov, mc_cov).max() < COV_BOUND


def test_linearization_matches_monte_carlo_covariance_but_its_mean_is_biased():
    model = RangeBearingModel()
    mean, cov = MC_GAUSSIANS["moderate"]
    mc_mean, mc_cov, se = monte_carlo(model.predict_joint, mean, cov, seed=7)
    out = Linearization().transform(model.predict_joint, mean, cov, jacobian=model.jacobian_joint, angle_dims=(1,))
    assert normalised_cov_error(out.cov, mc_cov).max() < COV_BOUND
    # first order only: the range mean misses the second-order term, which 1e6 samples resolve
    assert abs(out.mean[0] - mc_mean[0]) > 10 * se[0]


@pytest.mark.parametrize("rule", [UnscentedTransform(), CubatureRule()], ids=["ut", "cubature"])
def test_inverse_model_moments_match_monte_carlo(rule):
    model = RangeBearingModel()
    pose = np.array([3.0, -1.0, 0.4])
    z, r_cov = np.array([12.0, 0.3]), np.diag([0.01, math.radians(1) ** 2])
    mc_mean, mc_cov, se = monte_carlo(lambda x: model.inverse(x, pose), z, r_cov, seed=9)
    out = rule.transform(lambda x: model.inverse(x, pose), z, r_cov)
    assert np.all(np.abs(out.mean - mc_mean) < MEAN_SE_BOUND * se)
    assert normalised_cov_error(out.cov, mc_cov).max() < COV_BOUND


def test_range_bearing_point_rules_beat_linearization_on_the_mean():
    rng = np.random.default_rng(8)
    model = RangeBearingModel()
    mean = np.array([0.0, 0.0, 0.0, 3.0, 0.0])
    cov = np.diag([0.5, 0.5, 0.0, 0.5, 0.5])
    mc = model.predict_joint(rng.multivariate_normal(mean, cov, size=1_000_000)).mean(axis=0)
    lin = Linearization().transform(model.predict_joint, mean, cov, jacobian=model.jacobian_joint)
    cub = CubatureRule().transform(model.predict_joint, mean, cov)
    assert abs(cub.mean[0] - mc[0]) < 0.5 * abs(lin.mean[0] - mc[0])


class TestSqrt:
    def test_positive_definite(self, rng):
        _, cov = random_gaussian(rng, (6,), 5)
        s, report = psd_sqrt(cov)
        np.testing.assert_allclose(s @ np.swapaxes(s, -1, -2), cov, atol=1e-12)
        assert report.repaired == 0

    def test_exactly_singular_blocks(self):
        q = np.diag([0.09, 0.0003])
        cov = np.zeros((4, 5, 5))
        cov[:, 3:, 3:] = q  # a zero pose block, as after every sampling
        s, report = psd_sqrt(cov)
        assert np.all(np.isfinite(s)) and report.repaired == 0
        np.testing.assert_allclose(s @ np.swapaxes(s, -1, -2), cov, atol=1e-15)

    def test_rank_deficient_not_block(self, rng):
        a = rng.normal(size=(5, 2))
        cov = a @ a.T  # rank 2
        s, report = psd_sqrt(cov)
        np.testing.assert_allclose(s @ s.T, cov, atol=1e-10)
        assert report.repaired == 0

    def test_zero_matrix(self):
        s, _ = psd_sqrt(np.zeros((3, 3)))
        np.testing.assert_array_equal(s, np.zeros((3, 3)))

    def test_indefinite_raises_by_default(self):
        cov = np.stack([np.eye(2), np.diag([1.0, -0.5])])
        with pytest.raises(ValueError, match=r"pose_cov.*\(1,\)"):
            psd_sqrt(cov, name="pose_cov")

    def test_indefinite_repair_reports(self):
        cov = np.stack([np.eye(2), np.diag([1.0, -0.5]), np.diag([-0.2, 2.0])])
        s, report = psd_sqrt(cov, "repair")
        assert report.repaired == 2
        assert report.most_negative == pytest.approx(-0.5)
        assert np.all(np.isfinite(s))
        np.testing.assert_allclose((s @ np.swapaxes(s, -1, -2))[1], np.diag([1.0, 0.0]))
        np.testing.assert_allclose((s @ np.swapaxes(s, -1, -2))[2], np.diag([0.0, 2.0]))

    def test_bad_input(self):
        with pytest.raises(ValueError, match="non-finite"):
            psd_sqrt(np.array([[np.nan, 0], [0, 1.0]]))
        with pytest.raises(ValueError, match="shape"):
            psd_sqrt(np.zeros((2, 3)))
        with pytest.raises(ValueError, match="policy"):
            psd_sqrt(np.eye(2), "clip")

    def test_ut_repair_counts_through_transform(self):
        cov = np.diag([1.0, 1.0, -1e-3, 1.0, 1.0])
        out = UnscentedTransform().transform(lambda x: x, np.zeros(5), cov, policy="repair")
        assert out.report.repaired == 1
        with pytest.raises(ValueError):
            UnscentedTransform().transform(lambda x: x, np.zeros(5), cov)


def test_pseudo_inverse_leaves_out_the_directions_without_spread(rng):
    a = rng.normal(size=(4, 3, 2))
    singular = a @ np.swapaxes(a, -1, -2)  # rank 2 in three dimensions
    full = singular + np.eye(3)
    both = np.stack([singular, full])  # (2, 4, 3, 3): any leading shape
    _, _, keep = psd_eigen(both)
    assert keep[0].sum(axis=-1).tolist() == [2, 2, 2, 2] and keep[1].all()
    np.testing.assert_allclose(psd_pseudo_inverse(both)[0], np.linalg.pinv(singular, hermitian=True), atol=1e-9)
    np.testing.assert_allclose(psd_pseudo_inverse(both)[1], np.linalg.inv(full), atol=1e-12)
    np.testing.assert_array_equal(psd_pseudo_inverse(np.zeros((3, 3))), np.zeros((3, 3)))  # no spread at all
