"""The divergence guard: a warning and a flag when the estimate stops agreeing with the measurements."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = ["DivergenceGuard"]


class DivergenceGuard:
    """Flags a run whose estimate has become inconsistent with its measurements.

    It watches two signs over ``window`` consecutive scans, and flags the run
    (``diagnostics()["diverged"]``, and one ``RuntimeWarning``) when either
    stays too large:

    - the weighted share of the measurements with a mapped landmark nearby
      that failed the gates (discarded, or beyond ``gate_new`` and so started
      anew), above ``fraction``. A filter that has lost track sees its own
      landmarks where they are not. Exploring new ground starts landmarks with
      none nearby and does not count.
    - the mean NIS of the re-observed measurements (2 for a consistent
      filter; each scan's from :func:`agents.fastslam.landmarks.scan_nis`),
      above ``nis_limit``. Wide gates let the wrong matches of a lost filter
      pass, and the share of failures then stays low; their innovations do
      not (the revisit drift widens the gates, not the NIS).
    """

    def __init__(self, window: int = 50, fraction: float = 0.45, nis_limit: float = np.inf) -> None:
        self.window, self.fraction, self.nis_limit = int(window), float(fraction), float(nis_limit)
        self.reset()

    def reset(self) -> None:
        """A new episode."""
        self.recent: list[float] = []
        self.recent_nis: list[float] = []
        self.diverged_at: int | None = None
        self.worst = 0.0
        self.worst_nis = 0.0

    def observe(self, failed: float, nearby: float, scan: int, nis: float = float("nan")) -> None:
        """One scan's weighted counts of failed and of nearby measurements, and its NIS (NaN: none)."""
        if np.isfinite(nis):
            self.recent_nis = [*self.recent_nis[-(self.window - 1) :], nis]
            if len(self.recent_nis) == self.window:
                mean_nis = float(np.mean(self.recent_nis))
                self.worst_nis = max(self.worst_nis, mean_nis)
                if mean_nis > self.nis_limit:
                    self._flag(scan, f"the mean NIS of the re-observed measurements was {mean_nis:.1f}")
        if nearby <= 0:
            return
        self.recent = [*self.recent[-(self.window - 1) :], failed / nearby]
        if len(self.recent) == self.window:
            share = float(np.mean(self.recent))
            self.worst = max(self.worst, share)
            if share > self.fraction:
                self._flag(scan, f"{share:.0%} of the measurements near mapped landmarks failed the gates")

    def _flag(self, scan: int, why: str) -> None:
        if self.diverged_at is None:
            self.diverged_at = scan
            warnings.warn(
                f"the estimate diverged at scan {scan}: {why} over the last {self.window} scans",
                RuntimeWarning,
                stacklevel=3,
            )

    def diagnostics(self) -> dict[str, Any]:
        """``diverged``, ``diverged_at_scan``, and the largest windowed share and mean NIS seen."""
        return {"diverged": self.diverged_at is not None, "diverged_at_scan": self.diverged_at,
                "gate_failure_share_max": self.worst, "nis_window_max": self.worst_nis}  # fmt: skip
