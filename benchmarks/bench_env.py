"""Speed of the environment: steps per second, one simulate() loop, one rendered frame.

Run: ``python benchmarks/bench_env.py`` (writes benchmarks/results/local/env.json).
"""

from __future__ import annotations

import json
import platform
import time

import numpy as np
from _results import save_result

import slam_env


def best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> dict:
    env = slam_env.LandmarkSLAMEnv(max_episode_steps=10**7)
    env.reset(seed=0)
    action = np.array([3.0, 0.01])
    n = 20_000
    step_s = best_of(lambda: [env.step(action) for _ in range(n)], 3) / n

    simulate_s = best_of(lambda: slam_env.simulate("paper41", "low", seed=0), 5)

    log = slam_env.simulate("paper41", "low", seed=0)
    renv = slam_env.LandmarkSLAMEnv(render_mode="rgb_array", render_size=600)
    _, info = renv.reset(seed=0)
    ctrl = slam_env.WaypointController(renv.scenario.waypoints, renv.config.vehicle, renv.config.dt)
    for _ in range(log.n_steps - 10):  # a full path to draw
        _, _, _, _, info = renv.step(ctrl(info["true_pose"]))
    renv.set_overlay(
        slam_env.Overlay(
            particle_poses=log.true_poses[-100:],
            path=log.true_poses,
            landmark_means=log.true_landmarks,
            landmark_covs=np.tile(np.eye(2) * 0.1, (41, 1, 1)),
        )
    )
    frame_s = best_of(renv.render, 50)
    result = {
        "machine": f"{platform.machine()} {platform.python_version()}",
        "env_steps_per_s": round(1.0 / step_s),
        "simulate_paper41_loop_s": round(simulate_s, 3),
        "paper41_steps": log.n_steps,
        "render_600px_frame_ms_full_path_and_overlay": round(frame_s * 1e3, 2),
    }
    save_result("env", result, indent=2)
    return result


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
