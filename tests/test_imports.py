"""Imports point one way (DESIGN.md): read every module's imports with ast and check them."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "stepstl"
MODULES = sorted(SRC.rglob("*.py"))


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def rel(path: Path) -> str:
    return path.relative_to(SRC).as_posix()


# heavy or rim dependencies -> where they may be imported (path prefixes under src/stepstl)
ALLOWED = {
    "mujoco": ("sim/",),
    "torch": ("stl/smooth.py", "predicates/_xp.py", "control/", "planner/", "runtime/", "eval/",
              "policy/model.py", "policy/train.py", "policy/executor.py"),
    "openai": ("planner/llm/",),
    "gymnasium": ("sim/",),
    "matplotlib": ("runtime/report.py", "eval/report.py"), "tqdm": ("cli/run.py",),
}

# DESIGN.md's package order: a package imports only packages listed before it.
ORDER = ("stl", "world", "predicates", "skills", "spec", "compiler", "planner", "control",
         "runtime", "policy", "perception", "sim", "eval", "cli")


@pytest.mark.parametrize("path", MODULES, ids=rel)
def test_heavy_dependencies_stay_where_they_belong(path):
    for name in imports_of(path):
        root = name.split(".")[0]
        if root in ALLOWED:
            assert rel(path).startswith(ALLOWED[root]), f"{rel(path)} imports {name}"


@pytest.mark.parametrize("path", [p for p in MODULES if "/" in rel(p)], ids=rel)
def test_imports_point_down_the_package_order(path):
    package = rel(path).split("/")[0]
    assert package in ORDER, f"add the new package {package!r} to ORDER (and DESIGN.md)"
    for name in imports_of(path):
        parts = name.split(".")
        if parts[0] != "stepstl" or len(parts) < 2 or parts[1] in ("errors", "textio", package):
            continue
        assert parts[1] in ORDER[: ORDER.index(package)], f"{rel(path)} imports {name}"


@pytest.mark.parametrize("path", MODULES, ids=rel)
def test_core_never_imports_the_simulator(path):
    if rel(path).startswith(("sim/", "cli/", "eval/")):
        return
    for name in imports_of(path):
        assert not name.startswith("stepstl.sim"), f"{rel(path)} imports {name}"


def test_importing_the_package_loads_nothing_heavy():
    code = (
        "import sys, stepstl, stepstl.stl, stepstl.stl.robustness, stepstl.stl.monitor, "
        "stepstl.world, stepstl.predicates, stepstl.skills, stepstl.spec, stepstl.compiler, "
        "stepstl.cli, stepstl.cli.monitor, stepstl.cli.spec; heavy = [m for m in ('torch', 'mujoco', 'openai', 'scipy') if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "" and out.stderr == ""
