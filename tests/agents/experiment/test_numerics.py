"""The arithmetic a task ran with: recorded in its file, summarised, and a warning when an experiment mixes several."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents.experiment import ExperimentSpec, SimulatedLogs, run_experiment
from agents.experiment.compare_cli import main
from agents.experiment.numerics import (
    distinct_numerics,
    mixed_numerics_warning,
    numerics,
    numerics_lines,
    package_version,
)
from agents.experiment.runner import failed_task
from agents.experiment.store import _checksum, read_task, store_result, task_path

threadpoolctl = pytest.importorskip("threadpoolctl")


def _numpy_uses_openblas() -> bool:
    return any(b["library"] == "openblas" for b in numerics()["blas"] or [])


def _rewrite_meta(path, edit) -> None:
    """Edit a task file's metadata and seal it again with its checksum (a file from elsewhere, not a damaged one)."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "meta"}
        meta = json.loads(str(data["meta"]))
    meta.pop("checksum")
    edit(meta)
    meta["checksum"] = _checksum(meta, arrays)
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)


def _numerics_of_a_new_process(prelude: str = "", **env: str) -> dict:
    code = f"{prelude}import json; from agents.experiment.numerics import numerics; print(json.dumps(numerics()))"
    run = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_numerics_names_numpy_and_the_blas_of_numpy_and_scipy():
    record = numerics()
    assert record["numpy"] == np.__version__
    assert {b["package"] for b in record["blas"]} == {"numpy", "scipy"}  # pip's wheels each ship an OpenBLAS
    assert all(b["architecture"] for b in record["blas"])


def test_package_version_names_installed_distributions_and_none_for_others():
    assert package_version("numpy") == np.__version__
    assert package_version("no-such-distribution-here") is None


def test_numerics_do_not_depend_on_what_the_process_imported_before():
    assert _numerics_of_a_new_process() == _numerics_of_a_new_process("import scipy.optimize; ")


@pytest.mark.skipif(not _numpy_uses_openblas(), reason="OPENBLAS_CORETYPE applies to OpenBLAS only")
def test_numerics_report_the_kernels_openblas_was_told_to_use():
    told = _numerics_of_a_new_process(OPENBLAS_CORETYPE="Sandybridge")
    assert {b["architecture"] for b in told["blas"] if b["library"] == "openblas"} == {"Sandybridge"}


def test_distinct_numerics_leaves_out_unrecorded_tasks_and_repeats():
    a = {"machine": "x86_64", "numpy": "2.4.6", "numba": None, "blas": None}
    b = {**a, "blas": [{"library": "openblas", "version": "0.3.31", "architecture": "SkylakeX"}]}
    assert distinct_numerics([a, {}, b, a]) == distinct_numerics([b, a])
    assert len(distinct_numerics([a, {}, b, a])) == 2
    assert mixed_numerics_warning(distinct_numerics([a, {}, a])) is None
    assert "2 different sets" in mixed_numerics_warning(distinct_numerics([a, b]))
    lines = numerics_lines(distinct_numerics([a, b]))
    assert any("SkylakeX kernels" in line for line in lines) and any("BLAS unknown" in line for line in lines)
    assert "do not record" in numerics_lines(distinct_numerics([{}, {}]))[0]


def test_task_files_record_their_numerics_and_older_files_still_read(tmp_path, tiny_scenario):
    spec = ExperimentSpec(
        logs=SimulatedLogs(scenario=tiny_scenario, noise=("low",), runs=2), particles=5, agents=("fastslam1",)
    )
    records = run_experiment(spec, tmp_path, progress=False)
    assert [r.numerics for r in records] == [numerics(), numerics()]
    older = task_path(tmp_path, "low", 1)
    _rewrite_meta(older, lambda meta: meta.pop("numerics"))  # as written before the record existed
    assert read_task(older, spec).numerics == {}
    # a worker that failed as a whole computed nothing, and the parent that writes its record may be elsewhere
    failed = store_result(tmp_path, spec, "low", 0, failed_task(spec, "low", 0, "killed"))
    assert read_task(failed, spec).numerics == {}


def test_a_resumed_experiment_that_mixes_arithmetic_says_so(tmp_path, tiny_scenario, capsys):
    args = ["--scenario", tiny_scenario, "--runs", "2", "--particles", "5", "--noise", "low", "--agents", "fastslam1"]
    args += ["--out", str(tmp_path / "out"), "--no-progress", "--jobs", "1"]
    assert main(args) == 0
    assert "different sets" not in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["numerics"] == [numerics()]

    elsewhere = {**numerics(), "blas": [{"library": "openblas", "version": "0.3.26", "architecture": "SkylakeX"}]}
    _rewrite_meta(task_path(tmp_path / "out", "low", 0), lambda meta: meta.update(numerics=elsewhere))
    assert main(args) == 0  # resumes: both files are read, none is recomputed
    assert "2 different sets of numeric libraries" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert len(summary["numerics"]) == 2 and elsewhere in summary["numerics"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "SkylakeX kernels" in report and "2 different sets" in report


def test_a_sweep_whose_tasks_ran_with_different_arithmetic_says_so(tmp_path):
    from agents.experiment.store import TaskRecord
    from agents.experiment.sweep import SweepSpec
    from agents.experiment.sweep_report import write_sweep_outputs

    spec = SweepSpec(plans=("fastslam2",), noise=("low",), runs=2)
    here = numerics()
    elsewhere = {**here, "numpy": "2.0.0"}
    records = [
        TaskRecord(group, seed, [{"agent": "fastslam2", "status": "ok", "diagnostics": {},
                                  "metrics": {"position_error_mean": 1.0 + seed, "landmark_error_mean": 0.5}}],
                   {}, here if seed == spec.seeds[0] else elsewhere)
        for group, seed in spec.tasks()
    ]  # fmt: skip
    summary = write_sweep_outputs(spec, records, tmp_path)
    assert summary["numerics"] == distinct_numerics([here, elsewhere]) and len(summary["numerics"]) == 2
    assert "2 different sets" in (tmp_path / "report.md").read_text()
    (tmp_path / "one").mkdir()  # the runner makes the output folder before the report is written
    one = write_sweep_outputs(spec, [dataclasses.replace(r, numerics=here) for r in records], tmp_path / "one")
    assert one["numerics"] == [here] and "Every task ran with" in (tmp_path / "one" / "report.md").read_text()
