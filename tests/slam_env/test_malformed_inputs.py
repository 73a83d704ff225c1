"""Property tests: malformed scenario JSON and EpisodeLog arrays give a clear error or a valid object."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slam_env

CLEAR = (ValueError, TypeError)
values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=12,
)
KEYS = ["name", "start_pose", "waypoints", "landmarks", "walls", "description"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=6), values, max_size=6))
def test_malformed_scenario_json_is_a_clear_error_or_a_scenario(tmp_path, document):
    path = tmp_path / "fuzzed.json"
    path.write_text(json.dumps(document))
    try:
        scenario = slam_env.load_scenario(path)
    except CLEAR as err:
        assert str(err)  # a message, naming the file
        return
    assert isinstance(scenario, slam_env.Scenario)


@pytest.fixture(scope="module")
def small_log():
    return slam_env.simulate("paper41", "low", seed=0)


ARRAY_FIELDS = ["times", "true_poses", "odometry", "controls", "initial_pose", "scan_steps", "scan_offsets",
                "scan_ids", "scan_ranges", "scan_bearings", "true_landmarks"]  # fmt: skip
shapes = st.lists(st.integers(0, 4), max_size=3).map(tuple)
# each dtype filled with its own values (casting NaN or inf to an integer array only draws numpy's warning)
arrays = st.one_of(
    st.builds(lambda shape, fill: np.full(shape, fill, dtype=np.float64), shapes,
              st.floats(allow_nan=True, allow_infinity=True, width=32) | st.integers(-5, 5)),
    st.builds(lambda shape, fill: np.full(shape, fill, dtype=np.int64), shapes, st.integers(-(10**6), 10**6)),
    st.builds(lambda shape, fill: np.full(shape, fill, dtype=bool), shapes, st.booleans()),
)  # fmt: skip


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(ARRAY_FIELDS), arrays)
def test_malformed_log_arrays_are_a_clear_error_or_a_valid_log(small_log, field, value):
    try:
        log = dataclasses.replace(small_log, **{field: value})
    except CLEAR as err:
        assert field.split("_")[0] in str(err) or "EpisodeLog" in str(err)
        return
    assert log.n_steps == len(log.times)
