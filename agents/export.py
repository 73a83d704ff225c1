"""Write estimated and true paths and maps in the field's plain formats (TUM for evo, CSV).

- TUM trajectory (evo's ``evo_ape tum TRUTH ESTIMATE``): one line per pose,
  ``t x y z qx qy qz qw`` (time [s], position [m], unit quaternion); the plane
  is z = 0 and the heading phi is the rotation about z, (0, 0, sin(phi/2),
  cos(phi/2)). A pose without a heading (Victoria Park's GPS) gets the
  identity orientation.
- CSV path: a header and ``t,x,y,heading`` per pose.
- CSV map: a header and ``id,x,y,cov_xx,cov_xy,cov_yy`` per landmark (the
  estimate's mixture covariance [m^2]; empty cells for the true landmarks).

The truth is written at the steps the project's scorer uses
(:func:`agents.evaluation.scored_truth`: finite, and for truth in another
frame without the fixes rejected as jumps), so that evo's APE with SE(3)
alignment on the exported files is the project's ``ate_m``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMATS", "export_log_truth", "export_run", "write_map_csv", "write_path_csv", "write_tum"]

#: The formats :func:`export_run` writes.
FORMATS = ("tum", "csv")


def _check_path(times: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times, poses = np.asarray(times, dtype=np.float64), np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or times.shape != (len(poses),):
        raise ValueError(f"times (T,) and poses (T, 3) are needed, got shapes {times.shape} and {poses.shape}")
    return times, poses


def write_tum(path: str | Path, times: np.ndarray, poses: np.ndarray) -> int:
    """Write the poses with a finite position as a TUM trajectory; returns the number of lines."""
    times, poses = _check_path(times, poses)
    keep = np.isfinite(times) & np.isfinite(poses[:, :2]).all(axis=1)
    heading = np.where(np.isfinite(poses[:, 2]), poses[:, 2], 0.0)[keep]
    zeros = np.zeros(keep.sum())
    rows = np.column_stack(
        [times[keep], poses[keep, 0], poses[keep, 1], zeros, zeros, zeros, np.sin(heading / 2), np.cos(heading / 2)]
    )
    np.savetxt(path, rows, fmt="%.9f", header="t x y z qx qy qz qw")
    return len(rows)


def write_path_csv(path: str | Path, times: np.ndarray, poses: np.ndarray) -> int:
    """Write the poses with a finite position as ``t,x,y,heading``; returns the number of rows."""
    times, poses = _check_path(times, poses)
    keep = np.isfinite(times) & np.isfinite(poses[:, :2]).all(axis=1)
    rows = np.column_stack([times[keep], poses[keep]])
    np.savetxt(path, rows, fmt="%.9f", delimiter=",", header="t,x,y,heading", comments="")
    return len(rows)


def write_map_csv(path: str | Path, ids: np.ndarray, means: np.ndarray, covs: np.ndarray | None = None) -> int:
    """Write landmarks as ``id,x,y,cov_xx,cov_xy,cov_yy`` (covariance cells empty without ``covs``)."""
    ids, means = np.asarray(ids).reshape(-1), np.asarray(means, dtype=np.float64).reshape(-1, 2)
    if len(ids) != len(means) or (covs is not None and np.shape(covs) != (len(means), 2, 2)):
        raise ValueError(f"ids (K,), means (K, 2) and covs (K, 2, 2) must agree, got {len(ids)} and {means.shape}")
    lines = ["id,x,y,cov_xx,cov_xy,cov_yy"]
    for k, (landmark, (x, y)) in enumerate(zip(ids.tolist(), means.tolist(), strict=True)):
        cells = "" if covs is None else f"{covs[k][0][0]:.9g},{covs[k][0][1]:.9g},{covs[k][1][1]:.9g}"
        lines.append(f"{landmark},{x:.9f},{y:.9f}," + (cells or ",,"))
    Path(path).write_text("\n".join(lines) + "\n")
    return len(ids)


def export_run(
    folder: str | Path,
    name: str,
    times: np.ndarray,
    path: np.ndarray,
    landmarks: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None,
    fmt: str = "tum",
) -> list[Path]:
    """Write one estimate: ``<name>.tum`` (or ``<name>_path.csv``) and ``<name>_map.csv``; returns the files.

    Parameters
    ----------
    folder : path
        Created if missing.
    name : str
        File stem (an agent's name, or ``truth``).
    times, path : ndarray, shapes (T,) and (T, 3)
    landmarks : (ids (K,), means (K, 2), covs (K, 2, 2) or None), optional
    fmt : {"tum", "csv"}
        The path's format (the map is CSV in both).
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {list(FORMATS)}, got {fmt!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = name.replace("/", "_").replace(":", "_")
    out = folder / (f"{stem}.tum" if fmt == "tum" else f"{stem}_path.csv")
    (write_tum if fmt == "tum" else write_path_csv)(out, times, path)
    written = [out]
    if landmarks is not None:
        written.append(folder / f"{stem}_map.csv")
        write_map_csv(written[-1], *landmarks)
    return written


def export_log_truth(folder: str | Path, log: Any, fmt: str = "tum") -> list[Path]:
    """Write a log's truth as ``truth.tum`` (or ``truth_path.csv``) and ``truth_map.csv``: the steps the
    scorer uses (:func:`agents.evaluation.scored_truth`) and the true landmarks (ids 0..K-1)."""
    from agents.evaluation import scored_truth

    poses = np.array(log.true_poses, dtype=np.float64)
    poses[~scored_truth(log)[0]] = np.nan
    landmarks = np.asarray(log.true_landmarks, dtype=np.float64).reshape(-1, 2)
    true_map: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = (
        (np.arange(len(landmarks)), landmarks, None) if len(landmarks) else None
    )
    return export_run(folder, "truth", log.times, poses, true_map, fmt)
