"""Motion and measurement models with analytic Jacobians, vectorised over any leading axes.

Each model is a small object that the FastSLAM framework takes in. Poses are
(x [m], y [m], heading [rad]); measurements are (range [m], bearing [rad]) in
the order of :data:`slam_env.RANGE` and :data:`slam_env.BEARING`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, Protocol

import numpy as np

from slam_env.geometry import wrap_angle
from slam_env.sensor import BEARING, RANGE
from slam_env.vehicle import bicycle_step

__all__ = [
    "BEARING",
    "RANGE",
    "BicycleModel",
    "MotionModel",
    "RangeBearingModel",
    "TruckModel",
    "UnicycleModel",
    "motion_model_for",
]


def _pose_jacobian(shape: tuple[int, ...], dx_dheading: np.ndarray, dy_dheading: np.ndarray) -> np.ndarray:
    """d pose' / d pose (..., 3, 3) of a motion that moves x and y by heading-dependent amounts."""
    fs = np.zeros((*shape, 3, 3))
    fs[..., 0, 0] = fs[..., 1, 1] = fs[..., 2, 2] = 1.0
    fs[..., 0, 2] = dx_dheading
    fs[..., 1, 2] = dy_dheading
    return fs


class MotionModel(Protocol):
    """pose' = f(pose, control, dt), with the Jacobians an EKF-style rule needs."""

    @property
    def control_dim(self) -> int:
        """The number of control inputs."""
        ...

    def step(self, pose: np.ndarray, control: np.ndarray, dt: float) -> np.ndarray:
        """(..., 3), (..., c) -> (..., 3)."""
        ...

    def jacobians(self, pose: np.ndarray, control: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """d pose' / d pose (..., 3, 3) and d pose' / d control (..., 3, c)."""
        ...


@dataclasses.dataclass(frozen=True)
class BicycleModel:
    """The front-wheel bicycle model of the reference simulator.

    ``x' = x + V dt cos(G + phi)``, ``y' = y + V dt sin(G + phi)``,
    ``phi' = wrap(phi + V dt sin(G) / WB)``; control (V [m/s], G [rad]).

    Parameters
    ----------
    wheelbase : float
        WB [m].
    """

    wheelbase: float = 4.0
    control_dim: int = 2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.wheelbase) and self.wheelbase > 0):
            raise ValueError(f"BicycleModel.wheelbase must be > 0 [m], got {self.wheelbase!r}")

    def step(self, pose: np.ndarray, control: np.ndarray, dt: float) -> np.ndarray:
        """Move poses (..., 3) with controls (..., 2) over dt [s]."""
        control = np.asarray(control, dtype=np.float64)
        return bicycle_step(pose, control[..., 0], control[..., 1], dt, self.wheelbase)

    def jacobians(self, pose: np.ndarray, control: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """d pose'/d pose (..., 3, 3) and d pose'/d (V, G) (..., 3, 2)."""
        pose, control = np.asarray(pose, dtype=np.float64), np.asarray(control, dtype=np.float64)
        v, g = control[..., 0], control[..., 1]
        a = g + pose[..., 2]
        c, s = np.cos(a), np.sin(a)
        shape = np.broadcast_shapes(pose.shape[:-1], control.shape[:-1])
        fs = _pose_jacobian(shape, -v * dt * s, v * dt * c)
        fu = np.zeros((*shape, 3, 2))
        fu[..., 0, 0] = dt * c
        fu[..., 0, 1] = -v * dt * s
        fu[..., 1, 0] = dt * s
        fu[..., 1, 1] = v * dt * c
        fu[..., 2, 0] = dt * np.sin(g) / self.wheelbase
        fu[..., 2, 1] = v * dt * np.cos(g) / self.wheelbase
        return fs, fu


@dataclasses.dataclass(frozen=True)
class UnicycleModel:
    """Unicycle odometry (real robots such as UTIAS MRCLAM's).

    ``x' = x + v dt cos(phi)``, ``y' = y + v dt sin(phi)``,
    ``phi' = wrap(phi + w dt)``; control (v [m/s], w [rad/s]).
    """

    control_dim: int = 2

    def step(self, pose: np.ndarray, control: np.ndarray, dt: float) -> np.ndarray:
        """Move poses (..., 3) with controls (..., 2) over dt [s]."""
        pose, control = np.asarray(pose, dtype=np.float64), np.asarray(control, dtype=np.float64)
        v, w = control[..., 0], control[..., 1]
        out = np.empty(np.broadcast_shapes(pose.shape, (*control.shape[:-1], 3)))
        out[..., 0] = pose[..., 0] + v * dt * np.cos(pose[..., 2])
        out[..., 1] = pose[..., 1] + v * dt * np.sin(pose[..., 2])
        out[..., 2] = wrap_angle(pose[..., 2] + w * dt)
        return out

    def jacobians(self, pose: np.ndarray, control: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """d pose'/d pose (..., 3, 3) and d pose'/d (v, w) (..., 3, 2)."""
        pose, control = np.asarray(pose, dtype=np.float64), np.asarray(control, dtype=np.float64)
        v = control[..., 0]
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        shape = np.broadcast_shapes(pose.shape[:-1], control.shape[:-1])
        fs = _pose_jacobian(shape, -v * dt * s, v * dt * c)
        fu = np.zeros((*shape, 3, 2))
        fu[..., 0, 0] = dt * c
        fu[..., 1, 0] = dt * s
        fu[..., 2, 1] = dt
        return fs, fu


@dataclasses.dataclass(frozen=True)
class TruckModel:
    """The Victoria Park utility truck, laser-centred (the dataset's kinematic model).

    With ``Vc = V / (1 - tan(G) H / L)``:
    ``x' = x + dt (Vc cos(phi) - Vc / L tan(G) (a sin(phi) + b cos(phi)))``,
    ``y' = y + dt (Vc sin(phi) + Vc / L tan(G) (a cos(phi) - b sin(phi)))``,
    ``phi' = wrap(phi + dt Vc tan(G) / L)``; control (V [m/s] at the encoder, G [rad]).

    Parameters
    ----------
    wheelbase : float
        L [m] (2.83).
    encoder_offset : float
        H [m], the encoder's offset from the rear axle's centre line (0.76).
    laser_x, laser_y : float
        a, b [m], the laser's position relative to the rear axle as the dataset notes give
        it (a = 0.95, b = 0.5; published UFastSLAM code uses a = 3.78).
    """

    wheelbase: float = 2.83
    encoder_offset: float = 0.76
    laser_x: float = 0.95
    laser_y: float = 0.5
    control_dim: int = 2

    def _terms(self, pose: np.ndarray, control: np.ndarray):
        v = control[..., 0]
        tan_g = np.tan(control[..., 1])
        vc = v / (1.0 - tan_g * self.encoder_offset / self.wheelbase)
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        return v, tan_g, vc, c, s

    def step(self, pose: np.ndarray, control: np.ndarray, dt: float) -> np.ndarray:
        """Move poses (..., 3) with controls (..., 2) over dt [s]."""
        pose, control = np.asarray(pose, dtype=np.float64), np.asarray(control, dtype=np.float64)
        _, tan_g, vc, c, s = self._terms(pose, control)
        a, b, L = self.laser_x, self.laser_y, self.wheelbase
        turn = vc / L * tan_g
        return np.stack(
            [
                pose[..., 0] + dt * (vc * c - turn * (a * s + b * c)),
                pose[..., 1] + dt * (vc * s + turn * (a * c - b * s)),
                wrap_angle(pose[..., 2] + dt * turn),
            ],
            axis=-1,
        )

    def jacobians(self, pose: np.ndarray, control: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """d pose'/d pose (..., 3, 3) and d pose'/d (V, G) (..., 3, 2)."""
        pose, control = np.asarray(pose, dtype=np.float64), np.asarray(control, dtype=np.float64)
        v, tan_g, vc, c, s = self._terms(pose, control)
        a, b, L, H = self.laser_x, self.laser_y, self.wheelbase, self.encoder_offset
        turn = vc / L * tan_g
        shape = np.broadcast_shapes(pose.shape[:-1], control.shape[:-1])
        fs = _pose_jacobian(shape, dt * (-vc * s - turn * (a * c - b * s)), dt * (vc * c + turn * (-a * s - b * c)))
        # derivatives of vc and turn with respect to V and G
        denom = 1.0 - tan_g * H / L
        sec2 = 1.0 + tan_g**2
        dvc_dv = 1.0 / denom
        dvc_dg = v * (H / L) * sec2 / denom**2
        dturn_dv = dvc_dv * tan_g / L
        dturn_dg = (dvc_dg * tan_g + vc * sec2) / L
        fu = np.zeros((*shape, 3, 2))
        for j, (dvc, dturn) in enumerate(((dvc_dv, dturn_dv), (dvc_dg, dturn_dg))):
            fu[..., 0, j] = dt * (dvc * c - dturn * (a * s + b * c))
            fu[..., 1, j] = dt * (dvc * s + dturn * (a * c - b * s))
            fu[..., 2, j] = dt * dturn
        return fs, fu


@dataclasses.dataclass(frozen=True)
class RangeBearingModel:
    """Range and bearing from a pose to a point landmark, and the inverse.

    ``h(s, mu) = (sqrt(dx^2 + dy^2), wrap(atan2(dy, dx) - phi))`` with
    ``(dx, dy) = mu - (x, y)``; inverse
    ``h^-1(z, s) = (x + r cos(phi + b), y + r sin(phi + b))``.

    ``range_noise_per_m`` [m of noise per m of range] makes the noise grow with the measured
    range r: ``R(z) = R + diag((range_noise_per_m * r)^2, 0)`` (:meth:`noise_cov`), the law of
    ``slam_env.NoiseConfig.sigma_r_per_m``. Taken at the measured range, not a particle's
    predicted one, R(z) is the same for every particle and landmark a measurement is tried on.
    """

    #: Index of the bearing in a measurement (an angle output for the GWI rules); a class constant,
    #: not a field, so that ``RangeBearingModel(0.1)`` is refused instead of setting it.
    angle_dims: ClassVar[tuple[int, ...]] = (BEARING,)
    range_noise_per_m: float = dataclasses.field(default=0.0, kw_only=True)

    def __post_init__(self) -> None:
        value = self.range_noise_per_m
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"range_noise_per_m must be a number [m/m], got {value!r}")
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"range_noise_per_m must be a finite number >= 0 [m/m], got {value!r}")

    def noise_cov(self, base: np.ndarray, z: np.ndarray) -> np.ndarray:
        """R(z) for measurements ``z`` (..., 2): (..., 2, 2) from ``base`` (2, 2), the noise at zero range;
        ``base`` itself when the noise does not grow with the range (it broadcasts)."""
        if self.range_noise_per_m == 0.0:
            return base
        z = np.asarray(z, dtype=np.float64)
        out = np.array(np.broadcast_to(base, (*z.shape[:-1], 2, 2)), dtype=np.float64)
        out[..., RANGE, RANGE] += (self.range_noise_per_m * z[..., RANGE]) ** 2
        return out

    def check_measurements(self, z: np.ndarray) -> None:
        """Refuse measurements (K, 2) this model cannot have produced: a negative range."""
        negative = z[..., RANGE] < 0
        if np.any(negative):
            raise ValueError(f"ranges must be >= 0 [m], got {z[..., RANGE][negative].tolist()}")

    def predict(self, pose: np.ndarray, landmark: np.ndarray) -> np.ndarray:
        """h: poses (..., 3) and landmarks (..., 2) -> (..., 2)."""
        dx = landmark[..., 0] - pose[..., 0]
        dy = landmark[..., 1] - pose[..., 1]
        out = np.empty((*np.broadcast_shapes(pose.shape[:-1], landmark.shape[:-1]), 2))
        out[..., RANGE] = np.sqrt(dx * dx + dy * dy)  # np.hypot is several times slower here
        out[..., BEARING] = wrap_angle(np.arctan2(dy, dx) - pose[..., 2])
        return out

    def jacobians(self, pose: np.ndarray, landmark: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hs = dh/ds (..., 2, 3) and Hm = dh/dmu (..., 2, 2) (REFERENCE.md section 3)."""
        dx = landmark[..., 0] - pose[..., 0]
        dy = landmark[..., 1] - pose[..., 1]
        d2 = dx * dx + dy * dy
        d = np.sqrt(d2)
        hm = np.empty((*d.shape, 2, 2))
        hm[..., 0, 0], hm[..., 0, 1] = dx / d, dy / d
        hm[..., 1, 0], hm[..., 1, 1] = -dy / d2, dx / d2
        hs = np.empty((*d.shape, 2, 3))
        hs[..., :, :2] = -hm
        hs[..., 0, 2], hs[..., 1, 2] = 0.0, -1.0
        return hs, hm

    def predict_joint(self, b: np.ndarray) -> np.ndarray:
        """h of the stacked vector b = [s; mu] (..., 5) -> (..., 2)."""
        return self.predict(b[..., :3], b[..., 3:5])

    def jacobian_joint(self, b: np.ndarray) -> np.ndarray:
        """d h / d b = [Hs, Hm] (..., 2, 5)."""
        hs, hm = self.jacobians(b[..., :3], b[..., 3:5])
        return np.concatenate([hs, hm], axis=-1)

    def inverse(self, z: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """h^-1: measurements (..., 2) and poses (..., 3) -> landmark positions (..., 2)."""
        a = pose[..., 2] + z[..., BEARING]
        out = np.empty((*np.broadcast_shapes(z.shape[:-1], pose.shape[:-1]), 2))
        out[..., 0] = pose[..., 0] + z[..., RANGE] * np.cos(a)
        out[..., 1] = pose[..., 1] + z[..., RANGE] * np.sin(a)
        return out

    def inverse_jacobian(self, z: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """d h^-1 / d z (..., 2, 2)."""
        a = pose[..., 2] + z[..., BEARING]
        c, s, r = np.cos(a), np.sin(a), z[..., RANGE]
        jac = np.empty((*np.broadcast_shapes(z.shape[:-1], pose.shape[:-1]), 2, 2))
        jac[..., 0, 0], jac[..., 0, 1] = c, -r * s
        jac[..., 1, 0], jac[..., 1, 1] = s, r * c
        return jac


def motion_model_for(metadata: dict, wheelbase: float = 4.0) -> MotionModel:
    """The motion model a log was recorded with (``metadata["motion_model"]``, default bicycle).

    ``"bicycle"``: :class:`BicycleModel` with ``wheelbase``; ``"unicycle"``:
    :class:`UnicycleModel`; ``"truck"``: :class:`TruckModel` with the
    parameters in ``metadata["truck"]``.
    """
    kind = metadata.get("motion_model", "bicycle")
    if kind == "bicycle":
        return BicycleModel(wheelbase)
    if kind == "unicycle":
        return UnicycleModel()
    if kind == "truck":
        return TruckModel(**metadata.get("truck", {}))
    raise ValueError(f"unknown motion_model {kind!r} in the log's metadata; expected bicycle, unicycle or truck")


def measurement_noise_at(model: object, base: np.ndarray, z: np.ndarray) -> np.ndarray:
    """R(z) of a measurement ``model``: its ``noise_cov(base, z)`` (:meth:`RangeBearingModel.noise_cov`), or
    the constant ``base`` for a model without one (a plug-in's)."""
    noise_cov = getattr(model, "noise_cov", None)
    return base if noise_cov is None else noise_cov(base, z)


def noise_grows_with_range(model: object) -> bool:
    """Whether a measurement ``model``'s R depends on the measurement (``range_noise_per_m`` > 0)."""
    return bool(getattr(model, "range_noise_per_m", 0.0))
