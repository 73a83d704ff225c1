"""slam-run on simulated and dataset logs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.experiment.figures import _aligned_trajectory_figure
from agents.experiment.run_cli import main
from agents.experiment.store import read_task
from agents.metrics import absolute_trajectory_error


def test_sim_run_writes_metrics_and_picture(tmp_path, tiny_scenario):
    out = tmp_path / "run"
    code = main(["--scenario", tiny_scenario, "--compare", "deadreckoning", "fastslam2", "--particles", "20",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    fs2, dead = metrics["estimators"]["fastslam2"], metrics["estimators"]["deadreckoning"]
    assert fs2["status"] == "ok" and fs2["landmarks"] == 8
    assert fs2["ate_m"] < dead["ate_m"] or fs2["ate_m"] < 0.5
    assert math.isfinite(fs2["aligned_landmark_rmse_m"]) and math.isfinite(fs2["aligned_map_ospa_m"])
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    assert metrics["numerics"]["numpy"] == np.__version__  # what the run was computed with


@pytest.mark.parametrize("fmt", ["tum", "csv"])
def test_export_writes_each_path_and_map_and_the_truth(tmp_path, tiny_scenario, fmt):
    out = tmp_path / "run"
    code = main(["--scenario", tiny_scenario, "--compare", "deadreckoning", "fastslam2", "--particles", "20",
                 "--export", fmt, "--out", str(out)])  # fmt: skip
    assert code == 0
    path_name = "{}.tum" if fmt == "tum" else "{}_path.csv"
    steps = json.loads((out / "metrics.json").read_text())["steps"]
    for name in ("deadreckoning", "fastslam2", "truth"):
        rows = np.loadtxt(out / "export" / path_name.format(name), delimiter=None if fmt == "tum" else ",",
                          skiprows=0 if fmt == "tum" else 1)  # fmt: skip
        assert rows.shape == (steps, 8 if fmt == "tum" else 4)
        assert np.all(np.diff(rows[:, 0]) > 0)
    estimated = np.loadtxt(out / "export" / "fastslam2_map.csv", delimiter=",", skiprows=1)
    assert estimated.shape == (8, 6) and np.all(estimated[:, 3] > 0)  # the variances are written
    truth = np.loadtxt(out / "export" / "truth_map.csv", delimiter=",", skiprows=1, usecols=(0, 1, 2))
    assert truth.shape == (8, 3)


def test_hidden_ids_default_to_ml_association(tmp_path, tiny_scenario):
    out = tmp_path / "run"
    assert main(["--scenario", tiny_scenario, "--hide-ids", "--particles", "20", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["association"] == "ml"
    assert metrics["estimators"]["hybrid"]["landmarks"] >= 6


def test_utias_excerpt_runs(tmp_path, utias_excerpt):
    out = tmp_path / "run"
    code = main(["--dataset", "utias", "--path", str(utias_excerpt), "--robot", "1", "--agent", "fastslam1",
                 "--particles", "10", "--out", str(out)])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["steps"] > 10 and metrics["estimators"]["fastslam1"]["landmarks"] == 2


def test_victoria_excerpt_runs_with_ml(tmp_path, victoria_excerpt):
    out = tmp_path / "run"
    code = main(["--dataset", "victoria", "--path", str(victoria_excerpt), "--particles", "10", "--out", str(out)])
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["association"] == "ml" and m["estimators"]["hybrid"]["truth_points"] == 3
    assert np.isfinite(m["estimators"]["hybrid"]["ate_m"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agent", "fastslam9"], "unknown agent"),
        (["--dataset", "utias"], "--path"),
        (["--dataset", "utias", "--path", "/nonexistent"], "does not exist"),
        (["--particles", "0"], "particles"),
    ],
)
def test_bad_options(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_slam_run_takes_plug_ins_and_options_like_slam_compare(tmp_path, tiny_scenario, monkeypatch):
    (tmp_path / "local_plugin.py").write_text(
        "from agents import DeadReckoning\n"
        "from agents.models import motion_model_for\n\n\n"
        "def Plugin(log):\n"
        "    return DeadReckoning(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)\n"
    )
    monkeypatch.chdir(tmp_path)  # module:Class for a module in the current folder
    out = tmp_path / "run"
    code = main(["--scenario", tiny_scenario, "--compare", "local_plugin:Plugin", "deadreckoning", "fastslam2",
                 "--option", "exact_weight=true", "--particles", "10", "--out", str(out)])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())["estimators"]
    assert metrics["local_plugin:Plugin"]["ate_m"] == metrics["deadreckoning"]["ate_m"]  # the same estimator
    assert metrics["fastslam2"]["status"] == "ok"


def test_kept_lineage_is_scored_in_metrics_json_and_exported(tmp_path, tiny_scenario):
    out = tmp_path / "run"
    code = main(["--scenario", tiny_scenario, "--compare", "deadreckoning", "fastslam2", "--particles", "10",
                 "--option", "keep_lineage=true", "--export", "tum", "--out", str(out)])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())["estimators"]
    fs2 = metrics["fastslam2"]
    assert 0 < fs2["lineage_ate_m"] < 1.0 and fs2["lineage_ate_m"] != fs2["ate_m"]
    assert "lineage_ate_m" not in metrics["deadreckoning"]  # it keeps no lineage: left out, as undefined metrics are
    lineage, truth = (np.loadtxt(out / "export" / f"{name}.tum") for name in ("fastslam2_lineage", "truth"))
    assert lineage.shape == truth.shape and not (out / "export" / "deadreckoning_lineage.tum").exists()
    assert absolute_trajectory_error(lineage[:, 1:3], truth[:, 1:3]) == pytest.approx(fs2["lineage_ate_m"], rel=1e-6)
    (stored,) = out.glob("runs/*/*.npz")
    record = read_task(stored)
    axes = _aligned_trajectory_figure(record, ("deadreckoning", "fastslam2"), "tiny").axes[0]
    lines = {line.get_label(): line for line in axes.lines}
    assert lines["fastslam2 lineage"].get_linestyle() == "--" and "deadreckoning lineage" not in lines
    a = fs2["alignment"]["rotation_rad"]  # drawn under the path's alignment, as the path is
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = record.array(1, "lineage_path")[:, :2] @ rot.T + fs2["alignment"]["shift_m"]
    np.testing.assert_allclose(lines["fastslam2 lineage"].get_xydata(), moved, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--compare", "fastslam2", "fastslam2"], "listed twice"),
        (["--option", "exact_weight=yes"], "exact_weight must be True or False"),
        (["--option", "gate_nwe=3"], "unknown setting"),
        (["--option", "n_particles=3"], "--particles"),
        (["--agent", "fastslam1", "--option", "exact_weight=true"], "needs a proposal"),
    ],
)
def test_bad_estimator_options_exit_2(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
