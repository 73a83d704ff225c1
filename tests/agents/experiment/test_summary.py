"""summary.json's lineage block, report.md's and both runs.csv writers' columns for it and the trajectory figure's
dashed lineage."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from agents.experiment import ExperimentSpec, SimulatedLogs
from agents.experiment import figures as fig_module
from agents.experiment.report import CSV_FIELDS, runs_csv, summary_table
from agents.experiment.runner import run_task
from agents.experiment.stats import bootstrap_ci
from agents.experiment.store import read_task
from agents.experiment.summary import BOOTSTRAP_SEED, per_agent_values, summarise
from agents.experiment.sweep_report import runs_csv as sweep_runs_csv


@pytest.fixture(scope="module")
def lineage_runs(tmp_path_factory, tiny_scenario):
    """Three runs of FastSLAM 2.0 keeping its lineage beside dead reckoning, which keeps none."""
    out = tmp_path_factory.mktemp("lineage")
    logs = SimulatedLogs(tiny_scenario, noise=("high",), runs=3)
    spec = ExperimentSpec(logs, agents=("deadreckoning", "fastslam2"), particles=10, options=(("keep_lineage", True),))
    return spec, [read_task(run_task(spec, "high", i, out)) for i in range(3)]


def test_the_lineage_block_summarises_the_runs_lineage_errors(lineage_runs):
    spec, records = lineage_runs
    agents = summarise(spec, records)["noise"]["high"]["agents"]
    assert "lineage" not in agents["deadreckoning"]  # it keeps no lineage
    block = agents["fastslam2"]["lineage"]
    lineage = per_agent_values(records, "high", 1, "lineage_position_error_mean")
    path = per_agent_values(records, "high", 1, "position_error_mean")
    assert np.isfinite(lineage).all() and not np.array_equal(lineage, path)
    assert block["position_error_mean"] == pytest.approx(lineage.mean(), rel=1e-12)
    assert block["position_error_ci95"] == list(bootstrap_ci(lineage, seed=BOOTSTRAP_SEED))
    assert block["diff_mean"] == pytest.approx((lineage - path).mean(), rel=1e-12)
    assert block["lower_runs"] == int(np.sum(lineage < path))
    stored = records[0].array(1, "lineage_path")
    truth = records[0].arrays["true_poses"]
    error = np.linalg.norm(stored[:, :2] - truth[:, :2], axis=1).mean()  # the metric is the stored path's
    assert records[0].agents[1]["metrics"]["lineage_position_error_mean"] == pytest.approx(error, rel=1e-12)


def test_the_report_table_has_a_lineage_column_only_when_an_agent_kept_one(lineage_runs):
    spec, records = lineage_runs
    summary = summarise(spec, records)
    head, _, dead, fs2 = summary_table(spec, summary)
    assert "lineage path's position error" in head
    assert dead.count("|") == head.count("|") == fs2.count("|")
    lineage = summary["noise"]["high"]["agents"]["fastslam2"]["lineage"]
    assert f"{lineage['position_error_mean']:.3f}" in fs2 and f"{lineage['lower_runs']} of 3" in fs2
    assert "| - |" in dead
    without = summarise(spec, records)
    for block in without["noise"]["high"]["agents"].values():
        block.pop("lineage", None)
    assert "lineage" not in summary_table(spec, without)[0]


def test_the_trajectory_figure_draws_the_kept_lineage_dashed(lineage_runs):
    spec, records = lineage_runs
    axes = fig_module._trajectory_figure(spec, records[0]).axes[0]
    dashed = [line for line in axes.lines if line.get_label() == "fastslam2 lineage"]
    assert len(dashed) == 1 and dashed[0].get_linestyle() == "--"
    np.testing.assert_array_equal(dashed[0].get_xydata(), records[0].array(1, "lineage_path")[:, :2])
    path = next(line for line in axes.lines if line.get_label() == "fastslam2 path")
    assert dashed[0].get_color() == path.get_color()
    assert not [line for line in axes.lines if line.get_label() == "deadreckoning lineage"]


def test_runs_csv_has_the_lineage_column_only_when_an_agent_kept_one(lineage_runs, tiny_scenario, tmp_path):
    spec, records = lineage_runs
    rows = list(csv.DictReader(io.StringIO(runs_csv(spec, records))))
    assert list(rows[0])[3:6] == ["position_error_mean", "position_error_final", "lineage_position_error_mean"]
    by_agent = {(r["agent"], int(r["seed"])): r for r in rows}
    for record in records:
        stored = record.agents[1]["metrics"]["lineage_position_error_mean"]
        assert float(by_agent[("fastslam2", record.index)]["lineage_position_error_mean"]) == stored
        assert by_agent[("deadreckoning", record.index)]["lineage_position_error_mean"] == ""
    plain = ExperimentSpec(SimulatedLogs(tiny_scenario, noise=("high",), runs=1), agents=spec.agents, particles=10)
    without = [read_task(run_task(plain, "high", 0, tmp_path))]  # no keep_lineage: the usual columns
    assert next(csv.reader(io.StringIO(runs_csv(plain, without)))) == list(CSV_FIELDS)


def test_the_sweeps_runs_csv_takes_the_same_lineage_column(lineage_runs):
    _, records = lineage_runs
    rows = list(csv.DictReader(io.StringIO(sweep_runs_csv(records))))
    assert list(rows[0])[4:7] == ["position_error_mean", "landmark_error_mean", "lineage_position_error_mean"]
    stored = {r.index: r.agents[1]["metrics"]["lineage_position_error_mean"] for r in records}
    assert {int(r["seed"]): float(r["lineage_position_error_mean"]) for r in rows if r["plan"] == "fastslam2"} == stored
    assert {r["lineage_position_error_mean"] for r in rows if r["plan"] == "deadreckoning"} == {""}
