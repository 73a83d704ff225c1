"""Data association behind one small interface, and known ids (ML in :mod:`~agents.fastslam.ml`, JCBB in
:mod:`~agents.fastslam.jcbb`).

An association is built once per filter and reset per episode. For each scan
it opens a :class:`ScanAssociation` that decides, measurement by measurement,
which landmark slot each particle assigns it to and what it does with it
(:class:`Decision`), places the landmarks that a scan starts, and closes the
scan (bookkeeping after the weights are applied). A joint-compatibility test
would be one more implementation of :class:`Association`.

Statuses: ``UPDATE`` (a re-observed landmark: proposal and landmark update),
``NEW`` (a new landmark, initialised after sampling), ``LATE`` (a landmark first
seen earlier in the same scan: updated after its initialisation) and
``DISCARD`` (ambiguous: between the gates).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np

from agents.fastslam.particles import ParticleSet
from agents.models import RangeBearingModel

__all__ = [
    "ASSOCIATIONS",
    "DISCARD",
    "LATE",
    "MAX_LANDMARK_ID",
    "NEW",
    "UPDATE",
    "Association",
    "Decision",
    "KnownAssociation",
    "ScanAssociation",
]

UPDATE, NEW, LATE, DISCARD = 0, 1, 2, 3
#: The largest landmark id known association accepts (every particle holds a slot per id up to it).
MAX_LANDMARK_ID = 100_000


@dataclasses.dataclass(frozen=True)
class Decision:
    """What every particle does with one measurement.

    Attributes
    ----------
    slots : ndarray of int64, shape (N,)
        The landmark slot of each particle (for ``NEW`` under ML association, a
        placeholder until :meth:`ScanAssociation.place_new` gives the slot).
    rows : dict
        Status (``UPDATE``, ``NEW``, ``LATE``) -> the particles with it.
    weight_rows, weight_terms : ndarray
        Log-weight terms of the particles that neither update nor wait
        (started or discarded under ML association); empty for known ids.
    """

    slots: np.ndarray
    rows: dict[int, np.ndarray]
    weight_rows: np.ndarray
    weight_terms: np.ndarray

    @classmethod
    def of(cls, slots: np.ndarray, status: np.ndarray, weight_rows=None, weight_terms=None) -> Decision:
        """The decision of per-particle ``slots`` and ``status`` (and the non-updates' weight terms)."""
        rows = {wanted: np.flatnonzero(status == wanted) for wanted in (UPDATE, NEW, LATE)}
        empty = np.zeros(0, dtype=np.int64)
        return cls(
            slots, rows, empty if weight_rows is None else weight_rows, empty if weight_terms is None else weight_terms
        )

    @classmethod
    def same(cls, slots: np.ndarray, status: int) -> Decision:
        """Every particle with one ``status`` (known association), without searching the statuses."""
        empty = np.zeros(0, dtype=np.int64)
        rows = {wanted: empty for wanted in (UPDATE, NEW, LATE)}
        rows[status] = np.arange(len(slots))
        return cls(slots, rows, empty, empty)


class ScanAssociation(Protocol):
    """One scan's association (see the module docstring)."""

    z: np.ndarray  # the scan's usable measurements, (K, 2)

    def decide(self, k: int) -> Decision:
        """The decision for measurement ``k`` given the particles as they are now."""
        ...

    def place_new(self, rows: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """The slots where the particles ``rows`` start a landmark (the arrays may grow)."""
        ...

    def close(self, nis: float) -> None:
        """Bookkeeping after the scan's weights are applied; ``nis`` is the scan's NIS (NaN when not computed)."""
        ...


class Association(Protocol):
    """Known or estimated data association, as the filter uses it."""

    name: str
    supports_exact_weight: bool

    @property
    def watches_nis(self) -> bool:
        """Whether :meth:`ScanAssociation.close` needs the scan's NIS (the filter computes it then)."""
        ...

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """A new episode; ``rng`` is the filter's generator, for an association that draws."""
        ...

    def begin_scan(
        self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray, predicted_covs: np.ndarray
    ) -> ScanAssociation:
        """Open a scan of measurements ``z`` (K, 2) with ids (K,) (-1: unknown)."""
        ...

    def map_estimate(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ids (K,), means (K, 2) and covariances (K, 2, 2) of the map to report."""
        ...

    def map_means(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ids and means of :meth:`map_estimate` (it may skip the covariances)."""
        ...

    def diagnostics(self) -> dict[str, int]:
        """Counts to report."""
        ...


# --------------------------------------------------------------------------- known ids
class KnownAssociation:
    """The measurement's landmark id is its association; slot = id, the same for every particle.

    A measurement with id -1 (a false detection or a hidden id) cannot be used
    and is counted in ``unassociated_measurements``.
    """

    name = "known"
    #: FastSLAM 2.0's exact weight needs every particle to re-observe the same landmark
    supports_exact_weight = True
    watches_nis = False

    @classmethod
    def from_settings(
        cls, settings: Any, model: RangeBearingModel, keeps_pose_covariance: bool, compiled: Any = None
    ) -> KnownAssociation:
        """Known association has no settings (and no kernel of its own)."""
        return cls()

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """A new episode: the unassociated count restarts (known ids draw nothing)."""
        self.unassociated = 0

    def begin_scan(self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray, predicted_covs: np.ndarray) -> _KnownScan:
        """Open a scan; measurements with id -1 are counted and left out."""
        if np.any(ids < -1):
            raise ValueError("landmark_ids must be >= 0, or -1 for an unassociated measurement")
        if np.any(ids > MAX_LANDMARK_ID):
            raise ValueError(
                f"landmark_ids must be <= {MAX_LANDMARK_ID:,} (the map holds a slot per id), got {ids.max()}"
            )
        unknown = ids == -1
        if unknown.any():
            self.unassociated += int(unknown.sum())
            ids, z = ids[~unknown], z[~unknown]
        return _KnownScan(ps, ids, z)

    def map_estimate(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The weighted mean and mixture covariance of each landmark id."""
        return ps.landmark_summary(weights)

    def map_means(self, ps: ParticleSet, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The weighted mean of each landmark id."""
        return ps.landmark_mean_summary(weights)

    def diagnostics(self) -> dict[str, int]:
        """The count of measurements that had no id."""
        return {"unassociated_measurements": self.unassociated}


class _KnownScan:
    def __init__(self, ps: ParticleSet, ids: np.ndarray, z: np.ndarray) -> None:
        self.ps, self.ids, self.z = ps, ids, z
        self.new_this_scan: set[int] = set()

    def decide(self, k: int) -> Decision:
        """Slot = id for every particle: an update, a landmark new in this scan, or one seen earlier in it."""
        ps, landmark_id = self.ps, int(self.ids[k])
        ps.ensure_capacity(landmark_id)
        slots = np.full(ps.n, landmark_id, dtype=np.int64)
        if landmark_id in self.new_this_scan:
            status = LATE
        elif ps.exists[0, landmark_id]:
            status = UPDATE
        else:
            self.new_this_scan.add(landmark_id)
            status = NEW
        return Decision.same(slots, status)

    def place_new(self, rows: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """The id's slot (known association allocates nothing)."""
        return slots

    def close(self, nis: float) -> None:
        """Nothing to keep across scans."""
        pass


#: The association modes: known ids, per-measurement maximum likelihood, joint compatibility (JCBB).
ASSOCIATIONS = ("known", "ml", "jcbb")


def association_type(mode: str) -> Any:
    """The implementation of an association mode (one registry: a new mode is one more entry here)."""
    from agents.fastslam.jcbb import JointCompatibilityAssociation
    from agents.fastslam.ml import MaximumLikelihoodAssociation

    types = {cls.name: cls for cls in (KnownAssociation, MaximumLikelihoodAssociation, JointCompatibilityAssociation)}
    return types[mode]
