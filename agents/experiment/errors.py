"""What the commands do with an error that is not the user's: one line, and the traceback in a file."""

from __future__ import annotations

import argparse
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

__all__ = ["report_internal_error", "run_command", "run_stoppable"]

T = TypeVar("T")


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run_stoppable(parser: argparse.ArgumentParser, work: Callable[[], T]) -> T | None:
    """Run a command's long work with SIGTERM acting as Ctrl-C. An output folder that holds another
    experiment is the user's mistake (``parser.error``: exit code 2); an interruption prints how to
    resume and returns None (the command then exits 130: what finished is kept)."""
    from agents.experiment.store import ConfigMismatchError

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return work()
    except ConfigMismatchError as err:
        parser.error(str(err))
    except KeyboardInterrupt:
        print("\ninterrupted: finished runs are kept; run the same command again to resume", file=sys.stderr)
        return None
    finally:
        signal.signal(signal.SIGTERM, previous)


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


def run_command(
    build_parser: Callable[[], argparse.ArgumentParser],
    body: Callable[[argparse.ArgumentParser, argparse.Namespace], int],
    argv: Sequence[str] | None,
) -> int:
    """Parse ``argv`` and run ``body``: a user's mistake exits 2 inside ``body`` (``parser.error``); any other
    exception is an internal error, reported by :func:`report_internal_error` (exit code 1)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return body(parser, args)
    except Exception as err:  # not the user's mistake: keep the traceback, say where
        return report_internal_error(err, args.out)
