"""Sweeps: the plan notation, the sweep spec, local and Dask execution, resume, and the per-slot analysis."""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from agents.experiment.executor import LocalProcesses
from agents.experiment.runner import run_tasks
from agents.experiment.store import TaskRecord, task_path
from agents.experiment.sweep import SWEEP_TASKS, SweepSpec, noise_config
from agents.experiment.sweep_report import slot_effects, verdict
from agents.fastslam import PRESETS
from agents.fastslam.plan import SLOTS, all_plan_codes, parse_plan, plan_code
from agents.gwi import UnscentedTransform


# ------------------------------------------------------------------ the plan notation
def test_every_plan_code_round_trips():
    codes = all_plan_codes()
    assert len(codes) == 81 + 9 and len(set(codes)) == 90
    for code in codes:
        plan = parse_plan(code)
        assert plan_code(plan) == code
        assert plan_code(parse_plan(" ".join(code))) == code  # "C C U U" is the same plan
        assert repr(parse_plan(plan_code(plan)).describe()) == repr(plan.describe())


def test_presets_have_their_codes():
    five = ("fastslam1", "fastslam2", "ufastslam", "cfastslam", "hybrid")  # Kim's own variants have scaled UTs
    codes = {name: plan_code(PRESETS[name]()) for name in five}
    assert codes == {"fastslam1": "--LL", "fastslam2": "LLLL", "ufastslam": "UUUU", "cfastslam": "CCCC",
                     "hybrid": "CCUU"}  # fmt: skip
    with pytest.raises(ValueError, match="has no letter"):
        plan_code(PRESETS["ukf-fastslam2"]())
    assert parse_plan("- - L L").samples_motion and not parse_plan("L L L L").samples_motion


@pytest.mark.parametrize("code", ["CCU", "CCUUU", "XCUU", "-LUU", "CC-U", ""])
def test_bad_plan_codes_are_refused(code):
    with pytest.raises(ValueError, match="plan code"):
        parse_plan(code)


def test_a_rule_without_a_letter_has_no_code():
    scaled = UnscentedTransform(0.002, 2.0, 0.0)
    with pytest.raises(ValueError, match="has no letter"):
        plan_code(PRESETS["ufastslam"](ut="kim2008"))
    assert plan_code(PRESETS["ufastslam"](ut=UnscentedTransform())) == "UUUU"
    assert scaled is not None


# ------------------------------------------------------------------ the spec
def test_all_expands_to_every_plan_once():
    spec = SweepSpec(plans=("all", "C C U U", "hybrid"), runs=2, noise=("low",))
    assert len(spec.plans) == 91 and spec.plans[-1] == "hybrid" and spec.plans.count("CCUU") == 1


def test_toml_and_json_files_give_the_same_spec(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('plans = ["C C U U", "--LL"]\nnoise = ["low", {sigma_b = 0.05}]\nparticles = [10, 20]\nruns = 3\n')
    js = tmp_path / "s.json"
    js.write_text(json.dumps({"plans": ["CCUU", "- - L L"], "noise": ["low", "sigma_b=0.05"], "particles": [10, 20],
                              "runs": 3}))  # fmt: skip
    a, b = SweepSpec.load(toml), SweepSpec.load(js)
    assert a == b and a.plans == ("CCUU", "--LL") and a.noise == ("low", "sigma_b=0.05")
    assert noise_config("sigma_b=0.05").sigma_b == 0.05
    assert len(a.tasks()) == 2 * 2 * 3


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"plan": ["CCUU"]}, "unknown key"),
        ({"plans": ["CXUU"]}, "unknown agent"),
        ({"particles": [0]}, "particles must be"),
        ({"noise": ["sigma_q=1"]}, "unknown field"),
        ({"association": ["guess"]}, "association must be"),
        ({"runs": 0}, "runs must be"),
    ],
)
def test_bad_specs_are_refused(data, message):
    with pytest.raises(ValueError, match=message):
        SweepSpec.from_mapping(data)


def test_more_seeds_extend_the_same_sweep():
    a, b = SweepSpec(plans=("CCUU",), runs=2), SweepSpec(plans=("CCUU",), runs=5)
    assert a.identity() == b.identity()
    assert SweepSpec(plans=("LLLL",)).identity() != a.identity()


def test_a_sweep_written_under_other_estimator_defaults_is_another_sweep(monkeypatch):
    import agents.fastslam.settings as settings_module

    before = SweepSpec(plans=("CCUU",)).identity()
    changed = {**settings_module.DATASET_SETTINGS, "utias": {}}  # a recommendation withdrawn
    monkeypatch.setattr(settings_module, "DATASET_SETTINGS", changed)
    after = SweepSpec(plans=("CCUU",)).identity()
    assert after != before and {k for k in after if after[k] != before[k]} == {"estimator_defaults"}


# ------------------------------------------------------------------ running
def _small(tiny_scenario: str, **changes) -> SweepSpec:
    base = {"plans": ("CCUU", "LLLL"), "scenarios": (tiny_scenario,), "noise": ("low",), "particles": (8, 16),
            "runs": 2}  # fmt: skip
    return SweepSpec(**{**base, **changes})


def _metrics(records: list[TaskRecord]) -> dict:
    return {(r.group, r.index, e["agent"]): e["metrics"]["position_error_mean"] for r in records for e in r.agents}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory, tiny_scenario):
    spec = _small(tiny_scenario)
    out = tmp_path_factory.mktemp("sweep_local")
    records = run_tasks(SWEEP_TASKS, spec, out, LocalProcesses(2), progress=False)
    return spec, out, records


def test_local_sweep_stores_one_task_per_cell_and_seed(local_run):
    spec, out, records = local_run
    assert len(records) == len(spec.tasks()) == 4
    assert all(e["status"] == "ok" for r in records for e in r.agents)
    assert all(task_path(out, g, i).exists() for g, i in spec.tasks())


def test_resume_recomputes_nothing_finished_and_growing_computes_only_the_new_seed(local_run, tiny_scenario):
    spec, out, records = local_run
    before = {p: p.read_bytes() for p in out.glob("runs/*/*.npz")}
    finished: list = []
    again = run_tasks(SWEEP_TASKS, spec, out, LocalProcesses(2), progress=False, on_finished=finished.append)
    assert finished == [] and _metrics(again) == _metrics(records)
    grown = _small(tiny_scenario, runs=3)
    run_tasks(SWEEP_TASKS, grown, out, LocalProcesses(2), progress=False, on_finished=finished.append)
    assert sorted(p.name for p in finished) == ["seed_00002.npz", "seed_00002.npz"]  # one new seed per cell
    assert all(p.read_bytes() == data for p, data in before.items())


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_results(local_run):
    pytest.importorskip("dask.distributed")
    from agents.experiment.executor import DaskExecutor

    spec, _, records = local_run
    out = local_run[1].parent / "sweep_dask"
    dask_records = run_tasks(SWEEP_TASKS, spec, out, DaskExecutor(n_workers=2), progress=False)
    assert _metrics(dask_records) == _metrics(records)  # bit for bit: same logs, same seeds


@pytest.mark.slow
def test_a_killed_dask_worker_loses_no_finished_task(tiny_scenario, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from agents.experiment.executor import DaskExecutor

    spec = _small(tiny_scenario, runs=4, particles=(30,))
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    finished: dict = {}
    killed: list[int] = []

    def kill_a_worker_after_the_first(path):
        finished[path] = path.read_bytes()
        if len(finished) == 1:  # three tasks are still to come, one of them on each worker
            pid = next(iter(cluster.workers.values())).process.process.pid
            os.kill(pid, signal.SIGKILL)  # the nanny starts a new worker
            killed.append(pid)

    try:
        records = run_tasks(SWEEP_TASKS, spec, tmp_path, DaskExecutor(cluster.scheduler_address), progress=False,
                            on_finished=kill_a_worker_after_the_first)  # fmt: skip
        alive = [nanny.process.process.pid for nanny in cluster.workers.values() if nanny.process is not None]
    finally:
        cluster.close()
    assert killed and killed[0] not in alive  # a worker really died mid-sweep
    assert len(records) == len(spec.tasks()) and all(e["status"] == "ok" for r in records for e in r.agents)
    assert all(path.read_bytes() == data for path, data in finished.items())  # nothing finished was redone


# ------------------------------------------------------------------ the analysis
def _synthetic(spec: SweepSpec, effect_of) -> list[TaskRecord]:
    """Records whose path error is 1 m + effect_of(plan) + small seed noise (no simulation)."""
    rng = np.random.default_rng(0)
    records = []
    for group, seed in spec.tasks():
        agents = [
            {"agent": p, "status": "ok", "diagnostics": {},
             "metrics": {"position_error_mean": 1.0 + effect_of(p) + 0.01 * rng.standard_normal(),
                         "landmark_error_mean": 0.5}}
            for p in spec.plans
        ]  # fmt: skip
        records.append(TaskRecord(group, seed, agents, {}))
    return records


def test_slot_effects_find_the_one_slot_that_matters():
    spec = SweepSpec(plans=("all",), noise=("low",), runs=12)
    landmark_update = SLOTS.index("landmark_update")
    records = _synthetic(spec, lambda p: 0.3 if p[landmark_update] == "U" else 0.0)
    rows = {(r["slot"], r["switch"]): r for r in slot_effects(spec, records)}
    assert rows[("landmark_update", "L->U")]["diff_mean"] == pytest.approx(0.3, abs=0.01)
    assert rows[("landmark_update", "U->C")]["diff_mean"] == pytest.approx(-0.3, abs=0.01)
    assert rows[("landmark_update", "L->U")]["resolved"] and not rows[("landmark_update", "L->C")]["resolved"]
    assert not any(r["resolved"] for (slot, _), r in rows.items() if slot != "landmark_update")
    assert rows[("landmark_update", "L->U")]["pairs"] == 27 + 3  # 81 proposal plans / 3, and the 9 FastSLAM 1.0 / 3
    assert rows[("proposal_update", "L->U")]["pairs"] == 27  # FastSLAM 1.0 has no proposal to switch
    assert rows[("landmark_update", "L->U")]["runs"] == 2 * 30 * 12
    (line,) = verdict(spec, slot_effects(spec, records))
    assert "the rule matters in landmark_update" in line and "proposal_prediction (largest effect" in line


@pytest.mark.slow
def test_slam_sweep_command_from_a_file_with_flags_over_it(tmp_path, tiny_scenario):
    from agents.experiment.sweep_cli import main

    spec_file = tmp_path / "sweep.toml"
    spec_file.write_text(f'plans = ["C C U U", "C C L U", "- - L L"]\nscenarios = ["{tiny_scenario}"]\n'
                         'noise = ["low"]\nparticles = [8]\nruns = 5\n')  # fmt: skip
    out = tmp_path / "out"
    assert main([str(spec_file), "--runs", "2", "--out", str(out), "--no-progress", "--jobs", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["spec"]["runs"] == 2 and summary["runs"] == 2 * 3
    report = (out / "report.md").read_text()
    assert "## Which slots' rules matter" in report and "CCUU (hybrid)" in report
    assert (out / f"slot_effects_{SweepSpec.load(spec_file).cells()[0].group}.png").exists()


def test_slam_sweep_bad_options_exit_2(tmp_path, capsys):
    from agents.experiment.sweep_cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('plans = ["CCUU"]\nseeds = 3\n')
    with pytest.raises(SystemExit) as exit_info:
        main([str(bad), "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2 and "unknown key(s) ['seeds']" in capsys.readouterr().err


def test_options_reach_every_built_in_agent_and_enter_the_identity_only_when_given(tiny_scenario):
    from agents.experiment.sweep import compute_sweep_task

    plain = _small(tiny_scenario, plans=("CCUU", "ufastslam-kim"), particles=(10,), runs=1)
    never = _small(tiny_scenario, plans=("CCUU", "ufastslam-kim"), particles=(10,), runs=1,
                   options={"resample_threshold": 0.0})  # fmt: skip
    assert "options" not in plain.identity() and never.identity()["options"] == [["resample_threshold", 0.0]]
    group = plain.cells()[0].group
    resampled = [e["diagnostics"]["resample_count"] for e in compute_sweep_task(plain, group, 0).agents]
    held = [e["diagnostics"]["resample_count"] for e in compute_sweep_task(never, group, 0).agents]
    assert all(n > 0 for n in resampled) and held == [0, 0]


def test_particle_curves_give_one_point_per_count_and_the_reference_as_a_level(tmp_path):
    from agents.experiment.sweep_report import particle_curves, particles_figure, write_sweep_outputs

    spec = SweepSpec(plans=("CCUU", "gtsam-isam2"), noise=("low",), particles=(30, 300, 3000), runs=4)
    # the filter's error falls as 1/sqrt(particles); the reference does not depend on them
    records = [
        TaskRecord(group, seed, [
            {"agent": "CCUU", "status": "ok", "diagnostics": {},
             "metrics": {"position_error_mean": 0.4 + 3.0 / np.sqrt(spec.cell(group).particles) + 0.001 * seed,
                         "landmark_error_mean": 0.3}},
            {"agent": "gtsam-isam2", "status": "ok", "diagnostics": {},
             "metrics": {"position_error_mean": 0.4, "landmark_error_mean": 0.2}},
        ], {})
        for group, seed in spec.tasks()
    ]  # fmt: skip
    curves = particle_curves(spec, records)
    hybrid = [r for r in curves if r["plan"] == "CCUU"]
    assert [r["particles"] for r in hybrid] == [30, 300, 3000] and all(r["runs"] == 4 for r in hybrid)
    assert hybrid[0]["mean"] == pytest.approx(0.4 + 3.0 / np.sqrt(30) + 0.0015)
    assert hybrid[0]["mean"] > hybrid[1]["mean"] > hybrid[2]["mean"]
    assert particle_curves(SweepSpec(plans=("CCUU",), particles=(100,), runs=2), records[:1]) == []
    summary = write_sweep_outputs(spec, records, tmp_path)
    assert summary["particle_curves"] == curves
    assert (tmp_path / "particles_paper41_low_known.png").read_bytes()[:4] == b"\x89PNG"
    ax = particles_figure(curves, ("paper41", "low", "known")).axes[0]
    levels = [line for line in ax.lines if "smoothing reference" in line.get_label()]
    assert len(levels) == 1 and np.allclose(levels[0].get_ydata(), 0.4)
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert "## Error against particle count" in (tmp_path / "report.md").read_text()


# ------------------------------------------------------------------ datasets as an axis
def test_dataset_entries_become_cells_one_per_utias_robot(utias_excerpt, victoria_excerpt):
    spec = SweepSpec.from_mapping({
        "plans": ["fastslam2"],
        "datasets": [f"utias:{utias_excerpt}", {"dataset": "victoria", "path": str(victoria_excerpt), "max_range": 15}],
        "dataset_noise": ["dataset", "sigma_r=0.3"],
        "association": ["ml"],
        "runs": 2,
    })  # fmt: skip
    cells = spec.cells()
    assert spec.scenarios == ()  # datasets alone: no simulated scenario
    assert [c.scenario for c in cells[::2]] == [f"utias:{utias_excerpt.name}:r{r}" for r in range(1, 6)] + [
        "victoria:vp"
    ]
    assert [c.noise for c in cells[:2]] == ["dataset", "sigma_r=0.3"]
    assert [c.path_metric for c in cells[-2:]] == ["ate_m", "ate_m"] and cells[0].path_metric == "position_error_mean"
    assert len(spec.tasks()) == 12 * 2
    assert spec.datasets[1].max_range == 15
    both = SweepSpec(plans=("fastslam2",), scenarios=("paper41",), noise=("low",), datasets=spec.datasets[:1])
    assert len(both.cells()) == 1 + 5


def test_dataset_noise_sets_the_given_fields_over_the_datasets_own(utias_excerpt):
    from slam_env.datasets import UTIAS_NOISE

    spec = SweepSpec(plans=("fastslam2",), datasets=({"dataset": "utias", "path": str(utias_excerpt), "robots": [1]},),
                     dataset_noise=("dataset", "sigma_r=0.3,sigma_b=0.02"))  # fmt: skip
    own, given = (c.load(0).config.noise for c in spec.cells())
    assert own == UTIAS_NOISE
    assert (given.sigma_r, given.sigma_b, given.sigma_v, given.sigma_g) == (0.3, 0.02, UTIAS_NOISE.sigma_v,
                                                                            UTIAS_NOISE.sigma_g)  # fmt: skip


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"datasets": ["kitti:/tmp"]}, "dataset must be one of"),
        ({"datasets": ["utias"]}, "is 'utias:PATH'"),
        ({"datasets": ["utias:/no/such/folder"]}, "does not exist"),
        ({"datasets": [{"dataset": "utias", "path": ".", "sensor": 1}]}, "unknown \\['sensor'\\]"),
        ({"datasets": [{"dataset": "utias", "path": ".", "robots": [6]}]}, "robots \\[6\\] do not exist"),
        ({"datasets": [{"dataset": "utias", "path": ".", "odometry_scale": 0.9}]}, "odometry_scale must be two"),
        ({"datasets": [{"dataset": "utias", "path": ".", "odometry_scale": [True, 1.0]}]}, "odometry_scale must be"),
        ({"datasets": [{"dataset": "utias", "path": ".", "odometry_curvature": [0.1]}]}, "odometry_curvature must"),
        ({"datasets": [{"dataset": "utias", "path": ".", "odometry_curvature": True}]}, "odometry_curvature must"),
        ({"datasets": ["victoria:."], "association": ["known"]}, "victoria has no landmark ids"),
        ({"datasets": ["utias:."], "dataset_noise": ["low"]}, "presets describe the simulator"),
        ({"datasets": ["utias:."], "dataset_noise": ["sigma_q=1"]}, "unknown field"),
        ({"scenarios": [], "datasets": []}, "at least one scenario or dataset"),
    ],
)
def test_bad_dataset_entries_are_refused(data, message):
    with pytest.raises(ValueError, match=message):
        SweepSpec.from_mapping({"plans": ["fastslam2"], **data})


def test_dataset_options_enter_the_identity_only_when_given(utias_excerpt):
    from agents.experiment.spec import DatasetLogs

    plain = DatasetLogs("utias", str(utias_excerpt))
    assert set(plain.identity()) == {"logs", "dataset", "folder", "robots"}  # as before the options entered it
    assert DatasetLogs("utias", str(utias_excerpt), duration=0.5).identity()["duration"] == 0.5
    cut = DatasetLogs("utias", str(utias_excerpt), max_range=2.0)  # the 2.2 m measurement goes
    assert cut.identity()["max_range"] == 2.0 and cut.load("utias", 1).n_scans == 1
    with pytest.raises(ValueError, match="truck"):
        DatasetLogs("utias", str(utias_excerpt), truck=(("wheelbase", 3.0),))
    scaled = DatasetLogs("utias", str(utias_excerpt), odometry_scale=(0.5, 2.0))
    assert scaled.identity()["odometry_scale"] == [0.5, 2.0]
    np.testing.assert_allclose(scaled.load("utias", 1).odometry[0], [0.25, 0.2])  # the excerpt logs (0.5, 0.1)
    with pytest.raises(ValueError, match="odometry_scale must be two positive"):
        DatasetLogs("utias", str(utias_excerpt), odometry_scale=(0.5, -2.0))
    from_table = SweepSpec.from_mapping({"plans": ["fastslam2"], "datasets": [
        {"dataset": "utias", "path": str(utias_excerpt), "odometry_scale": [0.5, 2.0]}]})  # fmt: skip
    assert from_table.datasets[0] == DatasetLogs(
        "utias", str(utias_excerpt), (1, 2, 3, 4, 5), odometry_scale=(0.5, 2.0)
    )
    assert from_table.to_mapping()["datasets"][0]["odometry_scale"] == [0.5, 2.0]
    curved = DatasetLogs("utias", str(utias_excerpt), odometry_curvature=-0.4)
    assert curved.identity()["odometry_curvature"] == -0.4 and "odometry_curvature" not in scaled.identity()
    np.testing.assert_allclose(curved.load("utias", 1).odometry[0], [0.5, 0.1 - 0.4 * 0.5])
    curved_table = SweepSpec.from_mapping({"plans": ["fastslam2"], "datasets": [
        {"dataset": "utias", "path": str(utias_excerpt), "odometry_curvature": -0.4}]})  # fmt: skip
    assert curved_table.datasets[0].odometry_curvature == -0.4
    assert curved_table.to_mapping()["datasets"][0]["odometry_curvature"] == -0.4
    assert SweepSpec(plans=("fastslam2",)).identity().keys() == SweepSpec(plans=("LLLL",)).identity().keys()
    with_data = SweepSpec(plans=("fastslam2",), datasets=(f"utias:{utias_excerpt}",))
    shorter = SweepSpec(plans=("fastslam2",), datasets=({"dataset": "utias", "path": str(utias_excerpt),
                                                         "duration": 0.5},))  # fmt: skip
    assert with_data.identity()["datasets"] != shorter.identity()["datasets"]


def test_a_dataset_sweep_replays_each_seed_with_its_estimator_seed(tmp_path, utias_excerpt, victoria_excerpt):
    from agents.experiment.plugins import resolve_agent
    from agents.experiment.spec import estimator_seed
    from agents.experiment.sweep_report import write_sweep_outputs
    from agents.replay import replay

    spec = SweepSpec(plans=("fastslam2", "CCUU"), association=("ml",), particles=(10,), runs=2,
                     datasets=({"dataset": "utias", "path": str(utias_excerpt), "robots": [1]},
                               f"victoria:{victoria_excerpt}"))  # fmt: skip
    records = run_tasks(SWEEP_TASKS, spec, tmp_path / "out", LocalProcesses(1), progress=False)
    assert all(e["status"] == "ok" for r in records for e in r.agents) and len(records) == 4
    victoria = spec.cells()[1]
    for rec in records:
        cell = spec.cell(rec.group)
        for e in rec.agents:  # each equals a replay built by hand with the task's estimator seed
            by_hand = replay(resolve_agent(e["agent"])(cell.load(rec.index), 10, estimator_seed(rec.index, 0),
                                                       "ml", {}), cell.load(rec.index))  # fmt: skip
            assert e["metrics"][cell.path_metric] == by_hand.metrics()[cell.path_metric]
    a, b = victoria.load(0), victoria.load(1)  # a real log has one realisation: every seed replays it
    assert np.array_equal(a.times, b.times) and np.array_equal(a.scan_ranges, b.scan_ranges, equal_nan=True)
    summary = write_sweep_outputs(spec, records, tmp_path / "out")
    strict = json.loads((tmp_path / "out" / "summary.json").read_text(), parse_constant=lambda c: 1 / 0)
    victoria_rows = [r for r in strict["plans"] if r["scenario"] == victoria.scenario and r["metric"] ==
                     "position_error_mean"]  # fmt: skip
    assert len(victoria_rows) == 2 and all(r["runs"] == 2 and r["mean"] > 0 for r in victoria_rows)
    assert len(summary["plans"]) == 4 and "victoria:vp" in (tmp_path / "out" / "report.md").read_text()


def test_slam_sweep_flags_name_datasets_and_replace_the_files_scenarios_only_when_given(tmp_path, utias_excerpt):
    from agents.experiment.sweep_cli import build_parser, spec_from_arguments

    spec_file = tmp_path / "s.toml"
    spec_file.write_text('plans = ["fastslam2"]\nassociation = ["ml"]\nruns = 3\n')
    parser = build_parser()
    only_data = spec_from_arguments(parser.parse_args([str(spec_file), "--datasets", f"utias:{utias_excerpt}"]))
    assert only_data.scenarios == () and len(only_data.cells()) == 5 and only_data.runs == 3
    flags = ["--datasets", f"utias:{utias_excerpt}", "--scenarios", "paper41", "--dataset-noise", "sigma_r=0.2"]
    both = spec_from_arguments(parser.parse_args([str(spec_file), *flags]))
    assert both.scenarios == ("paper41",) and both.dataset_noise == ("sigma_r=0.2",) and len(both.cells()) == 2 + 5
