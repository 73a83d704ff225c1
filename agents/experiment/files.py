"""Writing an experiment's output files: atomically (a reader never sees half a file), JSON as standard JSON."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["atomic_write", "json_text"]


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def json_text(data: Any) -> str:
    """``data`` as standard JSON: a number that is not finite (a metric a run does not define, such as the
    landmark error where the truth has no map) is written as ``null``, not as JavaScript's ``NaN``."""

    def finite(value: Any) -> Any:
        if isinstance(value, float):
            return value if math.isfinite(value) else None
        if isinstance(value, dict):
            return {k: finite(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [finite(v) for v in value]
        return value

    return json.dumps(finite(data), indent=1, allow_nan=False) + "\n"
