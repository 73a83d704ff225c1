"""End-to-end tests of slam-compare on small configurations."""

from __future__ import annotations

import csv
import json
import struct
import sys
import textwrap

import numpy as np
import pytest

from agents.experiment import ExperimentSpec, SimulatedLogs, load_records, run_experiment
from agents.experiment.compare_cli import main
from agents.experiment.summary import summarise

AGENT_KEYS = {
    "position_error_mean",
    "position_error_ci95",
    "landmark_error_mean",
    "landmark_error_ci95",
    "nees_mean",
    "nees_median",
    "landmark_nees_mean",
    "nis_mean",
    "nis_median",
    "wall_time_s_mean",
}
PAIR_KEYS = {
    "position_error_diff_mean",
    "position_error_diff_ci95",
    "landmark_error_diff_mean",
    "landmark_error_diff_ci95",
    "a_better_runs",
}


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory, tiny_scenario):
    out = tmp_path_factory.mktemp("quick")
    args = ["--scenario", tiny_scenario, "--runs", "3", "--particles", "15", "--jobs", "2", "--out", str(out)]
    code = main([*args, "--no-progress", "--animate"])
    return out, code


def test_every_file_is_written(quick_run):
    out, code = quick_run
    assert code == 0
    for name in ("runs.csv", "summary.json", "report.md", "config.json", "diagnostics.json"):
        assert (out / name).stat().st_size > 0
    for noise in ("low", "high"):
        for stem in ("path_error", "landmark_error", "nees", "trajectory"):
            width, height = png_size(out / f"{stem}_{noise}.png")
            assert width >= 500 and height >= 400
        assert len(list((out / "runs" / noise).glob("seed_*.npz"))) == 3
    assert list(out.glob("animation_*.gif"))


def test_summary_has_the_documented_shape(quick_run):
    out, _ = quick_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "tiny" and summary["particles"] == 15 and summary["runs"] == 3
    assert set(summary["noise"]) == {"low", "high"}
    for block in summary["noise"].values():
        assert set(block["agents"]) == {"fastslam2", "ufastslam", "hybrid"}
        for stats in block["agents"].values():
            assert set(stats) == AGENT_KEYS
            lo, hi = stats["position_error_ci95"]
            assert lo <= stats["position_error_mean"] <= hi
        assert set(block["paired"]) == {"fastslam2-ufastslam", "fastslam2-hybrid", "ufastslam-hybrid"}
        for pair in block["paired"].values():
            assert set(pair) == PAIR_KEYS
            assert 0 <= pair["a_better_runs"] <= 3


def test_csv_has_a_row_per_run(quick_run):
    out, _ = quick_run
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 2 * 3 * 3
    assert {r["status"] for r in rows} == {"ok"}
    assert all(float(r["position_error_mean"]) > 0 for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    hybrid_low = [float(r["position_error_mean"]) for r in rows if r["agent"] == "hybrid" and r["noise"] == "low"]
    assert summary["noise"]["low"]["agents"]["hybrid"]["position_error_mean"] == pytest.approx(np.mean(hybrid_low))


def test_report_of_few_runs_draws_no_verdict(quick_run):
    out, _ = quick_run
    text = (out / "report.md").read_text()
    assert "**No verdict:** 3 run(s) per noise level" in text
    assert "Verdict:" not in text and "better than" not in text and "run-to-run spread" not in text
    assert "runs needed" in text and "repairs" in text
    assert "percentile-bootstrap" in text and "1.96 standard errors" in text  # both interval methods named
    assert "![path_error_low.png](path_error_low.png)" in text


def test_report_explains_the_nees_with_its_band(quick_run):
    out, _ = quick_run
    text = (out / "report.md").read_text()
    section = text[text.index("## Consistency") : text.index("## How many runs")]
    assert "3 for the pose" in section and "0.90-6.34 (pose; the figures' band)" in section  # chi2(9) / 3
    summary = json.loads((out / "summary.json").read_text())
    rows = [line for line in section.splitlines() if line.startswith("| low | hybrid |")]
    assert rows == [
        f"| low | hybrid | {summary['noise']['low']['agents']['hybrid']['nees_mean']:.1f} "
        f"| {summary['noise']['low']['agents']['hybrid']['nees_median']:.1f} "
        f"| {summary['noise']['low']['agents']['hybrid']['landmark_nees_mean']:.1f} "
        f"| {summary['noise']['low']['agents']['hybrid']['nis_mean']:.2f} "
        f"| {summary['noise']['low']['agents']['hybrid']['nis_median']:.2f} |"
    ]
    assert "NIS is the same test on each scan's innovations" in section and "averages 2" in section
    assert 1.0 < summary["noise"]["low"]["agents"]["hybrid"]["nis_median"] < 4.0


def test_nees_band_is_the_chi_square_interval():
    from agents.experiment.figures import nees_band

    assert nees_band(3, 1) == pytest.approx((0.2158, 9.3484), abs=1e-4)
    low, high = nees_band(2, 100)
    assert low < 2.0 < high and high - low < 0.8 < nees_band(2, 10)[1] - nees_band(2, 10)[0]  # narrows with runs


def _summary(runs: int, hybrid: float, other: float, diff_ci: tuple[float, float]) -> dict:
    agent = lambda m: {"position_error_mean": m, "landmark_error_mean": m}  # noqa: E731
    paired = {"fastslam2-hybrid": {"position_error_diff_ci95": [-x for x in diff_ci[::-1]],
                                   "landmark_error_diff_ci95": [-x for x in diff_ci[::-1]]}}  # fmt: skip
    return {"runs": runs, "noise": {"low": {"agents": {"fastslam2": agent(other), "hybrid": agent(hybrid)},
                                            "paired": paired}}}  # fmt: skip


@pytest.mark.parametrize(
    ("runs", "hybrid", "other", "diff_ci", "head", "phrase"),
    [
        (10, 0.5, 0.7, (-0.3, -0.1), "the paper's claim holds", "better than fastslam2 by more than"),
        (10, 0.5, 0.7, (-0.3, 0.1), "not confirmed", "includes zero or lies above it"),
        (10, 0.8, 0.7, (0.05, 0.15), "not confirmed", "fastslam2 has the lowest mean, 0.700 m; the hybrid's is 0.800"),
        (3, 0.5, 0.7, (-0.3, -0.1), "No verdict", "the hybrid has the lowest mean, 0.500 m."),
    ],
)
def test_verdict_sentences(runs, hybrid, other, diff_ci, head, phrase):
    from types import SimpleNamespace

    from agents.experiment.report import verdict

    spec = SimpleNamespace(agents=("fastslam2", "hybrid"), aligned=False)
    lines = verdict(spec, _summary(runs, hybrid, other, diff_ci))
    assert head in lines[0]
    assert all(phrase in line for line in lines[2:])
    if runs < 10:
        assert not any("better than" in line or "interval" in line for line in lines[2:])


def test_one_run_prints_no_interval(tmp_path, tiny_scenario):
    out = tmp_path / "one"
    args = ["--scenario", tiny_scenario, "--runs", "1", "--particles", "10", "--agents", "fastslam2", "hybrid"]
    assert main([*args, "--noise", "low", "--jobs", "1", "--out", str(out), "--no-progress"]) == 0
    table = [line for line in (out / "report.md").read_text().splitlines() if line.startswith("| low |")]
    assert len(table) >= 2 and all(line.count("(one run)") == 2 for line in table[:2])  # the summary table first


def without_wall_time(summary):
    """The summary minus the measured wall times (the only figures that differ between two runs)."""
    for block in summary["noise"].values():
        for stats in block["agents"].values():
            stats.pop("wall_time_s_mean")
    return summary


def test_resume_finishes_only_the_missing_runs(tmp_path, tiny_scenario):
    config = ExperimentSpec(
        logs=SimulatedLogs(scenario=tiny_scenario, noise=("low",), runs=3), particles=10, agents=("fastslam2", "hybrid")
    )
    full = tmp_path / "full"
    reference = summarise(config, run_experiment(config, full, progress=False))
    part = tmp_path / "part"
    one_run = SimulatedLogs(scenario=tiny_scenario, noise=("low",), runs=1)
    run_experiment(ExperimentSpec(**{**config.__dict__, "logs": one_run}), part, progress=False)  # "interrupted"
    first = (part / "runs" / "low" / "seed_00000.npz").stat().st_mtime_ns
    written = []
    records = run_experiment(config, part, progress=False, on_finished=written.append)
    assert [p.name for p in written] == ["seed_00001.npz", "seed_00002.npz"]
    assert (part / "runs" / "low" / "seed_00000.npz").stat().st_mtime_ns == first  # read, not recomputed
    assert without_wall_time(summarise(config, records)) == without_wall_time(reference)
    assert len(load_records(config, part)) == 3


def test_different_configuration_is_refused(tmp_path, tiny_scenario):
    args = ["--scenario", tiny_scenario, "--runs", "1", "--particles", "5", "--noise", "low", "--out", str(tmp_path)]
    assert main([*args, "--jobs", "1", "--no-progress", "--agents", "fastslam1"]) == 0
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--jobs", "1", "--no-progress", "--agents", "fastslam2"])
    assert exit_info.value.code == 2


PLUGIN = """
    import numpy as np
    import agents
    from agents.models import BicycleModel


    class DeadReckoning:
        association_mode = "known"

        def __init__(self, config):
            self.model, self.dt = BicycleModel(config.wheelbase), config.dt
            self._path = []

        def reset(self, initial_pose, *, seed=None):
            self.pose = np.asarray(initial_pose, float).copy()
            self._path = [self.pose.copy()]

        def observe(self, obs):
            self.predict(obs["odometry"], obs.get("dt", self.dt))

        def predict(self, control, dt):
            self.pose = self.model.step(self.pose, np.asarray(control, float), dt)
            self._path.append(self.pose.copy())

        def update(self, landmark_ids, ranges, bearings):
            pass

        def estimate(self):
            return agents.SLAMEstimate(self.pose.copy(), np.eye(3), np.zeros(0, np.int64), np.zeros((0, 2)),
                                       np.zeros((0, 2, 2)), self.pose[None].copy(), np.ones(1))

        @property
        def path(self):
            return np.asarray(self._path)


    class Exploding(DeadReckoning):
        def observe(self, obs):
            if len(self._path) > 50:
                raise RuntimeError("boom")
            super().observe(obs)


    class NotAnEstimator:
        pass
"""


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    (tmp_path / "my_plugins.py").write_text(textwrap.dedent(PLUGIN))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path / "my_plugins.py"
    sys.modules.pop("my_plugins", None)


@pytest.mark.parametrize("form", ["module", "path"])
def test_plugin_estimator_runs_through_the_cli(tmp_path, tiny_scenario, plugin_module, form):
    spec = "my_plugins:DeadReckoning" if form == "module" else f"{plugin_module}:DeadReckoning"
    out = tmp_path / "out"
    args = ["--scenario", tiny_scenario, "--runs", "2", "--particles", "10", "--noise", "low", "--jobs", "1"]
    assert main([*args, "--out", str(out), "--no-progress", "--agents", "hybrid", spec]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert spec in summary["noise"]["low"]["agents"]
    assert summary["noise"]["low"]["agents"][spec]["position_error_mean"] > 0


def test_failing_agent_is_recorded_and_others_go_on(tmp_path, tiny_scenario, plugin_module):
    out = tmp_path / "out"
    args = ["--scenario", tiny_scenario, "--runs", "2", "--particles", "10", "--noise", "low", "--jobs", "1"]
    code = main([*args, "--out", str(out), "--no-progress", "--agents", "fastslam2", "my_plugins:Exploding"])
    assert code == 1
    rows = list(csv.DictReader((out / "runs.csv").open()))
    status = {(r["agent"], r["seed"]): r["status"] for r in rows}
    assert status["fastslam2", "0"] == "ok" and status["fastslam2", "1"] == "ok"
    assert status["my_plugins:Exploding", "0"].startswith("error: RuntimeError: boom")
    assert len(list((out / "logs").glob("*.log"))) == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agents", "fastslam9"], "unknown agent"),
        (["--noise", "medium"], "medium"),
        (["--runs", "0"], "runs"),
        (["--particles", "-1"], "particles"),
        (["--agents", "my_plugins:NotAnEstimator"], "does not implement"),
        (["--agents", "no_such_module:Thing"], "could not be loaded"),
        (["--scenario", "nowhere.json"], "nowhere"),
        (["--jobs", "0"], "jobs"),
        (["--seed", "-1"], "seed must be an integer >= 0"),
        (["--noise", "low", "low"], "listed twice"),
        (["--option", "revisit_drift=no"], "revisit_drift must be True or False"),
    ],
)
def test_bad_options_exit_2_before_any_work(tmp_path, plugin_module, capsys, args, message):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out), "--no-progress"])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_python_dash_m_agents_is_the_cli():
    import subprocess

    result = subprocess.run([sys.executable, "-m", "agents", "--help"], capture_output=True, text=True, check=True)
    assert "slam-compare" in result.stdout and "--quick" in result.stdout


def test_slam_compare_runs_a_dataset(tmp_path, utias_excerpt):
    out = tmp_path / "utias"
    code = main(["--dataset", "utias", "--path", str(utias_excerpt), "--runs", "1", "--agents", "fastslam2",
                 "hybrid", "--particles", "10", "--out", str(out), "--jobs", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["noise"]) == {"utias"} and summary["runs"] == 1
    assert summary["noise"]["utias"]["agents"]["hybrid"]["position_error_mean"] >= 0


def test_quick_on_utias_runs_two_robots(tmp_path, utias_excerpt):
    import shutil

    for part in ("Groundtruth", "Measurement", "Odometry"):  # the excerpt has robot 1 only: robot 2 is its copy
        shutil.copy(utias_excerpt / f"Robot1_{part}.dat", utias_excerpt / f"Robot2_{part}.dat")
    out = tmp_path / "quick"
    code = main(["--dataset", "utias", "--path", str(utias_excerpt), "--quick", "--agents", "fastslam2",
                 "--out", str(out), "--jobs", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    assert json.loads((out / "summary.json").read_text())["runs"] == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--dataset", "utias"], "needs --path"),
        (["--dataset", "utias", "--path", ".", "--runs", "6"], "robots 1-5"),
        (["--dataset", "victoria", "--path", ".", "--runs", "2"], "runs must be 1"),
    ],
)
def test_bad_dataset_options(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(tmp_path / "never"), "--no-progress"])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_a_path_plugin_is_imported_once_per_process(tmp_path, tiny_scenario):
    counter = tmp_path / "imports.txt"
    plugin = tmp_path / "counted.py"
    plugin.write_text(
        f"from pathlib import Path\nwith Path({str(counter)!r}).open('a') as f:\n    f.write('imported\\n')\n"
        "from agents import DeadReckoning\nfrom agents.models import motion_model_for\n\n\n"
        "def Counted(log):\n"
        "    return DeadReckoning(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)\n"
    )
    args = ["--scenario", tiny_scenario, "--runs", "3", "--noise", "low", "--jobs", "1", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "out"), "--agents", f"{plugin}:Counted", "deadreckoning"]) == 0
    assert counter.read_text().splitlines() == ["imported"]  # not once per task
    rows = list(csv.DictReader((tmp_path / "out" / "runs.csv").open()))
    assert {r["agent"] for r in rows} == {f"{plugin}:Counted", "deadreckoning"} and len(rows) == 6
    by_agent = {}
    for r in rows:
        by_agent.setdefault(r["agent"], []).append(r["position_error_mean"])
    assert by_agent[f"{plugin}:Counted"] == by_agent["deadreckoning"]  # the baseline, through both routes


def test_an_internal_error_is_one_line_and_a_log(tmp_path, tiny_scenario, monkeypatch, capsys):
    import agents.experiment.report as report

    def broken(*args, **kwargs):
        raise RuntimeError("the report broke")

    monkeypatch.setattr(report, "write_outputs", broken)
    out = tmp_path / "out"
    args = ["--scenario", tiny_scenario, "--runs", "1", "--particles", "5", "--noise", "low", "--agents", "fastslam1"]
    assert main([*args, "--out", str(out), "--jobs", "1", "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("internal error: RuntimeError: the report broke; the traceback is in")
    assert "Traceback" not in "\n".join(err)
    logs = list((out / "logs").glob("internal_error_*.log"))
    assert len(logs) == 1 and "the report broke" in logs[0].read_text()
    assert len(list((out / "runs" / "low").glob("seed_*.npz"))) == 1  # what finished is kept


@pytest.mark.slow
def test_the_comparison_on_a_dask_cluster_gives_the_local_numbers(tmp_path, tiny_scenario):
    pytest.importorskip("dask.distributed")
    args = ["--scenario", tiny_scenario, "--runs", "2", "--particles", "10", "--noise", "low", "--no-progress",
            "--agents", "fastslam2", "hybrid"]  # fmt: skip
    assert main([*args, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--executor", "dask", "--workers", "2", "--out", str(tmp_path / "dask")]) == 0
    local, dask = ((tmp_path / name / "runs.csv").read_text().splitlines() for name in ("local", "dask"))
    drop_time = [",".join(f for i, f in enumerate(row.split(",")) if i != 8) for row in local]  # wall time differs
    assert drop_time == [",".join(f for i, f in enumerate(row.split(",")) if i != 8) for row in dask]


def test_scheduler_without_dask_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path)])
    assert exit_info.value.code == 2 and "--scheduler applies to --executor dask" in capsys.readouterr().err


def test_what_a_dataset_does_not_define_is_null_in_the_json_and_a_dash_in_the_report(tmp_path, victoria_excerpt):
    out = tmp_path / "vp"
    args = ["--dataset", "victoria", "--path", str(victoria_excerpt), "--runs", "1", "--agents", "fastslam2",
            "--association", "ml", "--particles", "5", "--out", str(out), "--jobs", "1", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    text = (out / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} is not standard JSON"))
    agent = summary["noise"]["victoria"]["agents"]["fastslam2"]
    assert agent["landmark_error_mean"] is None and agent["ate_mean"] > 0  # the GPS holds no map
    json.loads((out / "diagnostics.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in diagnostics"))
    row = next(line for line in (out / "report.md").read_text().splitlines() if line.startswith("| victoria |"))
    assert "nan" not in row and row.count(" - ") == 2  # landmark error and NEES
