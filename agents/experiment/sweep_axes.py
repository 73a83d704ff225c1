"""The axes of a sweep (:mod:`agents.experiment.sweep`): plan codes, noise entries, dataset entries, and the
:class:`Cell` that one combination of them is."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import slam_env
from agents.experiment.plugins import resolve_agent
from agents.experiment.spec import DATASETS, NOISE_FIELDS, DatasetLogs
from agents.fastslam.plan import is_plan_code, parse_plan, plan_code

__all__ = [
    "DATASET_FIELDS",
    "DATASET_NOISE",
    "Cell",
    "canonical_dataset_noise",
    "canonical_noise",
    "canonical_plan",
    "dataset_entry",
    "noise_config",
]

#: The noise entry of a dataset cell that keeps the dataset's own noise model.
DATASET_NOISE = "dataset"
#: The fields a dataset entry's table may have (of :class:`agents.experiment.spec.DatasetLogs`).
DATASET_FIELDS = ("dataset", "path", "robots", "duration", "max_range", "truck", "odometry_scale", "odometry_curvature")


def canonical_plan(plan: str) -> str:
    """A plan code in its compact form (``"C C U U"`` -> ``"CCUU"``); an agent name unchanged.

    Raises
    ------
    ValueError
        For a name that is neither a plan code nor an agent ``slam-compare`` can build.
    """
    if not isinstance(plan, str) or not plan.strip():
        raise ValueError(f"a plan must be a plan code such as 'C C U U' or an agent name, got {plan!r}")
    if is_plan_code(plan):
        return plan_code(parse_plan(plan))
    resolve_agent(plan)  # an AgentSpecError (a ValueError) that names the valid agents
    return plan


def noise_config(noise: str) -> slam_env.NoiseConfig:
    """A noise entry of a sweep: a preset name, or ``"sigma_b=0.05,sigma_r=0.2"`` over the defaults.

    Raises
    ------
    ValueError
        For an unknown preset or field, or a value that is not a number >= 0.
    """
    if "=" not in noise:
        return slam_env.NoiseConfig.preset(noise)
    return slam_env.NoiseConfig(**dict(_noise_values(noise)))


def _noise_values(noise: str) -> tuple[tuple[str, float], ...]:
    """The fields an explicit noise entry sets, sorted (none for a preset or ``"dataset"``).

    Raises
    ------
    ValueError
        For an unknown field or a value that is not a number.
    """
    if "=" not in noise:
        return ()
    values: dict[str, float] = {}
    for part in noise.split(","):
        key, _, raw = part.partition("=")
        key = key.strip()
        if key not in NOISE_FIELDS:
            raise ValueError(f"noise {noise!r}: unknown field {key!r}; expected some of {list(NOISE_FIELDS)}")
        try:
            values[key] = float(raw)
        except ValueError:
            raise ValueError(f"noise {noise!r}: {key} must be a number, got {raw!r}") from None
    return tuple(sorted(values.items()))


def dataset_entry(entry: Any) -> DatasetLogs:
    """A dataset entry of a sweep: ``"utias:PATH"``, ``"victoria:PATH"`` or a table of
    :class:`agents.experiment.spec.DatasetLogs` fields (module docstring). UTIAS takes every robot
    unless ``robots`` is given.

    Raises
    ------
    ValueError
        For an unknown dataset or field, a folder that does not exist, or a bad value.
    """
    if isinstance(entry, DatasetLogs):
        return entry
    if isinstance(entry, str):
        name, sep, path = entry.partition(":")
        if not sep or not path:
            raise ValueError(f"a dataset entry is 'utias:PATH' or 'victoria:PATH', got {entry!r}")
        fields: dict[str, Any] = {"dataset": name, "path": path}
    elif isinstance(entry, dict):
        unknown = sorted(set(entry) - set(DATASET_FIELDS))
        if unknown or "dataset" not in entry or "path" not in entry:
            raise ValueError(
                f"dataset entry {entry!r}: needs 'dataset' and 'path', may have {list(DATASET_FIELDS)}"
                + (f"; unknown {unknown}" if unknown else "")
            )
        fields = dict(entry)
    else:
        raise ValueError(f"a dataset entry is 'utias:PATH' or a table of {list(DATASET_FIELDS)}, got {entry!r}")
    if fields["dataset"] not in DATASETS:
        raise ValueError(f"dataset entry {entry!r}: dataset must be one of {list(DATASETS)}")
    if "robots" not in fields:
        fields["robots"] = [1, 2, 3, 4, 5] if fields["dataset"] == "utias" else [1]
    if isinstance(fields["robots"], (str, int)) or not hasattr(fields["robots"], "__iter__"):
        raise ValueError(f"dataset entry {entry!r}: robots must be a list, got {fields['robots']!r}")
    fields["robots"] = tuple(fields["robots"])
    fields["truck"] = tuple(sorted(dict(fields.get("truck", ())).items()))
    if isinstance(fields.get("odometry_scale"), list):  # a table's array; anything else DatasetLogs refuses
        fields["odometry_scale"] = tuple(fields["odometry_scale"])
    return DatasetLogs(**fields)


def canonical_dataset_noise(entry: Any) -> str:
    """A ``dataset_noise`` entry in canonical form: ``"dataset"``, or explicit values as :func:`canonical_noise`."""
    if entry == DATASET_NOISE:
        return entry
    if isinstance(entry, str) and "=" not in entry:
        raise ValueError(
            f"dataset_noise entries are {DATASET_NOISE!r} or 'sigma_r=0.3,...' over the dataset's noise, got {entry!r}"
            " (noise presets describe the simulator)"
        )
    return canonical_noise(entry)


def canonical_noise(entry: Any) -> str:
    """A ``noise`` entry in canonical form: a preset name, or ``"sigma_b=0.05,sigma_r=0.2"`` sorted by field."""
    if isinstance(entry, dict):  # a TOML inline table or a JSON object
        entry = ",".join(f"{k}={entry[k]!r}" for k in sorted(entry))
    if not isinstance(entry, str):
        raise ValueError(f"a noise entry must be a preset name or 'sigma_b=0.05,...', got {entry!r}")
    noise_config(entry)  # checked now
    if "=" not in entry:
        return entry
    parts = sorted(p.strip().replace(" ", "") for p in entry.split(","))
    return ",".join(parts)


@dataclasses.dataclass(frozen=True)
class Cell:
    """One combination of the grid's axes (its seeds are the sweep's).

    ``scenario`` names a simulated scenario, or a dataset's log (``"utias:MRCLAM_Dataset6:r2"``,
    ``"victoria:victoria_park"``) whose source is ``dataset`` and ``robot``.
    """

    scenario: str
    noise: str
    particles: int
    association: str
    dataset: DatasetLogs | None = dataclasses.field(default=None, compare=False, repr=False)
    robot: int = dataclasses.field(default=1, compare=False, repr=False)

    @property
    def path_metric(self) -> str:
        """The metric that is the cell's path error: ``ate_m`` where the truth is in another frame."""
        return "ate_m" if self.dataset is not None and self.dataset.aligned else "position_error_mean"

    def fields(self) -> dict[str, Any]:
        """The axes' values, as the report's rows carry them."""
        return {k: getattr(self, k) for k in ("scenario", "noise", "particles", "association")}

    def load(self, seed: int) -> slam_env.EpisodeLog:
        """The cell's log for ``seed``: simulated with that seed, or the dataset's (the same for every seed)."""
        if self.dataset is None:
            return slam_env.simulate(self.scenario, noise_config(self.noise), seed=seed)
        noise = () if self.noise == DATASET_NOISE else _noise_values(self.noise)
        return dataclasses.replace(self.dataset, noise=noise).load(self.dataset.dataset, self.robot)

    @property
    def group(self) -> str:
        """The cell's name in the run store (a folder name)."""
        scenario = Path(self.scenario).stem if self.scenario.endswith(".json") else self.scenario
        noise = self.noise.replace(",", "+")
        return re.sub(r"[^A-Za-z0-9_.=+-]", "_", f"{scenario}_{noise}_n{self.particles}_{self.association}")
