"""Numbers a task spec cannot mean: overflowing, beyond the platform, or too big for Python's
own parsers. Each is an issue with its path (never an OverflowError or numpy's
ArrayMemoryError later); the compiler refuses windows that no validation bounded."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from stepstl.compiler import compile_plan
from stepstl.compiler.compile import MAX_WINDOW_STEPS, _steps
from stepstl.errors import SpecError
from stepstl.skills import default_catalog
from stepstl.skills.units import UnitProblem, quantity
from stepstl.spec import validate
from stepstl.world import tabletop_scene

ROOT = Path(__file__).resolve().parents[2]
SPEC = json.loads((ROOT / "examples/specs/red_cube_left_of_mug.json").read_text())


def issues_of(spec):
    return validate(spec, default_catalog(), tabletop_scene())


def with_(path, value):
    out = copy.deepcopy(SPEC)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


END = ["subtasks", 1, "constraints", 0, "end"]
OFFSET = ["subtasks", 1, "params", "offset", 0]


@pytest.mark.parametrize("value", [10 ** 400, -(10 ** 400), "1e400 s", "1e308 min", "9" * 500 + " s"])
def test_overflowing_quantities_are_problems_not_crashes(value):
    assert isinstance(quantity(value, "duration"), UnitProblem)


@pytest.mark.parametrize("path, value, code, words", [
    (END, 10 ** 40, "implausible_value", "episode length (600 s)"),
    (END, 1e12, "implausible_value", "episode length"),
    (END, "1e305 s", "implausible_value", "episode length"),
    (END, "1e400 s", "bad_value", "beyond the float range"),
    (END, 10 ** 400, "bad_value", "finite"),
    (OFFSET, "100 m", "implausible_value", "workspace diagonal"),
    (OFFSET, -1e308, "implausible_value", "workspace diagonal"),
    (["constraints", 0, "margin"], 1e8, "implausible_value", "workspace diagonal"),
])
def test_absurd_values_are_issues_with_their_path(path, value, code, words):
    issues = issues_of(with_(path, value))
    assert any(i.code == code and words in i.message for i in issues), issues
    assert any(i.path.startswith("$." + ".".join(map(str, path[:1]))) for i in issues)


def test_a_hold_of_1e9_s_is_refused_before_anything_allocates():
    spec = with_(["subtasks", 1, "constraints"],
                 [{"kind": "hold_for", "duration": 1e9}])
    with pytest.raises(SpecError, match="hold_for.*episode length|episode length"):
        compile_plan(spec, default_catalog(), tabletop_scene())


def test_json_text_with_deep_nesting_or_huge_integers_is_one_issue():
    deep = json.dumps(SPEC).replace('"offset": [', '"offset": ' + "[" * 3000 + "[", 1)
    huge = json.dumps(SPEC).replace('"end": 8', '"end": ' + "9" * 5000)
    for text, words in [(deep, "levels deep"), (huge, "5000 digits")]:
        issues = issues_of(text)
        assert len(issues) == 1 and issues[0].code == "invalid_json" and words in issues[0].message
    value = [1]
    for _ in range(100):
        value = [value]
    assert any("levels deep" in i.message for i in issues_of(with_(OFFSET, value)))


def test_a_huge_received_value_is_shown_cut():
    issues = issues_of(with_(["subtasks", 0, "params", "object"], "x" * 5000))
    assert issues and all(len(i.received) <= 200 for i in issues)


def test_steps_refuses_windows_no_array_could_hold():
    assert _steps(5.0, 0.02) == 250
    for seconds, dt in [(1e12, 0.02), (1.0, 1e-300), (float("inf"), 0.02), (float("nan"), 1.0)]:
        with pytest.raises(SpecError, match=f"more than the {MAX_WINDOW_STEPS} steps"):
            _steps(seconds, dt)
    with pytest.raises(SpecError, match="steps one window may span"):
        compile_plan(SPEC, default_catalog(), tabletop_scene(), dt=1e-9)
