"""The dependency direction and the import rules of the layers.

agents may import slam_env, never the reverse; the GWI rules import nothing
from slam_env; the estimator modules import neither matplotlib, tqdm nor the
experiment layer; the association mode is tested in one module only.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(package: str, depth: int = 1) -> set[str]:
    """Modules imported anywhere under ``package`` (a folder or a .py file), cut to ``depth`` dotted parts."""
    target = ROOT / package
    names = set()
    for path in [target] if target.suffix == ".py" else target.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(".".join(alias.name.split(".")[:depth]) for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(".".join(node.module.split(".")[:depth]))
    return names


#: The estimator modules: everything in agents but the experiment layer.
CORE = ["agents/gwi", "agents/fastslam", "agents/models.py", "agents/estimator.py", "agents/baselines.py",
        "agents/replay.py", "agents/evaluation.py", "agents/metrics.py", "agents/__init__.py"]  # fmt: skip


def test_gwi_imports_nothing_from_slam_env():
    assert "slam_env" not in imported_modules("agents/gwi")
    assert imported_modules("agents/gwi") <= {"__future__", "agents", "collections", "dataclasses", "math", "numpy",
                                               "typing"}  # fmt: skip


@pytest.mark.parametrize("module", CORE)
def test_estimator_modules_import_no_plotting_progress_or_experiment(module):
    imported = imported_modules(module, depth=2)
    assert not {"matplotlib", "tqdm", "pygame"} & {name.split(".")[0] for name in imported}
    assert not any(name.startswith("agents.experiment") for name in imported)


def test_association_mode_is_tested_in_one_module():
    """Only the association module compares with the association names; the rest asks the association object."""
    pattern = re.compile(r"""(==|!=)\s*["'](known|ml)["']|["'](known|ml)["']\s*(==|!=)""")
    offenders = []
    for path in (ROOT / "agents" / "fastslam").rglob("*.py"):
        if path.name != "settings.py" and pattern.search(path.read_text()):
            offenders.append(path.name)
    assert offenders == []
    for name in ("association.py", "ml.py", "jcbb.py"):  # they dispatch by class, never by name
        assert pattern.search((ROOT / "agents/fastslam" / name).read_text()) is None


def test_no_module_in_agents_is_over_about_400_lines():
    sizes = {p.relative_to(ROOT).as_posix(): len(p.read_text().splitlines()) for p in (ROOT / "agents").rglob("*.py")}
    assert max(sizes.values()) <= 420, {k: v for k, v in sizes.items() if v > 420}
    assert sizes["agents/fastslam/filter.py"] <= 300


def test_slam_env_never_imports_agents():
    assert "agents" not in imported_modules("slam_env")


def test_agents_import_slam_env():
    # the check above is only meaningful if the scan sees real imports
    assert "slam_env" in imported_modules("agents")


def test_importing_the_rules_loads_no_simulator():
    import subprocess
    import sys

    code = "import sys, agents.gwi; print(sorted(m for m in ('slam_env', 'pymunk', 'gymnasium') if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert result.stdout.strip() == "[]"
