"""Every example's ``main()`` runs and gives what its docstring promises."""

from __future__ import annotations

import importlib

import numpy as np
import pytest


@pytest.mark.slow
def test_plugin_estimator_example_runs():
    errors = importlib.import_module("examples.plugin_estimator").main()
    assert set(errors) == {"dead reckoning", "hybrid"}
    assert all(np.isfinite(v) and v > 0 for v in errors.values())
    assert errors["hybrid"] < errors["dead reckoning"]  # SLAM beats dead reckoning at low noise


@pytest.mark.slow
def test_drive_episode_example_runs(tmp_path):
    from matplotlib.image import imread

    out = importlib.import_module("examples.drive_episode").main(str(tmp_path / "episode.png"))
    picture = imread(out)
    assert picture.ndim == 3 and picture.shape[0] >= 300 and picture.std() > 0  # a drawn frame, not blank
