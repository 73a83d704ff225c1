"""The experiment's figures: walls on the trajectory figure, the NEES and NIS panels."""

from __future__ import annotations

import numpy as np

import slam_env
from agents.experiment import ExperimentSpec, SimulatedLogs
from agents.experiment import figures as fig_module
from agents.experiment.runner import run_task
from agents.experiment.store import read_task


def test_a_scenario_with_walls_has_them_drawn(tmp_path):
    spec = ExperimentSpec(SimulatedLogs("walls", noise=("low",), runs=1), agents=("deadreckoning",), particles=5)
    record = read_task(run_task(spec, "low", 0, tmp_path))
    walls = slam_env.load_scenario("walls").walls
    assert len(walls) > 0
    np.testing.assert_array_equal(record.arrays["walls"], walls)
    figure = fig_module._trajectory_figure(spec, record)
    drawn = [line for line in figure.axes[0].lines if line.get_linewidth() == 3]
    assert len(drawn) == len(walls)
    np.testing.assert_array_equal(drawn[0].get_xydata(), walls[0])
    assert "walls" in [t.get_text() for t in figure.axes[0].get_legend().get_texts()]


def test_consistency_figure_has_a_nis_panel_with_its_band(tmp_path, tiny_scenario):
    spec = ExperimentSpec(SimulatedLogs(tiny_scenario, noise=("low",), runs=2), agents=("fastslam2",), particles=10)
    records = [read_task(run_task(spec, "low", i, tmp_path)) for i in (0, 1)]
    assert records[0].array(0, "nis").shape == records[0].array(0, "nis_times").shape
    figure = fig_module._nees_figure(spec, records, "low")
    nees_ax, nis_ax = figure.axes
    low, high = fig_module.nees_band(2, 2)
    labels = [t.get_text() for t in nis_ax.get_legend().get_texts()]
    assert f"95% band of a consistent mean ({low:.2f}-{high:.2f})" in labels
    assert "NIS" in nis_ax.get_ylabel() and "NEES" in nees_ax.get_ylabel()
