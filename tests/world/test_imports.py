"""Import direction of the System 2 packages: nothing heavy at import, nothing upward."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).parents[2] / "src" / "stepstl"
# Each package may import only the packages listed (plus errors and itself).
ALLOWED = {
    "world": set(),
    "predicates": {"world"},
    "skills": {"world", "predicates"},
    "spec": {"world", "predicates", "skills"},
    "compiler": {"world", "predicates", "skills", "spec", "stl"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_point_down(package: str) -> None:
    for path in sorted((SRC / package).rglob("*.py")):
        for name in _imports(path):
            parts = name.split(".")
            if parts[0] == "torch":
                assert path.name == "_xp.py", f"{path} imports torch"
            if parts[0] != "stepstl" or len(parts) < 2 or parts[1] in ("errors", package):
                continue
            assert parts[1] in ALLOWED[package], f"{path.relative_to(SRC)} imports {name}"


def test_importing_system2_loads_no_torch() -> None:
    code = ("import sys, stepstl.world, stepstl.predicates, stepstl.skills, stepstl.spec, "
            "stepstl.compiler, stepstl.cli.spec; print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
