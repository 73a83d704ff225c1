"""Speed of every preset: ms per control step, ms per scan, and one whole paper41 loop.

Run: ``python benchmarks/bench_agents.py [--particles 100 1000]``; writes
benchmarks/results/agents.json and prints a Markdown table. Run it on an idle
machine: it uses one core.
"""

from __future__ import annotations

import argparse
import platform
import time

from _results import save_result

import agents
import slam_env
from agents.estimator import check_observation

PRESETS = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")


def time_loop(name: str, n_particles: int, log: slam_env.EpisodeLog) -> dict:
    """Replay the log once, timing the control steps and the scans separately."""
    est = agents.make(name, log.config, n_landmarks=log.true_landmarks.shape[0], n_particles=n_particles, seed=1)
    est.reset(log.initial_pose)
    predict_s = update_s = 0.0
    start = time.perf_counter()
    for obs in log.observations():
        t0 = time.perf_counter()
        control, dt, scan = check_observation(obs)
        est.predict(control, dt)
        t1 = time.perf_counter()
        predict_s += t1 - t0
        if scan is not None:
            est.update(*scan)
            update_s += time.perf_counter() - t1
    loop_s = time.perf_counter() - start
    return {
        "agent": name,
        "particles": n_particles,
        "ms_per_control_step": 1e3 * predict_s / log.n_steps,
        "ms_per_scan": 1e3 * update_s / log.n_scans,
        "loop_s": loop_s,
        "real_time_factor": float(log.times[-1] / loop_s),
    }


def main(particles: tuple[int, ...] = (100, 1000)) -> list[dict]:
    log = slam_env.simulate("paper41", "low", seed=0)
    rows = [time_loop(name, n, log) for n in particles for name in PRESETS]
    save_result("agents", {"machine": platform.machine(), "rows": rows}, indent=1)
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--particles", type=int, nargs="+", default=[100, 1000])
    rows = main(tuple(parser.parse_args().particles))
    print("| agent | particles | ms / control step | ms / scan | one loop [s] | x real time |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['agent']} | {r['particles']} | {r['ms_per_control_step']:.3f} | {r['ms_per_scan']:.2f} "
            f"| {r['loop_s']:.2f} | {r['real_time_factor']:.0f} |"
        )
