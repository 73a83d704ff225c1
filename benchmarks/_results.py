"""Where the benchmarks record their figures.

By default a run writes ``benchmarks/results/local/<name>.json``, a folder git
ignores, so rerunning a benchmark never changes the committed results. To
update the committed file ``benchmarks/results/<name>.json`` (the figures the
README quotes), run the script with ``UPDATE_RESULTS=1`` in the environment.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results"


def results_folder() -> Path:
    """``benchmarks/results`` with ``UPDATE_RESULTS=1``, else its untracked ``local/`` subfolder."""
    return RESULTS if os.environ.get("UPDATE_RESULTS") == "1" else RESULTS / "local"


def save_result(name: str, data: Any, indent: int = 1) -> Path:
    """Write ``data`` as JSON to :func:`results_folder`/<name>.json and return the path."""
    folder = results_folder()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps(data, indent=indent) + "\n")
    print(f"results written to {path}", file=sys.stderr)
    return path
