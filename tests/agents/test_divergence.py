"""The divergence guard's two signs: the share of failed gates and the mean NIS of the re-observed measurements."""

import math
import warnings

import pytest

from agents.fastslam.divergence import DivergenceGuard


def feed(guard, scans, failed=0.0, nearby=1.0, nis=2.0, start=1):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for scan in range(start, start + scans):
            guard.observe(failed, nearby, scan, nis)
    return [str(w.message) for w in caught]


def test_a_high_mean_nis_flags_the_run_once_though_the_gates_pass():
    guard = DivergenceGuard(window=10, fraction=0.45, nis_limit=30.0)
    assert feed(guard, 20, nis=20.0) == []  # below the limit
    messages = feed(guard, 20, nis=40.0, start=21)  # wrong matches that pass the gates: no failures
    diag = guard.diagnostics()
    assert diag["diverged"] and len(messages) == 1 and "NIS" in messages[0]
    # after j scans of 40 the window's mean is 20 + 2 j: above 30 from j = 6
    assert diag["diverged_at_scan"] == 26
    assert diag["nis_window_max"] == pytest.approx(40.0)
    assert diag["gate_failure_share_max"] == 0.0


def test_scans_without_a_reobserved_measurement_leave_the_nis_window_alone():
    guard = DivergenceGuard(window=4, nis_limit=30.0)
    feed(guard, 3, nis=100.0)
    feed(guard, 50, nis=math.nan, start=4)  # NaN: nothing re-observed
    assert not guard.diagnostics()["diverged"]
    feed(guard, 1, nis=100.0, start=54)  # the fourth finite value completes the window
    assert guard.diagnostics()["diverged_at_scan"] == 54


def test_the_failed_gate_share_still_flags_and_inf_turns_the_nis_test_off():
    guard = DivergenceGuard(window=10, fraction=0.45)  # nis_limit inf by default
    assert feed(guard, 30, nis=1e6) == []
    messages = feed(guard, 10, failed=0.9, start=31)
    assert len(messages) == 1 and "failed the gates" in messages[0]
    assert guard.diagnostics()["diverged_at_scan"] == 36  # a mean of 0.09 j over the window: above 0.45 from j = 6
