"""The divergence guard: a warning and a flag when the estimate stops agreeing with the measurements."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = ["DivergenceGuard"]


class DivergenceGuard:
    """Flags a run whose estimate has become inconsistent with its measurements.

    Per scan it takes the weighted share of the measurements with a mapped
    landmark nearby that failed the gates (discarded, or beyond ``gate_new``
    and so started anew). A filter that has lost track sees its own landmarks
    where they are not; when that share stays above ``fraction`` over
    ``window`` consecutive scans the run is flagged (``diagnostics()["diverged"]``)
    and a ``RuntimeWarning`` is issued once. Exploring new ground starts
    landmarks with none nearby and does not count.
    """

    def __init__(self, window: int = 50, fraction: float = 0.45) -> None:
        self.window, self.fraction = int(window), float(fraction)
        self.reset()

    def reset(self) -> None:
        """A new episode."""
        self.recent: list[float] = []
        self.diverged_at: int | None = None
        self.worst = 0.0

    def observe(self, failed: float, nearby: float, scan: int) -> None:
        """One scan's weighted counts of failed and of nearby measurements."""
        if nearby <= 0:
            return
        self.recent = [*self.recent[-(self.window - 1) :], failed / nearby]
        if len(self.recent) == self.window:
            share = float(np.mean(self.recent))
            self.worst = max(self.worst, share)
            if share > self.fraction and self.diverged_at is None:
                self.diverged_at = scan
                warnings.warn(
                    f"the estimate diverged at scan {scan}: {share:.0%} of the measurements near mapped landmarks "
                    f"failed the gates over the last {self.window} scans",
                    RuntimeWarning,
                    stacklevel=2,
                )

    def diagnostics(self) -> dict[str, Any]:
        """``diverged``, ``diverged_at_scan`` and the largest windowed share seen."""
        return {"diverged": self.diverged_at is not None, "diverged_at_scan": self.diverged_at,
                "gate_failure_share_max": self.worst}  # fmt: skip
