import math

import numpy as np
import pytest

from slam_env import EnvConfig, NoiseConfig, SensorConfig, VehicleConfig, resolve_noise


def test_defaults_are_the_reference_simulator():
    v, s = VehicleConfig(), SensorConfig()
    assert v.wheelbase == 4.0
    assert v.max_steer == pytest.approx(math.radians(30))
    assert v.max_steer_rate == pytest.approx(math.radians(20))
    assert v.speed == 3.0
    assert s.max_range == 30.0 and s.field_of_view == pytest.approx(math.pi) and s.scan_every == 8
    assert EnvConfig().dt == 0.025


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("low", (0.3, 1.0, 0.1, 1.0)),
        ("high", (0.5, 2.0, 0.1, 6.0)),
        ("bailey", (0.3, 3.0, 0.1, 1.0)),
    ],
)
def test_noise_presets(name, expected):
    n = NoiseConfig.preset(name)
    sv, sg_deg, sr, sb_deg = expected
    assert (n.sigma_v, n.sigma_r) == (sv, sr)
    assert math.degrees(n.sigma_g) == pytest.approx(sg_deg)
    assert math.degrees(n.sigma_b) == pytest.approx(sb_deg)
    np.testing.assert_allclose(n.control_noise_cov, np.diag([sv**2, math.radians(sg_deg) ** 2]))
    np.testing.assert_allclose(n.measurement_noise_cov, np.diag([sr**2, math.radians(sb_deg) ** 2]))


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        VehicleConfig().wheelbase = 3.0  # type: ignore[misc]


@pytest.mark.parametrize("kind", [VehicleConfig, SensorConfig, NoiseConfig])
def test_unknown_key_is_named(kind):
    with pytest.raises(ValueError, match="wheel_base"):
        kind.from_dict({"wheel_base": 4.0})


@pytest.mark.parametrize(
    ("kind", "field", "value"),
    [
        (NoiseConfig, "sigma_v", -0.1),
        (NoiseConfig, "sigma_b", float("nan")),
        (NoiseConfig, "sigma_r", float("inf")),
        (NoiseConfig, "sigma_r_per_m", -0.01),
        (VehicleConfig, "wheelbase", 0.0),
        (VehicleConfig, "max_steer", float("nan")),
        (SensorConfig, "max_range", -1.0),
        (SensorConfig, "scan_every", 0),
    ],
)
def test_bad_values_name_the_field(kind, field, value):
    with pytest.raises(ValueError, match=field):
        kind(**{field: value})


def test_unknown_preset_lists_the_valid_ones():
    with pytest.raises(ValueError, match="bailey"):
        resolve_noise("medium")


def test_env_config_round_trips_through_dict():
    cfg = EnvConfig(dt=0.05, noise=NoiseConfig.preset("high"), sensor=SensorConfig(max_range=20.0))
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    np.testing.assert_allclose(cfg.measurement_noise_cov, cfg.noise.measurement_noise_cov)
    assert cfg.max_range == 20.0 and cfg.wheelbase == 4.0
