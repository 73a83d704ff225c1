"""The dependency direction: agents may import slam_env, never the reverse."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(package: str) -> set[str]:
    names = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names


def test_slam_env_never_imports_agents():
    assert "agents" not in imported_modules("slam_env")


def test_agents_import_slam_env():
    # the check above is only meaningful if the scan sees real imports
    assert "slam_env" in imported_modules("agents")
