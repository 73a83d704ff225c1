"""Soak: many laps at high noise, checked throughout, with the memory each lap adds.

paper41 at high noise with the ids hidden, ``--loops`` laps (20), the hybrid
with known association (the log's true ids) and with ML association, 100
particles. After every scan it checks that the particles' poses, weights and
landmark means are finite and that every pose and landmark covariance is
positive semi-definite (smallest eigenvalue above -1e-9 of the largest); it
records the process's resident memory at the end of every lap.

Run: ``python benchmarks/bench_soak.py [--loops 20] [--seed 0]``; writes benchmarks/results/local/soak.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import warnings
from pathlib import Path

import numpy as np
from _results import save_result

import agents
import slam_env


def resident_mb() -> float:
    """Resident memory of this process [MB] (from /proc; the peak where /proc is missing)."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def psd(covs: np.ndarray) -> bool:
    if not len(covs):
        return True
    values = np.linalg.eigvalsh(0.5 * (covs + np.swapaxes(covs, -1, -2)))
    scale = np.maximum(np.abs(values).max(axis=-1), 1e-300)
    return bool(np.all(values[..., 0] >= -1e-9 * scale))


def soak(log: slam_env.EpisodeLog, association: str, laps: int, seed: int) -> dict:
    est = agents.for_log("hybrid", log, n_particles=100, seed=seed, association=association)
    est.reset(log.initial_pose.copy())
    scans = set(log.scan_steps.tolist())
    lap_steps = max(log.n_steps // laps, 1)
    memory, failures = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the divergence guard's warning is reported below
        for k, obs in enumerate(log.observations()):
            est.observe(obs)
            if k in scans:
                ps = est.particles
                used = ps.exists
                ok = (np.isfinite(ps.poses).all() and np.isfinite(ps.log_weights).all()
                      and np.isfinite(ps.landmark_means[used]).all() and psd(ps.pose_covs)
                      and psd(ps.landmark_covs[used]))  # fmt: skip
                if not ok:
                    failures.append(k)
            if (k + 1) % lap_steps == 0:
                memory.append(resident_mb())
    estimate = est.estimate()
    error = float(np.linalg.norm(estimate.pose_mean[:2] - log.true_poses[-1, :2]))
    growth = np.diff(memory)
    return {
        "association": association,
        "scans_checked": len(scans),
        "scans_failing_checks": len(failures),
        "final_position_error_m": error,
        "landmarks": len(estimate.landmark_ids),
        "diverged": bool(est.diagnostics().get("diverged", False)),
        "memory_mb_per_lap": memory,
        "memory_growth_mb_per_lap_median": float(np.median(growth)) if len(growth) else 0.0,
    }


def main(loops: int, seed: int) -> dict:
    hidden = slam_env.simulate("paper41", "high", seed=seed, loops=loops, hide_ids=True)
    known = dataclasses.replace(hidden, scan_ids=hidden.scan_true_ids.copy())
    return {"loops": loops, "seed": seed, "runs": [soak(known, "known", loops, seed), soak(hidden, "ml", loops, seed)]}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--loops", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    result = main(args.loops, args.seed)
    save_result("soak", result, indent=1)
    for run in result["runs"]:
        print(json.dumps({k: v for k, v in run.items() if k != "memory_mb_per_lap"}))
