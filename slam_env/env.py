"""The Gymnasium environment: a car-like robot with odometry and a range-bearing sensor."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from slam_env.config import EnvConfig, NoiseConfig, SensorConfig, VehicleConfig, resolve_noise
from slam_env.controller import Route
from slam_env.scenario import Scenario, load_scenario
from slam_env.sensor import corrupt_scan, observe_landmarks
from slam_env.vehicle import PymunkCar, add_walls

__all__ = ["MAX_EPISODE_STEPS", "LandmarkSLAMEnv"]

#: The longest episode the env accepts [steps]: 10^7 steps of 25 ms are about 69 simulated hours. A
#: route that would need more (zero speed, a tiny dt, a waypoint far away) is refused before it starts.
MAX_EPISODE_STEPS = 10_000_000


def _with_defaults(kind: Any, given: Any, defaults: Mapping[str, Any] | None, argument: str) -> Any:
    """``given`` (an instance, a mapping of fields or None) over the scenario's ``defaults`` (a mapping)."""
    if not defaults or isinstance(given, kind):
        return kind.coerce(given, argument)
    if given is not None and not isinstance(given, Mapping):
        kind.coerce(given, argument)  # the usual TypeError
    return kind.coerce({**defaults, **dict(given or {})}, argument)


class LandmarkSLAMEnv(gym.Env):
    """Landmark SLAM with a car-like robot, noisy odometry and a range-bearing sensor.

    ## Description

    The reference simulation of particle-filter SLAM (Tim Bailey's simulator, as
    used by the FastSLAM 2.0, UFastSLAM and the seed paper's studies), built on a
    pymunk space. A car with a 4 m wheelbase drives through a field of point
    landmarks. Its true motion follows the discrete front-wheel bicycle model
    ``x' = x + V dt cos(G + phi)``, ``y' = y + V dt sin(G + phi)``,
    ``phi' = phi + V dt sin(G) / WB`` (to 1e-9 m over a loop) until a wall stops
    it. An estimator sees only the noisy odometry and the sensor's measurements;
    the truth is in ``info``. Scripted episodes drive the scenario's waypoint
    route with :class:`slam_env.WaypointController`.

    ## Action Space

    ``Box(low=[-max_speed, -max_steer], high=[max_speed, max_steer], shape=(2,),
    dtype=float64)``: the commanded speed [m/s] and steering angle [rad]. The
    steering actuator follows the command at most at ``max_steer_rate`` (20
    deg/s): the executed angle moves toward the commanded one by at most
    ``max_steer_rate * dt`` per step. An action outside the space, of the wrong
    shape, or not finite raises ``ValueError``; nothing is clipped.

    ## Observation Space

    A ``Dict`` of fixed-shape arrays (M = number of landmarks):

    - ``odometry`` (2,) float64: executed (speed, steering) plus N(0, Q) noise,
      drawn fresh every step.
    - ``ranges`` (M,) float64 [m] and ``bearings`` (M,) float64 [rad]: the
      measurements of this step's scan, one per slot, plus N(0, R) noise.
    - ``landmark_ids`` (M,) int64: the landmark id of each slot.
    - ``mask`` ``MultiBinary(M)``: which slots hold a measurement. All zero on
      steps without a scan (a scan is taken every ``scan_every`` = 8 steps).

    Unused slots are zero, never NaN. A landmark is measured when it is closer
    than ``max_range``, inside the field of view and not hidden by a wall.

    ## Rewards

    Always 0.0. This is a state-estimation benchmark: the quantity of interest
    is the estimator's error, which needs the truth in ``info`` and is computed
    by the estimators' tools, not by the environment.

    ## Starting State

    The scenario's start pose with zero steering; ``info`` at reset holds
    ``true_landmarks`` (M, 2) too.

    ## Episode End

    ``terminated`` once the last waypoint of the last loop is reached (closer
    than 1 m). ``truncated`` after ``max_episode_steps`` steps (by default three
    times the steps a scripted drive of the route needs, plus 1,000), so a car
    that never gets there stops.

    ## Info

    Copies (never views of internal state) of ``true_pose`` (3,), ``time``
    [s], ``step``, ``waypoint_index``, ``executed_control`` (2,), and after
    each step ``scan`` (whether this step's observation holds a scan) and
    ``scan_true_ids`` (M,) int64, the true landmark id of each slot of the
    observation, even when ``hide_ids`` hides them from it: -1 for a false
    detection and for an empty slot (``obs["mask"]`` tells which are filled;
    all -1 on steps without a scan). Every info array has a fixed shape, so
    Gymnasium's vector envs stack them.

    ## Arguments

    ```python
    import gymnasium as gym
    import slam_env

    env = gym.make("slam_env/LandmarkSLAM-v0", scenario="paper41", noise="low")
    ```

    - ``scenario``: a built-in name (``"paper41"``, ``"walls"``, and Kim et al.'s
      2008 simulations ``"kim-preliminary"``, ``"kim-noise"``, ``"kim-consistency"``),
      a JSON file path, or a :class:`slam_env.Scenario`.
    - ``noise``: ``"low"``, ``"high"``, ``"bailey"``, a :class:`NoiseConfig` or
      a mapping of its fields.
    - ``loops``: laps of the waypoint route (default 1).
    - ``vehicle``, ``sensor``: :class:`VehicleConfig`, :class:`SensorConfig` or
      mappings of their fields; a mapping overrides the scenario's own settings
      (its ``env`` table, :class:`slam_env.Scenario`) field by field.
    - ``dt``: control period [s] (the scenario's, else 0.025).
    - ``max_episode_steps``: step budget before truncation (None: automatic, three times the
      route's nominal steps plus 1,000); at most ``MAX_EPISODE_STEPS`` (10^7), and a route whose
      automatic budget exceeds it is refused with a ``ValueError`` before anything runs.
    - ``hide_ids``: fill ``landmark_ids`` with -1 (unknown data association).
      Missed and false detections are ``sensor`` settings
      (``detection_probability``, ``clutter_rate``, ``clutter_slots``): false
      detections have id -1 and take ``clutter_slots`` extra observation slots.
    - ``render_mode``: ``"rgb_array"`` or ``"human"``; ``render_size``: frame
      side [px] (600). Frames show the walls, a colour key and the time.

    ``env.unwrapped.config`` (an :class:`EnvConfig`) holds dt, the vehicle,
    sensor and noise configuration, Q and R.

    ## Version History

    - v0: initial version.
    """

    # Gymnasium declares metadata on Env as an instance attribute: a ClassVar here would contradict its type
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 40}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Path | Scenario = "paper41",
        noise: str | NoiseConfig | Mapping[str, Any] = "low",
        loops: int = 1,
        vehicle: VehicleConfig | Mapping[str, Any] | None = None,
        sensor: SensorConfig | Mapping[str, Any] | None = None,
        dt: float | None = None,
        max_episode_steps: int | None = None,
        hide_ids: bool = False,
        render_mode: str | None = None,
        render_size: int = 600,
    ) -> None:
        self.scenario = load_scenario(scenario)
        defaults = self.scenario.env  # what the scenario is meant for; the arguments win field by field
        self.config = EnvConfig(
            dt=dt if dt is not None else float(defaults.get("dt", 0.025)),
            vehicle=_with_defaults(VehicleConfig, vehicle, defaults.get("vehicle"), "vehicle"),
            sensor=_with_defaults(SensorConfig, sensor, defaults.get("sensor"), "sensor"),
            noise=resolve_noise(noise),
        )
        if not isinstance(hide_ids, (bool, np.bool_)):
            raise TypeError(f"hide_ids must be True or False, got {hide_ids!r}")
        self.hide_ids = bool(hide_ids)
        self._route = Route(self.scenario.waypoints, loops)
        self.loops = self._route.loops
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = int(render_size)
        if max_episode_steps is None:
            nominal = self.scenario.route_length(self.loops) / max(self.config.vehicle.speed * self.config.dt, 1e-9)
            if not math.isfinite(nominal):
                raise ValueError(
                    f"the route's length ({self.scenario.route_length(self.loops)!r} m) is not finite: "
                    "check the waypoints"
                )
            max_episode_steps = math.ceil(3 * nominal) + 1000
            if max_episode_steps > MAX_EPISODE_STEPS:
                raise ValueError(
                    f"the route ({self.scenario.route_length(self.loops):.6g} m over {self.loops} loop(s)) at "
                    f"{self.config.vehicle.speed!r} m/s with dt {self.config.dt!r} s needs {max_episode_steps:.3g} "
                    "steps, over the "
                    f"limit of {MAX_EPISODE_STEPS:,}: check vehicle speed, dt and the waypoints"
                )
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)):
            raise TypeError(f"max_episode_steps must be an int, got {max_episode_steps!r}")
        if not 1 <= max_episode_steps <= MAX_EPISODE_STEPS:
            raise ValueError(f"max_episode_steps must be in [1, {MAX_EPISODE_STEPS:,}], got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps)

        vc = self.config.vehicle
        self._action_low = np.array([-vc.max_speed, -vc.max_steer])
        self._action_high = np.array([vc.max_speed, vc.max_steer])
        self.action_space = spaces.Box(self._action_low, self._action_high, dtype=np.float64)
        m = self.scenario.n_landmarks + self.config.observation_slots_extra
        self.observation_space = spaces.Dict(
            {
                "odometry": spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64),
                "ranges": spaces.Box(-np.inf, np.inf, shape=(m,), dtype=np.float64),
                "bearings": spaces.Box(-np.pi, np.pi, shape=(m,), dtype=np.float64),
                "landmark_ids": spaces.Box(-1, m - 1, shape=(m,), dtype=np.int64),
                "mask": spaces.MultiBinary(m),
            }
        )
        self._noise_std = np.array([self.config.noise.sigma_v, self.config.noise.sigma_g])
        self._renderer: Any = None  # a slam_env.render.Renderer, made on the first render()
        self.overlay: Any = None  # a slam_env.Overlay or None
        self._space: pymunk.Space | None = None

    # ------------------------------------------------------------------ core API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode at the scenario's start pose (see the class docstring)."""
        super().reset(seed=seed)
        self._motion_rng, self._sensor_rng = self.np_random.spawn(2)
        self._space = pymunk.Space()
        self._space.gravity = (0.0, 0.0)
        add_walls(self._space, self.scenario.walls)
        self._car = PymunkCar(self._space, self.scenario.start_pose, self.config.vehicle)
        self._route.reset()
        self._steer = 0.0
        self._step = 0
        self._executed = np.zeros(2)
        self._path = [self.scenario.start_pose[:2].copy()]
        self._last_scan = (np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        obs = self._observation(np.zeros(2), None)
        info = self._info()
        info["true_landmarks"] = self.scenario.landmarks.copy()
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Drive one control period with ``action`` = (speed [m/s], steering [rad])."""
        if self._space is None:
            raise RuntimeError("call reset() before step()")
        speed, steer_command = self._check_action(action)
        dt = self.config.dt
        max_change = self.config.vehicle.max_steer_rate * dt
        self._steer += min(max(steer_command - self._steer, -max_change), max_change)
        self._car.drive(speed, self._steer)
        self._space.step(dt)
        self._step += 1
        self._executed = np.array([speed, self._steer])
        pose = self._car.pose
        self._path.append(pose[:2])
        odometry = self._executed + self._motion_rng.standard_normal(2) * self._noise_std
        terminated = self._route.advance(pose)
        scan = None
        if self._step % self.config.sensor.scan_every == 0:
            scan = observe_landmarks(
                pose,
                self.scenario.landmarks,
                self.config.sensor,
                self.config.noise,
                self._sensor_rng,
                self._space if len(self.scenario.walls) else None,
            )
            sensor = self.config.sensor
            if self.hide_ids or sensor.clutter_rate > 0 or sensor.detection_probability < 1:
                scan, self._last_true_ids = corrupt_scan(
                    scan, sensor, self.config.noise, self._sensor_rng, hide_ids=self.hide_ids
                )
            else:
                self._last_true_ids = scan[0].copy()
            self._last_scan = scan
        obs = self._observation(odometry, scan)
        truncated = (not terminated) and self._step >= self.max_episode_steps
        if self.render_mode == "human":
            self.render()
        info = self._info(pose)
        info["scan"] = scan is not None
        # the truth behind the slots (-1: a false detection or an empty slot), for evaluation; one
        # shape on every step so that vector envs can stack it
        true_ids = np.full(obs["mask"].shape, -1, dtype=np.int64)
        if scan is not None:
            true_ids[: self._last_true_ids.size] = self._last_true_ids
        info["scan_true_ids"] = true_ids
        return obs, 0.0, terminated, truncated, info

    def _check_action(self, action: Any) -> tuple[float, float]:
        kind = "U" if isinstance(action, (str, bytes)) else np.asarray(action).dtype.kind
        if kind in "bcUS":  # booleans, complex numbers and text are not converted silently
            raise ValueError(f"action must be real numeric values (speed, steering), got {action!r}")
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be numeric (speed, steering), got {action!r}") from None
        if arr.shape != (2,):
            raise ValueError(f"action must have shape (2,) (speed, steering), got shape {arr.shape}")
        speed, steer = float(arr[0]), float(arr[1])
        if not (math.isfinite(speed) and math.isfinite(steer)):
            raise ValueError(f"action must be finite, got {action!r}")
        low, high = self._action_low, self._action_high
        if not (low[0] <= speed <= high[0] and low[1] <= steer <= high[1]):
            raise ValueError(
                f"action {arr.tolist()} is outside the action space: speed in "
                f"[{low[0]}, {high[0]}] m/s, steering in [{low[1]:.6f}, {high[1]:.6f}] rad"
            )
        return speed, steer

    def _observation(self, odometry: np.ndarray, scan: tuple | None) -> dict[str, np.ndarray]:
        m = self.scenario.n_landmarks + self.config.observation_slots_extra
        ranges, bearings = np.zeros(m), np.zeros(m)
        ids, mask = np.zeros(m, np.int64), np.zeros(m, np.int8)
        if scan is not None:
            k = scan[0].size
            ids[:k], ranges[:k], bearings[:k] = scan
            mask[:k] = 1
        return {
            "odometry": np.asarray(odometry, dtype=np.float64).copy(),
            "ranges": ranges,
            "bearings": bearings,
            "landmark_ids": ids,
            "mask": mask,
        }

    def _info(self, pose: np.ndarray | None = None) -> dict[str, Any]:
        return {
            "true_pose": self._car.pose if pose is None else pose.copy(),
            "time": self._step * self.config.dt,
            "step": self._step,
            "waypoint_index": self._route.index,
            "executed_control": self._executed.copy(),
        }

    # ----------------------------------------------------------------- rendering
    def set_overlay(self, overlay: Any) -> None:
        """Draw an estimator's state on the next frames (a :class:`slam_env.Overlay` or None)."""
        from slam_env.render import Overlay

        if overlay is not None and not isinstance(overlay, Overlay):
            raise TypeError(f"overlay must be a slam_env.Overlay or None, got {type(overlay).__name__}")
        self.overlay = overlay

    def render(self) -> np.ndarray | None:
        """The current frame: (H, W, 3) uint8 for ``rgb_array``; a window for ``human``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to the env")
            return None
        if self._space is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from slam_env.render import Renderer

            self._renderer = Renderer(self.scenario, self.render_size, human=self.render_mode == "human")
        frame = self._renderer.draw(
            car_outline=self._car.outline_world(),
            pose=self._car.pose,
            path=np.asarray(self._path),
            scan=self._last_scan,
            sensor=self.config.sensor,
            overlay=self.overlay,
            time_s=self._step * self.config.dt,
        )
        if self.render_mode == "human":
            self._renderer.show(self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        """Release the renderer's window and surfaces."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # pygame surfaces do not pickle; a new one is made on demand
        return state
