"""Reading whitespace-separated numeric text files with clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["DatasetError", "read_table"]


class DatasetError(ValueError):
    """A dataset file or folder that cannot be read; the message names the file (and line)."""


def read_table(path: Path, columns: int, *, comment: str = "#") -> np.ndarray:
    """Rows of ``columns`` numbers from a text file.

    Blank lines and lines starting with ``comment`` are skipped; CRLF endings
    and tabs are accepted.

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message names it).
    DatasetError
        For a line with another number of fields (a truncated line, say) or a
        field that is not a number; the message names the file and the line.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"dataset file {path} does not exist")
    rows = []
    with path.open("r", encoding="utf-8", errors="replace", newline=None) as handle:
        for number, line in enumerate(handle, start=1):
            text = line.strip()
            if not text or text.startswith(comment):
                continue
            fields = text.split()
            if len(fields) != columns:
                raise DatasetError(f"{path}, line {number}: expected {columns} fields, found {len(fields)}: {text!r}")
            try:
                rows.append([float(f) for f in fields])
            except ValueError:
                raise DatasetError(f"{path}, line {number}: a field is not a number: {text!r}") from None
    if not rows:
        raise DatasetError(f"{path}: no data rows")
    values = np.asarray(rows, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        bad = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise DatasetError(f"{path}: data row {bad + 1} has a non-finite value")
    return values
