"""mujoco is imported only under stepstl/sim/, and importing stepstl.sim loads nothing heavy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import stepstl

SRC = Path(stepstl.__file__).parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            # Dynamic imports: require_package("mujoco", ...), importlib.import_module("mujoco").
            func = node.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            arg = node.args[0].value
            if fname in ("require_package", "import_module") and isinstance(arg, str):
                names.add(arg.split(".")[0])
    return names


def test_mujoco_is_imported_only_under_sim():
    offenders = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
                 if "mujoco" in _imports(p) and p.relative_to(SRC).parts[0] != "sim"]
    assert offenders == []
    assert "mujoco" in _imports(SRC / "sim" / "_mujoco.py")  # the scan sees real imports


def _modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_perception_needs_no_simulator():
    for p in (SRC / "perception").rglob("*.py"):
        assert not _imports(p) & {"mujoco", "gymnasium"}, p
        assert not any(m.startswith("stepstl.sim") for m in _modules(p)), p


def test_importing_the_packages_is_light():
    code = ("import sys, stepstl.sim, stepstl.perception, stepstl.cli.sim; "
            "print(sorted(m for m in ('mujoco', 'gymnasium', 'imageio') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
