"""The documentation: the tutorials' Python code runs, the site builds without a warning, and what it names exists."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
BLOCKS = [
    (page.stem, i, block)
    for page in TUTORIALS
    for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
]


def test_every_use_has_a_tutorial_page():
    assert {p.stem for p in TUTORIALS} == {"environment", "plugin-estimator", "comparison", "real-data"}
    nav = (ROOT / "mkdocs.yml").read_text()
    assert all(f"tutorials/{p.name}" in nav for p in TUTORIALS)


def test_every_agents_name_in_the_docs_exists():
    import agents

    pages = [*TUTORIALS, ROOT / "README.md"]
    names = {m for page in pages for m in re.findall(r"`agents\.([A-Za-z_]\w*)", page.read_text())}
    assert {"ReportsLineage", "ReportsPartialEstimates", "check_scan"} <= names  # the check reads them

    def exists(name: str) -> bool:  # a public name of the package, or one of its modules
        return hasattr(agents, name) or importlib.util.find_spec(f"agents.{name}") is not None

    assert [n for n in sorted(names) if not exists(n)] == []


#: The files the commands write, which the README names too.
OUTPUT_FILES = {"config.json", "diagnostics.json", "metrics.json", "summary.json"}


def test_every_results_file_the_readme_cites_is_committed():
    text = (ROOT / "README.md").read_text()
    cited = set(re.findall(r"`(?:benchmarks/results/)?([\w.*-]+\.json)`", text)) - OUTPUT_FILES
    cited = {name for name in cited if ".." not in name}  # "..._0.5_..." abbreviates the name before it
    assert len(cited) > 50 and "utias_pooled_held_out_seeds_1_30_numba.json" in cited  # the check reads them
    results = ROOT / "benchmarks" / "results"
    assert [name for name in sorted(cited) if not list(results.glob(name))] == []


@pytest.mark.slow
@pytest.mark.parametrize(("page", "index", "block"), BLOCKS, ids=[f"{p}-{i}" for p, i, _ in BLOCKS])
def test_tutorial_code_runs(page, index, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(block, f"docs/tutorials/{page}.md block {index}", "exec"), {"__name__": "__docs__"})


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mkdocs") is None and not (Path(sys.executable).parent / "mkdocs").exists(),
                    reason="mkdocs is not installed (the docs or test extra)")  # fmt: skip
def test_site_builds_strictly_with_the_api_reference(tmp_path):
    mkdocs = shutil.which("mkdocs") or str(Path(sys.executable).parent / "mkdocs")
    done = subprocess.run(
        [mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    reference = (tmp_path / "site" / "api" / "reference" / "index.html").read_text()
    assert "SmoothingReference" in reference and "batch" in reference
    fastslam = (tmp_path / "site" / "api" / "fastslam" / "index.html").read_text()
    assert "FastSLAMSettings" in fastslam


def test_every_sweep_file_in_the_tutorials_is_a_valid_sweep(utias_excerpt, victoria_excerpt):
    """A TOML block of a tutorial is a sweep file: it parses and SweepSpec accepts it, with the datasets'
    folders pointed at small folders of the datasets' formats."""
    import tomllib

    from agents.experiment.sweep import SweepSpec

    blocks = [b for page in TUTORIALS for b in re.findall(r"```toml\n(.*?)```", page.read_text(), flags=re.S)]
    assert blocks
    for block in blocks:
        text = block.replace("/data/MRCLAM_Dataset6", str(utias_excerpt)).replace("/data/victoria_park",
                                                                                   str(victoria_excerpt))  # fmt: skip
        spec = SweepSpec.from_mapping(tomllib.loads(text))
        assert spec.tasks() and (spec.datasets or spec.scenarios)
