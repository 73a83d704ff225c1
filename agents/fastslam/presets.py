"""The five estimators as plans of the one FastSLAM framework, and :func:`make`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from agents.fastslam.filter import FastSLAM, Plan
from agents.gwi import CubatureRule, Linearization, UnscentedTransform
from agents.models import BicycleModel, motion_model_for

__all__ = ["PRESETS", "for_log", "from_log_config", "make"]


def fastslam1_plan(**_: Any) -> Plan:
    """FastSLAM 1.0 (Montemerlo et al., AAAI 2002).

    No proposal: each particle samples its pose from the motion model with
    noisy controls; the weight is N(z; h(s_i, mu_ij), H Sigma H^T + R); EKF
    (linearization) landmark update and initialisation.
    """
    lin = Linearization()
    return Plan(None, None, lin, lin)


def fastslam2_plan(**_: Any) -> Plan:
    """FastSLAM 2.0 (Montemerlo et al., IJCAI 2003): linearization in all four slots.

    The proposal is the EKF posterior of the pose given the scan (seed Eqs. 4-8
    with J P J^T), the weight Eq. 9. Option ``exact_weight=True`` uses the
    reference code's likelihood x prior / proposal at the sampled pose.
    """
    lin = Linearization()
    return Plan(lin, lin, lin, lin)


def ufastslam_plan(ut: str | UnscentedTransform = "julier", **_: Any) -> Plan:
    """Unscented FastSLAM (Kim, Sakthivel and Chung, IEEE T-RO 2008): the UT in all four slots.

    ``ut="julier"`` (default) is the form the seed paper analyses: alpha = 1,
    beta = 0, kappa = 3 - n (a negative centre weight -2/3 in the n = 5
    proposal slots). ``ut="kim2008"`` takes the UFastSLAM paper's scaled
    parameters: beta = 2, kappa = 0, alpha = 0.002 for the vehicle slots and
    0.01 for the landmark slots. An :class:`UnscentedTransform` instance is
    used in every slot.
    """
    if isinstance(ut, UnscentedTransform):
        return Plan(ut, ut, ut, ut)
    if ut == "julier":
        rule = UnscentedTransform()
        return Plan(rule, rule, rule, rule)
    if ut == "kim2008":
        vehicle, landmark = UnscentedTransform(0.002, 2.0, 0.0), UnscentedTransform(0.01, 2.0, 0.0)
        return Plan(vehicle, vehicle, landmark, landmark)
    raise ValueError(f"ut must be 'julier', 'kim2008' or an UnscentedTransform, got {ut!r}")


def cfastslam_plan(**_: Any) -> Plan:
    """Cubature FastSLAM (Song et al., ICRA 2012): the cubature rule in all four slots."""
    cub = CubatureRule()
    return Plan(cub, cub, cub, cub)


def hybrid_plan(**_: Any) -> Plan:
    """The seed paper's FastSLAM: cubature for the proposal, the UT for the landmarks.

    Proposal prediction and update (n = 5 > 3): the cubature rule (stability
    factor 1, positive semi-definite covariance). Landmark update and
    initialisation (n = 2 < 3): the UT with kappa = 3 - n = 1, which also
    matches part of the fourth moments (seed section 3.3).
    """
    cub, ut = CubatureRule(), UnscentedTransform()
    return Plan(cub, cub, ut, ut)


#: name -> plan factory; the docstrings name each paper and its choices.
PRESETS: dict[str, Callable[..., Plan]] = {
    "fastslam1": fastslam1_plan,
    "fastslam2": fastslam2_plan,
    "ufastslam": ufastslam_plan,
    "cfastslam": cfastslam_plan,
    "hybrid": hybrid_plan,
}

_PLAN_OPTIONS = {"ufastslam": {"ut"}}
_FILTER_OPTIONS = {
    "motion_model",
    "control_noise_cov",
    "measurement_noise_cov",
    "measurement_model",
    "dt",
    "resampler",
    "resample_threshold",
    "exact_weight",
    "landmark_capacity",
    "association",
    "gate_accept",
    "gate_new",
    "revisit_drift",
    "max_revisit_drift",
    "sensor_range",
    "field_of_view",
}


def make(
    name: str,
    *,
    env: Any = None,
    n_particles: int = 100,
    seed: int | None = None,
    **options: Any,
) -> FastSLAM:
    """Build one of the five estimators.

    Parameters
    ----------
    name : {"fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid"}
    env : gymnasium.Env, optional
        A ``slam_env`` env: the motion model (bicycle with its wheelbase), dt, Q,
        R and the number of landmarks are read from ``env.unwrapped.config``.
    n_particles : int
    seed : int, optional
        Seed of the estimator's own generator.
    **options
        Without ``env``: ``motion_model``, ``control_noise_cov``,
        ``measurement_noise_cov`` and ``dt`` are required. Any preset also takes
        ``resampler``, ``resample_threshold``, ``landmark_capacity``,
        ``measurement_model``; ``fastslam2`` (and the proposal presets) take
        ``exact_weight``; ``ufastslam`` takes ``ut``. An explicit option
        overrides what ``env`` says.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones), an unknown
        option, or a missing model without ``env``.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown estimator {name!r}; valid names are {sorted(PRESETS)}")
    plan_keys = _PLAN_OPTIONS.get(name, set())
    unknown = sorted(set(options) - _FILTER_OPTIONS - plan_keys)
    if unknown:
        valid = sorted(_FILTER_OPTIONS | plan_keys)
        raise ValueError(f"unknown option(s) {unknown} for {name!r}; valid options are {valid}")
    plan = PRESETS[name](**{k: options.pop(k) for k in plan_keys if k in options})
    settings: dict[str, Any] = {}
    if env is not None:
        config = env.unwrapped.config
        settings = {
            "motion_model": BicycleModel(config.wheelbase),
            "control_noise_cov": config.control_noise_cov,
            "measurement_noise_cov": config.measurement_noise_cov,
            "dt": config.dt,
            "landmark_capacity": max(env.unwrapped.scenario.n_landmarks, 1),
            "sensor_range": config.max_range,
            "field_of_view": config.field_of_view,
        }
    settings.update(options)
    missing = [k for k in ("motion_model", "control_noise_cov", "measurement_noise_cov", "dt") if k not in settings]
    if missing:
        raise ValueError(f"make({name!r}) without env= needs {missing}")
    return FastSLAM(plan, n_particles=n_particles, seed=seed, name=name, **settings)


def from_log_config(name: str, config: Any, n_landmarks: int = 64, **kwargs: Any) -> FastSLAM:
    """:func:`make` for a :class:`slam_env.EnvConfig` (as stored in an EpisodeLog)."""
    kwargs.setdefault("motion_model", BicycleModel(config.wheelbase))
    kwargs.setdefault("control_noise_cov", np.asarray(config.control_noise_cov))
    kwargs.setdefault("measurement_noise_cov", np.asarray(config.measurement_noise_cov))
    kwargs.setdefault("dt", config.dt)
    kwargs.setdefault("landmark_capacity", max(n_landmarks, 1))
    kwargs.setdefault("sensor_range", config.max_range)
    kwargs.setdefault("field_of_view", config.field_of_view)
    return make(name, **kwargs)


def for_log(name: str, log: Any, **kwargs: Any) -> FastSLAM:
    """:func:`make` for an :class:`slam_env.EpisodeLog`: its config, its landmark count, the
    motion model it was recorded with (``log.metadata["motion_model"]``) and the estimator
    settings it recommends (``log.metadata["estimator_defaults"]``); ``kwargs`` override them."""
    kwargs.setdefault("motion_model", motion_model_for(log.metadata, log.config.wheelbase))
    for key, value in log.metadata.get("estimator_defaults", {}).items():
        kwargs.setdefault(key, value)
    return from_log_config(name, log.config, max(len(log.true_landmarks), 1), **kwargs)
