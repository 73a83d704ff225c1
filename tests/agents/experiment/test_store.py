"""The run store: damaged, edited and foreign run files are named, quarantined and recomputed."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest

from agents.experiment import ExperimentSpec, SimulatedLogs, run_experiment
from agents.experiment.compare_cli import main
from agents.experiment.store import ConfigMismatchError, DamagedRunError, read_task, task_path
from agents.experiment.summary import summarise


def spec_of(scenario: str, particles: int = 8) -> ExperimentSpec:
    return ExperimentSpec(
        logs=SimulatedLogs(scenario=scenario, noise=("low",), runs=3), particles=particles, agents=("fastslam1",)
    )


def without_wall_time(summary: dict) -> dict:
    for block in summary["noise"].values():
        for stats in block["agents"].values():
            stats.pop("wall_time_s_mean")
    return summary


@pytest.fixture(scope="module")
def reference(tmp_path_factory, tiny_scenario):
    out = tmp_path_factory.mktemp("reference")
    records = run_experiment(spec_of(tiny_scenario), out, progress=False)
    return out, without_wall_time(summarise(spec_of(tiny_scenario), records))


def _truncate(path):
    path.write_bytes(path.read_bytes()[:200])


def _empty(path):
    path.write_bytes(b"")


def _edit(path):
    with np.load(path) as data:
        content = {k: data[k] for k in data.files}
    meta = json.loads(str(content["meta"]))
    meta["agents"][0]["metrics"]["position_error_mean"] = 0.001  # a hand-edited result
    content["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **content)


def _foreign(path):
    np.savez(path, something=np.arange(3))  # an npz that is no run file


DAMAGES = {"truncated": _truncate, "empty": _empty, "edited": _edit, "foreign npz": _foreign}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_run_file_is_quarantined_and_recomputed(tmp_path, tiny_scenario, reference, damage):
    ref_out, ref_summary = reference
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    victim = task_path(out, "low", 1)
    DAMAGES[damage](victim)
    with pytest.raises(DamagedRunError, match=str(victim.name)):
        read_task(victim, spec_of(tiny_scenario))
    (out / "runs" / "low" / ".seed_00002.4242.tmp.npz").write_bytes(b"half written")  # a killed run's leftover
    with pytest.warns(RuntimeWarning, match=f"{victim.name}.*quarantine"):
        records = run_experiment(spec_of(tiny_scenario), out, progress=False)
    assert without_wall_time(summarise(spec_of(tiny_scenario), records)) == ref_summary
    assert len(list((out / "runs" / ".quarantine").glob("*.npz"))) == 1
    assert not list((out / "runs" / "low").glob(".*.tmp.npz"))


def test_a_run_file_of_another_experiment_is_not_merged(tmp_path, tiny_scenario, reference):
    ref_out, ref_summary = reference
    other = tmp_path / "other"
    run_experiment(spec_of(tiny_scenario, particles=3), other, progress=False)  # a 3-particle experiment
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    shutil.copy(task_path(other, "low", 0), task_path(out, "low", 0))  # copied in by hand
    shutil.copy(task_path(out, "low", 2), task_path(out, "low", 1))  # and one copied under another seed's name
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = run_experiment(spec_of(tiny_scenario), out, progress=False)
    messages = " ".join(str(w.message) for w in caught)
    assert "another experiment" in messages and "holds task" in messages
    assert without_wall_time(summarise(spec_of(tiny_scenario), records)) == ref_summary


def test_a_broken_config_is_refused_with_a_way_out(tmp_path, tiny_scenario, reference, capsys):
    ref_out, ref_summary = reference
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    (out / "config.json").write_text("{not json")
    with pytest.raises(ConfigMismatchError, match="force-resume"):
        run_experiment(spec_of(tiny_scenario), out, progress=False)
    args = ["--scenario", tiny_scenario, "--runs", "3", "--particles", "8", "--noise", "low", "--agents", "fastslam1"]
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out), "--no-progress", "--jobs", "1"])
    assert exit_info.value.code == 2 and "force-resume" in capsys.readouterr().err
    assert main([*args, "--out", str(out), "--no-progress", "--jobs", "1", "--force-resume"]) == 0
    summary = without_wall_time(json.loads((out / "summary.json").read_text()))
    assert summary == json.loads(json.dumps(ref_summary))


def test_runs_written_under_other_estimator_defaults_are_refused_then_recomputed(
    tmp_path, tiny_scenario, reference, monkeypatch
):
    import agents.fastslam.settings as settings_module

    ref_out, ref_summary = reference
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    # a dataset recommendation changed since the runs were written (a simulated log does not read it, but the
    # store cannot know which runs a recommendation reaches)
    changed = {**settings_module.DATASET_SETTINGS, "utias": {"ml": {"member_map": 5}}}
    monkeypatch.setattr(settings_module, "DATASET_SETTINGS", changed)
    with pytest.raises(ConfigMismatchError, match="estimator_defaults"):
        run_experiment(spec_of(tiny_scenario), out, progress=False)
    with pytest.warns(RuntimeWarning, match="quarantine"):
        records = run_experiment(spec_of(tiny_scenario), out, progress=False, force_resume=True)
    assert len(list((out / "runs" / ".quarantine").glob("*.npz"))) == 3  # none of the old runs was reused
    assert without_wall_time(summarise(spec_of(tiny_scenario), records)) == ref_summary


@pytest.mark.parametrize("where", ["file", "under a file"])
def test_out_that_cannot_be_a_folder_exits_2(tmp_path, tiny_scenario, capsys, where):
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    out = blocker if where == "file" else blocker / "sub"
    args = ["--scenario", tiny_scenario, "--runs", "1", "--particles", "5", "--noise", "low", "--agents", "fastslam1"]
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out), "--no-progress", "--jobs", "1"])
    assert exit_info.value.code == 2 and "--out" in capsys.readouterr().err


def test_an_edited_plugin_is_a_different_experiment(tmp_path, tiny_scenario, capsys):
    import agents.experiment.plugins as plugins

    plugin = tmp_path / "edited_plugin.py"
    source = (
        "from agents import DeadReckoning\nfrom agents.models import motion_model_for\n\n\n"
        "def Plugin(log):\n"
        "    return DeadReckoning(motion_model_for(log.metadata, log.config.wheelbase), log.config.dt)\n"
    )
    plugin.write_text(source)
    args = ["--scenario", tiny_scenario, "--runs", "1", "--particles", "5", "--noise", "low", "--jobs", "1"]
    args += ["--agents", f"{plugin}:Plugin", "--out", str(tmp_path / "out"), "--no-progress"]
    assert main(args) == 0
    config = json.loads((tmp_path / "out" / "config.json").read_text())
    assert config["plugin_sources"][f"{plugin}:Plugin"] and config["code_version"]
    plugin.write_text(source + "# changed\n")
    plugins._MODULES.clear()  # a new command would import the edited file
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2 and "plugin_sources" in capsys.readouterr().err
