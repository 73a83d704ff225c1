"""Where tasks run, behind one seam (:class:`Executor`): local worker processes, or a Dask cluster.

:class:`LocalProcesses` (the default) runs each task in its own worker process, a few at a time,
with a time limit. :class:`DaskExecutor` submits the tasks to a Dask distributed cluster (or a
``LocalCluster`` it starts); the workers need only the project installed, compute the tasks and send
the results back, and this process stores each as it arrives, so a lost worker loses no finished
task (Dask reschedules the tasks that were running on it).

Local processes:

A task that raises, exits its process (a plug-in calling ``os._exit``), is
killed (the out-of-memory killer) or runs past ``run_timeout`` is recorded as
failed with the reason, and the others go on. Workers ignore Ctrl-C; the
parent stops them on SIGINT or SIGTERM, and on Linux the kernel kills them if
the parent dies (``PR_SET_PDEATHSIG``), so no worker outlives the command.
Workers are forked, so a plug-in module imported by the parent is not
imported again.

Threads: the compiled kernels may split their particles over numba's threads
(:func:`agents.fastslam.backend.set_kernel_threads`). A local worker gets its
share of the cores (all of them with ``--jobs 1``, one each with ``--jobs`` equal
to the cores), and a Dask task one thread: a cluster's parallelism is its workers.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol

from agents.experiment.store import StoredExperiment, TaskKind, store_result, task_path
from agents.fastslam.backend import set_kernel_threads

__all__ = ["DEFAULT_RUN_TIMEOUT_S", "DaskExecutor", "Executor", "LocalProcesses"]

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


#: The signals that stop an experiment. They are held back while a worker is forked (:func:`_stop_signals_held`):
#: a Ctrl-C that arrives during the fork would otherwise raise inside an at-fork hook (logging registers one),
#: where Python prints and drops the KeyboardInterrupt, and the experiment would run on.
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _block_stop_signals(block: bool) -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK if block else signal.SIG_UNBLOCK, _STOP_SIGNALS)


@contextlib.contextmanager
def _stop_signals_held() -> Iterator[None]:
    """Hold the stop signals back while a worker is forked and registered, and deliver them after.

    Blocking them in this thread is not enough: another thread of the process (numba's, BLAS's) may take
    the signal, and Python then runs its handler in this thread at the next chance, which can be inside an
    at-fork hook, where the KeyboardInterrupt is printed and dropped. So, in the main thread, the handlers
    are replaced by ones that only record the signal for the time of the fork, and a recorded signal is
    raised again once the worker is registered and the handlers are back.
    """
    held: list[int] = []

    def record(number: int, _frame: Any) -> None:
        held.append(number)

    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
        for sig in _STOP_SIGNALS:
            if signal.getsignal(sig) is not None:  # None: a handler not set from Python, which cannot be put back
                previous[sig] = signal.signal(sig, record)
    _block_stop_signals(True)
    try:
        yield
    finally:
        _block_stop_signals(False)  # a blocked signal is delivered here, to the recorder
        for number, handler in previous.items():
            signal.signal(number, handler)
        if held:
            signal.raise_signal(held[0])  # now to the handler the process had: KeyboardInterrupt for Ctrl-C


class Executor(Protocol):
    """Runs the missing tasks of an experiment and yields each task's stored file as it is written."""

    def run(self, kind: TaskKind, spec: StoredExperiment, out: Path, todo: list[tuple[str, int]]) -> Iterator[Path]:
        """Compute ``todo`` with ``kind``, store each result in ``out``; a failed task is stored as failed."""
        ...


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _worker(kind: TaskKind, spec: StoredExperiment, group: str, index: int, out: Path, threads: int) -> None:
    _die_with_parent()
    set_kernel_threads(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what stops
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _block_stop_signals(False)  # the fork inherited the parent's blocked mask
    try:
        store_result(out, spec, group, index, kind.compute(spec, group, index))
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

    def run(self, kind: TaskKind, spec: StoredExperiment, out: Path, todo: list[tuple[str, int]]) -> Iterator[Path]:
        """Yield each task's run file as it is written (a failed task's too)."""
        context = multiprocessing.get_context("fork")
        queue = list(todo)
        running: dict[Any, tuple[str, int, float]] = {}  # worker process -> its task and start time
        try:
            while queue or running:
                while queue and len(running) < self.jobs:
                    group, index = queue.pop(0)
                    args = (kind, spec, group, index, out, max(1, _cores() // self.jobs))
                    worker = context.Process(target=_worker, args=args, daemon=True)
                    with _stop_signals_held():  # a stop arrives after the fork, once the worker is registered
                        worker.start()
                        running[worker] = (group, index, time.monotonic())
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
                        yield store_result(out, spec, group, index, kind.failure(spec, group, index, reason))
                        continue
                    worker.join()
                    del running[worker]
                    if worker.exitcode == 0 and task_path(out, group, index).exists():
                        yield task_path(out, group, index)
                        continue
                    reason = _reason(worker.exitcode, group, index)
                    yield store_result(out, spec, group, index, kind.failure(spec, group, index, reason))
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


class DaskExecutor:
    """Run tasks on a Dask distributed cluster (the ``dask`` extra: ``pip install -e ".[dask]"``).

    Each task is one Dask task: a worker computes it (:attr:`TaskKind.compute`) and sends the
    :class:`~agents.experiment.store.TaskResult` back; this process stores each as it arrives, in
    the order they finish. The workers need only the project installed (not the output folder). A
    worker that dies takes no finished task with it: the scheduler reschedules its running tasks on
    the other workers (up to Dask's ``distributed.scheduler.allowed-failures``, default 3; past that
    the task is stored as failed with the reason). A task that raises is retried ``retries`` times
    and then stored as failed.

    Parameters
    ----------
    scheduler : str, optional
        The scheduler's address (``tcp://host:8786``). None: start a ``LocalCluster`` of
        ``n_workers`` single-threaded worker processes on this machine for the run.
    n_workers : int
        Workers of the local cluster (ignored with ``scheduler``).
    retries : int
        Retries of a task that raised.
    """

    def __init__(self, scheduler: str | None = None, *, n_workers: int = 2, retries: int = 1) -> None:
        if scheduler is not None and not (isinstance(scheduler, str) and scheduler):
            raise ValueError(f"scheduler must be an address such as 'tcp://host:8786', got {scheduler!r}")
        if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
            raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
        self.scheduler, self.n_workers, self.retries = scheduler, n_workers, retries
        _dask()  # a missing extra is an ImportError here, before any work

    def run(self, kind: TaskKind, spec: StoredExperiment, out: Path, todo: list[tuple[str, int]]) -> Iterator[Path]:
        """Submit every task of ``todo`` and store each result as it arrives."""
        distributed = _dask()
        cluster = None
        if self.scheduler is None:
            cluster = distributed.LocalCluster(
                n_workers=self.n_workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
        client = distributed.Client(self.scheduler or cluster)
        try:
            futures = {
                client.submit(_one_thread_task, kind.compute, spec, group, index, key=f"{group}-{index:05d}",
                              pure=False, retries=self.retries): (group, index)
                for group, index in todo
            }  # fmt: skip
            for future in distributed.as_completed(futures):
                group, index = futures.pop(future)
                try:
                    result = future.result()
                except Exception as err:  # the task raised every time, or its workers kept dying
                    reason = f"{type(err).__name__}: {err} (on the Dask cluster)"
                    yield store_result(out, spec, group, index, kind.failure(spec, group, index, reason))
                    continue
                yield store_result(out, spec, group, index, result)
        finally:  # interrupted: cancel what has not finished; what finished is stored
            client.close()
            if cluster is not None:
                cluster.close()


def _one_thread_task(compute: Any, spec: StoredExperiment, group: str, index: int) -> Any:
    """A Dask task: ``compute`` with the kernels on the worker thread alone."""
    set_kernel_threads(1)
    return compute(spec, group, index)


def _dask() -> Any:
    try:
        import dask.distributed
    except ImportError as error:
        raise ImportError('the Dask executor needs dask.distributed: pip install -e ".[dask]"') from error
    return dask.distributed
