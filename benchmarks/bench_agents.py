"""Speed of every preset on one paper41 loop (135.8 s simulated), numpy and numba backends side by side.

Each figure is one whole replay (``agents.replay.record``: the filter and the
replay around it), low noise, known association, the same log for every run.
The numba kernels are compiled (or loaded from numba's on-disk cache) once
before any timing, and that time is reported on its own (``compile_s``).
``--big N`` adds the hybrid at N particles, each in a fresh process so that its
peak memory (``peak_rss_mb``) is its own.

Run: ``python benchmarks/bench_agents.py [--particles 100 1000] [--backends numpy numba] [--big 10000]``;
writes benchmarks/results/local/agents.json and prints a Markdown table. Run it on an
idle machine: it uses one core.
"""

from __future__ import annotations

import argparse
import multiprocessing
import platform
import resource
import time

from _results import save_result

import agents
import slam_env
from agents.fastslam.backend import warm_up
from agents.replay import record

PRESETS = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")
SIMULATED_S = 135.8


def time_loop(name: str, n_particles: int, backend: str, log: slam_env.EpisodeLog) -> dict:
    """One replay of ``log``."""
    est = agents.make(name, log, n_particles=n_particles, seed=1, backend=backend)
    start = time.perf_counter()
    record(est, log)
    loop_s = time.perf_counter() - start
    return {
        "agent": name,
        "particles": n_particles,
        "backend": backend,
        "loop_s": loop_s,
        "us_per_particle_step": 1e6 * loop_s / (n_particles * log.n_steps),
        "real_time_factor": float(log.times[-1] / loop_s),
    }


def _big_run(args: tuple[str, int, str]) -> dict:
    """A run in a fresh (spawned) process: its time and its peak resident memory."""
    name, n_particles, backend = args
    warm_up()
    row = time_loop(name, n_particles, backend, slam_env.simulate("paper41", "low", seed=0))
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def main(particles=(100, 1000), backends=("numpy", "numba"), big=()) -> dict:
    compile_s = warm_up() if "numba" in backends else 0.0
    log = slam_env.simulate("paper41", "low", seed=0)
    # interleaved so that load on the machine hits both backends alike
    rows = [time_loop(name, n, backend, log) for n in particles for name in PRESETS for backend in backends]
    context = multiprocessing.get_context("spawn")
    for n in big:
        for backend in backends:
            with context.Pool(1) as pool:
                rows.append(pool.apply(_big_run, (("hybrid", n, backend),)))
    result = {"machine": platform.machine(), "compile_s": compile_s, "rows": rows}
    save_result("agents", result, indent=1)
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--backends", nargs="+", choices=["numpy", "numba"], default=["numpy", "numba"])
    parser.add_argument("--big", type=int, nargs="*", default=[], help="hybrid particle counts run in a fresh process")
    args = parser.parse_args()
    result = main(tuple(args.particles), tuple(args.backends), tuple(args.big))
    print(f"numba kernels compiled or loaded in {result['compile_s']:.1f} s (not in the figures below)\n")
    print("| agent | particles | backend | one loop [s] | x real time | us per particle-step | peak memory [MB] |")
    print("|---|---:|---|---:|---:|---:|---:|")
    for r in result["rows"]:
        peak = f"{r['peak_rss_mb']:.0f}" if "peak_rss_mb" in r else ""
        print(
            f"| {r['agent']} | {r['particles']} | {r['backend']} | {r['loop_s']:.2f} | {r['real_time_factor']:.1f} "
            f"| {r['us_per_particle_step']:.3f} | {peak} |"
        )
