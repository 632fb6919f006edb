"""Task YAML validation and the shipped task files."""

from __future__ import annotations

import pytest

from stepstl.errors import EvalTaskError
from stepstl.eval.tasks import builtin_tasks, task_from_dict

BASE = {"id": "t", "experiment": "rq1", "group": "spatial", "instruction": "put the red cube "
        "on the plate", "scenario": "tabletop",
        "checks": [{"name": "on", "kind": "at", "object": "red_cube", "relative_to": "plate"}]}


def with_(**kw):
    return {**BASE, **kw}


def test_a_valid_task_loads_with_defaults():
    t = task_from_dict(BASE)
    assert t.checks[0].tolerance == 0.02 and t.checks[0].offset == (0.0, 0.0)
    assert t.time_budget == 60.0 and t.max_recalls == 3


@pytest.mark.parametrize(("data", "match"), [
    (with_(colour="red"), r"unknown key\(s\) colour; allowed:"),
    (with_(experiment="rq9"), r"experiment: expected one of rq1, rq3, suite, got 'rq9'"),
    (with_(group="fun"), r"group: expected one of"),
    ({k: v for k, v in BASE.items() if k != "checks"}, r"missing key\(s\) checks"),
    (with_(checks=[{"kind": "near", "object": "red_cube"}]), r"unknown check kind 'near'"),
    (with_(checks=[{"kind": "at"}]), r"the 'at' check needs object; add them"),
    (with_(checks=[*BASE["checks"], {"kind": "window", "check": "nope", "start": 1, "end": 2}]),
     r"refers to 'nope', which is not an 'at' check; 'at' checks: on"),
    (with_(checks=[*BASE["checks"], {"kind": "window", "check": "on", "start": 3, "end": 2}]),
     r"window end 2.0 is before its start 3.0"),
    (with_(checks=[{"kind": "unmoved", "objects": ["plate"]}]), r"no 'at' check"),
    (with_(checks=[{"kind": "at", "object": "purple_cube"}]),
     r"object\(s\) purple_cube are not in scenario 'tabletop'"),
    (with_(checks=[{"kind": "at", "object": "red_cube", "tolerance": -1}]),
     r"tolerance: expected a number > 0, got -1"),
    (with_(time_budget="long"), r"time_budget: expected a number, got 'long'"),
    (with_(scenario="moon"), r"scenario 'moon' cannot be loaded"),
])
def test_invalid_tasks_say_what_is_wrong(data, match):
    with pytest.raises(EvalTaskError, match=match):
        task_from_dict(data, source="task.yaml")


def test_the_nine_rq1_tasks_cover_the_seed_groups():
    tasks = builtin_tasks("rq1")
    assert len(tasks) == 9
    groups = {t.group for t in tasks}
    assert groups == {"logical", "spatial", "logical+spatial", "temporal"}


@pytest.mark.parametrize("task", builtin_tasks(), ids=lambda t: t.id)
def test_every_shipped_instruction_formalizes_offline(task):
    from stepstl.planner import PlanRequest, make_planner
    from stepstl.spec import validate
    from stepstl.world import tabletop_scene

    scene = tabletop_scene()
    request = PlanRequest(task.instruction, scene)
    spec = make_planner("rules").plan(request)
    assert validate(spec, request.catalog, scene) == []
