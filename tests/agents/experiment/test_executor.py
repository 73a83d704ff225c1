"""Isolation and interruption: a run that dies, hangs or is interrupted never takes the experiment with it."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents.experiment.compare_cli import main

PLUGIN = """
import os
import time

from agents import DeadReckoning
from agents.models import motion_model_for


class _Base(DeadReckoning):
    def __init__(self, log):
        super().__init__(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)


class Exiting(_Base):
    def __init__(self, log):
        super().__init__(log)
        self.fatal = log.metadata.get("seed") == 1  # only the run of seed 1 dies

    def observe(self, obs):
        if self.fatal and len(self._path) > 20:
            os._exit(7)  # takes its whole process down
        super().observe(obs)


class Killed(_Base):
    def observe(self, obs):
        if len(self._path) > 20:
            os.kill(os.getpid(), 9)  # as the out-of-memory killer would
        super().observe(obs)


class Hanging(_Base):
    def observe(self, obs):
        if len(self._path) > 20:
            time.sleep(3600)
        super().observe(obs)


class Slow(_Base):
    def observe(self, obs):
        time.sleep(float(os.environ.get("SLOW_STEP_S", "0.002")))
        super().observe(obs)
"""


@pytest.fixture
def plugin(tmp_path) -> Path:
    path = tmp_path / "faulty.py"
    path.write_text(PLUGIN)
    return path


def _args(scenario: str, out: Path, *agents: str, runs: int = 2, jobs: int = 1) -> list[str]:
    return ["--scenario", scenario, "--runs", str(runs), "--particles", "5", "--noise", "low", "--jobs", str(jobs),
            "--out", str(out), "--no-progress", "--agents", *agents]  # fmt: skip


def _status(out: Path) -> dict[tuple[str, str], str]:
    return {(r["agent"], r["seed"]): r["status"] for r in csv.DictReader((out / "runs.csv").open())}


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_worker_that_exits_is_recorded_and_the_rest_go_on(tmp_path, tiny_scenario, plugin, jobs):
    out = tmp_path / "out"
    code = main([*_args(tiny_scenario, out, f"{plugin}:Exiting", "fastslam1", runs=3, jobs=jobs)])
    assert code == 1
    status = _status(out)
    assert status[f"{plugin}:Exiting", "1"] == "error: the worker exited with code 7"
    assert status["fastslam1", "1"] == "error: the worker exited with code 7"  # the run's process died
    assert {status[a, s] for a in (f"{plugin}:Exiting", "fastslam1") for s in ("0", "2")} == {"ok"}


def test_a_killed_worker_is_recorded(tmp_path, tiny_scenario, plugin):
    out = tmp_path / "out"
    assert main(_args(tiny_scenario, out, f"{plugin}:Killed", runs=2, jobs=2)) == 1
    assert set(_status(out).values()) == {"error: the worker was killed by signal SIGKILL"}


def test_a_hanging_run_times_out(tmp_path, tiny_scenario, plugin):
    out = tmp_path / "out"
    start = time.monotonic()
    code = main([*_args(tiny_scenario, out, f"{plugin}:Hanging", runs=2, jobs=2), "--run-timeout", "2"])
    assert code == 1 and time.monotonic() - start < 30
    assert set(_status(out).values()) == {"error: timed out after 2 s (--run-timeout)"}


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    found.add(int(entry.name))
            except (OSError, IndexError, ValueError):
                pass
    return found


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(tmp_path: Path, scenario: str, plugin: Path, out: Path) -> subprocess.Popen:
    # about 4 s per run of the tiny scenario; faulthandler: a SIGABRT makes the parent print every thread's stack
    env = {**os.environ, "SLOW_STEP_S": "0.004", "PYTHONFAULTHANDLER": "1"}
    command = [sys.executable, "-m", "agents", *_args(scenario, out, "fastslam1", f"{plugin}:Slow", runs=6, jobs=2)]
    return subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _stderr_after_exit(process: subprocess.Popen, timeout: float, what: str) -> str:
    """The parent's stderr once it has exited, read while waiting (a full pipe cannot hold it up). A parent
    still running after ``timeout`` s fails the test with its threads' stacks (SIGABRT to faulthandler)."""
    try:
        return process.communicate(timeout=timeout)[1].decode(errors="replace")[-6000:]
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGABRT)
        try:
            stderr = process.communicate(timeout=10)[1].decode(errors="replace")[-6000:]
        except subprocess.TimeoutExpired:
            process.kill()
            stderr = process.communicate()[1].decode(errors="replace")[-6000:]
        pytest.fail(f"the parent had not exited {timeout:g} s after {what}; its stderr and stacks:\n{stderr}")


#: A shell that starts a command in the background without job control makes it ignore SIGINT, and a
#: Ctrl-C cannot stop what ignores it: the tests that send SIGINT are skipped there instead of failing.
SIGINT_IGNORED = signal.getsignal(signal.SIGINT) is signal.SIG_IGN


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_interruption_stops_promptly_keeps_what_finished_and_resumes(tmp_path, tiny_scenario, plugin, how):
    if how == signal.SIGINT and SIGINT_IGNORED:
        pytest.skip("SIGINT is ignored here (a background job without job control)")
    out = tmp_path / "out"
    process = _start(tmp_path, tiny_scenario, plugin, out)
    deadline = time.monotonic() + 120
    while not list((out / "runs" / "low").glob("seed_*.npz")) and time.monotonic() < deadline:
        time.sleep(0.2)  # until the first run has finished
    workers = _children(process.pid)
    assert workers  # runs are under way
    sent = time.monotonic()
    process.send_signal(how)
    stderr = _stderr_after_exit(process, timeout=10, what=how.name)
    assert process.returncode == 130, stderr
    assert time.monotonic() - sent < 5
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)
    finished = len(list((out / "runs" / "low").glob("seed_*.npz")))
    assert 1 <= finished < 6
    # the same command resumes and ends with the summary an uninterrupted run gives
    env = {**os.environ, "SLOW_STEP_S": "0.0"}
    for folder in (out, tmp_path / "uninterrupted"):
        args = _args(tiny_scenario, folder, "fastslam1", f"{plugin}:Slow", runs=6, jobs=2)
        subprocess.run([sys.executable, "-m", "agents", *args], cwd=tmp_path, env=env, check=True, capture_output=True)

    def summary(folder: Path) -> dict:
        data = json.loads((folder / "summary.json").read_text())
        for block in data["noise"].values():
            for stats in block["agents"].values():
                stats.pop("wall_time_s_mean")
        return data

    assert summary(out) == summary(tmp_path / "uninterrupted")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc and uses PR_SET_PDEATHSIG")
def test_workers_die_with_a_killed_parent(tmp_path, tiny_scenario, plugin):
    out = tmp_path / "out"
    process = _start(tmp_path, tiny_scenario, plugin, out)
    deadline = time.monotonic() + 120
    workers: set[int] = set()
    while not workers and time.monotonic() < deadline:
        time.sleep(0.2)
        workers = _children(process.pid)
    assert workers
    process.kill()
    process.wait(timeout=10)
    time.sleep(3)
    assert not any(_alive(w) for w in workers)


def _sleep_task(spec, group, index):
    time.sleep(60)


# It failed 2 of 8 suite runs from a cold numba cache on 2026-12-17, once at c9b39e3 (before that day's
# changes): the Ctrl-C did not reach the parent and the worker ended early; not reproduced with the failure
# instrumented, cause not found. It runs again before it fails.
@pytest.mark.flaky(reruns=2)
@pytest.mark.skipif(SIGINT_IGNORED, reason="SIGINT is ignored here (a background job without job control)")
@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
@pytest.mark.parametrize("other_thread", [False, True])
def test_a_stop_during_the_fork_still_stops_and_kills_the_new_worker(tmp_path, monkeypatch, other_thread):
    """Ctrl-C while a worker is being forked is delivered after the worker is registered, so it is killed; also
    when another thread of the process (as numba's or BLAS's) takes the signal, which the main thread's mask
    does not hold back."""
    import multiprocessing.context
    import threading

    if other_thread:
        done = threading.Event()
        helper = threading.Thread(target=done.wait, daemon=True)  # SIGINT unblocked there
        helper.start()

    from agents.experiment.executor import LocalProcesses
    from agents.experiment.store import TaskKind

    started = []
    original = multiprocessing.context.ForkProcess.start

    def start_then_interrupt(self):
        original(self)
        started.append(self.pid)
        os.kill(os.getpid(), signal.SIGINT)  # arrives inside the fork's critical section

    monkeypatch.setattr(multiprocessing.context.ForkProcess, "start", start_then_interrupt)
    begun = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        list(LocalProcesses(jobs=1).run(TaskKind(_sleep_task, None), None, tmp_path, [("low", 0)]))
    while started and _alive(started[0]) and time.monotonic() - begun < 10:  # a loaded machine reaps slowly
        time.sleep(0.05)
    assert len(started) == 1 and not _alive(started[0])
    assert time.monotonic() - begun < 10  # stopped at once, not after the task's 60 s
    if other_thread:
        done.set()
        helper.join()


@pytest.mark.parametrize("jobs", [1, 2])
def test_each_local_worker_gets_its_share_of_the_cores_for_the_kernels(tmp_path, tiny_scenario, jobs):
    import numba

    from agents.experiment import executor
    from agents.experiment.executor import LocalProcesses
    from agents.experiment.store import TaskKind
    from agents.experiment.sweep import SWEEP_TASKS, SweepSpec, compute_sweep_task
    from agents.fastslam import kernels
    from agents.fastslam.backend import kernel_threads

    def recording_threads(spec, group, index):
        (tmp_path / f"threads_{index}").write_text(str(kernel_threads()))
        return compute_sweep_task(spec, group, index)

    spec = SweepSpec(plans=("LLLL",), scenarios=(tiny_scenario,), noise=("low",), particles=(5,), runs=2)
    kind = TaskKind(recording_threads, SWEEP_TASKS.failure)
    list(LocalProcesses(jobs=jobs).run(kind, spec, tmp_path / "out", spec.tasks()))
    seen = {int((tmp_path / f"threads_{i}").read_text()) for i in range(2)}
    cap = numba.config.NUMBA_NUM_THREADS if kernels.PARALLEL_AVAILABLE else 1  # numba's own limit
    assert seen == {min(max(1, executor._cores() // jobs), cap)}


FLAKY = """
from pathlib import Path

from agents import DeadReckoning
from agents.models import motion_model_for


class Flaky(DeadReckoning):
    '''Fails while a file named 'broken' lies beside this module (a bug since fixed).'''

    def __init__(self, log):
        super().__init__(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)

    def observe(self, obs):
        if (Path(__file__).parent / "broken").exists():
            raise RuntimeError("broken")
        super().observe(obs)
"""


def test_retry_failed_computes_only_the_failed_tasks_again_and_keeps_their_old_files(tmp_path, tiny_scenario):
    (tmp_path / "flaky.py").write_text(FLAKY)
    (tmp_path / "broken").write_text("")
    out, agent = tmp_path / "out", f"{tmp_path / 'flaky.py'}:Flaky"
    args = _args(tiny_scenario, out, agent, "fastslam1", runs=2)
    assert main(args) == 1 and set(_status(out)[agent, s] for s in ("0", "1")) == {"error: RuntimeError: broken"}
    (tmp_path / "broken").unlink()
    assert main(args) == 1  # a plain resume computes nothing: the failures are final
    assert main([*args, "--retry-failed"]) == 0
    assert {_status(out)[agent, s] for s in ("0", "1")} == {"ok"}
    assert len(list((out / "runs" / ".failed").glob("*.npz"))) == 2
    assert main([*args, "--retry-failed"]) == 0  # nothing failed now: nothing is set aside
    assert len(list((out / "runs" / ".failed").glob("*.npz"))) == 2
