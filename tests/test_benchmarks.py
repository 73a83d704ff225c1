"""Diagnostics of the benchmark scripts whose figures the README quotes."""

from __future__ import annotations

import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

import agents
from agents.models import RangeBearingModel
from slam_env.datasets import load_utias

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def test_nearest_landmark_error_counts_measurements_nearer_another_landmark(utias_excerpt):
    from bench_utias import nearest_landmark_error

    log = load_utias(utias_excerpt, 1)
    steps = log.scan_steps[np.repeat(np.arange(log.n_scans), np.diff(log.scan_offsets))]
    exact = RangeBearingModel().predict(log.true_poses[steps], log.true_landmarks[log.scan_true_ids])
    # both measurements exactly where their landmarks are: nothing wrong; then the second one is
    # labelled with the other landmark: half of them are nearer another landmark than their own
    exact_log = dataclasses.replace(log, scan_ranges=exact[:, 0], scan_bearings=exact[:, 1])
    assert nearest_landmark_error(exact_log) == (0.0, 2)
    relabelled = dataclasses.replace(exact_log, scan_true_ids=exact_log.scan_true_ids[::-1].copy())
    assert nearest_landmark_error(relabelled) == (1.0, 2)
    relabelled.scan_true_ids[0] = exact_log.scan_true_ids[0]
    assert nearest_landmark_error(relabelled) == (0.5, 2)


@dataclasses.dataclass
class _Ids:
    """The two fields of an EpisodeLog that merge_cluster_ids reads, with any number of measurements."""

    true_landmarks: np.ndarray
    scan_ids: np.ndarray


@dataclasses.dataclass
class _Drive:
    """The fields of an EpisodeLog that dead_reckoning_errors reads."""

    start_time: float
    times: np.ndarray
    odometry: np.ndarray
    true_poses: np.ndarray


def _drive(controls: np.ndarray, dt: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Unicycle poses after each step (a step moves along the heading it starts with)."""
    poses, pose = [], start.astype(float)
    for (v, w), h in zip(controls, dt, strict=True):
        pose = np.array([pose[0] + v * h * np.cos(pose[2]), pose[1] + v * h * np.sin(pose[2]), pose[2] + w * h])
        poses.append(pose)
    return np.array(poses)


def test_dead_reckoning_errors_are_zero_for_exact_odometry_and_grow_with_a_bias():
    from bench_utias import dead_reckoning_errors

    rng = np.random.default_rng(3)
    dt = rng.uniform(0.005, 0.05, 2000)  # irregular steps, as a real log's
    times = 10.0 + np.cumsum(dt)
    controls = np.column_stack([rng.uniform(0.05, 0.3, 2000), rng.uniform(-0.5, 0.5, 2000)])
    truth = _drive(controls, dt, np.array([1.0, -2.0, 2.5]))
    along, cross, heading, duration = dead_reckoning_errors(_Drive(10.0, times, controls, truth), 5.0)
    assert len(along) == int((times[-1] - times[0]) // 5.0)
    np.testing.assert_allclose(np.concatenate([along, cross, heading]), 0.0, atol=1e-9)
    assert np.all((duration > 5.0 - 0.05) & (duration < 5.0 + 0.05))  # 5 s, to within a step
    # the odometry reports 10% more speed on a straight drive: along-track error -0.1 of the distance
    straight = controls * [1.0, 0.0]
    truth = _drive(straight, dt, np.array([0.0, 0.0, 0.7]))
    along, cross, heading, _ = dead_reckoning_errors(_Drive(10.0, times, straight * [1.1, 1.0], truth), 5.0)
    edges = np.searchsorted(times, np.arange(times[0], times[-1], 5.0))
    distance = np.array([np.sum((straight[:, 0] * dt)[a + 1 : b + 1]) for a, b in itertools.pairwise(edges)])
    np.testing.assert_allclose(along, -0.1 * distance, rtol=1e-9)
    np.testing.assert_allclose(np.concatenate([cross, heading]), 0.0, atol=1e-9)
    # a turn-rate bias of +0.02 rad/s: the heading error is -0.02 rad per second of the window
    biased = _Drive(10.0, times, controls + [0.0, 0.02], _drive(controls, dt, np.zeros(3)))
    along, cross, heading, _ = dead_reckoning_errors(biased, 5.0)
    np.testing.assert_allclose(heading, -0.02 * duration, rtol=1e-9)
    # a gap in the truth leaves out the windows that start or end in it
    gappy = truth.copy()
    gappy[edges[3]] = np.nan
    assert len(dead_reckoning_errors(_Drive(10.0, times, straight, gappy), 5.0)[0]) == len(edges) - 1 - 2


@pytest.mark.slow
def test_odometry_residuals_on_dataset_6_show_a_persistent_speed_error():
    """The README's figures: the filters' model column is sigma sqrt(dt_nominal T) with UTIAS_NOISE's
    sigma_v and sigma_g at the nominal 0.01 s; the along-track error over 20 s is more than twice it (a
    persistent speed error), the heading error over 1 s below it."""
    from bench_utias import DEFAULT_PATH, odometry_residuals

    from slam_env.datasets import UTIAS_NOISE

    if not DEFAULT_PATH.exists():
        pytest.skip("shared/data is not beside the repository")
    rows = [line.strip("|").split("|") for line in odometry_residuals(DEFAULT_PATH).splitlines()[2:]]
    assert [float(row[0]) for row in rows] == [1.0, 5.0, 20.0]
    cells = {float(row[0]): [[float(x) for x in cell.split(",")] for cell in row[2:]] for row in rows}
    for window, (along, _, heading) in cells.items():
        assert along[1] == pytest.approx(UTIAS_NOISE.sigma_v * np.sqrt(0.01 * window), abs=6e-4)
        assert heading[1] == pytest.approx(UTIAS_NOISE.sigma_g * np.sqrt(0.01 * window), abs=6e-4)
    assert cells[20.0][0][0] > 2 * cells[20.0][0][1]
    assert cells[1.0][2][0] < cells[1.0][2][1]


def test_merge_cluster_ids_gives_each_chain_of_near_landmarks_its_smallest_id():
    from bench_utias import merge_cluster_ids

    # six landmarks: a chain 0-2-4 (0.2 m steps, 0.4 m end to end), a pair 1-3 and one alone; -1 is unknown
    landmarks = np.array([[0.0, 0.0], [5.0, 0.0], [0.2, 0.0], [5.25, 0.0], [0.4, 0.0], [9.0, 9.0]])
    ids = np.array([4, 3, -1, 2, 1, 0, 5])
    assert merge_cluster_ids(_Ids(landmarks, ids), 0.3).scan_ids.tolist() == [0, 1, -1, 0, 1, 0, 5]
    assert merge_cluster_ids(_Ids(landmarks, ids), 0.1).scan_ids.tolist() == ids.tolist()  # none that near


def test_range_residuals_bin_each_measurement_by_its_true_range(utias_excerpt):
    """The excerpt's two measurements fall in the bins of their true ranges (one each); each bin's median range
    residual is that measurement's own, and bins below min_count are left out."""
    from bench_utias import RANGE_BINS_M, range_residuals

    log = load_utias(utias_excerpt, 1)
    steps = log.scan_steps[np.repeat(np.arange(log.n_scans), np.diff(log.scan_offsets))]
    true_range = RangeBearingModel().predict(log.true_poses[steps], log.true_landmarks[log.scan_true_ids])[:, 0]
    residual = log.scan_ranges - true_range
    rows = range_residuals(utias_excerpt, robots=(1,), min_count=1).splitlines()[2:]
    bins = np.searchsorted(RANGE_BINS_M, true_range, side="right")
    assert bins[0] != bins[1]  # one measurement per bin
    lows = (0.0, *RANGE_BINS_M)
    assert [row.split(" | ")[0] for row in rows] == [f"| {lows[i]:g}-{RANGE_BINS_M[i]:g}" for i in sorted(bins)]
    assert [row.split(" | ")[1] for row in rows] == ["1", "1"]
    medians = [float(row.split(" | ")[2].split(",")[0]) for row in rows]
    assert medians == pytest.approx(residual[np.argsort(bins)], abs=5e-4)
    assert len(range_residuals(utias_excerpt, robots=(1,), min_count=2).splitlines()) == 2  # the header only


def test_detection_by_range_counts_pairs_in_view_by_their_true_range(utias_excerpt):
    """In the excerpt the true pose puts landmark 1 in the camera's view in both scans, 1.9 and 1.7 m away,
    and it is detected in the second; landmark 0 is detected in the first but lies outside the view (1.06
    rad off the heading, half the field of view is 0.58 rad), so it is neither in view nor counted."""
    from bench_utias import detection_by_range, detection_probability

    assert detection_probability(load_utias(utias_excerpt, 1)) == 0.5
    rows = detection_by_range(utias_excerpt, robots=(1,)).splitlines()
    assert rows[2:] == ["| 0-2 | 2 | 0.500 | 1.00 |"]  # one detection of two chances: break-even at a penalty of 1


def test_long_runs_take_the_estimated_association_from_the_options(monkeypatch):
    from bench_long_runs import one_seed

    made = []
    for_log = agents.for_log

    def spy(name, log, **kwargs):
        made.append((kwargs["association"], kwargs.get("backend"), kwargs["seed"]))
        return for_log(name, log, **kwargs)

    monkeypatch.setattr(agents, "for_log", spy)
    out = one_seed((3, 1, 5, {"association": "jcbb", "backend": "numpy"}, 2000))
    # the known run keeps the true ids, the estimated one runs JCBB; the other options and the filter
    # seed (first_filter_seed + scenario seed) reach both
    assert made == [("known", "numpy", 2003), ("jcbb", "numpy", 2003)]
    assert out["association"] == "jcbb" and np.isfinite(out["ml"]["final_position_error_m"])
    assert out["filter_seed"] == 2003


def test_long_runs_summary_gives_per_run_maxima_and_ratios_of_means():
    from bench_long_runs import summarise

    def run(ml_final, known_final, ml_mean, known_mean, flagged=False):
        return {"ml": {"final_position_error_m": ml_final, "position_error_mean_m": ml_mean, "diverged": flagged},
                "known": {"final_position_error_m": known_final, "position_error_mean_m": known_mean,
                          "diverged": False}}  # fmt: skip

    # a run ending 0.3 m off against known's 0.1 m is the largest per-run ratio (3), while over both runs
    # ML ends closer on average (1.3 against 2.1 m)
    summary = summarise([run(0.3, 0.1, 1.0, 2.0), run(1.0, 2.0, 2.0, 1.0)])
    assert summary["max_final_ratio"] == pytest.approx(3.0)
    assert summary["mean_final_ratio"] == pytest.approx(1.3 / 2.1)
    assert summary["max_time_averaged_ratio"] == pytest.approx(2.0)
    assert summary["mean_time_averaged_ratio"] == pytest.approx(1.0)
    assert summary["any_diverged"] is False
    assert summarise([run(0.3, 0.1, 1.0, 2.0, flagged=True)])["any_diverged"] is True
    with pytest.raises(ValueError, match="runs"):
        summarise([])


def test_association_benchmark_simulates_at_the_noise_it_is_given(monkeypatch):
    from bench_association import one_seed

    import slam_env

    asked = []

    class Stop(Exception):
        pass

    def spy(scenario, noise, **kwargs):
        asked.append((scenario, noise))
        raise Stop

    monkeypatch.setattr(slam_env, "simulate", spy)
    for noise in ("high", "low"):
        with pytest.raises(Stop):
            one_seed(0, noise=noise)
    assert asked == [("paper41", "high"), ("paper41", "low")]


def test_every_landmark_ospa_counts_what_the_report_thresholds_leave_out(utias_excerpt):
    from bench_utias import every_landmark_ospa

    log = load_utias(utias_excerpt, 1)
    # the particles' own map (the member map's reading is tested below)
    agent = agents.for_log(
        "fastslam2", log, n_particles=5, seed=1, association="ml", report_detection_share=0.5, member_map=0
    )
    result = agents.replay(agent, log)
    assert agent.estimate().landmark_means.shape[0] >= 1  # matched in every scan that expected it: reported
    assert every_landmark_ospa(agent, log, result) == pytest.approx(result.aligned_map_ospa_m)
    agent.particles.missed_scans[:] = 10  # now matched in 1 of 11 scans: the map estimate leaves all out
    assert agent.estimate().landmark_means.shape[0] == 0
    assert every_landmark_ospa(agent, log, result) == pytest.approx(result.aligned_map_ospa_m)
    assert agent.association.report_detection_share == 0.5  # the thresholds are put back
    known = agents.for_log("fastslam2", log, n_particles=5, seed=1, association="known")
    assert every_landmark_ospa(known, log, agents.replay(known, log)) is None


def test_reported_map_ospa_scores_the_map_as_another_threshold_would_report_it(utias_excerpt):
    from bench_utias import every_landmark_ospa, reported_map_ospa

    log = load_utias(utias_excerpt, 1)
    agent = agents.for_log("fastslam2", log, n_particles=5, seed=1, association="ml")
    result = agents.replay(agent, log)
    held = agent.estimate().landmark_means.shape[0]
    assert held >= 1 and agent.association.report_after == 0  # UTIAS's own setting
    assert reported_map_ospa(agent, log, result, 0) == (pytest.approx(result.aligned_map_ospa_m), held)
    assert reported_map_ospa(agent, log, result, 0, 0.0)[0] == pytest.approx(every_landmark_ospa(agent, log, result))
    # a threshold no counter reaches leaves the map empty: every true landmark costs the 5 m cutoff
    assert reported_map_ospa(agent, log, result, 10**6) == (pytest.approx(5.0), 0)
    assert agent.association.report_after == 0 and agent.estimate().landmark_means.shape[0] == held  # put back


def test_spurious_every_landmark_counts_what_the_confirmation_count_leaves_out(paper41_log):
    from bench_association import every_landmark, spurious_landmarks

    est = agents.make("fastslam2", paper41_log.config, n_landmarks=41, n_particles=5, seed=1, association="ml")
    agents.replay(est, paper41_log)
    held = every_landmark(est)
    est.association.report_after = 10**6  # no counter reaches it: the map estimate is empty
    assert est.estimate().landmark_means.shape[0] == 0
    np.testing.assert_array_equal(every_landmark(est), held)
    assert est.association.report_after == 10**6 and len(held) >= 35  # put back; nearly all 41 held
    far = np.array([[1e4, 1e4]])
    assert (
        spurious_landmarks(np.vstack([held, far]), paper41_log.true_landmarks)
        == spurious_landmarks(held, paper41_log.true_landmarks) + 1
    )


def test_association_audit_counts_which_landmark_each_update_went_to(paper41_log):
    """On paper41 at low noise every ML update goes to the landmark that the slot has always had (share 0,
    purity 1), and the audit leaves the run as it was. With landmarks 0 and 1 relabelled as each other on
    every other scan, half of their updates count as another member's: about half their share of the
    measurements."""
    from audit_association import audit_run

    from agents.experiment.plugins import resolve_agent
    from agents.replay import replay

    clean = audit_run(paper41_log, "fastslam2", 1, {}, particles=20)
    plain = replay(resolve_agent("fastslam2")(paper41_log, 20, 1, "ml", {}), paper41_log).metrics()
    assert clean["ate_m"] == plain["ate_m"]
    assert clean["other_member_share"] == 0.0 and clean["best_particle_purity"] == 1.0
    ids = paper41_log.scan_true_ids
    odd = np.repeat(np.arange(paper41_log.n_scans), np.diff(paper41_log.scan_offsets)) % 2 == 1
    swapped = np.where(odd & (ids == 0), 1, np.where(odd & (ids == 1), 0, ids))
    relabelled = audit_run(dataclasses.replace(paper41_log, scan_true_ids=swapped), "fastslam2", 1, {}, particles=20)
    half_their_share = 0.5 * np.mean((ids == 0) | (ids == 1))
    assert relabelled["ate_m"] == plain["ate_m"]  # the filter never sees the true ids
    assert 0.5 * half_their_share < relabelled["other_member_share"] < 1.5 * half_their_share
    assert relabelled["best_particle_purity"] < 1.0
    from audit_association import AssociationAudit

    unused = AssociationAudit(paper41_log, resolve_agent("fastslam2")(paper41_log, 20, 1, "ml", {}).association)
    with pytest.raises(ValueError, match="saw no scan"):
        unused.summary()


def test_lineage_benchmark_summarises_errors_and_ratios_to_the_batch_smoother():
    from bench_lineage import summarise

    def row(path, lineage, batch):
        return {"hybrid": {"path": path, "lineage": lineage, "ratio_to_batch": {"path": path / batch,
                                                                               "lineage": lineage / batch}},
                "gtsam-batch": {"path": batch, "ratio_to_batch": {"path": 1.0}}}  # fmt: skip

    rows = [row(2.0, 1.0, 1.0), row(1.0, 3.0, 0.5)]
    hybrid = summarise(rows, "hybrid")
    assert hybrid["path_mean_m"] == 1.5 and hybrid["lineage_mean_m"] == 2.0
    assert hybrid["path_ratio_to_batch_mean"] == 2.0 and hybrid["lineage_ratio_to_batch_mean"] == 3.5  # run by run
    assert hybrid["lineage_lower_in"] == 1
    assert summarise(rows, "gtsam-batch") == {"path_mean_m": 0.75, "path_ratio_to_batch_mean": 1.0}  # keeps no lineage


def test_utias_pool_keeps_one_row_per_run_and_refuses_two_draws_of_one_run():
    from pool_utias import pooled_rows, summary

    def run(robot, seed, association, ate, ospa=0.5, diverged=False):
        return {"robot": robot, "seed": seed, "estimator": "fastslam2", "association": association, "ate_m": ate,
                "map_ospa_m": ospa, "diverged": diverged}  # fmt: skip

    first = [run(1, 1, "known", 0.2), run(1, 1, "ml", 0.4, 1.0), run(2, 1, "known", 0.1)]
    second = [run(1, 1, "ml", 0.4, 1.0), run(2, 1, "ml", 0.5, 2.0, True), run(1, 2, "ml", 9.0)]
    rows = pooled_rows({"a": first, "b": second})
    assert len(rows) == 5  # the run both files hold, with the same ATE, counts once
    with pytest.raises(ValueError, match=r"'robot': 1, 'seed': 1.*0\.4 in a and 0\.41 in b"):
        pooled_rows({"a": first, "b": [run(1, 1, "ml", 0.41)]})
    named = [{**r, "options": {"backend": "numba"}, "log_noise": {}} for r in first]
    assert len(pooled_rows({"a": named, "b": second})) == 5  # rows without settings are not checked
    wider = [{**r, "options": {"backend": "numba", "gate_accept": 13.8}, "log_noise": {}} for r in second]
    with pytest.raises(ValueError, match=r"fastslam2 \(ml association, robot 1\) ran with .* in a and .*gate_accept"):
        pooled_rows({"a": named, "b": wider})
    as_logged = [{**r, "odometry_scale": [1.0, 1.0]} for r in second]
    calibrated = [{**r, "odometry_scale": [0.93, 0.94]} for r in first]
    with pytest.raises(ValueError, match=r"\{'odometry_scale': \[0\.93, 0\.94\]\} in a and \{'odometry_scale': \[1\.0"):
        pooled_rows({"a": calibrated, "b": as_logged})  # older rows record the odometry: checked as well
    known_default = [r for r in named if r["association"] == "known"]
    assert len(pooled_rows({"a": known_default, "b": wider})) == 5  # a setting of ML runs beside known's default
    fs2 = summary(rows, dead_reckoning={1: 1.0, 2: 0.45})["fastslam2"]
    assert fs2["runs"] == 2 and fs2["seeds"] == [1]  # robot 1 seed 2 has no known-association pair: left out
    assert fs2["known_ate_mean_m"] == pytest.approx(0.15) and fs2["ml_ate_mean_m"] == pytest.approx(0.45)
    assert fs2["ml_over_known"] == pytest.approx(3.0) and fs2["map_ospa_mean_m"] == pytest.approx(1.5)
    assert fs2["ml_ate_se_m"] == pytest.approx(np.std([0.4, 0.5], ddof=1) / np.sqrt(2))
    assert fs2["ml_diverged_runs"] == 1
    assert fs2["ml_runs_above_dead_reckoning"] == [{"robot": 2, "seed": 1, "ate_m": 0.5, "dead_reckoning_ate_m": 0.45}]
    assert fs2["ml_robot_means_above_dead_reckoning"] == [2]
    assert "ml_runs_above_dead_reckoning" not in summary(rows)["fastslam2"]  # without dead reckoning's rows


def test_utias_pool_takes_known_association_alone_from_the_known_files(tmp_path, capsys):
    import json

    from pool_utias import main

    def run(association, ate, **settings):
        return {"robot": 1, "seed": 1, "estimator": "hybrid", "association": association, "ate_m": ate,
                "map_ospa_m": 0.8, "diverged": False, "options": settings, "log_noise": {}}  # fmt: skip

    defaults, wider = tmp_path / "defaults.json", tmp_path / "wider.json"
    defaults.write_text(json.dumps({"note": "", "rows": [run("known", 0.2), run("ml", 0.5)]}))
    wider.write_text(json.dumps([run("ml", 0.3, gate_accept=13.8)]))
    pooled = main([str(wider), "--known", str(defaults)])["hybrid"]
    assert pooled["ml_ate_mean_m"] == 0.3 and pooled["ml_over_known"] == pytest.approx(1.5)  # not the defaults' ML run
    assert "| hybrid | 1 (1-1) | 0.200" in capsys.readouterr().out
    with pytest.raises(ValueError, match=r"has ATE 0\.3 in .*wider\.json and 0\.5 in .*defaults\.json"):
        main([str(wider), str(defaults)])  # both ML runs pooled: two draws of one run


def test_utias_pool_pairs_ml_runs_with_a_baseline_and_refuses_a_nan_score():
    from pool_utias import paired, summary

    def run(seed, association, ate, ospa=1.0):
        return {"robot": 1, "seed": seed, "estimator": "hybrid", "association": association, "ate_m": ate,
                "map_ospa_m": ospa, "diverged": False}  # fmt: skip

    rows = [run(1, "known", 0.2), run(1, "ml", 0.3, 0.9), run(2, "known", 0.2), run(2, "ml", 0.5, 1.2)]
    baseline = [run(1, "ml", 0.4, 1.0), run(2, "ml", 0.4, 1.0), run(3, "ml", 9.0)]  # seed 3: no pair
    d = summary(rows, baseline=baseline)["hybrid"]["ml_paired_with_baseline"]
    assert d["runs"] == 2 and d["ate_diff_mean_m"] == pytest.approx(0.0) and d["ate_lower_runs"] == 1
    assert d["ate_diff_se_m"] == pytest.approx(np.std([-0.1, 0.1], ddof=1) / np.sqrt(2))
    assert d["map_ospa_diff_mean_m"] == pytest.approx(0.05)
    assert paired(rows, [{**baseline[0], "estimator": "fastslam2"}], "hybrid") is None
    with pytest.raises(ValueError, match=r"'seed': 2.*map_ospa_m = nan"):
        summary([*rows[:3], run(2, "ml", 0.5, float("nan"))])


def test_the_reported_landmarks_of_an_agent_with_a_member_map_are_the_member_maps():
    from _maps import landmarks_as_reported

    from tests.agents.test_association import _planted, make_ml

    est = make_ml(n=4, mutual_exclusion=False, member_map=2, report_after=5)
    _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    _planted(est.member_map.filter, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    est.update(np.array([-1, -1]), np.array([10.4, 10.05]), np.zeros(2))  # the member map starts a second one
    assert len(landmarks_as_reported(est)) == 1  # the new one is below report_after
    assert len(landmarks_as_reported(est, report_after=0)) == 2  # the particles hold one
    assert est.member_map.filter.association.report_after == 5  # put back
