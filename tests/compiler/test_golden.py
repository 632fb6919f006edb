"""Golden files: hand-written task specs compile to the stored plans (formulas and provenance).

Regenerate with ``python tests/compiler/golden/regenerate.py`` after an intended change.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from stepstl.compiler import check_consistency, compile_plan
from stepstl.skills import CONSTRAINT_KINDS, default_catalog
from stepstl.stl import parse
from stepstl.world import tabletop_scene

GOLDEN = Path(__file__).parent / "golden"
SPECS = sorted((GOLDEN / "specs").glob("*.json"))

_spec = importlib.util.spec_from_file_location("golden_regenerate", GOLDEN / "regenerate.py")
regenerate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(regenerate)


def test_enough_specs_cover_every_skill_and_constraint() -> None:
    assert len(SPECS) >= 12
    skills, kinds = set(), set()
    for path in SPECS:
        data = json.loads(path.read_text())
        for sub in data["subtasks"]:
            skills.add(sub["skill"])
            kinds.update(c["kind"] for c in sub.get("constraints", []))
        kinds.update(c["kind"] for c in data.get("constraints", []))
    assert skills == set(default_catalog().names)
    assert kinds == set(CONSTRAINT_KINDS)


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_compiled_plan_matches_golden(path: Path) -> None:
    expected = (GOLDEN / f"{path.stem}.txt").read_text(encoding="utf-8")
    assert regenerate.render(path) == expected


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_golden_specs_are_consistent_and_formulas_reparse(path: Path) -> None:
    scene = tabletop_scene()
    plan = compile_plan(path.read_text(), default_catalog(), scene)
    assert check_consistency(plan, scene) == []
    for sub in plan.subtasks:
        assert parse(str(sub.formula)) == sub.formula
        assert sub.formula.signals() == set(sub.channels)
