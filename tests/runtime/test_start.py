"""Start-state checks: a home pose inside an inflated keep-out zone is reported before
execution, and the plan leaves the zone first (instead of a violation at the first steps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stepstl.compiler import compile_plan
from stepstl.runtime.start import leave_start_zones, start_violations
from stepstl.skills import default_catalog
from stepstl.spec import TaskSpec
from stepstl.world import RobotState, tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()


def spec(margin: float) -> TaskSpec:
    return TaskSpec.model_validate({
        "instruction": "go 10 cm above the blue bowl, keeping away from the pink mug",
        "subtasks": [{"skill": "hover", "params": {"target": "blue_bowl"},
                      "description": "hover above the blue bowl"}],
        "constraints": [{"kind": "avoid", "applies_to": ["pink_mug"], "margin": margin,
                         "text": "keeping away from the pink mug"}],
    })


def at_home() -> RobotState:
    return RobotState(np.array(SCENE.platform.home, float), np.zeros(3),
                      np.array(SCENE.platform.gripper_max_width))


def test_a_start_outside_every_zone_changes_nothing() -> None:
    s = spec(0.05)
    plan = compile_plan(s, CATALOG, SCENE)
    assert start_violations(plan, SCENE, at_home()) == []
    assert leave_start_zones(s, plan, SCENE, at_home(), CATALOG) == (s, [])


def test_a_start_inside_a_keep_out_circle_is_reported_and_left_first() -> None:
    s = spec(0.15)  # home is 20 cm from the mug; the zone reaches 4 + 6.2 + 15 = 25.2 cm
    plan = compile_plan(s, CATALOG, SCENE)
    found = start_violations(plan, SCENE, at_home())
    assert [(v.kind, v.source, v.channel) for v in found] == [
        ("avoid", "$.constraints[0]", "avoid.pink_mug")]
    mug = SCENE.get("pink_mug").position
    home = SCENE.platform.home
    inside = math.hypot(home[0] - mug[0], home[1] - mug[1]) - (0.04 + 0.062 + 0.15)
    assert found[0].margin == pytest.approx(inside, abs=1e-4)
    assert "inside the zone of avoid" in found[0].text()
    fixed, again = leave_start_zones(s, plan, SCENE, at_home(), CATALOG)
    assert again == found
    first = fixed.subtasks[0]
    assert first.skill == "move_to" and fixed.subtasks[1:] == s.subtasks[:0] + [
        s.subtasks[0].model_copy(update={"constraints": [s.constraints[0]]})]
    x, y, z = first.params["point"]
    lo, hi = SCENE.platform.workspace_lo, SCENE.platform.workspace_hi
    assert lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and z == pytest.approx(home[2])
    assert math.hypot(x - mug[0], y - mug[1]) > 0.04 + 0.062 + 0.15  # out of the zone
    # the user's margin is unchanged, only moved past the exit move; the changes are recorded
    assert fixed.constraints == [] and fixed.subtasks[1].constraints[0].margin == 0.15
    assert [r.path for r in fixed.revisions] == ["$.subtasks[0]", "$.constraints[0]"]
    replanned = compile_plan(fixed, CATALOG, SCENE)
    assert start_violations(replanned, SCENE, at_home()) == []
    assert [c.kind for c in replanned.subtasks[1].clauses].count("avoid") == 1


def test_a_ceiling_below_the_home_height_is_reported_and_the_plan_goes_down_first() -> None:
    s = TaskSpec.model_validate({
        "instruction": "put the red cube on the plate, never higher than 15 cm",
        "subtasks": [{"skill": "pick", "params": {"object": "red_cube"}, "description": "pick"},
                     {"skill": "place", "params": {"object": "red_cube", "reference": "plate"},
                      "description": "place"}],
        "constraints": [{"kind": "max_height", "height": "15 cm",
                         "text": "never higher than 15 cm"}],
    })
    plan = compile_plan(s, CATALOG, SCENE)
    found = start_violations(plan, SCENE, at_home())
    home = SCENE.platform.home
    assert [v.kind for v in found] == ["max_height"]
    assert found[0].margin == pytest.approx(SCENE.platform.table_height + 0.15 - home[2])
    fixed, _ = leave_start_zones(s, plan, SCENE, at_home(), CATALOG)
    x, y, z = fixed.subtasks[0].params["point"]
    assert (x, y) == pytest.approx(home[:2]) and z < SCENE.platform.table_height + 0.15
    assert fixed.constraints == []
    assert all(c.kind == "max_height" for sub in fixed.subtasks[1:] for c in sub.constraints)
    replanned = compile_plan(fixed, CATALOG, SCENE)
    assert start_violations(replanned, SCENE, at_home()) == []
