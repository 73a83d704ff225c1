"""Speed of every preset on one paper41 loop (135.8 s simulated), numpy and numba backends side by side.

Each figure is one whole replay (``agents.replay.record``: the filter and the
replay around it), low noise, known association, the same log for every run.
The numba backend runs twice: on one thread, and with its kernels' particles
split over every core (``threads``; from ``PARALLEL_MIN_PARTICLES`` particles on,
the same numbers). The numba kernels are compiled (or loaded from numba's
on-disk cache) once before any timing, and that time is reported on its own:
``compile_s`` is this process's load, ``first_compile_s`` a compile from an
empty cache in a fresh process (what the first run on a machine pays).
``--big N`` adds the hybrid at N particles, each in a fresh process so that its
peak memory (``peak_rss_mb``) is its own. ``--growth R`` measures how the hybrid's
time per particle grows from 1,000 to 10,000 particles: R runs of each size,
alternating, on one thread and on every core, and the fastest run of each
(this machine's timings move by tens of percent from run to run, and the
fastest is the one least slowed by other load). ``--blas-own-threads`` leaves
BLAS on its own threads (the compiled backend puts it on one,
:func:`agents.fastslam.kernel_threads.blas_on_one_thread`), to measure what that
limit is for.

Run: ``python benchmarks/bench_agents.py [--particles 100 1000] [--backends numpy numba] [--big 10000] [--growth 3]
[--blas-own-threads] [--name agents]``; writes benchmarks/results/local/<name>.json and prints a Markdown
table. Run it on an idle machine.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

from _results import save_result

import agents
import slam_env
from agents.fastslam.backend import kernel_threads, set_kernel_threads, warm_up
from agents.replay import record

PRESETS = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")
SIMULATED_S = 135.8


def time_loop(name: str, n_particles: int, backend: str, log: slam_env.EpisodeLog, threads: int = 1) -> dict:
    """One replay of ``log``, the numba kernels on at most ``threads`` threads."""
    threads = set_kernel_threads(threads)
    est = agents.make(name, log, n_particles=n_particles, seed=1, backend=backend)
    start = time.perf_counter()
    record(est, log)
    loop_s = time.perf_counter() - start
    return {
        "agent": name,
        "particles": n_particles,
        "backend": backend,
        "threads": threads if backend == "numba" else 1,
        "loop_s": loop_s,
        "us_per_particle_step": 1e6 * loop_s / (n_particles * log.n_steps),
        "real_time_factor": float(log.times[-1] / loop_s),
    }


_BLAS_OWN = "BENCH_AGENTS_BLAS_OWN_THREADS"


def leave_blas_threads() -> None:
    """Keep the backend from putting BLAS on one thread (``--blas-own-threads``): both places it reaches the limit
    from."""
    from agents.fastslam import kernel_threads, kernels

    kernel_threads.blas_on_one_thread = kernels.blas_on_one_thread = lambda: False


def _big_run(args: tuple[str, int, str, int]) -> dict:
    """A run in a fresh (spawned) process: its time and its peak resident memory."""
    name, n_particles, backend, threads = args
    if os.environ.get(_BLAS_OWN) == "1":
        leave_blas_threads()
    warm_up()
    row = time_loop(name, n_particles, backend, slam_env.simulate("paper41", "low", seed=0), threads)
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def growth(repeats: int, log: slam_env.EpisodeLog, cores: int, sizes: tuple[int, int] = (1000, 10000)) -> list[dict]:
    """The hybrid's fastest time per particle-step at each of ``sizes`` over ``repeats`` alternating runs, on
    one thread and on ``cores``, and its growth from the first size to the second."""
    rows = []
    for threads in sorted({1, cores}):
        fastest = dict.fromkeys(sizes, math.inf)
        for _ in range(repeats):
            for n in sizes:
                fastest[n] = min(fastest[n], time_loop("hybrid", n, "numba", log, threads)["us_per_particle_step"])
        rows.append({"threads": threads, "repeats": repeats, "fastest_us_per_particle_step": fastest,
                     "growth": fastest[sizes[1]] / fastest[sizes[0]] - 1.0})  # fmt: skip
    return rows


def first_compile_s() -> float:
    """The kernels' compile time from an empty cache, in a fresh process (the machine's own cache is untouched)."""
    with tempfile.TemporaryDirectory() as cache:
        code = "from agents.fastslam.backend import warm_up; print(warm_up())"
        out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "NUMBA_CACHE_DIR": cache},
                             check=True, capture_output=True, text=True)  # fmt: skip
    return float(out.stdout.split()[-1])


def main(particles=(100, 1000), backends=("numpy", "numba"), big=(), growth_repeats=0, name="agents") -> dict:
    compile_s = warm_up() if "numba" in backends else 0.0
    cores = kernel_threads()
    variants = [(b, t) for b in backends for t in ((1, cores) if b == "numba" and cores > 1 else (1,))]
    log = slam_env.simulate("paper41", "low", seed=0)
    # interleaved so that load on the machine hits every variant alike
    rows = [time_loop(name, n, b, log, t) for n in particles for name in PRESETS for b, t in variants]
    context = multiprocessing.get_context("spawn")
    for n in big:
        for backend, threads in variants:
            with context.Pool(1) as pool:
                rows.append(pool.apply(_big_run, (("hybrid", n, backend, threads),)))
    result = {"machine": platform.machine(), "cores": cores, "compile_s": compile_s,
              "first_compile_s": first_compile_s() if "numba" in backends else 0.0, "rows": rows}  # fmt: skip
    if growth_repeats:
        result["growth"] = growth(growth_repeats, log, cores)
    save_result(name, result, indent=1)
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, nargs="*", default=[100, 1000])
    parser.add_argument("--backends", nargs="+", choices=["numpy", "numba"], default=["numpy", "numba"])
    parser.add_argument("--big", type=int, nargs="*", default=[], help="hybrid particle counts run in a fresh process")
    parser.add_argument("--growth", type=int, default=0, metavar="R",
                        help="R alternating runs of the hybrid at 1,000 and 10,000 particles (numba)")  # fmt: skip
    parser.add_argument("--blas-own-threads", action="store_true",
                        help="leave BLAS on its own threads (to measure what the one-thread limit is for)")  # fmt: skip
    parser.add_argument("--name", default="agents", help="results file name (agents)")
    args = parser.parse_args()
    if args.blas_own_threads:
        leave_blas_threads()
        os.environ[_BLAS_OWN] = "1"  # for the --big runs' spawned processes
    result = main(tuple(args.particles), tuple(args.backends), tuple(args.big), args.growth, args.name)
    print(f"numba kernels loaded in {result['compile_s']:.1f} s, compiled from an empty cache in "
          f"{result['first_compile_s']:.1f} s (neither in the figures below)\n")  # fmt: skip
    print("| agent | particles | backend | threads | one loop [s] | x real time | us per particle-step "
          "| peak memory [MB] |")  # fmt: skip
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for r in result["rows"]:
        peak = f"{r['peak_rss_mb']:.0f}" if "peak_rss_mb" in r else ""
        print(
            f"| {r['agent']} | {r['particles']} | {r['backend']} | {r['threads']} | {r['loop_s']:.2f} "
            f"| {r['real_time_factor']:.1f} "
            f"| {r['us_per_particle_step']:.3f} | {peak} |"
        )
    for g in result.get("growth", []):
        sizes = ", ".join(f"{n}: {us:.3f} us" for n, us in g["fastest_us_per_particle_step"].items())
        print(
            f"growth on {g['threads']} thread(s), fastest of {g['repeats']}: {sizes} per particle-step, "
            f"{100 * g['growth']:+.1f}%"
        )
