"""The experiment runner: paired runs of several estimators, one file per finished run, resumable.

Each (noise, seed) task simulates one :class:`slam_env.EpisodeLog` and replays
it through every agent (a paired comparison), then writes
``<out>/runs/<noise>/seed_<seed>.npz`` atomically (a temporary file renamed
into place). Running the same experiment again reads the finished files and
computes only the missing ones; an experiment whose configuration differs from
``<out>/config.json`` is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import json
import os
import sys
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

import slam_env
from agents.estimator import Estimator
from agents.fastslam import PRESETS, from_log_config
from agents.models import motion_model_for
from agents.replay import RunResult, replay

__all__ = [
    "AgentFactory",
    "AgentSpecError",
    "ConfigMismatchError",
    "ExperimentConfig",
    "TaskRecord",
    "load_records",
    "resolve_agent",
    "run_experiment",
]

DEFAULT_AGENTS = ("fastslam2", "ufastslam", "hybrid")
_FORMAT = "agents.compare/1"


class AgentSpecError(ValueError):
    """An ``--agents`` entry that names no usable estimator."""


class ConfigMismatchError(ValueError):
    """The output folder holds runs of a different experiment."""


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """What an experiment runs.

    Attributes
    ----------
    scenario : str
        Built-in scenario name or JSON path.
    noise : tuple of str
        Noise presets.
    runs : int
        Runs (seeds) per noise level.
    particles : int
        Particles of every built-in agent.
    agents : tuple of str
        Built-in names, or ``module:Class`` / ``path.py:Class`` plug-ins.
    seed : int
        First seed; run r uses seed + r for the simulator (for ``dataset="utias"``
        the robot number: run r is robot seed + r).
    loops : int
        Laps of the route per run.
    dataset : {"sim", "utias", "victoria"}
        "sim" simulates ``scenario``; a dataset replays its log(s) instead, and
        ``noise`` is then one label naming it.
    path : str, optional
        The dataset folder.
    association : {"known", "ml"}
        Data association of the built-in agents.
    """

    scenario: str = "paper41"
    noise: tuple[str, ...] = ("low", "high")
    runs: int = 10
    particles: int = 100
    agents: tuple[str, ...] = DEFAULT_AGENTS
    seed: int = 0
    loops: int = 1
    dataset: str = "sim"
    path: str | None = None
    association: str = "known"

    def __post_init__(self) -> None:
        if self.dataset not in ("sim", "utias", "victoria"):
            raise ValueError(f"dataset must be sim, utias or victoria, got {self.dataset!r}")
        if self.association not in ("known", "ml"):
            raise ValueError(f"association must be known or ml, got {self.association!r}")
        if self.dataset != "sim":
            self._check_dataset()
            return
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if self.particles < 1:
            raise ValueError(f"particles must be >= 1, got {self.particles}")
        if self.loops < 1:
            raise ValueError(f"loops must be >= 1, got {self.loops}")
        if not self.noise:
            raise ValueError("noise needs at least one preset")
        for preset in self.noise:
            slam_env.NoiseConfig.preset(preset)
        if not self.agents:
            raise ValueError("agents needs at least one estimator")
        if len(set(self.agents)) != len(self.agents):
            raise ValueError(f"agents are listed twice: {list(self.agents)}")
        slam_env.load_scenario(self.scenario)

    def _check_dataset(self) -> None:
        if self.path is None or not Path(self.path).is_dir():
            raise ValueError(f"dataset {self.dataset!r} needs path= an existing folder, got {self.path!r}")
        if self.runs < 1 or self.particles < 1:
            raise ValueError("runs and particles must be >= 1")
        if len(self.noise) != 1:
            raise ValueError("a dataset experiment has one log label in noise")
        if self.dataset == "utias" and not (1 <= self.seed and self.seed + self.runs - 1 <= 5):
            raise ValueError(f"utias runs are robots 1-5: seed {self.seed} and runs {self.runs} do not fit")
        if self.dataset == "victoria" and self.runs != 1:
            raise ValueError("victoria has one log: runs must be 1")

    def load(self, noise: str, seed: int) -> slam_env.EpisodeLog:
        """The log of one run: simulated, or the dataset's (robot ``seed`` for utias)."""
        if self.dataset == "utias":
            from slam_env.datasets import load_utias

            return load_utias(self.path, seed)
        if self.dataset == "victoria":
            from slam_env.datasets import load_victoria

            return load_victoria(self.path)
        return slam_env.simulate(self.scenario, noise, seed=seed, loops=self.loops)

    @property
    def seeds(self) -> list[int]:
        """Simulator seeds of the runs."""
        return [self.seed + r for r in range(self.runs)]

    def identity(self) -> dict[str, Any]:
        """Everything a finished run depends on (not ``runs``: more runs extend an experiment)."""
        if self.dataset != "sim":
            return {
                "format": _FORMAT,
                "scenario": f"{self.dataset}:{Path(self.path).name}",
                "dataset_path": str(Path(self.path).resolve()),
                "noise": list(self.noise),
                "particles": self.particles,
                "agents": list(self.agents),
                "seed": self.seed,
                "association": self.association,
            }
        scenario = slam_env.load_scenario(self.scenario)
        digest = hashlib.sha256(json.dumps(scenario.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
        return {
            "format": _FORMAT,
            "scenario": scenario.name,
            "scenario_sha256": digest,
            "noise": list(self.noise),
            "particles": self.particles,
            "agents": list(self.agents),
            "seed": self.seed,
            "loops": self.loops,
            "association": self.association,
        }


@dataclasses.dataclass(frozen=True)
class AgentFactory:
    """Builds the estimator an ``--agents`` entry names (see :func:`resolve_agent`)."""

    spec: str
    target: Callable[..., Estimator] | None = None  # a plug-in's class or callable; None: a preset
    accepted: frozenset[str] = frozenset()

    def __call__(
        self,
        config: slam_env.EnvConfig,
        n_landmarks: int,
        n_particles: int,
        seed: int,
        metadata: dict | None = None,
        association: str = "known",
    ) -> Estimator:
        """The estimator for one run (a plug-in gets those arguments its signature accepts)."""
        if self.target is None:
            motion_model = motion_model_for(metadata or {}, config.wheelbase)
            return from_log_config(
                self.spec,
                config,
                n_landmarks,
                n_particles=n_particles,
                seed=seed,
                association=association,
                motion_model=motion_model,
            )
        offered = {
            "config": config,
            "n_landmarks": n_landmarks,
            "n_particles": n_particles,
            "seed": seed,
            "metadata": metadata or {},
            "association": association,
        }
        return self.target(**{k: v for k, v in offered.items() if k in self.accepted})


def resolve_agent(spec: str) -> AgentFactory:
    """The :class:`AgentFactory` of an ``--agents`` entry.

    Built-in names build the preset with the motion model the log's metadata
    names. ``module:Name`` and ``path.py:Name`` load ``Name`` (a class or a
    callable) and call it with those of ``config``, ``n_landmarks``,
    ``n_particles``, ``seed``, ``metadata`` and ``association`` that it accepts.
    The factory is tried once here, so a spec that does not give an
    :class:`Estimator` fails before any work starts.

    Raises
    ------
    AgentSpecError
    """
    if spec in PRESETS:
        return AgentFactory(spec)
    if ":" not in spec:
        raise AgentSpecError(
            f"unknown agent {spec!r}: use a built-in name {sorted(PRESETS)} or module:Class / path.py:Class"
        )
    source, _, attr = spec.rpartition(":")
    try:
        if source.endswith(".py"):
            path = Path(source)
            if not path.exists():
                raise AgentSpecError(f"agent {spec!r}: file {path} does not exist")
            module_spec = importlib.util.spec_from_file_location(f"_slam_plugin_{path.stem}", path)
            module = importlib.util.module_from_spec(module_spec)  # type: ignore[arg-type]
            sys.modules[module_spec.name] = module  # type: ignore[union-attr]
            module_spec.loader.exec_module(module)  # type: ignore[union-attr]
        else:
            module = importlib.import_module(source)
        target = getattr(module, attr)
    except AgentSpecError:
        raise
    except Exception as err:  # any import failure is a bad spec, reported before work starts
        raise AgentSpecError(f"agent {spec!r} could not be loaded: {type(err).__name__}: {err}") from None
    if not callable(target):
        raise AgentSpecError(f"agent {spec!r}: {attr} is not a class or callable")
    try:
        accepted = frozenset(inspect.signature(target).parameters)
    except (TypeError, ValueError):
        accepted = frozenset()
    factory = AgentFactory(spec, target, accepted)
    try:
        probe = factory(slam_env.EnvConfig(), 1, 1, 0)
        if callable(getattr(probe, "reset", None)):
            probe.reset(np.zeros(3))  # some estimators only have a path after reset
    except Exception as err:
        raise AgentSpecError(f"agent {spec!r} could not be built: {type(err).__name__}: {err}") from None
    if not isinstance(probe, Estimator):
        missing = [m for m in ("reset", "observe", "predict", "update", "estimate", "path") if not hasattr(probe, m)]
        raise AgentSpecError(f"agent {spec!r} does not implement agents.Estimator (missing {missing})")
    return factory


def estimator_seed(seed: int, agent_index: int) -> int:
    """The estimator's own seed: a stream independent of the simulator's seed."""
    return int(np.random.SeedSequence(seed, spawn_key=(1, agent_index)).generate_state(1, np.uint64)[0])


@dataclasses.dataclass(frozen=True)
class TaskRecord:
    """One finished (noise, seed) run as read back from disk."""

    noise: str
    seed: int
    agents: list[dict[str, Any]]  # per agent: name, status, metrics, diagnostics
    arrays: dict[str, np.ndarray]

    def array(self, agent_index: int, name: str) -> np.ndarray | None:
        """An array of one agent (``position_error``, ``landmark_error``, ``path``, ...)."""
        return self.arrays.get(f"agent{agent_index}.{name}")


def task_path(out: Path, noise: str, seed: int) -> Path:
    """Where the (noise, seed) run is stored."""
    return out / "runs" / noise / f"seed_{seed:05d}.npz"


def _metrics(result: RunResult) -> dict[str, float]:
    return {
        "position_error_mean": result.position_error_mean,
        "position_error_final": result.final_position_error,
        "position_rmse": result.position_rmse,
        "landmark_error_mean": result.landmark_error_mean,
        "landmark_error_final": result.final_landmark_error,
        "nees_mean": result.nees_mean,
        "wall_time_s": result.wall_time_s,
    }


def run_task(config: ExperimentConfig, noise: str, seed: int, out: Path) -> Path:
    """Simulate one episode, replay every agent on it, write the run file atomically."""
    log = config.load(noise, seed)
    n_landmarks = max(log.true_landmarks.shape[0], 1)
    arrays: dict[str, np.ndarray] = {
        "times": log.times,
        "true_poses": log.true_poses,
        "true_landmarks": log.true_landmarks,
    }
    records = []
    for index, spec in enumerate(config.agents):
        record: dict[str, Any] = {"agent": spec, "status": "ok", "metrics": {}, "diagnostics": {}}
        try:
            estimator = resolve_agent(spec)(
                log.config, n_landmarks, config.particles, estimator_seed(seed, index), log.metadata, config.association
            )
            result = replay(estimator, log)
            metrics = _metrics(result)
            if not np.isfinite(metrics["position_error_mean"]):
                raise FloatingPointError("the position error is not finite (the estimator diverged)")
            # a NaN landmark error only means the estimator keeps no map (dead reckoning, say)
            record["metrics"] = metrics
            diag = result.diagnostics
            record["diagnostics"] = {
                "resample_count": diag.get("resample_count"),
                "repairs": diag.get("repairs", {}),
                "ess_mean": float(np.mean(diag["ess"])) if diag.get("ess") else None,
            }
            est = estimator.estimate()
            arrays.update(
                {
                    f"agent{index}.position_error": result.position_error,
                    f"agent{index}.landmark_error": result.landmark_error,
                    f"agent{index}.path": result.path,
                    f"agent{index}.landmarks": result.landmarks,
                    f"agent{index}.landmark_ids": np.asarray(est.landmark_ids),
                    f"agent{index}.landmark_covs": np.asarray(est.landmark_covs),
                    f"agent{index}.particles": np.asarray(est.particle_poses),
                }
            )
        except Exception as err:  # one agent failing must not stop the others
            record["status"] = f"error: {type(err).__name__}: {err}"
            log_dir = out / "logs"
            log_dir.mkdir(parents=True, exist_ok=True)
            (log_dir / f"{noise}_seed{seed:05d}_agent{index}.log").write_text(
                f"agent {spec!r}, noise {noise!r}, seed {seed}\n\n{traceback.format_exc()}"
            )
        records.append(record)
    meta = {"identity": config.identity(), "noise": noise, "seed": seed, "agents": records}
    path = task_path(out, noise, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)
    return path


def _read_task(path: Path) -> TaskRecord:
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        arrays = {k: data[k] for k in data.files if k != "meta"}
    return TaskRecord(meta["noise"], int(meta["seed"]), meta["agents"], arrays)


def check_output_folder(config: ExperimentConfig, out: Path) -> None:
    """Refuse an output folder that holds another experiment; record this one's identity."""
    out.mkdir(parents=True, exist_ok=True)
    marker = out / "config.json"
    identity = config.identity()
    if marker.exists():
        on_disk = json.loads(marker.read_text())
        if on_disk != identity:
            differ = sorted(k for k in set(on_disk) | set(identity) if on_disk.get(k) != identity.get(k))
            raise ConfigMismatchError(
                f"{out} holds runs of a different experiment (differs in {differ}); "
                "use another --out folder or delete it"
            )
    else:
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(identity, indent=1) + "\n")
        os.replace(tmp, marker)


def pending_tasks(config: ExperimentConfig, out: Path) -> list[tuple[str, int]]:
    """The (noise, seed) runs with no finished file yet."""
    return [(n, s) for n in config.noise for s in config.seeds if not task_path(out, n, s).exists()]


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    *,
    jobs: int = 1,
    progress: bool = True,
    on_finished: Callable[[Path], None] | None = None,
) -> list[TaskRecord]:
    """Run the missing runs of ``config`` into ``out`` and return every run of it.

    Parameters
    ----------
    config : ExperimentConfig
    out : path
        Output folder.
    jobs : int
        Worker processes (1 runs in this process).
    progress : bool
        Show a progress bar with elapsed and remaining time (tqdm, on stderr).
    on_finished : callable, optional
        Called with the path of each run file as it is written.

    Raises
    ------
    ConfigMismatchError
        If ``out`` holds another experiment.
    """
    out = Path(out)
    for spec in config.agents:
        resolve_agent(spec)  # fail before any work
    check_output_folder(config, out)
    todo = pending_tasks(config, out)
    bar = _progress(len(todo), progress)
    try:
        for path in _execute(config, out, todo, jobs):
            bar.update(1)
            if on_finished is not None:
                on_finished(path)
    finally:
        bar.close()
    return load_records(config, out)


def _execute(config: ExperimentConfig, out: Path, todo: list[tuple[str, int]], jobs: int) -> Iterable[Path]:
    if jobs <= 1 or len(todo) <= 1:
        for noise, seed in todo:
            yield run_task(config, noise, seed, out)
        return
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = [pool.submit(run_task, config, noise, seed, out) for noise, seed in todo]
        for future in as_completed(futures):
            yield future.result()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)  # finished runs are already on disk
        raise
    pool.shutdown()


def load_records(config: ExperimentConfig, out: str | Path) -> list[TaskRecord]:
    """Every finished run of ``config`` in ``out``, in (noise, seed) order."""
    out = Path(out)
    records = []
    for noise in config.noise:
        for seed in config.seeds:
            path = task_path(out, noise, seed)
            if path.exists():
                records.append(_read_task(path))
    return records


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool) -> Any:
    if not enabled or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="slam-compare", file=sys.stderr)
