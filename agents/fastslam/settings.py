"""The one construction route: :class:`FastSLAMSettings`, made from an env, an ``EnvConfig`` or a log.

:func:`settings_for` reads what the world says (motion model, dt, Q, R, the
number of landmarks, the sensor's reach, and for a dataset the settings
:data:`DATASET_SETTINGS` recommends for it) and applies the caller's
overrides, which are validated against the settings' own fields. Every way of
building an estimator (``agents.make``, ``agents.for_log``, both commands,
plug-in construction) goes through it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

from agents.fastslam.association import ASSOCIATIONS
from agents.fastslam.backend import BACKENDS, default_backend
from agents.fastslam.dataset_settings import DATASET_SETTINGS
from agents.fastslam.resampling import RESAMPLERS
from agents.models import MotionModel, RangeBearingModel, motion_model_for

__all__ = ["DATASET_SETTINGS", "FastSLAMSettings", "defaults_digest", "settings_for"]

Matrix = tuple[tuple[float, ...], ...]


def _matrix(value: Any, name: str) -> Matrix:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T):
        raise ValueError(f"{name} must be finite and symmetric")
    if np.linalg.eigvalsh(arr).min() < -1e-12 * max(1.0, np.abs(arr).max()):
        raise ValueError(f"{name} must be positive semi-definite")
    return tuple(tuple(float(x) for x in row) for row in arr)


def _boolean(value: Any, name: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {value!r}")


def _number(value: Any, name: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    return float(value)


@dataclasses.dataclass(frozen=True)
class FastSLAMSettings:
    """Everything a FastSLAM estimator is configured with, apart from its plan and seed.

    Attributes
    ----------
    motion_model : MotionModel
        f(pose, control, dt) with Jacobians.
    control_noise_cov : tuple of tuples, shape (c, c)
        Q, the odometry noise covariance over one step of ``dt``.
    measurement_noise_cov : tuple of tuples, shape (2, 2)
        R, the (range [m], bearing [rad]) noise covariance; positive definite.
    dt : float
        Nominal control period [s] (an observation's ``dt`` overrides it).
    n_particles : int
        N.
    measurement_model : RangeBearingModel
    resampler : {"systematic", "stratified"}
    resample_threshold : float
        Resample when N_eff < resample_threshold * N (0.75; UFastSLAM uses 0.5).
    exact_weight : bool
        FastSLAM 2.0's reference-code weight (likelihood x prior / proposal at
        the sample) instead of Eq. 9; proposal presets, known association.
    landmark_capacity : int
        Initial landmark slots per particle (grows by doubling).
    association : {"known", "ml", "jcbb"}
        Known ids, per-particle maximum likelihood, or joint compatibility branch and bound (ids ignored).
    gate_accept, gate_new : float
        ML gates on the squared Mahalanobis distance (chi-square, 2 degrees of
        freedom: 9.21 is 99%, 18.4 is 99.99%): below ``gate_accept`` an update,
        above ``gate_new`` a new landmark, between them a discard.
    revisit_drift : bool
        ML association with a proposal: widen the gates by the dead-reckoning
        drift since a landmark's last match (:class:`agents.fastslam.drift.RevisitDrift`).
    max_revisit_drift : float
        Cap on that drift's position standard deviation [m] (np.inf lifts it).
    revisit_inflation : bool
        ML association with the revisit drift: a particle that re-observes a
        landmark adds that landmark's drift to its pose covariance before the
        proposal update (the largest of a scan's, once), so that on a loop
        closure the update and its weight (Eq. 9) see the drift the gate allowed
        (:class:`agents.fastslam.ml.MaximumLikelihoodAssociation`). Not for
        JCBB; without a proposal (FastSLAM 1.0) there is no drift. It kept
        every 10-lap simulated run on track, but made both bundled real logs
        worse, and :data:`DATASET_SETTINGS` turns it off for them: measure it
        on a real log before trusting it there.
    confirm_revisit : bool
        With ``revisit_inflation``: a match that only the revisit drift lets
        through ``gate_accept`` is discarded unless the same landmark had one in
        the previous scan, so that one false detection near an old landmark does
        not pull the pose. With clutter, on paper41's scenario seeds 10-19, it
        lowered ML's path error by 0.145 m (SE 0.044; README, "Unknown data
        association and real data").
    sensor_range, field_of_view : float
        Sensor reach [m] and field of view [rad] for the existence counters.
    keep_after : float
        ML association: a landmark whose existence counter has reached this
        value is established and never removed (occlusion and a detector's
        misses on a real log would otherwise delete it); ``inf``: every
        landmark can be removed.
    miss_penalty : float
        ML association: what a scan that misses a landmark it expected in
        view takes off the landmark's existence counter (a match adds 1). 1
        suits a sensor that detects what is in view. With detection
        probability p_D per scan, a real landmark's counter drifts by
        p_D - (1 - p_D) * miss_penalty per scan in view, so it must stay below
        p_D / (1 - p_D) for real landmarks to survive (UTIAS MRCLAM's cameras:
        p_D 0.28-0.37 against the ground truth, ``benchmarks/bench_utias.py``).
    sample_association : bool
        ML association: each particle draws its landmark (or a new one) with
        probability proportional to the likelihood and is weighted by the sum
        of the likelihoods (data association sampling), instead of taking the
        most likely (:class:`agents.fastslam.ml.MaximumLikelihoodAssociation`).
        :data:`DATASET_SETTINGS` turns it on for UTIAS MRCLAM logs under ML association.
    nearest_first : bool
        ML and JCBB association: take each scan's measurements in order of
        increasing range instead of the order they came in. A scan's
        measurements update the pose one after another and each landmark
        takes one measurement per scan, so the order decides which
        measurement claims a landmark and which pose the later ones are
        associated from; a near measurement's noise is the smallest where
        the noise grows with the range. On UTIAS MRCLAM it made no
        difference beyond the seeds' spread (the note on :data:`DATASET_SETTINGS`).
    mutual_exclusion : bool
        ML association: each landmark takes at most one measurement per scan.
        False lets it take several, as a particle that maps a cluster of close
        landmarks as fewer landmarks needs (JCBB's joint test keeps it); on
        UTIAS MRCLAM it lowers the mean ATE and raises the map OSPA, which ``member_map`` wins back (README);
        :data:`DATASET_SETTINGS` turns it off, with ``member_map=20``, for those logs under ML association.
    member_map : int
        ML and JCBB association: with a positive count, the map estimate is a
        member map instead of the particles' own: a FastSLAM 1.0 particle set
        of this size that follows the filter's pose estimate after each scan
        and associates with mutual exclusion (:mod:`agents.fastslam.member_map`).
        It leaves the particles' paths as they are, so it pairs with
        ``mutual_exclusion=False``, whose merged maps it replaces. 0: off (20 for UTIAS MRCLAM
        logs under ML association, :data:`DATASET_SETTINGS`).
    report_after : int
        ML and JCBB association: the map estimate reports a landmark once its
        existence counter has reached this value (0: every landmark held). The
        default, 3, is a confirmation count: a landmark that false detections
        started and a scan has not yet expected in view counts only after two
        more matches than misses. It changes what is reported, not the filter;
        on the association benchmark's clutter runs the spurious landmarks fell
        from 2.04 to 0.95 per run (``association_100_pairs.json``).
    report_detection_share : float
        ML association: the map estimate leaves out a landmark matched in fewer
        than this share of the scans that matched it or missed it in view (0:
        none is left out). It changes what is reported, not the filter. A real
        landmark is matched in about the sensor's detection probability of
        those scans, so the share belongs below it.
    divergence_window : int
        ML association: the run is flagged as diverged when, over this many
        consecutive scans, more than ``divergence_fraction`` of the
        measurements that had a mapped landmark nearby failed the gates, or
        the mean NIS of the re-observed measurements exceeded
        ``divergence_nis`` (:class:`agents.fastslam.divergence.DivergenceGuard`).
    divergence_fraction : float
        0.45, from measured shares: healthy runs stayed at or below 0.37 (Victoria Park, whole log) and
        0.34 (paper41, high noise, clutter); the two ML runs of ``benchmarks/bench_long_runs.py`` that
        drifted 48-60 m over 10 laps without ``revisit_inflation`` reached 0.47 and 0.51; a sensor
        turned by 90 degrees mid-run, 0.9. A heuristic with a narrow margin: read the flag as a warning.
    divergence_nis : float
        200, from measured 50-scan means of the NIS (2 for a consistent filter): at most 10.5 in the
        healthy 10-lap paper41 runs (high noise, ``gate_accept`` 9.21 or 13.8), 50.6 in the 100 ML
        runs of ``benchmarks/bench_association.py`` and 9.3 on Victoria Park, 250-362
        in the 10-lap ML runs that drifted 50-75 m without ``revisit_inflation``;
        21-640 on UTIAS MRCLAM, whose ML maps merge landmarks. ``inf`` turns it
        off and saves the NIS's cost (3.83 s against 4.16 s for a two-lap paper41 hybrid ML run).
    backend : {"numba", "numpy"}
        Where the slots' arithmetic runs: compiled kernels (the default when
        numba is installed) or the numpy reference; both draw the same random
        numbers in the same order (:mod:`agents.fastslam.backend`).
    record_nis : bool
        Record each scan's NIS in ``diagnostics()["nis"]`` (:meth:`agents.fastslam.FastSLAM._scan_nis`); off by
        default because it costs a batched linearisation per scan. The experiment commands turn it on.
    keep_lineage : bool
        Keep every particle's pose after each step and the resamplings, for
        :meth:`agents.fastslam.FastSLAM.lineage_path` (:mod:`agents.fastslam.lineage`;
        24 bytes per particle and step, so off by default).
    """

    motion_model: MotionModel
    control_noise_cov: Matrix
    measurement_noise_cov: Matrix
    dt: float
    n_particles: int = 100
    measurement_model: RangeBearingModel = dataclasses.field(default_factory=RangeBearingModel)
    resampler: str = "systematic"
    resample_threshold: float = 0.75
    exact_weight: bool = False
    landmark_capacity: int = 64
    association: str = "known"
    gate_accept: float = 9.21
    gate_new: float = 18.4
    revisit_drift: bool = True
    max_revisit_drift: float = 2.0
    revisit_inflation: bool = True
    confirm_revisit: bool = True
    sensor_range: float = math.inf
    field_of_view: float = 2 * math.pi
    keep_after: float = math.inf
    miss_penalty: float = 1.0
    sample_association: bool = False
    nearest_first: bool = False
    mutual_exclusion: bool = True
    member_map: int = 0
    report_after: int = 3
    report_detection_share: float = 0.0
    divergence_window: int = 50
    divergence_fraction: float = 0.45
    divergence_nis: float = 200.0
    backend: str = dataclasses.field(default_factory=default_backend)
    record_nis: bool = False
    keep_lineage: bool = False

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        least_ints = (("n_particles", 1), ("landmark_capacity", 1), ("report_after", 0), ("divergence_window", 1),
                      ("member_map", 0))  # fmt: skip
        for name, least in least_ints:
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise TypeError(f"{name} must be an int, got {value!r}")
            if value < least:
                raise ValueError(f"{name} must be >= {least}, got {value}")
            put(name, int(value))
        if not callable(getattr(self.motion_model, "step", None)) or not hasattr(self.motion_model, "control_dim"):
            raise TypeError(
                f"motion_model must be a MotionModel (step, jacobians, control_dim), got {self.motion_model!r}"
            )
        put("control_noise_cov", _matrix(self.control_noise_cov, "control_noise_cov"))
        if len(self.control_noise_cov) != self.motion_model.control_dim:
            raise ValueError(
                f"control_noise_cov must have shape ({self.motion_model.control_dim}, {self.motion_model.control_dim}) "
                f"for {type(self.motion_model).__name__}, got {np.shape(self.control_noise_cov)}"
            )
        put("measurement_noise_cov", _matrix(self.measurement_noise_cov, "measurement_noise_cov"))
        if len(self.measurement_noise_cov) != 2:
            raise ValueError(
                f"measurement_noise_cov must have shape (2, 2), got {np.shape(self.measurement_noise_cov)}"
            )
        if np.linalg.eigvalsh(np.asarray(self.measurement_noise_cov)).min() <= 0:
            raise ValueError("measurement_noise_cov must be positive definite (every sigma > 0)")
        for name in (
            "dt",
            "resample_threshold",
            "gate_accept",
            "gate_new",
            "max_revisit_drift",
            "sensor_range",
            "field_of_view",
            "keep_after",
            "miss_penalty",
            "report_detection_share",
            "divergence_fraction",
            "divergence_nis",
        ):
            put(name, _number(getattr(self, name), name))
        for field in dataclasses.fields(self):  # every switch, so that a new one is checked too
            if field.type in ("bool", bool):
                put(field.name, _boolean(getattr(self, field.name), field.name))
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive duration [s], got {self.dt!r}")
        if self.resampler not in RESAMPLERS:
            raise ValueError(f"resampler must be one of {sorted(RESAMPLERS)}, got {self.resampler!r}")
        if not 0.0 <= self.resample_threshold <= 1.0:
            raise ValueError(f"resample_threshold must be in [0, 1] (a fraction of N), got {self.resample_threshold!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {self.backend!r}")
        if self.association not in ASSOCIATIONS:
            raise ValueError(f"association must be one of {sorted(ASSOCIATIONS)}, got {self.association!r}")
        if not 0 < self.gate_accept <= self.gate_new:
            raise ValueError(
                f"gates must satisfy 0 < gate_accept <= gate_new, got {self.gate_accept!r}, {self.gate_new!r}"
            )
        if not self.max_revisit_drift > 0:  # also rejects NaN; np.inf lifts the cap
            raise ValueError(f"max_revisit_drift must be a positive distance [m], got {self.max_revisit_drift!r}")
        if not self.keep_after >= 1:
            raise ValueError(f"keep_after must be >= 1 (or inf), got {self.keep_after!r}")
        if not (math.isfinite(self.miss_penalty) and self.miss_penalty >= 0):
            raise ValueError(f"miss_penalty must be a finite number >= 0, got {self.miss_penalty!r}")
        if not 0.0 <= self.report_detection_share <= 1.0:  # also rejects NaN
            raise ValueError(
                f"report_detection_share must be in [0, 1] (a share of scans), got {self.report_detection_share!r}"
            )
        for name, ml_only in (("sample_association", True), ("mutual_exclusion", False)):  # known ids ignore them
            if getattr(self, name) == ml_only and self.association == "jcbb":
                raise ValueError(f"{name}={ml_only} is ML association's and needs association='ml' or 'known' "
                                 "(JCBB decides a scan jointly), got association='jcbb'")  # fmt: skip
        if self.member_map and self.association == "known":
            raise ValueError("member_map builds a map under estimated association and needs association='ml' or "
                             f"'jcbb', got association='known' (member_map={self.member_map})")  # fmt: skip
        if not self.divergence_nis > 0:  # also rejects NaN; np.inf turns the NIS test off
            raise ValueError(f"divergence_nis must be a positive NIS (or inf), got {self.divergence_nis!r}")
        if not 0.0 < self.divergence_fraction <= 1.0:
            raise ValueError(f"divergence_fraction must be in (0, 1], got {self.divergence_fraction!r}")
        if not self.sensor_range > 0 or not self.field_of_view > 0:
            raise ValueError(
                f"sensor_range and field_of_view must be > 0, got {self.sensor_range!r}, {self.field_of_view!r}"
            )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names an override may use."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **overrides: Any) -> FastSLAMSettings:
        """A copy with ``overrides``; an unknown name is a ``ValueError`` that lists the valid ones."""
        unknown = sorted(set(overrides) - set(self.field_names()))
        if unknown:
            raise ValueError(f"unknown setting(s) {unknown}; valid settings are {sorted(self.field_names())}")
        return dataclasses.replace(self, **overrides)


def _world(source: Any) -> tuple[Any, dict, int | None]:
    """(EnvConfig, log metadata, number of landmarks) of an env, an EnvConfig or an EpisodeLog."""
    if hasattr(source, "unwrapped") and hasattr(source.unwrapped, "config"):  # a gymnasium env
        env = source.unwrapped
        return env.config, {}, int(env.scenario.n_landmarks)
    if hasattr(source, "true_landmarks") and hasattr(source, "config"):  # an EpisodeLog
        return source.config, dict(source.metadata), len(source.true_landmarks)
    if hasattr(source, "control_noise_cov") and hasattr(source, "measurement_noise_cov"):  # an EnvConfig
        return source, {}, None
    raise TypeError(
        f"source must be a slam_env env, a slam_env.EnvConfig or a slam_env.EpisodeLog, got {type(source).__name__}"
    )


def settings_for(source: Any = None, *, n_landmarks: int | None = None, **overrides: Any) -> FastSLAMSettings:
    """The settings of an estimator for ``source``, with ``overrides``.

    Parameters
    ----------
    source : gymnasium env, slam_env.EnvConfig, slam_env.EpisodeLog or None
        What the world says: the motion model (the log's
        ``metadata["motion_model"]``, a bicycle with the config's wheelbase
        otherwise), ``dt``, Q, R, the sensor's range and field of view, the
        landmark capacity (the number of landmarks), and for a log of a
        dataset the settings :data:`DATASET_SETTINGS` gives for it and the
        association. None: the overrides
        must give ``motion_model``, ``control_noise_cov``,
        ``measurement_noise_cov`` and ``dt``.
    n_landmarks : int, optional
        The landmark capacity to start with when ``source`` does not say
        (an ``EnvConfig``).
    **overrides
        Any field of :class:`FastSLAMSettings`; they win over the source.

    Raises
    ------
    ValueError
        For an unknown setting (the message lists the valid ones), a missing
        model without a source, or an invalid value; ``TypeError`` for a value
        of the wrong type or an unknown source.
    """
    unknown = sorted(set(overrides) - set(FastSLAMSettings.field_names()))
    if unknown:
        raise ValueError(f"unknown setting(s) {unknown}; valid settings are {sorted(FastSLAMSettings.field_names())}")
    values: dict[str, Any] = {}
    if source is not None:
        config, metadata, landmarks = _world(source)
        landmarks = landmarks if landmarks is not None else n_landmarks
        values = {
            "motion_model": motion_model_for(metadata, config.wheelbase),
            "control_noise_cov": config.control_noise_cov,
            "measurement_noise_cov": config.measurement_noise_cov,
            "measurement_model": RangeBearingModel(range_noise_per_m=config.noise.sigma_r_per_m),
            "dt": config.dt,
            "sensor_range": config.max_range,
            "field_of_view": config.field_of_view,
        }
        if landmarks is not None:
            values["landmark_capacity"] = max(int(landmarks), 1)
        recommended = DATASET_SETTINGS.get(metadata.get("source", ""), {})
        association = overrides.get("association", FastSLAMSettings.association)
        values.update({**recommended.get("any", {}), **recommended.get(association, {})})
    elif n_landmarks is not None:
        values["landmark_capacity"] = max(int(n_landmarks), 1)
    values.update(overrides)
    missing = [k for k in ("motion_model", "control_noise_cov", "measurement_noise_cov", "dt") if k not in values]
    if missing:
        raise ValueError(f"without a source (env, EnvConfig or EpisodeLog) the settings need {missing}")
    return FastSLAMSettings(**values)


def defaults_digest() -> str:
    """A 16-hex digest of every setting's default and of :data:`DATASET_SETTINGS`.

    The experiment store's identity carries it, so that a results folder written under other defaults
    (a recommendation changed since) is refused instead of resumed. ``backend`` is left out: its
    default follows what is installed, and the store records the arithmetic apart.
    """
    defaults = {}
    for f in dataclasses.fields(FastSLAMSettings):
        if f.name == "backend":
            continue
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = repr(f.default)
        elif callable(f.default_factory):
            defaults[f.name] = repr(f.default_factory())
    text = json.dumps({"defaults": defaults, "datasets": DATASET_SETTINGS}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
