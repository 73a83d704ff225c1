"""The plan: one GWI rule per slot of the unified FastSLAM step, and the transforms that count repairs."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from agents.gwi import GWIRule, Moments, SqrtReport

__all__ = ["SLOTS", "Plan", "SlotTransforms"]

#: The four rule slots of the unified step (REFERENCE.md section 3, seed Eqs. 4-13).
SLOTS = ("proposal_prediction", "proposal_update", "landmark_update", "landmark_init")
#: Where a square root is taken outside a rule: drawing the pose from the proposal.
SAMPLING = "sampling"


@dataclasses.dataclass(frozen=True)
class Plan:
    """One GWI rule per slot of the unified FastSLAM step.

    ``proposal_prediction`` and ``proposal_update`` are both None for FastSLAM
    1.0 (sampling from the motion model), or both rules.
    """

    proposal_prediction: GWIRule | None
    proposal_update: GWIRule | None
    landmark_update: GWIRule
    landmark_init: GWIRule

    def __post_init__(self) -> None:
        if (self.proposal_prediction is None) != (self.proposal_update is None):
            raise ValueError("Plan: proposal_prediction and proposal_update must both be rules or both None")
        for slot in SLOTS:
            rule = getattr(self, slot)
            if rule is None and slot.startswith("landmark"):
                raise ValueError("Plan: landmark_update and landmark_init need a rule")
            if rule is not None and not callable(getattr(rule, "transform", None)):
                raise TypeError(f"Plan.{slot} must be a GWI rule (with transform()), got {rule!r}")

    @property
    def samples_motion(self) -> bool:
        """True for FastSLAM 1.0 (no proposal)."""
        return self.proposal_prediction is None

    def describe(self) -> dict[str, str]:
        """Slot -> rule name."""
        return {
            slot: ("motion sampling" if getattr(self, slot) is None else getattr(self, slot).name) for slot in SLOTS
        }


class SlotTransforms:
    """Runs a plan's rules with the filters' square-root policy (``"repair"``) and counts the repairs per slot.

    Attributes
    ----------
    repairs : dict
        Slot (and ``"sampling"``) -> number of indefinite matrices repaired.
    worst_repair : dict
        Slot -> most negative relative eigenvalue met (0.0 when none).
    """

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.reset()

    def reset(self) -> None:
        """Zero the repair counters (a new episode)."""
        self.repairs = dict.fromkeys((*SLOTS, SAMPLING), 0)
        self.worst_repair = dict.fromkeys((*SLOTS, SAMPLING), 0.0)

    def transform(
        self,
        slot: str,
        fn: Callable[[np.ndarray], np.ndarray],
        mean: np.ndarray,
        cov: np.ndarray,
        jacobian: Callable[[np.ndarray], np.ndarray] | None,
        angle_dims: Sequence[int],
    ) -> Moments:
        """The moments of ``fn`` under ``slot``'s rule, its square root repaired if indefinite."""
        rule = getattr(self.plan, slot)
        out = rule.transform(fn, mean, cov, jacobian=jacobian, angle_dims=angle_dims, policy="repair")
        self.count(slot, out.report)
        return out

    def count(self, slot: str, report: SqrtReport) -> None:
        """Add a square root's repairs to ``slot``."""
        if report.repaired:
            self.repairs[slot] += report.repaired
            self.worst_repair[slot] = min(self.worst_repair[slot], report.most_negative)
