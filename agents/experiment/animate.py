"""An animation of one run: the env's renderer with the estimate overlay, saved as a GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import slam_env
from agents.experiment.plugins import resolve_agent
from agents.experiment.spec import ExperimentSpec, SimulatedLogs


def animate_run(spec: ExperimentSpec, out: Path, *, noise: str | None = None, every: int = 40, size: int = 480) -> Path:
    """Drive the first run's episode again, step the first agent with it, draw every ``every`` steps.

    The episode is the same as the experiment's (same scenario, noise and seed),
    so the picture shows what the runs measured. Returns the GIF's path.
    """
    from PIL import Image

    logs = spec.logs
    if not isinstance(logs, SimulatedLogs):
        raise ValueError("--animate draws simulated runs only")
    noise = noise or logs.noise[0]
    seed, name, position = logs.indices[0], spec.agents[-1], len(spec.agents) - 1
    env = slam_env.LandmarkSLAMEnv(
        scenario=logs.scenario, noise=noise, loops=logs.loops, render_mode="rgb_array", render_size=size
    )
    estimator = resolve_agent(name)(
        logs.load(noise, seed), spec.particles, spec.seed_of(seed, position), spec.association, dict(spec.options)
    )
    controller = slam_env.WaypointController(env.scenario.waypoints, env.config.vehicle, env.config.dt, logs.loops)
    obs, info = env.reset(seed=seed)
    estimator.reset(info["true_pose"])
    frames = []
    done = False
    step = 0
    while not done:
        obs, _, terminated, truncated, info = env.step(controller(info["true_pose"]))
        estimator.observe(obs)
        done = terminated or truncated
        step += 1
        if step % every == 0 or done:
            est = estimator.estimate()
            env.set_overlay(
                slam_env.Overlay(
                    particle_poses=est.particle_poses,
                    path=np.asarray(estimator.path),
                    landmark_means=est.landmark_means,
                    landmark_covs=est.landmark_covs,
                )
            )
            frame = env.render()
            assert frame is not None  # rgb_array mode returns the frame
            frames.append(Image.fromarray(frame))
    env.close()
    path = out / f"animation_{noise}_{name.replace(':', '_').replace('/', '_')}.gif"
    tmp = path.with_name(f".{path.stem}.tmp.gif")
    frames[0].save(tmp, save_all=True, append_images=frames[1:], duration=80, loop=0)
    tmp.replace(path)
    return path
