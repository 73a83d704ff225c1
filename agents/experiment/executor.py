"""Where tasks run: each in its own worker process, a few at a time, with a time limit.

A task that raises, exits its process (a plug-in calling ``os._exit``), is
killed (the out-of-memory killer) or runs past ``run_timeout`` is recorded as
failed with the reason, and the others go on. Workers ignore Ctrl-C; the
parent stops them on SIGINT or SIGTERM, and on Linux the kernel kills them if
the parent dies (``PR_SET_PDEATHSIG``), so no worker outlives the command.
Workers are forked, so a plug-in module imported by the parent is not
imported again.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from agents.experiment.spec import ExperimentSpec
from agents.experiment.store import task_path

__all__ = ["DEFAULT_RUN_TIMEOUT_S", "LocalProcesses"]

#: The default limit of one task [s]: ten times the longest built-in task (Victoria Park's whole log
#: with three agents, about 6 minutes here).
DEFAULT_RUN_TIMEOUT_S = 3600.0
_FAILED_EXIT = 3  # a worker whose task raised (the traceback is in logs/)


def _die_with_parent() -> None:
    """Ask the kernel to kill this process when its parent dies (Linux; a no-op elsewhere)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass


#: The signals that stop an experiment. They are blocked while a worker is forked: a Ctrl-C that
#: arrives during the fork would otherwise raise inside an at-fork hook (logging registers one), where
#: Python prints and drops the KeyboardInterrupt, and the experiment would run on.
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _block_stop_signals(block: bool) -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK if block else signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _worker(run: Callable[..., Path], spec: ExperimentSpec, group: str, index: int, out: Path) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what stops
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _block_stop_signals(False)  # the fork inherited the parent's blocked mask
    try:
        run(spec, group, index, out)
    except BaseException:
        log_dir = Path(out) / "logs"
        log_dir.mkdir(parents=True, exist_ok=True)
        (log_dir / f"{group}_seed{index:05d}.log").write_text(traceback.format_exc())
        os._exit(_FAILED_EXIT)
    os._exit(0)


class LocalProcesses:
    """Run tasks in forked worker processes on this machine.

    Parameters
    ----------
    jobs : int
        Tasks at once.
    run_timeout : float
        Seconds one task may take before it is stopped and recorded as failed.
    """

    def __init__(self, jobs: int = 1, run_timeout: float = DEFAULT_RUN_TIMEOUT_S) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        if not run_timeout > 0:
            raise ValueError(f"run_timeout must be a positive number of seconds, got {run_timeout!r}")
        self.jobs, self.run_timeout = int(jobs), float(run_timeout)

    def run(
        self,
        run: Callable[..., Path],
        record_failure: Callable[[ExperimentSpec, str, int, Path, str], Path],
        spec: ExperimentSpec,
        out: Path,
        todo: list[tuple[str, int]],
    ) -> Iterator[Path]:
        """Yield each task's run file as it is written (a failed task's too)."""
        context = multiprocessing.get_context("fork")
        queue = list(todo)
        running: dict[Any, tuple[str, int, float]] = {}  # worker process -> its task and start time
        try:
            while queue or running:
                while queue and len(running) < self.jobs:
                    group, index = queue.pop(0)
                    worker = context.Process(target=_worker, args=(run, spec, group, index, out), daemon=True)
                    _block_stop_signals(True)  # a stop arrives after the fork, once the worker is registered
                    try:
                        worker.start()
                        running[worker] = (group, index, time.monotonic())
                    finally:
                        _block_stop_signals(False)
                multiprocessing.connection.wait([w.sentinel for w in running], timeout=0.5)
                for worker in list(running):
                    group, index, started = running[worker]
                    if worker.is_alive():
                        if time.monotonic() - started <= self.run_timeout:
                            continue
                        worker.kill()
                        worker.join()
                        del running[worker]
                        reason = f"timed out after {self.run_timeout:g} s (--run-timeout)"
                        yield record_failure(spec, group, index, out, reason)
                        continue
                    worker.join()
                    del running[worker]
                    if worker.exitcode == 0 and task_path(out, group, index).exists():
                        yield task_path(out, group, index)
                        continue
                    yield record_failure(spec, group, index, out, _reason(worker.exitcode, group, index))
        finally:  # interrupted (or a failure while recording): stop every worker, keep what finished
            for worker in running:
                worker.kill()
            for worker in running:
                worker.join()


def _reason(code: int | None, group: str, index: int) -> str:
    if code == _FAILED_EXIT:
        return f"the task raised (traceback in logs/{group}_seed{index:05d}.log)"
    if code is not None and code < 0:
        return f"the worker was killed by signal {signal.Signals(-code).name}"
    return f"the worker exited with code {code}"
