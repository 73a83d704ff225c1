"""Which true landmark each ML association decision went to: a diagnostic of estimated association
on a log that knows its landmark ids (UTIAS MRCLAM's barcodes, or a simulated log).

Run: ``python benchmarks/audit_association.py [--path DIR] [--robots 1 2 3 4 5] [--seeds 1]
[--estimators fastslam2 ...] [--odometry-scale held-out] [--backend numba] [--slots ROBOT]
[--name audit_association]``; prints a Markdown table and writes benchmarks/results/local/<name>.json.

Every slot of every particle keeps a count of the true ids of the measurements that updated it; the
counts follow the particles through resampling. Per run, weighted by the particles' weights at each
decision:

- ``other_member_share``: of the updates of a slot that had been updated before, the share whose
  measurement belongs to another landmark than the one that had most often updated the slot;
- ``new_while_held_share``: of the new landmarks started, the share started for a landmark of which
  the particle already held a slot (one that this landmark had most often updated);
- ``best_particle_purity``: in the most probable particle at the end, the share of its slots' updates
  that came from each slot's most frequent landmark.

With ``--slots ROBOT`` the table is followed by the composition of that robot's best particle's slots.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from _results import save_result
from bench_utias import DEFAULT_PATH

from agents.experiment.plugins import resolve_agent
from agents.fastslam.association import NEW, UPDATE
from agents.replay import replay
from slam_env.datasets import load_utias, odometry_scale_from_truth
from slam_env.log import EpisodeLog


class AssociationAudit:
    """Counts, per particle and slot, the true ids matched to it (wrap the agent before the replay)."""

    def __init__(self, log: EpisodeLog, association: Any):
        self.true_ids = np.split(np.asarray(log.scan_true_ids), log.scan_offsets[1:-1])
        self.n_ids = len(log.true_landmarks)
        self.association, self.begin_scan = association, association.begin_scan
        association.begin_scan = self._begin_scan  # the filter looks the method up on its association
        self.scan = 0
        self.ps: Any = None
        self.updates = self.other_member = self.new = self.new_while_held = 0.0

    def _begin_scan(self, ps: Any, ids: np.ndarray, z: np.ndarray, predicted_covs: np.ndarray) -> Any:
        if ps is not self.ps:
            self._follow(ps)
        truth = self.true_ids[self.scan]
        if len(truth) != len(z) or self.association.nearest_first:
            raise ValueError("the audit needs the log's scans in order, as they came")
        self.scan += 1
        return _AuditedScan(self.begin_scan(ps, ids, z, predicted_covs), self, truth)

    def _follow(self, ps: Any) -> None:
        """Give ``ps`` the counts (N, M, L) and make resampling and growth carry them."""
        self.ps = ps
        ps.true_id_counts = np.zeros((ps.n, ps.capacity, self.n_ids))
        take, grow = ps.take, ps.ensure_capacity

        def take_counts(indices: np.ndarray) -> None:
            take(indices)
            ps.true_id_counts = ps.true_id_counts[indices]

        def grow_counts(landmark_id: int) -> None:
            before = ps.capacity
            grow(landmark_id)
            extra = np.zeros((ps.n, ps.capacity - before, self.n_ids))
            ps.true_id_counts = np.concatenate([ps.true_id_counts, extra], axis=1)

        ps.take, ps.ensure_capacity = take_counts, grow_counts

    def record(self, decision: Any, true_id: int) -> None:
        """Tally one measurement's decision (of landmark ``true_id``) for every particle, by its weight."""
        ps, weights = self.ps, self.ps.weights()
        counts = ps.true_id_counts
        rows = decision.rows[UPDATE]
        if rows.size:
            slot_counts = counts[rows, decision.slots[rows]]
            seen = slot_counts.sum(axis=1) > 0
            other = seen & (np.argmax(slot_counts, axis=1) != true_id)
            self.updates += weights[rows][seen].sum()
            self.other_member += weights[rows][other].sum()
            counts[rows, decision.slots[rows], true_id] += 1
        rows = decision.rows[NEW]
        if rows.size:
            owner = np.argmax(counts[rows], axis=2)  # (R, M): each slot's most frequent landmark
            held = (ps.exists[rows] & (counts[rows].sum(axis=2) > 0) & (owner == true_id)).any(axis=1)
            self.new += weights[rows].sum()
            self.new_while_held += weights[rows][held].sum()

    def summary(self) -> dict[str, Any]:
        """The module docstring's three shares (None where nothing was counted) and the best particle's slots,
        each a mapping of true id to updates."""
        if self.ps is None:
            raise ValueError("the audit saw no scan: replay the agent over a log with measurements first")
        ps = self.ps
        best = int(np.argmax(ps.log_weights))
        counts = ps.true_id_counts[best][ps.exists[best]]
        counts = counts[counts.sum(axis=1) > 0]
        return {
            "other_member_share": float(self.other_member / self.updates) if self.updates else None,
            "new_while_held_share": float(self.new_while_held / self.new) if self.new else None,
            "best_particle_purity": float(counts.max(axis=1).sum() / counts.sum()) if counts.size else None,
            "best_particle_slots": [{int(i): int(c) for i, c in enumerate(row) if c} for row in counts],
        }


class _AuditedScan:
    """A scan of the association that reports each decision to the audit; everything else is the scan's."""

    def __init__(self, scan: Any, audit: AssociationAudit, true_ids: np.ndarray):
        self._scan, self._audit, self._true_ids = scan, audit, true_ids

    def __getattr__(self, name: str) -> Any:
        return getattr(self._scan, name)

    def decide(self, k: int) -> Any:
        decision = self._scan.decide(k)
        self._audit.record(decision, int(self._true_ids[k]))
        return decision

    def place_new(self, rows: np.ndarray, slots: np.ndarray) -> np.ndarray:
        placed = self._scan.place_new(rows, slots)
        self._audit.ps.true_id_counts[rows, placed] = 0.0  # a reused slot starts afresh
        return placed


def audit_run(log: EpisodeLog, estimator: str, seed: int, options: dict, particles: int = 100) -> dict[str, Any]:
    """One ML run of ``estimator`` over ``log`` with the audit; its ATE and map OSPA beside the shares."""
    agent = resolve_agent(estimator)(log, particles, seed, "ml", options)
    audit = AssociationAudit(log, agent.association)
    metrics = replay(agent, log).metrics()
    return {"ate_m": metrics.get("ate_m"), "map_ospa_m": metrics.get("aligned_map_ospa_m"),
            "landmarks": int(metrics["landmarks"]), **audit.summary()}  # fmt: skip


def _share(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def main() -> None:
    """The command line (the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--path", type=Path, default=DEFAULT_PATH)
    parser.add_argument("--robots", nargs="+", type=int, default=[1, 2, 3, 4, 5])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1])
    parser.add_argument("--estimators", nargs="+", default=["fastslam2", "hybrid", "ufastslam"])
    parser.add_argument("--odometry-scale", choices=["held-out", "none"], default="none",
                        help="held-out: each robot's factors from the other four (as bench_utias.py)")  # fmt: skip
    parser.add_argument("--backend", choices=["numpy", "numba"], default=None)
    parser.add_argument("--name", default="audit_association", help="results file name")
    parser.add_argument("--slots", type=int, default=None, metavar="ROBOT",
                        help="print the composition of this robot's best particle's slots")  # fmt: skip
    args = parser.parse_args()
    options = {"backend": args.backend} if args.backend else {}
    rows = []
    for robot in args.robots:
        others = [k for k in range(1, 6) if k != robot]
        scale = odometry_scale_from_truth(args.path, others) if args.odometry_scale == "held-out" else (1.0, 1.0)
        log = load_utias(args.path, robot, odometry_scale=scale)
        for estimator in args.estimators:
            for seed in args.seeds:
                rows.append({"robot": robot, "estimator": estimator, "seed": seed,
                             **audit_run(log, estimator, seed, options)})  # fmt: skip
    save_result(args.name, rows, indent=1)
    print("| estimator | robot | seed | ATE [m] | map OSPA [m] | landmarks | other member | new while held | purity |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['estimator']} | {r['robot']} | {r['seed']} | {r['ate_m']:.3f} | {r['map_ospa_m']:.3f} | "
              f"{r['landmarks']} | {_share(r['other_member_share'])} | {_share(r['new_while_held_share'])} | "
              f"{_share(r['best_particle_purity'])} |")  # fmt: skip
    for r in rows:
        if r["robot"] == args.slots:
            print(f"\n{r['estimator']}, robot {r['robot']}, seed {r['seed']}: the best particle's slots (id: updates)")
            for slot in r["best_particle_slots"]:
                print("  " + ", ".join(f"{i}: {c}" for i, c in sorted(slot.items(), key=lambda t: -t[1])))


if __name__ == "__main__":
    main()
