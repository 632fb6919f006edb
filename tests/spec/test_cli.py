"""``stepstl check`` and ``stepstl compile`` on the example specs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stepstl.cli import main

ROOT = Path(__file__).parents[2]
SCENE = str(ROOT / "src" / "stepstl" / "world" / "scenes" / "tabletop.yaml")
EXAMPLES = sorted((ROOT / "examples" / "specs").glob("*.json"))
GOOD = str(ROOT / "examples" / "specs" / "red_cube_left_of_mug.json")
BAD = str(ROOT / "examples" / "specs" / "broken_for_check.json")


@pytest.mark.parametrize("path", [p for p in EXAMPLES if "broken" not in p.name], ids=lambda p: p.stem)
def test_examples_check_ok(path: Path, capsys) -> None:
    assert main(["check", str(path), "--scene", SCENE]) == 0
    assert capsys.readouterr().out == "ok\n"


def test_check_reports_every_issue(capsys) -> None:
    assert main(["check", BAD, "--scene", SCENE]) == 1
    out = capsys.readouterr().out
    assert out.startswith("3 issues found; fix all of them:\n")
    assert "there is no entity named 'pink_cup' in the scene [unknown_entity]" in out
    assert "skill 'pick' does not support constraint 'goal_position'" in out
    assert "time window ends at 5 s, not after its start 8 s" in out


def test_check_json(capsys) -> None:
    assert main(["check", BAD, "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] is False
    assert [i["code"] for i in data["issues"]] == [
        "unsupported_constraint", "unknown_entity", "unordered_window"]


def test_compile_prints_formulas(capsys) -> None:
    assert main(["compile", GOOD, "--scene", SCENE]) == 0
    assert capsys.readouterr().out == (
        "[0] pick: pick up the red cube\n"
        "    F[0,300]((holding.red_cube >= 0) & (lifted.red_cube >= 0)) & "
        "G[0,300](avoid.stove >= 0)\n"
        "[1] place: put the red cube 8 cm left of the pink mug\n"
        "    F[250,400]((at_offset.red_cube.pink_mug >= 0) & (set_down.red_cube >= 0) & "
        "(released.red_cube >= 0)) & G[0,249](holding.red_cube >= 0) & "
        "G[0,400](carry_clear >= 0) & G[0,400](clear_of.red_cube.pink_mug >= 0) & "
        "G[0,400](avoid.stove >= 0)\n"
    )


def test_compile_json_and_explain(capsys) -> None:
    assert main(["compile", GOOD, "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["dt"] == 0.02 and len(plan["subtasks"]) == 2
    assert plan["subtasks"][1]["channels"]["avoid.stove"]["predicate"] == "avoid"
    assert main(["compile", GOOD, "--explain"]) == 0
    out = capsys.readouterr().out
    assert ("avoid (global, task-anchored, $.constraints[0]): keeping 5 cm away from the stove"
            in out)
    # what the keep-out radius is made of
    assert ("the tool point at least 0.162 m from stove's centre = its radius 0.050 + the "
            "gripper's footprint 0.062 + the distance asked 0.05 m") in out


def test_compile_invalid_spec_exits_1(capsys) -> None:
    assert main(["compile", BAD]) == 1
    assert "does not validate" in capsys.readouterr().err


def test_missing_files_exit_2(capsys, tmp_path) -> None:
    assert main(["check", str(tmp_path / "nope.json")]) == 2
    assert "cannot read task spec" in capsys.readouterr().err
    assert main(["check", GOOD, "--scene", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read scene file" in capsys.readouterr().err
