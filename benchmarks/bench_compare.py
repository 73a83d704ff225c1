"""Wall time of the full default comparison (2 noise levels x 10 runs x 3 agents x 100 particles).

Run: ``python benchmarks/bench_compare.py [--runs 10] [--jobs 2]``; writes
benchmarks/results/local/compare_<runs>runs.json. It runs ``slam-compare`` into a
temporary folder, so nothing is resumed.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

from _results import save_result

from agents.experiment.compare_cli import main as slam_compare


def main(runs: int = 10, jobs: int = 2) -> dict:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        code = slam_compare(["--runs", str(runs), "--jobs", str(jobs), "--out", out, "--no-progress"])
        elapsed = time.perf_counter() - start
    result = {"runs": runs, "jobs": jobs, "cores": os.cpu_count(), "exit_code": code, "wall_time_s": round(elapsed, 1)}
    save_result(f"compare_{runs}runs", result, indent=2)
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print(json.dumps(main(args.runs, args.jobs), indent=2))
