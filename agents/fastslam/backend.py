"""Backends: the numpy reference and compiled numba kernels behind one seam.

The numpy code of the pose and landmark steps is the reference
(``backend="numpy"``). With ``backend="numba"`` each step first offers its call
to :class:`CompiledSteps`, which runs the kernel of
:mod:`agents.fastslam.kernels` when the step's rule, model and covariances
allow it and returns ``None`` otherwise; the step then runs its numpy code. So
there is one implementation of every formula in numpy, and the kernels are
checked against it (``tests/agents/test_backend.py`` runs both in lockstep).

What falls back to numpy: a rule that is neither :class:`~agents.gwi.Linearization`
nor a :class:`~agents.gwi.rules.PointRule`, a motion or measurement model the
kernels do not know (a user's own), and a batch with a covariance that is not
positive definite (the numpy square root repairs it and counts the repair).
Random numbers are always drawn by the caller with the filter's generator, in
the same order for both backends.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

from agents.gwi import Linearization
from agents.gwi.rules import CubatureRule, PointRule, UnscentedTransform
from agents.models import BicycleModel, RangeBearingModel, TruckModel, UnicycleModel

__all__ = [
    "BACKENDS",
    "PARALLEL_MIN_PARTICLES",
    "CompiledSteps",
    "compiled_steps",
    "default_backend",
    "kernel_threads",
    "numba_available",
    "set_kernel_threads",
    "warm_up",
]

#: The backends a filter can run on.
BACKENDS = ("numpy", "numba")


def numba_available() -> bool:
    """True when numba can be imported (``pip install -e ".[numba]"``)."""
    return importlib.util.find_spec("numba") is not None


def default_backend() -> str:
    """``"numba"`` when it is installed, else ``"numpy"``."""
    return "numba" if numba_available() else "numpy"


#: From this many particles on, the prediction, proposal-update and landmark-update kernels run on numba's
#: threads (when more than one is allowed): below it, starting the threads costs about what they save.
PARALLEL_MIN_PARTICLES = 256


def kernel_threads() -> int:
    """The threads the compiled kernels may use in the calling thread (1 without numba or its TBB layer)."""
    if not numba_available():
        return 1
    import numba

    from agents.fastslam.kernel_threads import PARALLEL_AVAILABLE

    return int(numba.get_num_threads()) if PARALLEL_AVAILABLE else 1


def set_kernel_threads(threads: int) -> int:
    """Let the compiled kernels of the calling thread use at most ``threads`` threads; returns the number set.

    The local executor gives each of its ``--jobs`` workers its share of the cores, and a Dask task gets
    one thread (a cluster's parallelism is its workers). Capped at numba's ``NUMBA_NUM_THREADS``.

    Raises
    ------
    ValueError
        For ``threads`` that is not an integer >= 1.
    """
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    if not numba_available():
        return 1
    import numba

    allowed = min(threads, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(allowed)
    return allowed


def _motion_code(model: Any) -> tuple[int, np.ndarray] | None:
    from agents.fastslam import kernels

    if type(model) is BicycleModel:
        return kernels.BICYCLE, np.array([model.wheelbase, 0.0, 0.0, 0.0])
    if type(model) is UnicycleModel:
        return kernels.UNICYCLE, np.zeros(4)
    if type(model) is TruckModel:
        return kernels.TRUCK, np.array([model.wheelbase, model.encoder_offset, model.laser_x, model.laser_y])
    return None


def _rule_arrays(rule: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, bool] | None:
    """(unit points (p, n), mean weights, covariance weights, symmetric, linear) of a rule in ``n`` dimensions
    (computed once, when the filter is built); None for a rule the kernels do not know, or whose weights'
    absolute sum exceeds :data:`MAX_COMPILED_STABILITY`."""
    if isinstance(rule, Linearization):
        return np.zeros((0, n)), np.zeros(0), np.zeros(0), True, True
    if isinstance(rule, PointRule):
        if rule.stability_factor(n) > MAX_COMPILED_STABILITY:
            return None
        wm, wc = rule.weights(n)
        unit = np.ascontiguousarray(rule.unit_points(n), dtype=np.float64)
        return unit, np.asarray(wm, dtype=np.float64), np.asarray(wc, dtype=np.float64), bool(rule.symmetric), False
    return None


#: A point rule whose weights sum in absolute value to more than this runs the numpy code in both backends.
#: Such weights (the scaled UT with a small alpha: about 2 x 10^4 at alpha = 0.01) amplify the rounding
#: difference of another summation order by as much, and the backends would drift apart by 1e-8 m
#: over a loop instead of staying within the lockstep tolerance of 1e-9 m.
MAX_COMPILED_STABILITY = 10.0


class CompiledSteps:
    """The numba kernels for one filter's plan and models; every method returns ``None`` where it does not apply.

    Parameters
    ----------
    plan : agents.Plan
    motion_model : MotionModel
    measurement_model : RangeBearingModel
    """

    def __init__(self, plan: Any, motion_model: Any, measurement_model: Any) -> None:
        from agents.fastslam import kernels

        self.kernels = kernels
        self.motion = _motion_code(motion_model)
        self.control_dim = int(motion_model.control_dim)
        measured = type(measurement_model) is RangeBearingModel
        n_pose_input = 3 + self.control_dim
        #: the prediction rule's point set is unchanged by permuting or negating the square root's columns
        self.axis_invariant = type(plan.proposal_prediction) in (UnscentedTransform, CubatureRule)
        self.rules = {
            "proposal_prediction": (
                _rule_arrays(plan.proposal_prediction, n_pose_input) if self.control_dim == 2 else None
            ),
            "proposal_update": _rule_arrays(plan.proposal_update, 5) if measured else None,
            "landmark_update": _rule_arrays(plan.landmark_update, 2) if measured else None,
            "landmark_init": _rule_arrays(plan.landmark_init, 2) if measured else None,
        }

    def _threads(self, poses: np.ndarray) -> int:
        """The threads a kernel over ``poses`` runs on; 1: the plain kernel (the same numbers either way)."""
        if poses.shape[0] < PARALLEL_MIN_PARTICLES:
            return 1
        threads = kernel_threads()
        if threads > 1:
            self.kernels.blas_on_one_thread()  # once per process (cached)
        return threads

    def motion_sample(
        self,
        poses: np.ndarray,
        normals: np.ndarray,
        control_sqrt: np.ndarray,
        scale: float,
        control: np.ndarray,
        dt: float,
    ) -> np.ndarray | None:
        """FastSLAM 1.0's step: each particle moved with u + scale Q^1/2 w_i (``normals`` w_i, (N, 2))."""
        if self.motion is None or self.control_dim != 2:
            return None
        return self.kernels.motion_sample(poses, normals, control_sqrt, scale, control, dt, *self.motion)

    def predict(
        self, poses: np.ndarray, covs: np.ndarray, control: np.ndarray, control_cov: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Seed Eqs. 4-5 (poses (N, 3), covs (N, 3, 3)), or None."""
        rule = self.rules["proposal_prediction"]
        if rule is None or self.motion is None:
            return None
        args = (poses, covs, control, control_cov, dt, *self.motion, *rule, self.axis_invariant)
        threads = self._threads(poses)
        kernel = self.kernels.predict_moments_parallel if threads > 1 else self.kernels.predict_moments
        out_poses, out_covs, ok = kernel(*args, threads)
        return (out_poses, out_covs) if ok else None

    def proposal_update(
        self,
        poses: np.ndarray,
        pose_covs: np.ndarray,
        means: np.ndarray,
        covs: np.ndarray,
        z: np.ndarray,
        noise: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Seed Eqs. 6-8 and Eq. 9's term (poses, pose covariances, log terms), or None."""
        rule = self.rules["proposal_update"]
        if rule is None:
            return None
        args = (
            np.ascontiguousarray(poses), np.ascontiguousarray(pose_covs), np.ascontiguousarray(means),
            np.ascontiguousarray(covs), z, noise, *rule,
        )  # fmt: skip
        threads = self._threads(poses)
        kernel = self.kernels.proposal_update_parallel if threads > 1 else self.kernels.proposal_update
        out_poses, out_covs, loglik, ok = kernel(*args, threads)
        return (out_poses, out_covs, loglik) if ok else None

    def landmark_update(
        self, poses: np.ndarray, means: np.ndarray, covs: np.ndarray, z: np.ndarray, noise: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Seed Eqs. 10-12 (means, covariances, log N(z; z_hat, P_zz)), or None."""
        rule = self.rules["landmark_update"]
        if rule is None:
            return None
        args = (np.ascontiguousarray(poses), np.ascontiguousarray(means), np.ascontiguousarray(covs), z, noise, *rule)
        threads = self._threads(poses)
        kernel = self.kernels.landmark_update_parallel if threads > 1 else self.kernels.landmark_update
        out_means, out_covs, loglik, ok = kernel(*args, threads)
        return (out_means, out_covs, loglik) if ok else None

    def landmark_init(
        self, poses: np.ndarray, z: np.ndarray, noise: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Seed Eq. 13 (means (N, 2), covariances (N, 2, 2)), or None."""
        rule = self.rules["landmark_init"]
        if rule is None:
            return None
        unit, wm, wc, _, linear = rule
        poses = np.ascontiguousarray(poses)
        out_means, out_covs, ok = self.kernels.landmark_init(poses, z, noise, unit, wm, wc, linear)
        return (out_means, out_covs) if ok else None

    def candidate_columns(
        self,
        world: np.ndarray,
        ps: Any,
        cols: np.ndarray,
        base: float,
        distance_sq: float,
        limit: float,
        window: np.ndarray | None,
        max_drift_sq: float,
    ) -> np.ndarray:
        """ML association's search window: the mask over ``cols`` of the landmarks some particle holds near
        ``world`` (the arguments as :func:`agents.fastslam.ml_kernels.candidate_columns` takes them)."""
        return self.kernels.candidate_columns(
            np.ascontiguousarray(world), np.ascontiguousarray(ps.poses), np.ascontiguousarray(ps.landmark_means),
            np.ascontiguousarray(ps.landmark_covs), np.ascontiguousarray(ps.exists), np.ascontiguousarray(ps.pose_covs),
            cols, float(base), float(distance_sq), float(limit),
            np.zeros((0, 11)) if window is None else np.ascontiguousarray(window), float(max_drift_sq),
        )  # fmt: skip

    def pose_mean(self, poses: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The weighted mean pose with the circular mean heading."""
        return self.kernels.pose_mean(poses, weights)


def compiled_steps(backend: str, plan: Any, motion_model: Any, measurement_model: Any) -> CompiledSteps | None:
    """The compiled steps for ``backend`` (None for numpy).

    Raises
    ------
    ImportError
        For ``backend="numba"`` without numba installed.
    """
    if backend == "numpy":
        return None
    if not numba_available():
        raise ImportError('backend="numba" needs numba: pip install -e ".[numba]" (or use backend="numpy")')
    if _ill_conditioned(plan):  # its rounding would amplify any other summation order: numpy throughout
        return None
    return CompiledSteps(plan, motion_model, measurement_model)


def _ill_conditioned(plan: Any) -> bool:
    """True when a point rule of ``plan`` has weights whose absolute sum exceeds :data:`MAX_COMPILED_STABILITY`
    (in the dimension of its slot). Such a rule amplifies the last-bit differences of a compiled slot anywhere in
    the step (a landmark mean feeds the proposal update), so the whole filter then runs the numpy code."""
    dims = {"proposal_prediction": 5, "proposal_update": 5, "landmark_update": 2, "landmark_init": 2}
    return any(
        isinstance(rule, PointRule) and rule.stability_factor(dims[slot]) > MAX_COMPILED_STABILITY
        for slot, rule in ((s, getattr(plan, s, None)) for s in dims)
    )


def warm_up() -> float:
    """Compile the kernels (or load them from numba's on-disk cache) and return the seconds it took.

    The first call on a machine compiles (tens of seconds); later processes load the cache. The
    experiment runner calls it once before it forks its workers, so that they inherit compiled code.
    Without numba it does nothing (0.0).
    """
    if not numba_available():
        return 0.0
    import time

    from agents.fastslam import kernels

    start = time.perf_counter()
    poses, covs = np.zeros((2, 3)), np.zeros((2, 3, 3))
    means, lm_covs = np.ones((2, 2)), np.tile(np.eye(2), (2, 1, 1))
    z, noise, params = np.array([1.0, 0.1]), 0.01 * np.eye(2), np.array([1.0, 0.0, 0.0, 0.0])
    for linear in (True, False):
        p5, p2 = (0, 0) if linear else (11, 5)
        u5, w5, u2, w2 = np.zeros((p5, 5)), np.full(p5, 1.0 / max(p5, 1)), np.zeros((p2, 2)), np.full(p2, 0.2)
        for suffix in ("", "_parallel") if kernels.PARALLEL_AVAILABLE else ("",):
            getattr(kernels, "predict_moments" + suffix)(
                poses, covs, np.ones(2), noise, 0.1, 0, params, u5, w5, w5, True, linear, True, 2
            )
            getattr(kernels, "proposal_update" + suffix)(
                poses, covs + np.eye(3), means, lm_covs, z, noise, u5, w5, w5, True, linear, 2
            )
            getattr(kernels, "landmark_update" + suffix)(poses, means, lm_covs, z, noise, u2, w2, w2, True, linear, 2)
        kernels.landmark_init(poses, z, noise, u2, w2, w2, linear)
    kernels.motion_sample(poses, np.ones((2, 2)), noise, 1.0, np.ones(2), 0.1, 0, params)
    exists, cols = np.ones((2, 2), dtype=bool), np.arange(2)
    for window in (np.zeros((0, 11)), np.zeros((2, 11))):
        kernels.candidate_columns(means, poses, np.ones((2, 2, 2)), lm_covs[:, None].repeat(2, 1), exists, covs, cols,
                                  1.0, 1.0, 4.0, window, 4.0)  # fmt: skip
    kernels.pose_mean(poses, np.full(2, 0.5))
    return time.perf_counter() - start
