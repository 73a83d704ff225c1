"""Command-line pieces the commands share: the log, agent and executor options and ``--option KEY=VALUE``."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from agents.experiment.plugins import BASELINES, probe_log, resolve_agent
from agents.experiment.spec import NOISE_FIELDS, DatasetLogs, ExperimentSpec, SimulatedLogs
from agents.fastslam import PRESETS, FastSLAMSettings, for_log
from agents.fastslam.presets import plan_options

if TYPE_CHECKING:
    from agents.experiment.executor import Executor

__all__ = [
    "add_estimator_arguments",
    "add_executor_arguments",
    "add_log_arguments",
    "executor_from_arguments",
    "parse_option",
    "spec_from_arguments",
]

#: Settings that have their own flags, so ``--option`` may not set them.
_OWN_FLAGS = {"n_particles": "--particles", "association": "--association"}


def parse_option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as a boolean (true/false), an integer, a float (inf too) or a string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ValueError(f"--option takes KEY=VALUE, got {text!r}")
    value: Any
    low = raw.strip().lower()
    if low in ("true", "false"):
        value = low == "true"
    else:
        try:
            value = int(raw)
        except ValueError:
            try:
                value = float(raw)
            except ValueError:
                value = raw
    if isinstance(value, float) and math.isnan(value):
        raise ValueError(f"--option {key}: NaN is not a value")
    return key, value


def add_log_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that choose the logs: a simulated scenario, or a dataset."""
    parser.add_argument(
        "--dataset",
        choices=["sim", "utias", "victoria"],
        default="sim",
        help="sim (default) simulates --scenario; utias / victoria replay the dataset at --path",
    )
    parser.add_argument("--path", help="dataset folder (utias: a MRCLAM_DatasetN folder)")
    parser.add_argument("--scenario", default="paper41", help="built-in scenario name or JSON file (paper41)")
    parser.add_argument("--loops", type=int, default=1, help="laps of the route per simulated run (1)")
    parser.add_argument(
        "--hide-ids", action="store_true", help="simulate without landmark ids (implies --association ml)"
    )
    parser.add_argument("--clutter", type=float, default=0.0, help="simulated false detections per scan (0)")
    parser.add_argument("--duration", type=float, default=None, help="datasets: use the first S seconds of each log")
    parser.add_argument("--max-range", type=float, default=None,
                        help="drop detections beyond M m (victoria: 30; utias: 9, all)")  # fmt: skip
    parser.add_argument("--truck", action="append", default=[], metavar="KEY=VALUE",
                        help="victoria: truck geometry [m], repeatable: wheelbase, encoder_offset, laser_x (3.78), "
                        "laser_y (0.5)")  # fmt: skip
    parser.add_argument("--odometry-scale", type=float, nargs=2, default=None, metavar=("V", "W"),
                        help="utias: factors on the logged speed and turn rate (a wheel calibration; "
                        "Dataset 6's motion capture gives about 0.94 0.95)")  # fmt: skip
    parser.add_argument("--odometry-curvature", type=float, default=None, metavar="K",
                        help="utias: a curvature bias [rad/m] added to the turn rate per metre driven "
                        "(unequal wheels; Dataset 6's motion capture gives about -0.04)")  # fmt: skip
    parser.add_argument("--log-noise", action="append", default=[], metavar="KEY=VALUE",
                        help="datasets: the filters' noise, repeatable: sigma_v [m/s], sigma_g [rad], sigma_r [m], "
                        "sigma_b [rad], sigma_r_per_m [m/m]")  # fmt: skip


def add_estimator_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the agents: association, particles, seeds and settings overrides."""
    parser.add_argument(
        "--association",
        choices=["known", "ml", "jcbb"],
        default=None,
        help="data association of the built-in agents (default: ml for victoria and --hide-ids, known otherwise)",
    )
    parser.add_argument("--particles", type=int, default=None, help="particles per estimator (100)")
    settings = sorted(set(FastSLAMSettings.field_names()) - set(_OWN_FLAGS) - {"motion_model", "measurement_model"})
    parser.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a setting of every built-in FastSLAM agent, repeatable: "
        + ", ".join(settings)
        + "; or a preset's plan option (ufastslam: ut=julier|kim2008). Example: --option exact_weight=true",
    )


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the tasks run: local worker processes (``--jobs``, ``--run-timeout``) or a Dask cluster."""
    from agents.experiment.executor import DEFAULT_RUN_TIMEOUT_S

    cores = os.cpu_count() or 1
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help="local worker processes (default) or a Dask cluster (the dask extra)")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=cores, help="local: parallel processes (all cores)")
    parser.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S,
                        help=f"local: seconds one task may take before it is stopped and recorded as failed "
                        f"({DEFAULT_RUN_TIMEOUT_S:g})")  # fmt: skip
    parser.add_argument("--scheduler", help="dask: the scheduler's address; without it a LocalCluster runs here")
    parser.add_argument("--workers", type=int, default=cores,
                        help="dask without --scheduler: worker processes of the LocalCluster (all cores)")  # fmt: skip


def add_store_arguments(parser: argparse.ArgumentParser) -> None:
    """What a resumed experiment does with the run store's folder (:mod:`agents.experiment.store`)."""
    parser.add_argument("--force-resume", action="store_true",
                        help="take over an --out folder whose config.json is unreadable or differs (foreign run "
                             "files are recomputed)")  # fmt: skip
    parser.add_argument("--retry-failed", action="store_true",
                        help="compute again the finished tasks with a failed run (their files are kept in "
                             "OUT/runs/.failed/)")  # fmt: skip


def executor_from_arguments(args: argparse.Namespace) -> Executor:
    """The executor the options of :func:`add_executor_arguments` ask for.

    Raises
    ------
    ValueError
        For ``--jobs`` or ``--workers`` below 1, a non-positive ``--run-timeout``, or ``--scheduler``
        without ``--executor dask``; ``ImportError`` for Dask without the extra.
    """
    from agents.experiment.executor import DaskExecutor, LocalProcesses

    if args.jobs < 1 or args.workers < 1:
        raise ValueError(f"--jobs and --workers must be >= 1, got {args.jobs} and {args.workers}")
    if not args.run_timeout > 0:
        raise ValueError(f"--run-timeout must be a positive number of seconds, got {args.run_timeout}")
    if args.executor == "dask":
        return DaskExecutor(args.scheduler, n_workers=args.workers)
    if args.scheduler is not None:
        raise ValueError("--scheduler applies to --executor dask")
    return LocalProcesses(args.jobs, args.run_timeout)


def agent_names() -> str:
    """The agents both commands accept, for --help."""
    return f"built-in {sorted(PRESETS)}, baselines {sorted(BASELINES)}, or module:Class / path.py:Class plug-ins"


def spec_from_arguments(
    args: argparse.Namespace,
    agents: Sequence[str],
    *,
    noise: Sequence[str],
    runs: int,
    first: int,
    particles: int,
    estimator_seed: int | None = None,
) -> ExperimentSpec:
    """The experiment the options describe; every option error is a ``ValueError`` naming the option."""
    if args.dataset == "sim":
        given = [f for f, v in (("--duration", args.duration), ("--max-range", args.max_range), ("--truck", args.truck),
                                ("--log-noise", args.log_noise), ("--odometry-scale", args.odometry_scale),
                                ("--odometry-curvature", args.odometry_curvature is not None))
                 if v]  # fmt: skip
        if given:
            raise ValueError(f"{given} apply to --dataset utias / victoria")
        logs: SimulatedLogs | DatasetLogs = SimulatedLogs(
            scenario=args.scenario,
            noise=tuple(noise),
            runs=runs,
            first_seed=first,
            loops=args.loops,
            hide_ids=bool(args.hide_ids),
            clutter_rate=float(args.clutter),
        )
    else:
        if args.path is None:
            raise ValueError(f"--dataset {args.dataset} needs --path DIR")
        if args.dataset == "victoria" and runs != 1:
            raise ValueError(f"victoria has one log: runs must be 1, got --runs {runs}")
        if args.dataset == "utias" and not (1 <= first and first + runs - 1 <= 5):
            raise ValueError(f"utias runs are robots 1-5: --seed {first} and --runs {runs} do not fit")
        robots = tuple(range(first, first + runs)) if args.dataset == "utias" else (1,)
        truck = _pairs(args.truck, "--truck", ("wheelbase", "encoder_offset", "laser_x", "laser_y"))
        log_noise = _pairs(args.log_noise, "--log-noise", NOISE_FIELDS)
        scale = None if args.odometry_scale is None else tuple(args.odometry_scale)
        logs = DatasetLogs(args.dataset, args.path, robots, args.duration, args.max_range, truck, log_noise, scale,
                           args.odometry_curvature)  # fmt: skip
    association = args.association or ("ml" if (args.dataset == "victoria" or args.hide_ids) else "known")
    options = [parse_option(text) for text in args.option]
    keys = [k for k, _ in options]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ValueError(f"--option sets {twice} more than once")
    for key, _ in options:
        if key in _OWN_FLAGS:
            raise ValueError(f"--option {key}: use {_OWN_FLAGS[key]} instead")
    spec = ExperimentSpec(
        logs=logs,
        agents=tuple(agents),
        particles=particles,
        association=association,
        options=tuple(options),
        estimator_seed=estimator_seed,
    )
    _check_agents(spec)
    return spec


def _pairs(texts: Sequence[str], flag: str, valid: Sequence[str]) -> tuple[tuple[str, float], ...]:
    pairs = [parse_option(t) for t in texts]
    for key, value in pairs:
        if key not in valid:
            raise ValueError(f"{flag}: unknown name {key!r}; expected one of {list(valid)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{flag} {key}: expected a finite number, got {value!r}")
    return tuple((k, float(v)) for k, v in pairs)


def _check_agents(spec: ExperimentSpec) -> None:
    """Every agent resolves and every built-in one accepts the options (tried on a tiny log)."""
    probe = probe_log()
    options = dict(spec.options)
    presets = [name for name in spec.agents if name in PRESETS]
    for name in spec.agents:
        resolve_agent(name)
    if options and not presets:
        raise ValueError(f"--option applies to built-in agents, and none of {list(spec.agents)} is one")
    allowed = set(FastSLAMSettings.field_names()).union(*(plan_options(n) for n in presets))
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"--option: unknown setting(s) {unknown}; valid: {sorted(allowed - set(_OWN_FLAGS))}")
    for name in presets:
        mine = {k: v for k, v in options.items() if k in FastSLAMSettings.field_names() or k in plan_options(name)}
        try:
            for_log(name, probe, n_particles=1, association=spec.association, **mine)
        except (TypeError, ValueError) as err:
            raise ValueError(f"--option for {name}: {err}") from None
