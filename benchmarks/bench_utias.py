"""UTIAS MRCLAM Dataset 6, robots 1-5: ATE and landmark RMSE of dead reckoning and three
estimators (100 particles), with known and with estimated (ML) association.

Run: ``python benchmarks/bench_utias.py [--path DIR] [--jobs 2] [--backend numpy|numba] [--name utias]
[--associations known ml jcbb] [--estimators fastslam2 ...] [--log-noise sigma_b=0.015 ...]``;
writes benchmarks/results/local/<name>.json and prints a Markdown table (the README's is ``--backend numpy``).
``--log-noise`` replaces fields of the filters' noise model (``slam_env.datasets.UTIAS_NOISE``).
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _results import save_result

from agents.experiment.options import parse_option
from agents.experiment.plugins import resolve_agent
from agents.replay import replay
from slam_env.datasets import UTIAS_NOISE, load_utias

DEFAULT_PATH = Path(__file__).resolve().parents[2] / "shared" / "data" / "utias_mrclam" / "MRCLAM_Dataset6"
ESTIMATORS = ("deadreckoning", "fastslam2", "ufastslam", "hybrid")
ASSOCIATIONS = ("known", "ml")


def one_robot(task: tuple[str, int, dict, tuple[str, ...], tuple[str, ...], dict]) -> list[dict]:
    path, robot, options, associations, estimators, noise = task
    log = load_utias(path, robot, noise=dataclasses.replace(UTIAS_NOISE, **noise))
    rows = []
    for association in associations:
        for name in estimators:
            if name == "deadreckoning" and association != "known":
                continue
            agent = resolve_agent(name)(log, 100, 1, association, options if name != "deadreckoning" else None)
            result = replay(agent, log)  # slam-run's estimator seed 1
            m = result.metrics()
            rows.append(
                {
                    "robot": robot,
                    "estimator": name,
                    "association": association,
                    "ate_m": m.get("ate_m"),
                    "landmark_rmse_m": m["aligned_landmark_rmse_m"],  # both after the path's rigid alignment
                    "map_ospa_m": m["aligned_map_ospa_m"],
                    "landmarks": int(m["landmarks"]),
                    "wall_time_s": m["wall_time_s"],
                    "log_duration_s": float(log.times[-1]),
                }
            )
    return rows


def main(path: Path = DEFAULT_PATH, jobs: int = 2, options: dict | None = None, name: str = "utias",
         associations: tuple[str, ...] = ASSOCIATIONS, estimators: tuple[str, ...] = ESTIMATORS,
         noise: dict | None = None) -> list[dict]:  # fmt: skip
    tasks = [(str(path), k, dict(options or {}), associations, estimators, dict(noise or {})) for k in range(1, 6)]
    with ProcessPoolExecutor(jobs) as pool:
        rows = [r for part in pool.map(one_robot, tasks) for r in part]
    save_result(name, rows, indent=1)
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| estimator | association | ATE [m], robots 1-5 | mean ATE [m] | landmark RMSE [m] (map OSPA for ml) | "
        "wall time per robot [s] |",
        "|---|---|---|---:|---:|---:|",
    ]
    for association in dict.fromkeys(r["association"] for r in rows):
        for name in dict.fromkeys(r["estimator"] for r in rows):
            sel = [r for r in rows if r["estimator"] == name and r["association"] == association]
            if not sel:
                continue
            ate = [r["ate_m"] for r in sel]
            key = "landmark_rmse_m" if association == "known" else "map_ospa_m"
            lm = np.mean([r[key] for r in sel])
            lines.append(
                f"| {name} | {association} | {', '.join(f'{a:.2f}' for a in ate)} | {np.mean(ate):.3f} | {lm:.3f} "
                f"| {np.mean([r['wall_time_s'] for r in sel]):.1f} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--path", type=Path, default=DEFAULT_PATH)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--backend", choices=["numpy", "numba"], help="the filters' backend (default: theirs)")
    parser.add_argument("--name", default="utias", help="results file name")
    parser.add_argument("--associations", nargs="+", choices=["known", "ml", "jcbb"], default=list(ASSOCIATIONS))
    parser.add_argument("--estimators", nargs="+", choices=list(ESTIMATORS), default=list(ESTIMATORS))
    parser.add_argument("--log-noise", action="append", default=[], metavar="KEY=VALUE",
                        help="the filters' noise, repeatable: sigma_v, sigma_g, sigma_r, sigma_b")  # fmt: skip
    args = parser.parse_args()
    options = {"backend": args.backend} if args.backend else {}
    noise = dict(parse_option(text) for text in args.log_noise)
    unknown = set(noise) - {f.name for f in dataclasses.fields(UTIAS_NOISE)}
    if unknown:
        parser.error(f"--log-noise: unknown name(s) {sorted(unknown)}")
    rows = main(args.path, args.jobs, options, args.name, tuple(args.associations), tuple(args.estimators), noise)
    print(table(rows))
