"""A smoothing reference on the same log: GTSAM's batch smoother and its causal iSAM2 run.

FastSLAM approximates the posterior over the whole path and map; a smoother
over the same factor graph is the answer it approximates. :class:`SmoothingReference`
builds that graph from the observations an estimator sees, with the filters'
own motion model, control noise and measurement noise, and known
association:

- one pose per scan (a keyframe) and one landmark per id;
- between consecutive keyframes, the odometry integrated with the motion model
  and its covariance propagated to first order,
  ``P <- F_s P F_s^T + F_u Q F_u^T`` (the filters' linearised prediction,
  REFERENCE.md section 3), as a ``BetweenFactorPose2`` whose noise is ``P``
  expressed in the end pose's body frame (GTSAM's right perturbation);
- each measurement as a ``BearingRangeFactor2D`` with noise ``R`` (``R(z)`` at its range when the
  measurement model's noise grows with the range, as the filters take it);
- a tight prior on the known initial pose.

``mode="isam2"`` is causal: after each scan iSAM2 updates the solution, and the
path holds the newest pose after every step (the keyframe's estimate at that
time, moved on by the odometry since). ``mode="batch"`` is the smoother: its
path is the Levenberg-Marquardt solution over everything observed, computed
when the path is read, with the keyframe poses moved on by the odometry between
them. Both report the incremental (iSAM2) estimate per scan, so that their maps
and NEES over time are the causal ones; the batch mode's final ``estimate()`` is
the batch solution once its path has been read.

GTSAM is an optional dependency: ``pip install -e ".[reference]"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.estimator import SLAMEstimate, check_observation
from agents.models import BEARING, RANGE, MotionModel, RangeBearingModel, measurement_noise_at

__all__ = ["MODES", "SmoothingReference"]

#: The reference's two modes.
MODES = ("isam2", "batch")

#: Variance added to the diagonal of each odometry factor's covariance [m^2, m^2, rad^2]: the
#: propagated covariance has rank 2 after one step (two control inputs) and less when the robot
#: stands still, and GTSAM's Gaussian noise model needs it positive definite. 1e-8 m^2 is a
#: standard deviation of 0.1 mm, far below any odometry noise of the logs.
ODOMETRY_FLOOR = (1e-8, 1e-8, 1e-10)

#: Standard deviations of the prior on the known initial pose [m, m, rad].
PRIOR_SIGMAS = (1e-4, 1e-4, 1e-5)


def _gtsam():
    try:
        import gtsam
    except ImportError as error:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            'the smoothing reference needs GTSAM: pip install -e ".[reference]" (or pip install gtsam)'
        ) from error
    return gtsam


def _check_cov(name: str, cov: Any, dim: int) -> np.ndarray:
    cov = np.asarray(cov, dtype=np.float64)
    if cov.shape != (dim, dim) or not np.all(np.isfinite(cov)):
        raise ValueError(f"{name} must be a finite ({dim}, {dim}) matrix, got shape {cov.shape}")
    if not np.allclose(cov, cov.T) or np.linalg.eigvalsh(cov)[0] < 0:
        raise ValueError(f"{name} must be symmetric positive semi-definite")
    return cov


def _body_rotation(heading: float) -> np.ndarray:
    """blockdiag(R(heading)^T, 1): a world-frame pose perturbation into the body frame."""
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


class SmoothingReference:
    """GTSAM's smoothing solution as an :class:`agents.Estimator` (module docstring for the graph).

    Parameters
    ----------
    motion_model : MotionModel
        The log's motion model (as the filters get it from :func:`agents.settings_for`).
    control_noise_cov : array_like, shape (c, c)
        Q, the control noise covariance per step.
    measurement_noise_cov : array_like, shape (2, 2)
        R over (range [m], bearing [rad]).
    dt : float
        Default step [s] when an observation carries no ``dt``.
    mode : {"isam2", "batch"}
        Causal newest-pose path, or the batch smoother's path.
    relinearize_threshold : float
        iSAM2's relinearisation threshold (on the update's tangent-space step).
    measurement_model : RangeBearingModel, optional
        Where R grows with the range (``range_noise_per_m``), each factor takes R at its measured
        range (:meth:`RangeBearingModel.noise_cov`); the filters' own model, from
        :func:`agents.settings_for`.

    Raises
    ------
    ValueError
        For an unknown ``mode``, a malformed covariance, a non-positive ``dt``, or (in ``update``)
        a measurement without a known landmark id: the reference needs known association.
    """

    association_mode = "known"

    def __init__(
        self,
        motion_model: MotionModel,
        control_noise_cov: Any,
        measurement_noise_cov: Any,
        dt: float,
        *,
        mode: str = "isam2",
        relinearize_threshold: float = 0.01,
        measurement_model: RangeBearingModel | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {list(MODES)}, got {mode!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite step > 0 [s], got {dt!r}")
        self.motion_model, self.dt, self.mode = motion_model, float(dt), mode
        self.control_noise_cov = _check_cov("control_noise_cov", control_noise_cov, motion_model.control_dim)
        self.measurement_noise_cov = _check_cov("measurement_noise_cov", measurement_noise_cov, 2)
        self.measurement_model = measurement_model if measurement_model is not None else RangeBearingModel()
        self.relinearize_threshold = float(relinearize_threshold)
        self._path: list[np.ndarray] = []
        self._gtsam = _gtsam()

    # -- the protocol -----------------------------------------------------------------------------
    def reset(self, initial_pose: np.ndarray, *, seed: int | None = None) -> None:
        """Start at ``initial_pose`` with an empty graph (``seed`` is unused: nothing is random)."""
        gtsam = self._gtsam
        pose = np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"initial_pose must be 3 finite numbers (x, y, heading), got {initial_pose!r}")
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.relinearize_threshold)
        params.relinearizeSkip = 1
        params.setFactorization("QR")  # the odometry floor makes the information matrix ill-conditioned for Cholesky
        self._isam = gtsam.ISAM2(params)
        self._graph = gtsam.NonlinearFactorGraph()  # every factor (the batch smoother's problem)
        self._new_graph, self._new_values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        self._noise_r = self._factor_noise(self.measurement_noise_cov)
        start = gtsam.Pose2(*pose)
        prior = gtsam.PriorFactorPose2(self._pose_key(0), start, gtsam.noiseModel.Diagonal.Sigmas(PRIOR_SIGMAS))
        self._add(prior, self._pose_key(0), start)
        self._commit()
        self._keyframe = 0
        self._keyframe_pose = pose.copy()  # the keyframe's estimate when the odometry since began
        self._odometry_pose = pose.copy()  # that estimate moved on by the odometry since
        self._odometry_jacobian = np.eye(3)  # d odometry pose / d keyframe pose
        self._odometry_cov = np.zeros((3, 3))  # covariance the odometry added, world frame
        self._landmarks: dict[int, int] = {}  # landmark id -> its row in the map
        self._steps: list[tuple[int, np.ndarray]] = [(0, np.zeros(3))]  # (keyframe, pose relative to it)
        self._path = [pose.copy()]
        self._batch: Any = None  # the batch solution, when it is current
        self._factors_solved = -1

    def observe(self, obs: Mapping[str, Any]) -> None:
        """Predict with the odometry; at a scan, add a keyframe and its measurements."""
        control, dt, scan = check_observation(obs)
        self._integrate(control, self.dt if dt is None else dt)
        if scan is not None:
            self._scan(*scan)
        self._record_step()

    def predict(self, control: np.ndarray, dt: float) -> None:
        """Integrate one odometry sample (no keyframe until the next scan)."""
        self._integrate(np.asarray(control, dtype=np.float64), float(dt))
        self._record_step()

    def update(self, landmark_ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Add a keyframe at the current pose with one bearing-range factor per measurement."""
        self._scan(np.asarray(landmark_ids, dtype=np.int64), np.asarray(ranges), np.asarray(bearings))
        self._steps[-1] = (self._keyframe, np.zeros(3))
        self._path[-1] = self._newest_pose()

    def estimate(self) -> SLAMEstimate:
        """The current solution: iSAM2's, or the batch solution once the path has been read and no
        data has come since. Covariances are the solution's marginals (pose: world frame)."""
        values = self._batch if self._batch_current() else self._isam.calculateEstimate()
        marginals = self._gtsam.Marginals(self._graph, values) if values is self._batch else self._isam
        pose = self._pose_of(values)
        pose_cov = self._pose_cov(marginals.marginalCovariance(self._pose_key(self._keyframe)), values)
        ids, means = self._map_of(values)
        covs = np.array([marginals.marginalCovariance(self._landmark_key(i)) for i in ids.tolist()]).reshape(-1, 2, 2)
        return SLAMEstimate(
            pose_mean=pose,
            pose_cov=pose_cov,
            landmark_ids=ids,
            landmark_means=means,
            landmark_covs=covs,
            particle_poses=pose[None].copy(),
            weights=np.ones(1),
        )

    def pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().pose_mean`` and ``pose_cov`` without the landmark marginals."""
        values = self._batch if self._batch_current() else self._isam.calculateEstimate()
        marginals = self._gtsam.Marginals(self._graph, values) if values is self._batch else self._isam
        cov = self._pose_cov(marginals.marginalCovariance(self._pose_key(self._keyframe)), values)
        return self._pose_of(values), cov

    def map_means(self) -> tuple[np.ndarray, np.ndarray]:
        """``estimate().landmark_ids`` and ``landmark_means``."""
        return self._map_of(self._batch if self._batch_current() else self._isam.calculateEstimate())

    @property
    def path(self) -> np.ndarray:
        """Pose after each step, (T, 3): the newest pose at that time (isam2), or the batch solution's."""
        if self.mode == "isam2" or len(self._path) == 0:
            return np.asarray(self._path).reshape(-1, 3)
        if not self._batch_current():
            self._solve_batch()
        poses = {k: self._batch.atPose2(self._pose_key(k)) for k in {k for k, _ in self._steps}}
        return np.array([self._compose(poses[k], rel) for k, rel in self._steps])

    def diagnostics(self) -> dict[str, Any]:
        """Graph size: keyframes, landmarks and factors."""
        return {"keyframes": self._keyframe + 1, "landmarks": len(self._landmarks), "factors": self._graph.size()}

    # -- the graph --------------------------------------------------------------------------------
    def _pose_key(self, k: int) -> int:
        return self._gtsam.symbol("x", k)

    def _landmark_key(self, landmark_id: int) -> int:
        return self._gtsam.symbol("l", landmark_id)

    def _add(self, factor: Any, key: int | None = None, value: Any = None) -> None:
        self._graph.add(factor)
        self._new_graph.add(factor)
        if key is not None:
            self._new_values.insert(key, value)

    def _commit(self) -> None:
        self._isam.update(self._new_graph, self._new_values)
        self._new_graph, self._new_values = self._gtsam.NonlinearFactorGraph(), self._gtsam.Values()

    def _integrate(self, control: np.ndarray, dt: float) -> None:
        """Move the odometry pose on and propagate its Jacobian and covariance (first order)."""
        f_s, f_u = self.motion_model.jacobians(self._odometry_pose, control, dt)
        self._odometry_pose = np.asarray(self.motion_model.step(self._odometry_pose, control, dt), dtype=np.float64)
        self._odometry_jacobian = f_s @ self._odometry_jacobian
        cov = f_s @ self._odometry_cov @ f_s.T + f_u @ self.control_noise_cov @ f_u.T
        self._odometry_cov = 0.5 * (cov + cov.T)

    def _scan(self, ids: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        gtsam = self._gtsam
        if np.any(ids < 0):
            raise ValueError("landmark_ids must be known (>= 0): the smoothing reference runs with known association")
        previous, k = self._pose_key(self._keyframe), self._pose_key(self._keyframe + 1)
        start, end = gtsam.Pose2(*self._keyframe_pose), gtsam.Pose2(*self._odometry_pose)
        body = _body_rotation(self._odometry_pose[2])
        cov = body @ self._odometry_cov @ body.T + np.diag(ODOMETRY_FLOOR)
        odometry = gtsam.BetweenFactorPose2(
            previous, k, start.between(end), gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov + cov.T))
        )
        self._add(odometry, k, end)
        for landmark_id, r, b in zip(ids.tolist(), ranges.tolist(), bearings.tolist(), strict=True):
            key = self._landmark_key(landmark_id)
            if landmark_id not in self._landmarks:
                a = self._odometry_pose[2] + b
                point = self._odometry_pose[:2] + r * np.array([math.cos(a), math.sin(a)])
                self._landmarks[landmark_id] = len(self._landmarks)
                self._new_values.insert(key, point)
            noise = measurement_noise_at(self.measurement_model, self.measurement_noise_cov, np.array([r, b]))
            factor_noise = self._noise_r if noise is self.measurement_noise_cov else self._factor_noise(noise)
            self._add(gtsam.BearingRangeFactor2D(k, key, gtsam.Rot2(b), r, factor_noise))
        self._commit()
        self._keyframe += 1
        keyframe = self._isam.calculateEstimate().atPose2(k)
        self._keyframe_pose = np.array([keyframe.x(), keyframe.y(), keyframe.theta()])
        self._odometry_pose = self._keyframe_pose.copy()
        self._odometry_jacobian = np.eye(3)
        self._odometry_cov = np.zeros((3, 3))

    def _factor_noise(self, cov: np.ndarray) -> Any:
        order = [BEARING, RANGE]  # GTSAM's BearingRange measures (bearing, range)
        return self._gtsam.noiseModel.Gaussian.Covariance(cov[np.ix_(order, order)])

    def _record_step(self) -> None:
        relative = self._gtsam.Pose2(*self._keyframe_pose).between(self._gtsam.Pose2(*self._odometry_pose))
        self._steps.append((self._keyframe, np.array([relative.x(), relative.y(), relative.theta()])))
        self._path.append(self._newest_pose())

    def _newest_pose(self) -> np.ndarray:
        return self._odometry_pose.copy()

    def _compose(self, keyframe: Any, relative: np.ndarray) -> np.ndarray:
        pose = keyframe.compose(self._gtsam.Pose2(*relative))
        return np.array([pose.x(), pose.y(), pose.theta()])

    def _pose_of(self, values: Any) -> np.ndarray:
        """The newest keyframe's pose in ``values`` moved on by the odometry since it."""
        relative = self._gtsam.Pose2(*self._keyframe_pose).between(self._gtsam.Pose2(*self._odometry_pose))
        return self._compose(
            values.atPose2(self._pose_key(self._keyframe)), np.array([relative.x(), relative.y(), relative.theta()])
        )

    def _pose_cov(self, keyframe_cov: np.ndarray, values: Any) -> np.ndarray:
        """World-frame covariance of the newest pose: the keyframe's marginal (body frame) rotated to the
        world and propagated through the odometry since, plus the odometry's own covariance."""
        heading = values.atPose2(self._pose_key(self._keyframe)).theta()
        world = _body_rotation(heading).T @ keyframe_cov @ _body_rotation(heading)
        cov = self._odometry_jacobian @ world @ self._odometry_jacobian.T + self._odometry_cov
        return 0.5 * (cov + cov.T)

    def _map_of(self, values: Any) -> tuple[np.ndarray, np.ndarray]:
        ids = np.array(sorted(self._landmarks), dtype=np.int64)
        means = np.array([values.atPoint2(self._landmark_key(i)) for i in ids.tolist()]).reshape(-1, 2)
        return ids, means

    def _batch_current(self) -> bool:
        return self._batch is not None and self._factors_solved == self._graph.size()

    def _solve_batch(self) -> None:
        """Levenberg-Marquardt over the whole graph, started from iSAM2's solution."""
        gtsam = self._gtsam
        params = gtsam.LevenbergMarquardtParams()
        params.setRelativeErrorTol(1e-10)
        params.setMaxIterations(100)
        optimizer = gtsam.LevenbergMarquardtOptimizer(self._graph, self._isam.calculateEstimate(), params)
        self._batch = optimizer.optimize()
        self._factors_solved = self._graph.size()
