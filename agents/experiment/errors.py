"""What the commands do with an error that is not the user's: one line, and the traceback in a file."""

from __future__ import annotations

import sys
import time
import traceback
from pathlib import Path

__all__ = ["report_internal_error"]


def report_internal_error(err: BaseException, out: Path) -> int:
    """Write ``err``'s traceback to ``<out>/logs/`` (or the current folder), print one line; return exit code 1."""
    text = traceback.format_exc()
    for folder in (Path(out) / "logs", Path.cwd()):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"internal_error_{time.strftime('%Y%m%d-%H%M%S')}.log"
            path.write_text(text)
            break
        except OSError:
            path = None
    where = f"the traceback is in {path}" if path else "the traceback could not be written"
    print(f"internal error: {type(err).__name__}: {err}; {where}", file=sys.stderr)
    return 1
