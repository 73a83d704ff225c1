"""The smoothing reference (agents.reference): GTSAM's batch smoother and causal iSAM2 on the filters' models."""

from __future__ import annotations

import json

import numpy as np
import pytest

import agents
from agents.baselines import DeadReckoning
from agents.experiment.plugins import resolve_agent

pytest.importorskip("gtsam")

from agents.reference import SmoothingReference


def _reference(log, mode: str) -> SmoothingReference:
    s = agents.settings_for(log)
    return SmoothingReference(s.motion_model, s.control_noise_cov, s.measurement_noise_cov, s.dt, mode=mode)


@pytest.fixture(scope="module")
def runs(paper41_log):
    """Both modes and dead reckoning on the low-noise paper41 loop (seed 0)."""
    out = {}
    for mode in ("isam2", "batch"):
        ref = _reference(paper41_log, mode)
        out[mode] = (ref, agents.replay(ref, paper41_log))
    s = agents.settings_for(paper41_log)
    out["dead"] = (None, agents.replay(DeadReckoning(s.motion_model, s.dt), paper41_log))
    return out


def test_both_beat_dead_reckoning(runs):
    batch, isam2, dead = (runs[k][1].position_rmse for k in ("batch", "isam2", "dead"))
    assert batch < 0.5 * dead and isam2 < dead
    assert batch < 0.5  # a smoothed paper41 loop at low noise: a few decimetres


def test_batch_optimum_has_the_chi_square_cost_of_a_correct_model(runs):
    """At the optimum, 2 x GTSAM's error is the sum of squared whitened residuals: chi-square with
    (factor dimensions - variable dimensions) degrees of freedom when the factors' noise is the log's."""
    ref, _ = runs["batch"]
    graph, values = ref._graph, ref._batch
    measured = sum(graph.at(i).dim() for i in range(graph.size()))
    dof = measured - 3 * (ref._keyframe + 1) - 2 * len(ref._landmarks)
    chi2 = 2.0 * graph.error(values)
    assert abs(chi2 - dof) < 4.0 * np.sqrt(2.0 * dof)


def test_causal_and_batch_agree_where_both_have_seen_everything(runs, paper41_log):
    """At the last step the causal estimate conditions on the whole log, as the smoother does."""
    isam2, batch = runs["isam2"][1].path[-1], runs["batch"][1].path[-1]
    assert np.linalg.norm(isam2[:2] - batch[:2]) < 0.01
    assert np.linalg.norm(isam2[:2] - paper41_log.true_poses[-1, :2]) < 0.5


def test_reference_is_consistent(runs):
    """NEES of a correct smoother on its own model: near 3 (pose) and 2 (landmark), far from FastSLAM's hundreds."""
    result = runs["isam2"][1]
    assert 1.0 < result.nees_mean < 6.0
    assert 0.5 < result.landmark_nees_mean < 5.0


def test_batch_estimate_is_the_batch_solution_once_its_path_is_read(runs):
    ref, result = runs["batch"]
    _ = ref.path  # solved already by the replay; reading again must not change it
    est = ref.estimate()
    ids, means = ref.map_means()
    np.testing.assert_array_equal(est.landmark_means, means)
    expected = np.array([ref._batch.atPoint2(ref._landmark_key(i)) for i in ids.tolist()])
    np.testing.assert_allclose(est.landmark_means, expected)
    assert est.landmark_covs.shape == (len(ids), 2, 2)
    assert np.all(np.linalg.eigvalsh(est.landmark_covs) > 0)
    assert result.landmark_count == 41


def test_odometry_only_path_is_dead_reckoning(paper41_log):
    """Without scans the reference integrates the same motion model as dead reckoning."""
    s = agents.settings_for(paper41_log)
    ref, dead = _reference(paper41_log, "isam2"), DeadReckoning(s.motion_model, s.dt)
    for est in (ref, dead):
        est.reset(paper41_log.initial_pose)
        for control, dt in zip(paper41_log.odometry[:200], paper41_log.dts[:200], strict=True):
            est.predict(control, dt)
    np.testing.assert_allclose(ref.path, np.asarray(dead._path), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "ekf"}, "mode must be one of"),
        ({"dt": 0.0}, "dt must be"),
        ({"measurement_noise_cov": np.eye(3)}, "measurement_noise_cov must be a finite"),
        ({"control_noise_cov": -np.eye(2)}, "control_noise_cov must be symmetric positive semi-definite"),
    ],
)
def test_bad_arguments(paper41_log, kwargs, message):
    s = agents.settings_for(paper41_log)
    base = {
        "motion_model": s.motion_model,
        "control_noise_cov": s.control_noise_cov,
        "measurement_noise_cov": s.measurement_noise_cov,
        "dt": s.dt,
    }
    with pytest.raises(ValueError, match=message):
        SmoothingReference(**{**base, **kwargs})


def test_unknown_ids_are_refused(paper41_log):
    ref = _reference(paper41_log, "isam2")
    ref.reset(paper41_log.initial_pose)
    with pytest.raises(ValueError, match="known association"):
        ref.update(np.array([-1]), np.array([5.0]), np.array([0.1]))


def test_named_as_baselines(paper41_log):
    for name, mode in (("gtsam-isam2", "isam2"), ("gtsam-batch", "batch")):
        est = resolve_agent(name)(paper41_log, 10, 0)
        assert isinstance(est, SmoothingReference) and est.mode == mode
        assert isinstance(est, agents.Estimator)


@pytest.mark.slow
def test_slam_compare_reports_each_error_as_a_ratio_to_the_causal_reference(tmp_path, tiny_scenario):
    from agents.experiment.compare_cli import main

    out = tmp_path / "cmp"
    code = main(["--scenario", tiny_scenario, "--noise", "low", "--runs", "2", "--particles", "20",
                 "--agents", "fastslam2", "hybrid", "gtsam-batch", "gtsam-isam2", "--out", str(out), "--no-progress",
                 "--jobs", "1"])  # fmt: skip
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())["noise"]["low"]["agents"]
    runs = [r for r in (out / "runs.csv").read_text().splitlines()[1:]]
    errors: dict[str, list[float]] = {}
    for row in runs:
        fields = row.split(",")
        errors.setdefault(fields[2], []).append(float(fields[3]))
    expected = np.mean(np.divide(errors["fastslam2"], errors["gtsam-isam2"]))
    assert summary["fastslam2"]["ratio_to_reference_mean"] == pytest.approx(expected)
    assert summary["gtsam-isam2"]["ratio_to_reference_mean"] == pytest.approx(1.0)
    report = (out / "report.md").read_text()
    assert "gtsam-isam2's, run by run" in report
    assert "left out of the claim" in report
    consistency = report[report.index("## Consistency") : report.index("## How many runs")]
    rows = [line for line in consistency.splitlines() if line.startswith("| low | gtsam-isam2 |")]
    assert len(rows) == 1 and rows[0].endswith("| - | - |")  # no NIS: a dash, not "nan"


def test_range_growing_noise_is_the_constant_noise_of_the_measured_range(paper41_log):
    """Every measurement at 6 m: the reference whose range noise grows by 0.05 m per m equals the one with
    sigma_r^2 = 0.1^2 + (0.05 * 6)^2 (each factor takes R at its range), and differs from the plain 0.1 m."""
    from agents.models import RangeBearingModel

    s = agents.settings_for(paper41_log)
    r0, growth, sigma_b = 6.0, 0.05, 0.02

    def run(model, sigma_r):
        ref = SmoothingReference(s.motion_model, s.control_noise_cov, np.diag([sigma_r**2, sigma_b**2]), s.dt,
                                 mode="batch", measurement_model=model)  # fmt: skip
        ref.reset(np.zeros(3))
        for k in range(4):
            for _ in range(5):
                ref.predict(np.array([2.0, 0.05]), 0.025)
            ref.update(np.array([0, 1]), np.full(2, r0), np.array([0.4, -0.3]) + 0.01 * k)
        return ref.estimate()

    grown = run(RangeBearingModel(range_noise_per_m=growth), 0.1)
    same = run(RangeBearingModel(), float(np.hypot(0.1, growth * r0)))
    plain = run(RangeBearingModel(), 0.1)
    np.testing.assert_allclose(grown.pose_mean, same.pose_mean, atol=1e-9)
    np.testing.assert_allclose(grown.landmark_covs, same.landmark_covs, rtol=1e-6)
    assert not np.allclose(grown.landmark_covs, plain.landmark_covs, rtol=1e-3)


def test_the_baseline_takes_the_logs_measurement_model(utias_excerpt):
    from slam_env.datasets import load_utias

    log = load_utias(utias_excerpt, 1)
    est = resolve_agent("gtsam-isam2")(log, 10, 0)
    assert est.measurement_model.range_noise_per_m == log.config.noise.sigma_r_per_m > 0
