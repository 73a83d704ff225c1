"""Motion and measurement models: closed forms and analytic Jacobians against finite differences."""

import dataclasses

import numpy as np
import pytest

from agents.models import BicycleModel, RangeBearingModel, TruckModel, UnicycleModel, motion_model_for
from slam_env import bicycle_step, wrap_angle


def numerical_jacobian(fn, x, eps=1e-6, angle_rows=()):
    cols = []
    for i in range(x.shape[-1]):
        dx = np.zeros_like(x)
        dx[..., i] = eps
        diff = fn(x + dx) - fn(x - dx)
        for r in angle_rows:
            diff[..., r] = wrap_angle(diff[..., r])
        cols.append(diff / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.fixture
def poses(rng):
    p = rng.normal(size=(6, 3)) * [5, 5, 2]
    return p


@pytest.mark.parametrize(
    "model", [BicycleModel(4.0), UnicycleModel(), TruckModel()], ids=["bicycle", "unicycle", "truck"]
)
def test_motion_jacobians(model, poses, rng):
    controls = np.c_[rng.uniform(0.5, 4, 6), rng.uniform(-0.5, 0.5, 6)]
    fs, fu = model.jacobians(poses, controls, 0.1)
    np.testing.assert_allclose(
        fs, numerical_jacobian(lambda p: model.step(p, controls, 0.1), poses, angle_rows=(2,)), atol=1e-8
    )
    np.testing.assert_allclose(
        fu, numerical_jacobian(lambda u: model.step(poses, u, 0.1), controls, angle_rows=(2,)), atol=1e-8
    )


def test_bicycle_model_is_the_simulators():
    pose, u = np.array([1.0, 2.0, 0.3]), np.array([3.0, 0.2])
    np.testing.assert_array_equal(BicycleModel(4.0).step(pose, u, 0.025), bicycle_step(pose, 3.0, 0.2, 0.025, 4.0))


def test_unicycle_closed_form():
    out = UnicycleModel().step(np.array([0.0, 0.0, np.pi / 2]), np.array([2.0, 0.5]), 1.0)
    np.testing.assert_allclose(out, [0.0, 2.0, np.pi / 2 + 0.5], atol=1e-12)


def test_bicycle_rejects_bad_wheelbase():
    with pytest.raises(ValueError, match="wheelbase"):
        BicycleModel(0.0)


def test_range_bearing_closed_form_and_inverse(poses, rng):
    model = RangeBearingModel()
    z = model.predict(np.array([0.0, 0.0, np.pi / 2]), np.array([3.0, 4.0]))
    np.testing.assert_allclose(z, [5.0, np.arctan2(4, 3) - np.pi / 2])
    landmarks = rng.normal(size=(6, 2)) * 20
    np.testing.assert_allclose(model.inverse(model.predict(poses, landmarks), poses), landmarks, atol=1e-10)


def test_range_bearing_jacobians(poses, rng):
    model = RangeBearingModel()
    landmarks = poses[:, :2] + rng.normal(size=(6, 2)) * 10
    hs, hm = model.jacobians(poses, landmarks)
    np.testing.assert_allclose(
        hs, numerical_jacobian(lambda p: model.predict(p, landmarks), poses, angle_rows=(1,)), atol=1e-7
    )
    np.testing.assert_allclose(
        hm, numerical_jacobian(lambda m: model.predict(poses, m), landmarks, angle_rows=(1,)), atol=1e-7
    )
    b = np.concatenate([poses, landmarks], axis=-1)
    np.testing.assert_allclose(model.jacobian_joint(b), np.concatenate([hs, hm], axis=-1))


def test_inverse_jacobian(poses, rng):
    model = RangeBearingModel()
    z = np.c_[rng.uniform(1, 30, 6), rng.uniform(-1.5, 1.5, 6)]
    np.testing.assert_allclose(
        model.inverse_jacobian(z, poses), numerical_jacobian(lambda q: model.inverse(q, poses), z), atol=1e-7
    )


def test_truck_model_closed_form():
    # straight ahead: the laser point moves V dt along the heading
    np.testing.assert_allclose(TruckModel().step(np.zeros(3), np.array([2.0, 0.0]), 0.5), [1.0, 0.0, 0.0], atol=1e-12)
    # steering: the heading turns by dt Vc tan(G) / L with Vc = V / (1 - tan(G) H / L)
    g = 0.2
    vc = 2.0 / (1 - np.tan(g) * 0.76 / 2.83)
    out = TruckModel().step(np.zeros(3), np.array([2.0, g]), 0.1)
    assert out[2] == pytest.approx(0.1 * vc * np.tan(g) / 2.83)


def test_motion_model_for_the_log_metadata():
    assert isinstance(motion_model_for({}), BicycleModel)
    assert isinstance(motion_model_for({"motion_model": "unicycle"}), UnicycleModel)
    truck = motion_model_for({"motion_model": "truck", "truck": {"laser_x": 3.78}})
    assert isinstance(truck, TruckModel) and truck.laser_x == 3.78
    with pytest.raises(ValueError, match="motion_model"):
        motion_model_for({"motion_model": "boat"})


def test_range_bearing_noise_grows_with_the_measured_range():
    base = np.diag([0.1**2, 0.02**2])
    assert RangeBearingModel().noise_cov(base, np.array([5.0, 0.1])) is base  # constant noise: R itself
    grown = RangeBearingModel(range_noise_per_m=0.04)
    np.testing.assert_allclose(grown.noise_cov(base, np.array([5.0, 0.1])), np.diag([0.01 + 0.2**2, 0.02**2]))
    many = grown.noise_cov(base, np.array([[0.0, 0.0], [10.0, -1.0]]))
    assert many.shape == (2, 2, 2)
    np.testing.assert_allclose(many[:, 0, 0], [0.01, 0.01 + 0.4**2])
    np.testing.assert_allclose(many[:, 1, 1], [0.02**2, 0.02**2])
    assert base[0, 0] == 0.1**2  # base is not written to


def test_range_bearing_growth_is_keyword_only_and_the_bearing_index_is_not_a_field():
    with pytest.raises(TypeError, match="positional"):
        RangeBearingModel(0.1)  # type: ignore[misc]
    assert RangeBearingModel.angle_dims == (1,)
    assert [f.name for f in dataclasses.fields(RangeBearingModel)] == ["range_noise_per_m"]
