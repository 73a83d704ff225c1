"""The map estimate of a finished run as other reporting thresholds would give it."""

from __future__ import annotations

from typing import Any

import numpy as np


def landmarks_as_reported(
    agent: Any, report_after: int | None = None, report_detection_share: float | None = None
) -> np.ndarray | None:
    """The means (K, 2) of ``agent``'s map estimate under ``report_after`` and ``report_detection_share``
    (None: the agent's own), its thresholds put back afterwards; it changes what is reported, not the run.
    None for an agent whose association has no such thresholds (known association). With a member map
    (``member_map``) its thresholds and map are the ones read."""
    member_map = getattr(agent, "member_map", None)
    if member_map is not None:  # the map estimate is the member map's (agents.fastslam.member_map)
        agent = member_map.filter
    association = getattr(agent, "association", None)
    if not (hasattr(association, "report_after") and hasattr(association, "report_detection_share")):
        return None
    kept = association.report_after, association.report_detection_share
    if report_after is not None:
        association.report_after = report_after
    if report_detection_share is not None:
        association.report_detection_share = report_detection_share
    try:
        return agent.estimate().landmark_means
    finally:
        association.report_after, association.report_detection_share = kept
