"""Drive one scripted paper41 episode and save a picture of the last frame.

Run: ``python examples/drive_episode.py [out.png]``
"""

from __future__ import annotations

import sys

import gymnasium as gym
from matplotlib.image import imsave

import slam_env


def main(out: str = "episode.png") -> str:
    env = gym.make(slam_env.ENV_ID, scenario="paper41", noise="low", render_mode="rgb_array")
    controller = slam_env.WaypointController(
        env.unwrapped.scenario.waypoints, env.unwrapped.config.vehicle, env.unwrapped.config.dt
    )
    obs, info = env.reset(seed=0)
    scans = 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _reward, terminated, truncated, info = env.step(controller(info["true_pose"]))
        scans += bool(obs["mask"].any())
    frame = env.render()
    env.close()
    imsave(out, frame)
    print(f"{info['step']} steps, {scans} scans, {info['time']:.1f} s simulated; picture in {out}")
    return out


if __name__ == "__main__":
    main(*sys.argv[1:2])
