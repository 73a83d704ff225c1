"""The five estimators as plans of the one FastSLAM framework, and :func:`make`, the one way to build them."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from agents.fastslam.filter import FastSLAM
from agents.fastslam.plan import Plan
from agents.fastslam.settings import FastSLAMSettings, settings_for
from agents.gwi import CubatureRule, Linearization, UnscentedTransform

__all__ = ["PRESETS", "build", "for_log", "make", "plan_options"]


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


def ufastslam_kim_plan(**_: Any) -> Plan:
    """UFastSLAM exactly as Kim, Sakthivel and Chung published it (IEEE T-RO 24(4), 2008).

    The pose steps draw one augmented point set of the scaled UT (alpha = 0.002, beta = 2,
    kappa = 0; Eqs. 2-7) over [pose; control noise; measurement noise] (7-D, 15 points), update it
    with the landmark mean held fixed and R inside the points (Eqs. 8-14, 16-17) and weigh by
    Eqs. 24-25 (:mod:`agents.fastslam.kim`); the landmark update and initialisation are the UT with
    alpha = 0.01, beta = 2, kappa = 0 (Eqs. 18-23). The paper resamples below N_eff = 50%: the
    study presets set ``resample_threshold=0.5``; the preset itself keeps the project's setting.
    """
    vehicle, landmark = UnscentedTransform(0.002, 2.0, 0.0), UnscentedTransform(0.01, 2.0, 0.0)
    return Plan(vehicle, vehicle, landmark, landmark, augmented=True)


def ukf_fastslam2_plan(**_: Any) -> Plan:
    """Kim et al. 2008's "UKF-aided FastSLAM 2.0" (Sec. V-A, B in Fig. 3): FastSLAM 2.0's linearised
    proposal, and their UT landmark update and initialisation (alpha = 0.01, beta = 2, kappa = 0)."""
    lin, landmark = Linearization(), UnscentedTransform(0.01, 2.0, 0.0)
    return Plan(lin, lin, landmark, landmark)


def upf_fastslam_plan(**_: Any) -> Plan:
    """Kim et al. 2008's "modified UPF-aided FastSLAM" (Sec. V-A, C in Fig. 3): their augmented unscented
    proposal and weight (:func:`ufastslam_kim_plan`), with EKF landmark steps."""
    vehicle, lin = UnscentedTransform(0.002, 2.0, 0.0), Linearization()
    return Plan(vehicle, vehicle, lin, lin, augmented=True)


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
    "ufastslam-kim": ufastslam_kim_plan,
    "ukf-fastslam2": ukf_fastslam2_plan,
    "upf-fastslam": upf_fastslam_plan,
    "cfastslam": cfastslam_plan,
    "hybrid": hybrid_plan,
}


def plan_options(name: str) -> frozenset[str]:
    """The options preset ``name``'s plan factory takes (``ut`` for ufastslam), read from its signature."""
    params = inspect.signature(PRESETS[name]).parameters.values()
    return frozenset(
        p.name
        for p in params
        if p.kind is inspect.Parameter.KEYWORD_ONLY or (p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD)
    )


def build(
    preset: str | Plan,
    settings: FastSLAMSettings,
    *,
    seed: int | None = None,
    name: str | None = None,
    **plan_kwargs: Any,
) -> FastSLAM:
    """The estimator of ``preset`` (a name of :data:`PRESETS` or a :class:`Plan`) with ``settings``.

    ``plan_kwargs`` go to the preset's plan factory (``ut`` for ufastslam); an
    option the factory does not take is a ``ValueError``.
    """
    if isinstance(preset, Plan):
        if plan_kwargs:
            raise ValueError(f"plan options {sorted(plan_kwargs)} apply to preset names, not to a Plan")
        return FastSLAM(preset, settings, seed=seed, name=name or "custom")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"unknown estimator {preset!r}; valid names are {sorted(PRESETS)} (or pass an agents.Plan)")
    unknown = sorted(set(plan_kwargs) - plan_options(preset))
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for {preset!r}")
    return FastSLAM(PRESETS[preset](**plan_kwargs), settings, seed=seed, name=name or preset)


def make(
    preset: str | Plan,
    source: Any = None,
    *,
    env: Any = None,
    n_particles: int = 100,
    seed: int | None = None,
    n_landmarks: int | None = None,
    **options: Any,
) -> FastSLAM:
    """Build one of the five estimators, or a custom :class:`Plan`.

    Parameters
    ----------
    preset : {"fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid"} or Plan
    source : gymnasium env, slam_env.EnvConfig or slam_env.EpisodeLog, optional
        Where the models, dt, Q, R, the sensor's reach and the number of
        landmarks come from (:func:`agents.fastslam.settings.settings_for`).
    env : gymnasium env, optional
        The same as ``source`` (kept for ``make(name, env=env)``).
    n_particles : int
    seed : int, optional
        Seed of the estimator's own generator.
    n_landmarks : int, optional
        Initial landmark capacity when the source does not say (an EnvConfig).
    **options
        Any field of :class:`FastSLAMSettings` (``association``, ``gate_new``,
        ``exact_weight``, ``motion_model``, ...), overriding the source, and the
        preset's plan options (``ut`` for ufastslam). Without a source,
        ``motion_model``, ``control_noise_cov``, ``measurement_noise_cov`` and
        ``dt`` are required.

    Raises
    ------
    ValueError
        For an unknown name or option (the message lists the valid ones), or
        a missing model without a source.
    """
    if source is not None and env is not None:
        raise ValueError("pass the world as source= or env=, not both")
    if isinstance(preset, str) and preset not in PRESETS:
        raise ValueError(f"unknown estimator {preset!r}; valid names are {sorted(PRESETS)} (or pass an agents.Plan)")
    plan_keys = plan_options(preset) if isinstance(preset, str) else frozenset()
    plan_kwargs = {k: options.pop(k) for k in plan_keys if k in options}
    unknown = sorted(set(options) - set(FastSLAMSettings.field_names()))
    if unknown:
        valid = sorted(set(FastSLAMSettings.field_names()) - {"n_particles"} | plan_keys)
        raise ValueError(f"unknown option(s) {unknown} for {preset!r}; valid options are {valid}")
    settings = settings_for(
        source if source is not None else env, n_landmarks=n_landmarks, n_particles=n_particles, **options
    )
    return build(preset, settings, seed=seed, **plan_kwargs)


def for_log(preset: str | Plan, log: Any, **kwargs: Any) -> FastSLAM:
    """:func:`make` for an :class:`slam_env.EpisodeLog`: its config, landmark count, motion model
    (``log.metadata["motion_model"]``) and, for a dataset, the recommended settings; ``kwargs`` override them."""
    return make(preset, log, **kwargs)
