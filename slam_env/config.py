"""Frozen configuration of the vehicle, the sensor and the noise.

Every dataclass here is immutable, validates its fields on construction and
builds from a mapping with :meth:`from_dict`, which rejects unknown keys with a
``ValueError`` that names them (a misspelled key is never ignored).

Units are SI: metres [m], seconds [s], radians [rad]. The defaults are the
reference simulator's (REFERENCE.md section 1).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar, Self

import numpy as np

__all__ = [
    "NOISE_PRESETS",
    "EnvConfig",
    "NoiseConfig",
    "SensorConfig",
    "VehicleConfig",
    "resolve_noise",
]


class _Config:
    """Mix-in: construction from a mapping and field validation helpers."""

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Self:
        """Build from a mapping, rejecting keys that are not fields.

        Raises
        ------
        ValueError
            If ``values`` has a key that is not a field of the class.
        """
        if not isinstance(values, Mapping):
            raise TypeError(f"{cls.__name__}.from_dict expects a mapping, got {type(values).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown key(s) {unknown}; valid keys are {sorted(names)}")
        return cls(**values)

    @classmethod
    def coerce(cls, value: Self | Mapping[str, Any] | None, argument: str) -> Self:
        """Accept an instance, a mapping of fields, or None (the defaults)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            return cls.from_dict(value)
        raise TypeError(f"{argument} must be a {cls.__name__} or a mapping of its fields, got {type(value).__name__}")

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (JSON-serialisable)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def _check(self, name: str, *, positive: bool = False, nonnegative: bool = False) -> None:
        value = getattr(self, name)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"{type(self).__name__}.{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{type(self).__name__}.{name} must be finite, got {value!r}")
        if positive and value <= 0:
            raise ValueError(f"{type(self).__name__}.{name} must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise ValueError(f"{type(self).__name__}.{name} must be >= 0, got {value!r}")


@dataclasses.dataclass(frozen=True)
class VehicleConfig(_Config):
    """The car-like vehicle (front-wheel bicycle model).

    Attributes
    ----------
    wheelbase : float
        Distance from the reference point to the steered wheel [m].
    max_steer : float
        Largest steering angle magnitude [rad] (30 deg).
    max_steer_rate : float
        Largest steering angle rate [rad/s] (20 deg/s); the steering actuator
        follows the commanded angle at most this fast.
    max_speed : float
        Largest speed magnitude that an action may ask for [m/s].
    speed : float
        Cruise speed of the scripted waypoint controller [m/s].
    length : float
        Length of the car outline used for collisions and drawing [m]; it
        must be at least the wheelbase and overhangs both axles equally.
    width : float
        Width of the car outline [m].
    """

    wheelbase: float = 4.0
    max_steer: float = math.radians(30.0)
    max_steer_rate: float = math.radians(20.0)
    max_speed: float = 5.0
    speed: float = 3.0
    length: float = 4.5
    width: float = 2.0

    def __post_init__(self) -> None:
        for name in ("wheelbase", "max_steer", "max_steer_rate", "max_speed", "length", "width"):
            self._check(name, positive=True)
        self._check("speed", nonnegative=True)
        if self.max_steer >= math.pi / 2:
            raise ValueError(f"VehicleConfig.max_steer must be < pi/2 rad, got {self.max_steer!r}")
        if self.length < self.wheelbase:
            raise ValueError(f"VehicleConfig.length ({self.length}) must be >= wheelbase ({self.wheelbase})")
        if self.speed > self.max_speed:
            raise ValueError(f"VehicleConfig.speed ({self.speed}) must not exceed max_speed ({self.max_speed})")


@dataclasses.dataclass(frozen=True)
class SensorConfig(_Config):
    """The range-bearing sensor over point landmarks.

    Attributes
    ----------
    max_range : float
        A landmark is visible only closer than this [m].
    field_of_view : float
        Full opening angle centred on the heading [rad]; pi is the front half
        plane of the reference simulator.
    scan_every : int
        A scan is taken every this many control steps (8 steps = 0.2 s).
    detection_probability : float
        Chance that a visible landmark is detected in a scan (1: always).
    clutter_rate : float
        Mean number of false detections per scan (Poisson), uniform in area
        over the field of view inside the range; their id is -1.
    clutter_slots : int
        Observation slots reserved for false detections when ``clutter_rate``
        is positive; the Poisson count is truncated there (10 slots hold a
        rate-1 count with probability 1 - 1e-8).
    """

    max_range: float = 30.0
    field_of_view: float = math.pi
    scan_every: int = 8
    detection_probability: float = 1.0
    clutter_rate: float = 0.0
    clutter_slots: int = 10

    def __post_init__(self) -> None:
        self._check("detection_probability", nonnegative=True)
        if self.detection_probability > 1:
            raise ValueError(
                f"SensorConfig.detection_probability must be in [0, 1], got {self.detection_probability!r}"
            )
        self._check("clutter_rate", nonnegative=True)
        if isinstance(self.clutter_slots, bool) or not isinstance(self.clutter_slots, (int, np.integer)):
            raise TypeError(f"SensorConfig.clutter_slots must be an int, got {self.clutter_slots!r}")
        if self.clutter_slots < 0:
            raise ValueError(f"SensorConfig.clutter_slots must be >= 0, got {self.clutter_slots!r}")
        if self.clutter_rate > self.clutter_slots / 2:  # the Poisson count would be cut at the slots, silently
            raise ValueError(
                f"SensorConfig.clutter_rate {self.clutter_rate!r} needs more than clutter_slots={self.clutter_slots} "
                "slots (at most half the slots on average): raise clutter_slots"
            )
        self._check("max_range", positive=True)
        self._check("field_of_view", positive=True)
        if self.field_of_view > 2 * math.pi:
            raise ValueError(f"SensorConfig.field_of_view must be <= 2 pi rad, got {self.field_of_view!r}")
        if isinstance(self.scan_every, bool) or not isinstance(self.scan_every, (int, np.integer)):
            raise TypeError(f"SensorConfig.scan_every must be an int, got {self.scan_every!r}")
        if self.scan_every < 1:
            raise ValueError(f"SensorConfig.scan_every must be >= 1, got {self.scan_every!r}")


@dataclasses.dataclass(frozen=True)
class NoiseConfig(_Config):
    """Standard deviations of the control and measurement noise.

    Attributes
    ----------
    sigma_v : float
        Odometry speed noise [m/s].
    sigma_g : float
        Odometry steering angle noise [rad].
    sigma_r : float
        Range noise [m] (at zero range when ``sigma_r_per_m`` is set).
    sigma_b : float
        Bearing noise [rad].
    sigma_r_per_m : float
        Growth of the range noise with the range [m of noise per m of range]: a measurement at
        range r has range variance ``sigma_r**2 + (sigma_r_per_m * r)**2``, as a camera that
        ranges by apparent size has. 0 (the default) keeps the range noise constant.
    """

    sigma_v: float = 0.3
    sigma_g: float = math.radians(1.0)
    sigma_r: float = 0.1
    sigma_b: float = math.radians(1.0)
    sigma_r_per_m: float = 0.0

    PRESETS: ClassVar[tuple[str, ...]] = ("low", "high", "bailey")

    def __post_init__(self) -> None:
        for name in ("sigma_v", "sigma_g", "sigma_r", "sigma_b", "sigma_r_per_m"):
            self._check(name, nonnegative=True)

    @classmethod
    def preset(cls, name: str) -> NoiseConfig:
        """One of the named noise levels of REFERENCE.md section 1."""
        try:
            return NOISE_PRESETS[name]
        except (KeyError, TypeError):
            raise ValueError(f"noise preset {name!r} is unknown; valid presets are {sorted(NOISE_PRESETS)}") from None

    @property
    def control_noise_cov(self) -> np.ndarray:
        """Q = diag(sigma_v^2, sigma_g^2), shape (2, 2), [m^2/s^2, rad^2]."""
        return np.diag([self.sigma_v**2, self.sigma_g**2])

    @property
    def measurement_noise_cov(self) -> np.ndarray:
        """R = diag(sigma_r^2, sigma_b^2), shape (2, 2), [m^2, rad^2] (at zero range; see ``sigma_r_per_m``)."""
        return np.diag([self.sigma_r**2, self.sigma_b**2])

    def range_std(self, ranges: np.ndarray) -> np.ndarray:
        """The range noise's standard deviation [m] at each of ``ranges`` [m]."""
        ranges = np.asarray(ranges, dtype=np.float64)
        if self.sigma_r_per_m == 0.0:
            return np.full(ranges.shape, self.sigma_r)
        return np.sqrt(self.sigma_r**2 + (self.sigma_r_per_m * ranges) ** 2)


#: The named noise levels (sigma_v [m/s], sigma_g [rad], sigma_r [m], sigma_b [rad]): ``low`` and ``high``
#: are the seed paper's two levels; ``bailey`` is the default of Tim Bailey's FastSLAM reference code
#: (the low level with 3 deg of steering noise instead of 1 deg).
NOISE_PRESETS: dict[str, NoiseConfig] = {
    "low": NoiseConfig(0.3, math.radians(1.0), 0.1, math.radians(1.0)),
    "high": NoiseConfig(0.5, math.radians(2.0), 0.1, math.radians(6.0)),
    "bailey": NoiseConfig(0.3, math.radians(3.0), 0.1, math.radians(1.0)),
}


def resolve_noise(noise: str | NoiseConfig | Mapping[str, Any]) -> NoiseConfig:
    """Turn a preset name, a mapping of fields or a NoiseConfig into a NoiseConfig."""
    if isinstance(noise, str):
        return NoiseConfig.preset(noise)
    return NoiseConfig.coerce(noise, "noise")


@dataclasses.dataclass(frozen=True)
class EnvConfig(_Config):
    """Everything an estimator needs to know about the simulated world.

    Attributes
    ----------
    dt : float
        Control period [s] (0.025 s = 40 Hz).
    vehicle, sensor, noise
        The component configurations.
    """

    dt: float = 0.025
    vehicle: VehicleConfig = dataclasses.field(default_factory=VehicleConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    noise: NoiseConfig = dataclasses.field(default_factory=NoiseConfig)

    def __post_init__(self) -> None:
        self._check("dt", positive=True)
        for name, kind in (("vehicle", VehicleConfig), ("sensor", SensorConfig), ("noise", NoiseConfig)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"EnvConfig.{name} must be a {kind.__name__}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvConfig:
        """Build from a nested mapping (as written by :meth:`to_dict`)."""
        values = dict(values)
        unknown = sorted(set(values) - {"dt", "vehicle", "sensor", "noise"})
        if unknown:
            raise ValueError(f"EnvConfig: unknown key(s) {unknown}")
        return cls(
            dt=values.get("dt", 0.025),
            vehicle=VehicleConfig.coerce(values.get("vehicle"), "vehicle"),
            sensor=SensorConfig.coerce(values.get("sensor"), "sensor"),
            noise=NoiseConfig.coerce(values.get("noise"), "noise"),
        )

    # Shorthands that estimators read (names as in REFERENCE.md).
    @property
    def wheelbase(self) -> float:
        """Vehicle wheelbase [m]."""
        return self.vehicle.wheelbase

    @property
    def control_noise_cov(self) -> np.ndarray:
        """Q, shape (2, 2): covariance of the odometry (speed, steering) noise."""
        return self.noise.control_noise_cov

    @property
    def measurement_noise_cov(self) -> np.ndarray:
        """R, shape (2, 2): covariance of the (range, bearing) noise."""
        return self.noise.measurement_noise_cov

    @property
    def observation_slots_extra(self) -> int:
        """Slots beyond one per landmark (for false detections)."""
        return self.sensor.clutter_slots if self.sensor.clutter_rate > 0 else 0

    @property
    def max_range(self) -> float:
        """Sensor range [m]."""
        return self.sensor.max_range

    @property
    def field_of_view(self) -> float:
        """Sensor opening angle [rad]."""
        return self.sensor.field_of_view
