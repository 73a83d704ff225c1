"""The plan: one GWI rule per slot of the unified FastSLAM step, and the transforms that count repairs."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from agents.gwi import CubatureRule, GWIRule, Linearization, Moments, PointRule, SqrtReport, UnscentedTransform

__all__ = [
    "PLAN_LETTERS",
    "SLOTS",
    "Plan",
    "SlotTransforms",
    "all_plan_codes",
    "is_plan_code",
    "parse_plan",
    "plan_code",
]

#: The four rule slots of the unified step (REFERENCE.md section 3, seed Eqs. 4-13).
SLOTS = ("proposal_prediction", "proposal_update", "landmark_update", "landmark_init")
#: Where a square root is taken outside a rule: drawing the pose from the proposal.
SAMPLING = "sampling"


#: The plan notation's letters: one per slot, in :data:`SLOTS` order (``"CCUU"`` or ``"C C U U"`` is the
#: hybrid). ``-`` in both proposal slots is FastSLAM 1.0's motion sampling.
PLAN_LETTERS: dict[str, Callable[[], GWIRule]] = {
    "L": Linearization,
    "U": UnscentedTransform,  # Julier's form of the seed paper: alpha 1, beta 0, kappa 3 - n
    "C": CubatureRule,
}
MOTION_SAMPLING = "-"


@dataclasses.dataclass(frozen=True)
class Plan:
    """One GWI rule per slot of the unified FastSLAM step.

    ``proposal_prediction`` and ``proposal_update`` are both None for FastSLAM
    1.0 (sampling from the motion model), or both rules. ``augmented=True``
    runs the pose steps as Kim et al. (2008) published UFastSLAM
    (:mod:`agents.fastslam.kim`): one point set of the (same) proposal rule
    over [pose; control noise; measurement noise], and their weight.
    """

    proposal_prediction: GWIRule | None
    proposal_update: GWIRule | None
    landmark_update: GWIRule
    landmark_init: GWIRule
    augmented: bool = False

    def __post_init__(self) -> None:
        if (self.proposal_prediction is None) != (self.proposal_update is None):
            raise ValueError("Plan: proposal_prediction and proposal_update must both be rules or both None")
        one_point_rule = isinstance(self.proposal_prediction, PointRule) and repr(self.proposal_prediction) == repr(
            self.proposal_update
        )
        if self.augmented and not one_point_rule:
            raise ValueError("Plan: augmented=True needs one point rule (such as the UT) in both proposal slots")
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
        """Slot -> rule name (the proposal slots of an augmented plan say so)."""
        names = {
            slot: ("motion sampling" if getattr(self, slot) is None else getattr(self, slot).name) for slot in SLOTS
        }
        if self.augmented:
            for slot in SLOTS[:2]:
                names[slot] += " (augmented over pose, control and measurement noise)"
        return names


def parse_plan(code: str) -> Plan:
    """The :class:`Plan` of a plan code: four letters of :data:`PLAN_LETTERS` (or ``-``), one per slot.

    Spaces and commas between the letters are ignored: ``"C C U U"``, ``"C,C,U,U"`` and ``"CCUU"``
    are the same plan. ``"--LL"`` is FastSLAM 1.0.

    Raises
    ------
    ValueError
        For a code that is not four such letters, or ``-`` in one proposal slot only or in a landmark slot.
    """
    if not isinstance(code, str):
        raise TypeError(f"a plan code must be a string such as 'C C U U', got {type(code).__name__}")
    letters = [c for c in code.upper() if c not in " ,"]
    valid = sorted(PLAN_LETTERS) + [MOTION_SAMPLING]
    if len(letters) != len(SLOTS) or any(c not in valid for c in letters):
        raise ValueError(
            f"plan code {code!r}: expected {len(SLOTS)} letters of {valid}, one per slot {list(SLOTS)} (e.g. 'C C U U')"
        )
    rules: list[Any] = [None if c == MOTION_SAMPLING else PLAN_LETTERS[c]() for c in letters]
    try:
        return Plan(*rules)
    except ValueError as err:
        raise ValueError(f"plan code {code!r}: {err} ('-' is for both proposal slots only)") from None


def is_plan_code(text: str) -> bool:
    """True when ``text`` is in the plan notation (:func:`parse_plan`) rather than, say, an agent's name."""
    try:
        parse_plan(text)
    except (TypeError, ValueError):
        return False
    return True


def plan_code(plan: Plan) -> str:
    """The compact code of ``plan`` (``"CCUU"``), the inverse of :func:`parse_plan`.

    Raises
    ------
    ValueError
        When a slot holds a rule the notation has no letter for (a scaled unscented transform, a
        user's own rule).
    """
    if plan.augmented:
        raise ValueError("an augmented plan (Kim et al.'s UFastSLAM) has no code in the plan notation")
    letters = []
    for slot in SLOTS:
        rule = getattr(plan, slot)
        if rule is None:
            letters.append(MOTION_SAMPLING)
            continue
        letter = next((k for k, make in PLAN_LETTERS.items() if repr(make()) == repr(rule)), None)
        if letter is None:
            raise ValueError(f"plan {plan.describe()}: {slot}'s rule {rule!r} has no letter in {sorted(PLAN_LETTERS)}")
        letters.append(letter)
    return "".join(letters)


def all_plan_codes(*, motion_sampling: bool = True) -> list[str]:
    """Every plan of the notation: the 81 proposal plans, then (``motion_sampling``) the 9 FastSLAM 1.0 plans."""
    rules = sorted(PLAN_LETTERS)
    codes = ["".join(c) for c in itertools.product(rules, repeat=len(SLOTS))]
    if motion_sampling:
        codes += [MOTION_SAMPLING * 2 + "".join(c) for c in itertools.product(rules, repeat=2)]
    return codes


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
