"""Scenarios: landmarks, a waypoint route, a start pose, optional walls, and the vehicle and sensor they suit."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["BUILTIN_SCENARIOS", "Scenario", "load_scenario"]

BUILTIN_SCENARIOS: tuple[str, ...] = ("paper41", "walls", "kim-preliminary", "kim-noise", "kim-consistency")
_REQUIRED_KEYS = ("start_pose", "waypoints", "landmarks")
_OPTIONAL_KEYS = ("name", "description", "walls", "env")
#: The keys of a scenario's ``env`` table: the env's own arguments that the scenario sets by default.
ENV_KEYS = ("vehicle", "sensor", "dt")


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A world to drive through.

    Attributes
    ----------
    name : str
    landmarks : ndarray, shape (M, 2)
        Point landmark positions [m]; the row index is the landmark id.
    waypoints : ndarray, shape (K, 2)
        Route in driving order [m].
    start_pose : ndarray, shape (3,)
        Initial (x [m], y [m], heading [rad]).
    walls : ndarray, shape (W, 2, 2)
        Static wall segments [m], each ((x0, y0), (x1, y1)); they stop the car
        and block the sensor's line of sight.
    description : str
    env : dict
        The env arguments this scenario is meant for (``vehicle``, ``sensor``: tables of
        :class:`slam_env.VehicleConfig` and :class:`slam_env.SensorConfig` fields; ``dt`` [s]).
        They are the defaults of :class:`slam_env.LandmarkSLAMEnv` on this scenario; arguments
        given to the env win, field by field.
    """

    name: str
    landmarks: np.ndarray
    waypoints: np.ndarray
    start_pose: np.ndarray
    walls: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2, 2)))
    description: str = ""
    env: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.env, dict) or set(self.env) - set(ENV_KEYS):
            unknown = sorted(set(self.env) - set(ENV_KEYS)) if isinstance(self.env, dict) else self.env
            raise ValueError(f"scenario {self.name!r}: env takes the keys {list(ENV_KEYS)}, got {unknown!r}")

        def as_array(key: str, shape_tail: tuple[int, ...], min_rows: int) -> None:
            try:
                arr = np.array(getattr(self, key), dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"scenario {self.name!r}: {key} must be numeric") from None
            if key == "start_pose":
                ok = arr.shape == (3,)
            else:
                if arr.size == 0 and min_rows == 0:
                    arr = arr.reshape((0, *shape_tail))
                ok = arr.ndim == 1 + len(shape_tail) and arr.shape[1:] == shape_tail
                ok = ok and arr.shape[0] >= min_rows
            if not ok:
                want = "(3,)" if key == "start_pose" else f"(n >= {min_rows}, {', '.join(map(str, shape_tail))})"
                raise ValueError(f"scenario {self.name!r}: {key} must have shape {want}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"scenario {self.name!r}: {key} must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)

        as_array("landmarks", (2,), 1)
        as_array("waypoints", (2,), 1)
        as_array("start_pose", (), 0)
        as_array("walls", (2, 2), 0)

    @property
    def n_landmarks(self) -> int:
        """Number of landmarks M."""
        return int(self.landmarks.shape[0])

    def route_length(self, loops: int = 1) -> float:
        """Length of the polyline start -> waypoints, repeated ``loops`` times [m]; inf when the coordinates
        are too large for their differences (the env refuses such a route by name)."""
        pts = np.vstack([self.start_pose[:2], np.tile(self.waypoints, (loops, 1))])
        with np.errstate(over="ignore"):  # an overflow is the inf that is returned (finite inputs: never NaN)
            return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    def to_dict(self) -> dict:
        """JSON-serialisable form (the keys of a scenario file)."""
        return {
            "name": self.name,
            "description": self.description,
            "start_pose": self.start_pose.tolist(),
            "waypoints": self.waypoints.tolist(),
            "landmarks": self.landmarks.tolist(),
            "walls": self.walls.tolist(),
            "env": dict(self.env),
        }

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "<dict>") -> Scenario:
        """Build from the keys of a scenario file; errors name ``source`` and the key."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: a scenario must be a JSON object")
        missing = [k for k in _REQUIRED_KEYS if k not in data]
        if missing:
            raise ValueError(f"{source}: missing key(s) {missing}")
        unknown = sorted(set(data) - set(_REQUIRED_KEYS) - set(_OPTIONAL_KEYS))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}")
        try:
            return cls(
                name=str(data.get("name", Path(source).stem)),
                landmarks=data["landmarks"],
                waypoints=data["waypoints"],
                start_pose=data["start_pose"],
                walls=data.get("walls", np.zeros((0, 2, 2))),
                description=str(data.get("description", "")),
                env=data.get("env", {}),
            )
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None


#: The largest scenario file read [bytes].
MAX_SCENARIO_BYTES = 10 * 1024**2


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """Load a built-in scenario by name, or a JSON scenario file by path.

    Parameters
    ----------
    name_or_path : str or Path or Scenario
        A name in :data:`BUILTIN_SCENARIOS`, or a path to a JSON file with the
        keys ``start_pose``, ``waypoints``, ``landmarks`` and optionally
        ``name``, ``description``, ``walls``. A Scenario is returned as is.

    Raises
    ------
    ValueError
        For an unknown name, or a malformed file (the message names the file
        and the key).
    FileNotFoundError
        For a path that does not exist.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    if not isinstance(name_or_path, (str, Path)):
        raise TypeError(f"scenario must be a name, a path or a Scenario, got {type(name_or_path).__name__}")
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_SCENARIOS:
        text = resources.files("slam_env").joinpath("data", f"{name_or_path}.json").read_text()
        return Scenario.from_dict(json.loads(text), source=f"built-in scenario {name_or_path!r}")
    path = Path(name_or_path)
    if path.suffix.lower() != ".json" and not path.exists():
        raise ValueError(
            f"scenario {str(name_or_path)!r} is neither a built-in name {list(BUILTIN_SCENARIOS)} "
            "nor an existing JSON file"
        )
    if not path.exists():
        raise FileNotFoundError(f"scenario file {path} does not exist")
    if not path.is_file():
        raise ValueError(f"scenario {path} is not a file (a folder?)")
    if path.stat().st_size > MAX_SCENARIO_BYTES:
        raise ValueError(f"scenario file {path} is over {MAX_SCENARIO_BYTES:,} bytes")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    except RecursionError:
        raise ValueError(f"{path}: JSON nested too deeply to be a scenario") from None
    return Scenario.from_dict(data, source=str(path))
