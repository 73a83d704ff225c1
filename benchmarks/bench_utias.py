"""UTIAS MRCLAM Dataset 6, robots 1-5: ATE and landmark RMSE of dead reckoning and three
estimators (100 particles unless ``--particles``), with known and with estimated (ML) association.

Run: ``python benchmarks/bench_utias.py [--path DIR] [--jobs 2] [--backend numpy|numba] [--name utias]
[--associations known ml jcbb] [--estimators fastslam2 ...] [--log-noise sigma_b=0.015 ...]
[--option miss_penalty=0.3 ...] [--seeds 1 2 3] [--particles 100] [--max-range 9] [--true-path]
[--merge-clusters 0.3] [--odometry-scale held-out|V W] [--odometry-curvature held-out|K]
[--range-residuals]``; writes
benchmarks/results/local/<name>.json and prints a Markdown table (the README's is ``--backend numpy``).
``--log-noise`` replaces fields of the filters' noise model (``slam_env.datasets.UTIAS_NOISE``);
``--option`` sets estimator settings (as ``slam-run --option``); ``--seeds`` are the estimators' seeds
(default 1, slam-run's), and the table's per-robot ATEs are their means. ``--true-path`` is a
diagnostic of mapping alone: after every prediction each particle's pose is set to the motion
capture's (interpolated over its gaps), so the map's errors are the association's and the landmark
management's; with ``fastslam1`` the pose stays there, FastSLAM 2.0's proposal moves it off again.
``--merge-clusters D`` is a diagnostic of the path alone: the barcodes of landmarks within D m of
each other (chained) are replaced by one id, so known association sees each cluster as one landmark
and maps it where its members' measurements average out: what merging the clusters, consistently,
costs the path.
``--odometry-scale V W`` multiplies the logged speed and turn rate by V and W (a wheel calibration);
``--odometry-scale held-out`` takes each robot's factors from the motion capture of the other four
(:func:`slam_env.datasets.odometry_scale_from_truth`), so that no robot is calibrated on its own
ground truth. ``--odometry-curvature K`` adds K [rad/m] per metre driven to the turn rate (unequal
wheels); ``held-out`` fits it on the other four robots, under the scale this robot gets
(:func:`slam_env.datasets.odometry_curvature_from_truth`).

Each row's ``map_ospa_m`` scores the map estimate; ``map_ospa_every_landmark_m`` scores every landmark
of the most probable particle, with what ``report_after`` and ``report_detection_share`` leave out.

The script also prints each robot's detection probability: the share of the scans in which a
landmark that the true pose puts in the camera's view (the existence counters' 95% margin) is
detected; and the share of the measurements whose nearest landmark, with the true pose and map and
the filters' R (``--log-noise`` changes it), is not their own: what per-measurement association gets
wrong even with the path and the map given. ``--range-residuals`` prints, instead of running the
filters, the residuals against the truth and the detection probability per bin of the true range, and
how the calibrated odometry's error grows over windows of 1, 5 and 20 s beside what the filters'
control noise gives (:func:`odometry_residuals`).
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from _maps import landmarks_as_reported
from _results import save_result

from agents.experiment.options import parse_option
from agents.experiment.plugins import resolve_agent
from agents.fastslam.existence import ExistenceCounters
from agents.gwi.gaussian import mahalanobis_2d, wrapped_difference
from agents.metrics import ospa
from agents.models import RangeBearingModel
from agents.replay import replay
from slam_env.datasets import (
    UTIAS_NOISE,
    UTIAS_SENSOR,
    check_odometry_curvature,
    check_odometry_scale,
    load_utias,
    odometry_curvature_from_truth,
    odometry_scale_from_truth,
)
from slam_env.geometry import wrap_angle

DEFAULT_PATH = Path(__file__).resolve().parents[2] / "shared" / "data" / "utias_mrclam" / "MRCLAM_Dataset6"
ESTIMATORS = ("deadreckoning", "fastslam2", "ufastslam", "hybrid")
ASSOCIATIONS = ("known", "ml")


def _in_view_and_detected(log: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Over the scans with a true pose, (S, M) masks of the landmarks that the true pose puts in the camera's
    view (the existence counters' 95% margin) and of those detected, and their true ranges [m]."""
    pose = log.true_poses[log.scan_steps]
    ok = np.isfinite(pose).all(axis=1)
    model = RangeBearingModel()
    z = model.predict(np.where(ok[:, None], pose, 0.0)[:, None, :], log.true_landmarks[None, :, :])
    counters = ExistenceCounters(model, UTIAS_SENSOR.max_range, UTIAS_SENSOR.field_of_view)
    in_view = counters.in_view(z[..., 0], z[..., 1])
    detected = np.zeros_like(in_view)
    scan = np.repeat(np.arange(log.n_scans), np.diff(log.scan_offsets))
    known = log.scan_true_ids >= 0
    detected[scan[known], log.scan_true_ids[known]] = True
    return in_view[ok], (detected & in_view)[ok], z[..., 0][ok]


def detection_probability(log: Any) -> float:
    """The share of (scan, landmark) pairs with the landmark in view from the true pose (as the existence
    counters judge it) that detect it."""
    in_view, detected, _ = _in_view_and_detected(log)
    return float(detected.sum() / in_view.sum())


DETECTION_BINS_M = (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0)


def detection_by_range(path: Path, robots: tuple[int, ...] = (1, 2, 3, 4, 5)) -> str:
    """``--range-residuals``, second table: :func:`detection_probability` pooled over ``robots`` per bin of the
    true range (bins without a pair in view are left out), beside p / (1 - p): the ``miss_penalty`` at which
    a real landmark's existence counter neither grows nor falls on average at that range."""
    pairs = [_in_view_and_detected(load_utias(path, robot)) for robot in robots]
    detected = np.concatenate([found[in_view] for in_view, found, _ in pairs])  # over the pairs in view
    ranges = np.concatenate([r[in_view] for in_view, _, r in pairs])
    lines = ["| true range [m] | in view | detected | break-even miss_penalty |", "|---|---:|---:|---:|"]
    for lo, hi in zip((0.0, *DETECTION_BINS_M[:-1]), DETECTION_BINS_M, strict=True):
        sel = (ranges >= lo) & (ranges < hi)
        if not sel.any():
            continue
        share = float(detected[sel].mean())
        odds = f"{share / (1.0 - share):.2f}" if share < 1 else "inf"
        lines.append(f"| {lo:g}-{hi:g} | {int(sel.sum())} | {share:.3f} | {odds} |")
    return "\n".join(lines)


def nearest_landmark_error(log: Any) -> tuple[float, int]:
    """With the true pose and the true map: the share of the measurements whose nearest landmark, in
    squared Mahalanobis distance under the log's R, is not the one their barcode names; and how many
    measurements have a true pose. A lower bound on what per-measurement association gets wrong."""
    steps = np.repeat(log.scan_steps, np.diff(log.scan_offsets))
    pose = log.true_poses[steps]
    ok = np.isfinite(pose).all(axis=1) & (log.scan_true_ids >= 0)
    z = np.column_stack([log.scan_ranges, log.scan_bearings])[ok]
    model = RangeBearingModel()
    z_hat = model.predict(pose[ok][:, None, :], log.true_landmarks[None, :, :])  # (Z, M, 2)
    innovation = wrapped_difference(z[:, None, :], z_hat, model.angle_dims)
    grown = RangeBearingModel(range_noise_per_m=log.config.noise.sigma_r_per_m)
    noise = np.broadcast_to(grown.noise_cov(log.config.measurement_noise_cov, z), (len(z), 2, 2))  # R at each range
    d2 = mahalanobis_2d(innovation, noise[:, None])[0]
    return float(np.mean(np.argmin(d2, axis=1) != log.scan_true_ids[ok])), int(ok.sum())


RANGE_BINS_M = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 9.0)


def range_residuals(path: Path, robots: tuple[int, ...] = (1, 2, 3, 4, 5), min_count: int = 20) -> str:
    """``--range-residuals``: the measurements' range and bearing residuals against the true pose and map,
    pooled over ``robots``, per bin of the true range (bins with at least ``min_count`` measurements): the
    median and the robust standard deviation (interquartile range / 1.349), the figures behind
    ``UTIAS_NOISE``'s growth with the range."""
    residuals, ranges = [], []
    model = RangeBearingModel()
    for robot in robots:
        log = load_utias(path, robot)
        pose = log.true_poses[np.repeat(log.scan_steps, np.diff(log.scan_offsets))]
        ok = np.isfinite(pose).all(axis=1) & (log.scan_true_ids >= 0)
        z_hat = model.predict(pose[ok], log.true_landmarks[log.scan_true_ids[ok]])
        z = np.column_stack([log.scan_ranges, log.scan_bearings])[ok]
        residuals.append(wrapped_difference(z, z_hat, model.angle_dims))
        ranges.append(z_hat[:, 0])
    res, true_range = np.concatenate(residuals), np.concatenate(ranges)
    lines = ["| true range [m] | measurements | range: median, robust std [m] | bearing: robust std [rad] |",
             "|---|---:|---|---:|"]  # fmt: skip
    for lo, hi in zip((0.0, *RANGE_BINS_M[:-1]), RANGE_BINS_M, strict=True):
        sel = res[(true_range >= lo) & (true_range < hi)]
        if len(sel) < min_count:
            continue
        q = np.percentile(sel, [25, 75], axis=0)
        robust = (q[1] - q[0]) / 1.349
        lines.append(f"| {lo:g}-{hi:g} | {len(sel)} | {np.median(sel[:, 0]):+.3f}, {robust[0]:.3f} | {robust[1]:.4f} |")
    return "\n".join(lines)


ODOMETRY_WINDOWS_S = (1.0, 5.0, 20.0)


def dead_reckoning_errors(log: Any, window_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The log's odometry integrated (unicycle) over windows of ``window_s`` seconds from the true pose at
    each window's start, against the true pose at its end: the along-track and cross-track errors [m] in
    the start's frame and the heading error [rad], truth minus odometry, one entry per window; and each
    window's duration [s]. Windows across a gap in the truth are left out."""
    dt = np.diff(np.concatenate([[log.start_time], log.times]))
    speed, turn = log.odometry[:, 0], log.odometry[:, 1]
    heading_after = np.cumsum(turn * dt)  # the odometry's heading after each step, from 0
    heading_before = heading_after - turn * dt  # a step moves along the heading it starts with
    east = np.concatenate([[0.0], np.cumsum(speed * dt * np.cos(heading_before))])
    north = np.concatenate([[0.0], np.cumsum(speed * dt * np.sin(heading_before))])
    turned = np.concatenate([[0.0], heading_after])
    edges = np.searchsorted(log.times, np.arange(log.times[0], log.times[-1], window_s))
    start, end = edges[:-1], edges[1:]
    keep = np.isfinite(log.true_poses[start]).all(axis=1) & np.isfinite(log.true_poses[end]).all(axis=1)
    start, end = start[keep], end[keep]
    # displacement in the odometry's frame at the window's start: rotate by minus its heading there
    c, s = np.cos(turned[start + 1]), np.sin(turned[start + 1])
    de, dn = east[end + 1] - east[start + 1], north[end + 1] - north[start + 1]
    along_odo, cross_odo = c * de + s * dn, -s * de + c * dn
    pose0, pose1 = log.true_poses[start], log.true_poses[end]
    ct, st = np.cos(pose0[:, 2]), np.sin(pose0[:, 2])
    dx, dy = pose1[:, 0] - pose0[:, 0], pose1[:, 1] - pose0[:, 1]
    along_true, cross_true = ct * dx + st * dy, -st * dx + ct * dy
    heading = wrap_angle((pose1[:, 2] - pose0[:, 2]) - (turned[end + 1] - turned[start + 1]))
    return along_true - along_odo, cross_true - cross_odo, heading, log.times[end] - log.times[start]


def odometry_residuals(path: Path, robots: tuple[int, ...] = (1, 2, 3, 4, 5),
                       windows_s: tuple[float, ...] = ODOMETRY_WINDOWS_S) -> str:  # fmt: skip
    """``--range-residuals``, third table: how the odometry's error grows, with each robot's odometry
    scaled by the other robots' factors (as ``--odometry-scale held-out``; a single robot by its own), pooled
    over ``robots``: per
    window length, the robust standard deviations (interquartile range / 1.349) of
    :func:`dead_reckoning_errors`, beside the standard deviation that the filters' control noise
    (``UTIAS_NOISE``'s sigma_v and sigma_g, white in continuous time: variance sigma^2 dt_nominal per
    second) gives over the median window. A speed error that persists grows the along-track error with the
    window, white noise with its square root."""
    pooled: dict[float, list] = {w: [] for w in windows_s}
    for robot in robots:
        others = [r for r in robots if r != robot] or [robot]
        log = load_utias(path, robot, odometry_scale=odometry_scale_from_truth(path, others))
        for w in windows_s:
            along, cross, heading, duration = dead_reckoning_errors(log, w)
            pooled[w].append(np.column_stack([along, cross, heading, log.config.dt * duration]))  # dt_nominal T
    noise = UTIAS_NOISE
    lines = ["| window [s] | windows | along-track [m]: measured, model | cross-track [m] "
             "| heading [rad]: measured, model |", "|---:|---:|---|---:|---|"]  # fmt: skip
    for w in windows_s:
        table = np.concatenate(pooled[w])
        if len(table) < 4:
            continue
        q = np.percentile(table[:, :3], [25, 75], axis=0)
        robust = (q[1] - q[0]) / 1.349
        root = float(np.sqrt(np.median(table[:, 3])))
        lines.append(f"| {w:g} | {len(table)} | {robust[0]:.3f}, {noise.sigma_v * root:.3f} | {robust[1]:.3f} | "
                     f"{robust[2]:.3f}, {noise.sigma_g * root:.3f} |")  # fmt: skip
    return "\n".join(lines)


def merge_cluster_ids(log: Any, distance_m: float) -> Any:
    """``log`` with each landmark's id replaced by the smallest id of its cluster: the landmarks joined by
    chains of neighbours nearer than ``distance_m`` (``--merge-clusters``)."""
    landmarks = log.true_landmarks
    near = np.linalg.norm(landmarks[:, None] - landmarks[None], axis=-1) < distance_m
    cluster = np.arange(len(landmarks))
    for _ in range(len(landmarks)):  # propagate the smallest id along the chains
        cluster = np.where(near, cluster[None, :], len(landmarks)).min(axis=1)
    ids = np.where(log.scan_ids >= 0, cluster[np.maximum(log.scan_ids, 0)], log.scan_ids)
    return dataclasses.replace(log, scan_ids=ids)


def pin_to_truth(agent: Any, log: Any) -> None:
    """Diagnostic (``--true-path``): after each prediction, every particle's pose is the true one."""
    truth = log.true_poses.copy()
    steps = np.arange(len(truth))
    ok = np.isfinite(truth).all(axis=1)
    truth[:, :2] = np.column_stack([np.interp(steps, steps[ok], truth[ok, c]) for c in range(2)])
    truth[:, 2] = wrap_angle(np.interp(steps, steps[ok], np.unwrap(truth[ok, 2])))
    step = {"k": -1}
    observe, pose_step = agent.observe, agent.pose_step
    predict = pose_step.predict

    def observe_step(obs: Any) -> None:
        step["k"] += 1
        observe(obs)

    def predict_to_truth(ps: Any, *args: Any) -> None:
        predict(ps, *args)
        ps.poses[:] = truth[step["k"]]

    agent.observe, pose_step.predict = observe_step, predict_to_truth


def every_landmark_ospa(agent: Any, log: Any, result: Any) -> float | None:
    """The map OSPA (cutoff 5 m, after the run's alignment) with every landmark the most probable particle
    holds: what ``report_after`` and ``report_detection_share`` leave out of the map estimate counted in
    (None for an estimator without ML or JCBB association's map)."""
    scored = reported_map_ospa(agent, log, result, 0, 0.0)
    return None if scored is None else scored[0]


def reported_map_ospa(
    agent: Any, log: Any, result: Any, report_after: int, report_detection_share: float | None = None
) -> tuple[float, int] | None:
    """The map OSPA (cutoff 5 m, after the run's alignment) and the landmark count of the map estimate as
    ``report_after`` and ``report_detection_share`` (None: the agent's own) would report it; it changes
    what is reported, not the run (None for an estimator without ML or JCBB association's map)."""
    means = landmarks_as_reported(agent, report_after, report_detection_share)
    if means is None or not result.alignment:
        return None
    angle = result.alignment["rotation_rad"]
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return ospa(means @ rotation.T + np.asarray(result.alignment["shift_m"]), log.true_landmarks), len(means)


def one_robot(
    task: tuple[
        str,
        int,
        dict,
        tuple[str, ...],
        tuple[str, ...],
        dict,
        tuple[int, ...],
        bool,
        int,
        float,
        float,
        Any,
        Any,
        tuple[int, ...],
    ],
) -> list[dict]:
    (path, robot, options, associations, estimators, noise, seeds, true_path, particles, max_range, merge, scale,
     curvature, report_thresholds) = task  # fmt: skip
    others = [k for k in range(1, 6) if k != robot]
    if scale == "held-out":
        scale = odometry_scale_from_truth(path, others)
    if curvature == "held-out":
        curvature = odometry_curvature_from_truth(path, others, scale)  # under the scale the filters get
    noise_model = dataclasses.replace(UTIAS_NOISE, **noise)
    log = load_utias(path, robot, noise=noise_model, max_range=max_range, odometry_scale=scale,
                     odometry_curvature=curvature)  # fmt: skip
    if merge > 0:
        log = merge_cluster_ids(log, merge)
    if true_path:
        log = dataclasses.replace(log, initial_pose=log.true_poses[np.isfinite(log.true_poses).all(axis=1)][0])
    rows = []
    wrong_nearest, measurements = nearest_landmark_error(log)
    for association in associations:
        for name in estimators:
            if name == "deadreckoning" and association != "known":
                continue
            for seed in seeds if name != "deadreckoning" else seeds[:1]:
                settings = options if name != "deadreckoning" else None
                agent = resolve_agent(name)(log, particles, seed, association, settings)
                if true_path and name != "deadreckoning":
                    pin_to_truth(agent, log)
                result = replay(agent, log)
                m = result.metrics()
                by_threshold = {str(n): reported_map_ospa(agent, log, result, n) for n in report_thresholds}
                rows.append(
                    {
                        "robot": robot,
                        "seed": seed,
                        "particles": particles,
                        "estimator": name,
                        "association": association,
                        "detection_probability": detection_probability(log),
                        "nearest_landmark_error": wrong_nearest,
                        "measurements_with_truth": measurements,
                        "ate_m": m.get("ate_m"),
                        "lineage_ate_m": m.get("lineage_ate_m"),  # NaN unless --option keep_lineage=true
                        "landmark_rmse_m": m["aligned_landmark_rmse_m"],  # both after the path's rigid alignment
                        "map_ospa_m": m["aligned_map_ospa_m"],
                        "map_ospa_every_landmark_m": every_landmark_ospa(agent, log, result),
                        "diverged": bool(result.diagnostics.get("diverged", False)),
                        "gate_failure_share_max": result.diagnostics.get("gate_failure_share_max"),
                        "nis_window_max": result.diagnostics.get("nis_window_max"),
                        "landmarks": int(m["landmarks"]),
                        "wall_time_s": m["wall_time_s"],
                        "log_duration_s": float(log.times[-1]),
                        "max_range_m": float(max_range),
                        "merge_clusters_m": float(merge),
                        "odometry_scale": [float(x) for x in scale],
                        "odometry_curvature_rad_per_m": float(curvature),
                        "options": dict(settings or {}),  # what --option and --backend set: pool_utias.py checks it
                        "log_noise": dict(noise),
                    }
                    | ({"map_ospa_by_report_after": by_threshold} if report_thresholds else {})
                )
    return rows


def main(path: Path = DEFAULT_PATH, jobs: int = 2, options: dict | None = None, name: str = "utias",
         associations: tuple[str, ...] = ASSOCIATIONS, estimators: tuple[str, ...] = ESTIMATORS,
         noise: dict | None = None, seeds: tuple[int, ...] = (1,), true_path: bool = False,
         particles: int = 100, max_range: float = UTIAS_SENSOR.max_range,
         merge_clusters: float = 0.0, odometry_scale: Any = (1.0, 1.0),
         odometry_curvature: Any = 0.0, report_thresholds: tuple[int, ...] = ()) -> list[dict]:  # fmt: skip
    common = (dict(options or {}), associations, estimators, dict(noise or {}), seeds, true_path, particles)
    tasks = [(str(path), k, *common, max_range, merge_clusters, odometry_scale, odometry_curvature,
              tuple(report_thresholds)) for k in range(1, 6)]  # fmt: skip
    with ProcessPoolExecutor(jobs) as pool:
        rows = [r for part in pool.map(one_robot, tasks) for r in part]
    save_result(name, rows, indent=1)
    return rows


def table(rows: list[dict]) -> str:
    """The README's table; with several seeds the per-robot ATEs are means over them, and the worst run's is added."""
    seeds = sorted({r.get("seed", 1) for r in rows})
    worst = len(seeds) > 1
    lines = [
        "| estimator | association | ATE [m], robots 1-5 | mean ATE [m] | "
        + ("worst run's ATE [m] | " if worst else "")
        + "landmark RMSE [m] (map OSPA for ml) | wall time per robot [s] |",
        "|---|---|---|---:|" + ("---:|" if worst else "") + "---:|---:|",
    ]
    for association in dict.fromkeys(r["association"] for r in rows):
        for name in dict.fromkeys(r["estimator"] for r in rows):
            sel = [r for r in rows if r["estimator"] == name and r["association"] == association]
            if not sel:
                continue
            robots = sorted({r["robot"] for r in sel})
            ate = [np.mean([r["ate_m"] for r in sel if r["robot"] == k]) for k in robots]
            key = "landmark_rmse_m" if association == "known" else "map_ospa_m"
            lm = np.mean([r[key] for r in sel])
            lines.append(
                f"| {name} | {association} | {', '.join(f'{a:.2f}' for a in ate)} | {np.mean(ate):.3f} | "
                + (f"{max(r['ate_m'] for r in sel):.2f} | " if worst else "")
                + f"{lm:.3f} | {np.mean([r['wall_time_s'] for r in sel]):.1f} |"
            )
    detection = {r["robot"]: r["detection_probability"] for r in rows}
    shares = ", ".join(f"{detection[k]:.2f}" for k in sorted(detection))
    lines.append(f"\ndetection probability per scan in view, robots {shares}")
    if all("nearest_landmark_error" in r for r in rows):
        per_robot = {r["robot"]: (r["nearest_landmark_error"], r["measurements_with_truth"]) for r in rows}
        wrong = [per_robot[k] for k in sorted(per_robot)]
        pooled = sum(e * n for e, n in wrong) / sum(n for _, n in wrong)
        lines.append(
            "nearest landmark wrong with the true pose and map, under the filters' R: robots "
            + ", ".join(f"{e:.3f}" for e, _ in wrong)
            + f"; pooled {pooled:.3f}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--path", type=Path, default=DEFAULT_PATH)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--backend", choices=["numpy", "numba"], help="the filters' backend (default: theirs)")
    parser.add_argument("--name", default="utias", help="results file name")
    parser.add_argument("--associations", nargs="+", choices=["known", "ml", "jcbb"], default=list(ASSOCIATIONS))
    parser.add_argument("--estimators", nargs="+", choices=[*ESTIMATORS, "fastslam1"], default=list(ESTIMATORS))
    parser.add_argument("--log-noise", action="append", default=[], metavar="KEY=VALUE",
                        help="the filters' noise, repeatable: sigma_v, sigma_g, sigma_r, sigma_b, "
                        "sigma_r_per_m")  # fmt: skip
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="an estimator setting, repeatable (as slam-run --option): miss_penalty=0.3")  # fmt: skip
    parser.add_argument("--seeds", nargs="+", type=int, default=[1], help="the estimators' seeds (default 1)")
    parser.add_argument("--particles", type=int, default=100, help="particles per filter (100)")
    parser.add_argument("--true-path", action="store_true", help="diagnostic: pin every particle to the true pose")
    parser.add_argument("--merge-clusters", type=float, default=0.0, metavar="D",
                        help="diagnostic: one id per cluster of landmarks within D m (known association)")  # fmt: skip
    parser.add_argument("--range-residuals", action="store_true",
                        help="print the measurements' residuals and the detection probability per range bin "
                        "(with the truth), and the calibrated odometry's error over 1-20 s, and stop")  # fmt: skip
    parser.add_argument("--odometry-scale", nargs="+", default=["1", "1"], metavar="V W",
                        help="factors on the logged speed and turn rate, or held-out: each robot's from the "
                        "motion capture of the other four (default 1 1)")  # fmt: skip
    parser.add_argument("--odometry-curvature", default="0", metavar="K",
                        help="a curvature bias [rad/m] added to the turn rate per metre driven, or held-out: "
                        "each robot's from the other four, under its scale (default 0)")  # fmt: skip
    parser.add_argument("--report-thresholds", nargs="+", type=int, default=[], metavar="N",
                        help="also score each ML map as report_after=N would report it (the same runs), "
                        "in map_ospa_by_report_after: [OSPA, landmarks]")  # fmt: skip
    parser.add_argument("--max-range", type=float, default=UTIAS_SENSOR.max_range,
                        help="drop measurements beyond this range [m] (default 9: keeps all)")  # fmt: skip
    args = parser.parse_args()
    if args.range_residuals:
        print(range_residuals(args.path))
        print()
        print(detection_by_range(args.path))
        print()
        print(odometry_residuals(args.path))
        raise SystemExit(0)
    options = dict(parse_option(text) for text in args.option)
    if args.backend:
        options["backend"] = args.backend
    noise = dict(parse_option(text) for text in args.log_noise)
    unknown = set(noise) - {f.name for f in dataclasses.fields(UTIAS_NOISE)}
    if unknown:
        parser.error(f"--log-noise: unknown name(s) {sorted(unknown)}")
    odometry_scale: Any = "held-out"
    if args.odometry_scale != ["held-out"]:
        try:
            odometry_scale = tuple(check_odometry_scale([float(x) for x in args.odometry_scale]))
        except ValueError:
            parser.error(f"--odometry-scale: two positive factors or held-out, got {args.odometry_scale}")
    odometry_curvature: Any = "held-out"
    if args.odometry_curvature != "held-out":
        try:
            odometry_curvature = check_odometry_curvature(float(args.odometry_curvature))
        except ValueError:
            parser.error(f"--odometry-curvature: a finite curvature [rad/m] or held-out, got {args.odometry_curvature}")
    rows = main(args.path, args.jobs, options, args.name, tuple(args.associations), tuple(args.estimators), noise,
                tuple(args.seeds), args.true_path, args.particles, args.max_range, args.merge_clusters,
                odometry_scale, odometry_curvature, tuple(args.report_thresholds))  # fmt: skip
    print(table(rows))
