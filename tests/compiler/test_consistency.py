"""Consistency checks: each deterministic check on a plan that trips it, and the hook."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

from stepstl.compiler import Clause, Plan, check_consistency, compile_plan
from stepstl.skills import default_catalog
from stepstl.spec import Issue
from stepstl.stl import F, G, signal
from stepstl.world import tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()
SPECS = Path(__file__).parent / "golden" / "specs"


def load(name: str) -> dict:
    return copy.deepcopy(json.loads((SPECS / name).read_text()))


def issues_of(data: dict) -> list[Issue]:
    return check_consistency(compile_plan(data, CATALOG, SCENE), SCENE)


def test_empty_window_from_local_and_global_timing() -> None:
    data = load("10_no_sooner_no_later.json")
    data["subtasks"][1]["constraints"] = [{"kind": "not_before", "after": 9}]
    data["constraints"] = [{"kind": "deadline", "by": 6}]
    plan = compile_plan(data, CATALOG, SCENE)
    assert str(plan.subtasks[1].clauses[0].formula) == "!(true)"
    found = [i for i in check_consistency(plan, SCENE) if i.code == "empty_window"]
    assert [(i.path, i.message) for i in found] == [(
        "$.subtasks[1].constraints",
        "subtask 1 (place) has an empty time window [9, 6] s",
    )]


def test_window_ends_before_earlier_subtasks_can_finish() -> None:
    data = load("01_red_cube_left_of_mug.json")
    data["subtasks"][1]["constraints"][0].update(start=0.5, end=1.5)
    # Straight lines at the platform's top speed: home -> red cube -> 8 cm left of the mug.
    speed = SCENE.platform.max_speed
    cube, mug = SCENE.get("red_cube").position, SCENE.get("pink_mug").position
    goal = (mug[0] - 0.08, mug[1], mug[2])
    pick = math.dist(SCENE.platform.home, cube) / speed
    carry = math.dist(cube, goal)
    assert pick + carry / speed > 1.5
    issues = issues_of(data)
    assert [i.code for i in issues] == ["window_too_early"]
    assert issues[0].message == (
        f"subtask 1 (place) must finish by 1.5 s after the task start, but cannot finish before "
        f"{pick + carry / speed:.2f} s (earlier subtasks take at least {pick:.2f} s, then "
        f"{carry:.3f} m at {speed:g} m/s)")


def test_speed_limit_makes_a_subtask_window_too_short() -> None:
    data = load("03_move_to_point_slowly.json")
    data["subtasks"][0]["constraints"][0].update(by=2, anchor="subtask")
    dist = math.dist(SCENE.platform.home, (0.1, 0.45, 0.2))  # the spec's point, at 0.1 m/s
    assert dist / 0.1 > 2
    issues = issues_of(data)
    assert [i.code for i in issues] == ["window_too_early"]
    assert issues[0].message == (
        f"subtask 0 (move_to) must finish 2 s after it starts, but needs at least "
        f"{dist / 0.1:.2f} s ({dist:.3f} m at 0.1 m/s)")


def test_goal_inside_keepout() -> None:
    data = load("01_red_cube_left_of_mug.json")
    data["subtasks"][1]["params"] = {"object": "red_cube", "reference": "stove",
                                     "offset": [0.1, 0, 0]}
    stove = SCENE.get("stove")
    # The stove's footprint and the gripper's (larger than the carried cube's); "avoiding the
    # stove" asks for no distance beyond that.
    need = stove.geometry.radius + SCENE.platform.ee_radius
    assert 0.1 < need
    issues = issues_of(data)
    assert [i.code for i in issues] == ["goal_in_keepout"]
    assert issues[0].message == (
        f"subtask 1 (place) targets ({stove.position[0] + 0.1:.3f}, {stove.position[1]:.3f}), "
        "0.100 m from stove's centre, inside the region it must avoid (avoid.stove): the keep-out "
        f"radius is {need:.3f} m = stove's radius 0.050 + the gripper's footprint 0.062 + the "
        "distance asked 0 m")
    assert issues[0].expected == f"a target at least {need:.3f} m from stove's centre in the table plane"


def test_keep_12_cm_from_the_stove_is_the_gap_between_footprints() -> None:
    """The user's distance is the distance: 'keep 12 cm from the stove' adds 12 cm to the
    footprints, nothing more; a target that leaves 12 cm is not inside the zone."""
    data = load("01_red_cube_left_of_mug.json")
    data["constraints"][0]["margin"] = "12 cm"
    gap = 0.12 + SCENE.get("stove").geometry.radius + SCENE.platform.ee_radius
    for extra, codes in ((0.001, []), (-0.001, ["goal_in_keepout"])):
        d = gap + extra
        data["subtasks"][1]["params"] = {"object": "red_cube", "reference": "stove",
                                         "offset": [0.6 * d, -0.8 * d, 0]}
        assert [i.code for i in issues_of(data) if i.path.startswith("$.subtasks[1]")] == codes


def test_contradiction_on_one_signal() -> None:
    plan = compile_plan(load("03_move_to_point_slowly.json"), CATALOG, SCENE)
    sub = plan.subtasks[0]
    extra = (
        Clause("llm", G(signal("height") >= 0.3, 0, 100), "subtask", "$.llm[0]", "stay high", "local"),
        Clause("llm", F(signal("height") <= 0.1, 20, 50), "subtask", "$.llm[1]", "dip low", "local"),
    )
    bad = dataclasses.replace(plan, subtasks=(dataclasses.replace(sub, clauses=sub.clauses + extra),))
    issues = check_consistency(bad, SCENE)
    assert [(i.code, i.path) for i in issues] == [("contradiction", "$.llm[1]")]
    assert issues[0].message == (
        "subtask 0: G[0,100](height >= 0.3) and F[20,50](height <= 0.1) cannot both hold: height "
        "must be >= 0.3 and <= 0.1 in the same time")
    # Disjoint windows do not clash.
    apart = (extra[0], dataclasses.replace(extra[1], formula=F(signal("height") <= 0.1, 150, 200)))
    ok = dataclasses.replace(plan, subtasks=(dataclasses.replace(sub, clauses=sub.clauses + apart),))
    assert check_consistency(ok, SCENE) == []


def test_released_and_holding_are_one_signal() -> None:
    plan = compile_plan(load("05_push_cube_into_tray.json"), CATALOG, SCENE)
    sub = plan.subtasks[0]
    from stepstl.predicates import instance

    grab = Clause("llm", F(signal("holding.blue_cube") >= 0.005, 0, 100), "subtask", "$.llm[0]",
                  "grab it", "local")
    channels = dict(sub.channels, **{"holding.blue_cube": instance("holding", object="blue_cube")})
    bad = dataclasses.replace(sub, clauses=sub.clauses + (grab,), channels=channels)
    issues = check_consistency(dataclasses.replace(plan, subtasks=(bad,)), SCENE)
    assert [i.code for i in issues] == ["contradiction"]
    assert "G[0,500](released.blue_cube >= 0) and F[0,100](holding.blue_cube >= 0.005)" in issues[0].message


def test_stale_coordinates_of_a_moved_object() -> None:
    cube = SCENE.get("red_cube").position
    data = load("07_place_mug_on_plate_then_tray.json")
    data["subtasks"] = [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick the red cube"},
        {"skill": "place", "params": {"object": "red_cube", "reference": "plate"},
         "description": "put it on the plate"},
        {"skill": "move_to", "params": {"point": [cube[0], cube[1], 0.1]},
         "description": "go above the red cube"},
    ]
    issues = issues_of(data)
    assert [i.code for i in issues] == ["stale_reference"]
    assert issues[0].message == (
        f"subtask 2 (move_to) targets ({cube[0]:.3f}, {cube[1]:.3f}), where 'red_cube' was "
        "before subtask 1 moved it")


def test_pick_and_place_preconditions() -> None:
    data = load("07_place_mug_on_plate_then_tray.json")
    data["subtasks"] = [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick the red cube"},
        {"skill": "pick", "params": {"object": "blue_cube"}, "description": "pick the blue cube"},
        {"skill": "place", "params": {"object": "green_cube", "reference": "plate"},
         "description": "put the green cube on the plate"},
    ]
    issues = issues_of(data)
    assert [i.code for i in issues] == ["hand_full", "not_held"]
    assert issues[0].message == "subtask 1 picks 'blue_cube' while 'red_cube' is still held"
    assert issues[1].message == (
        "subtask 2 places 'green_cube', which no earlier subtask picked up ('blue_cube' is held)")


def test_reference_in_the_gripper() -> None:
    data = load("07_place_mug_on_plate_then_tray.json")
    data["subtasks"] = [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick the red cube"},
        {"skill": "hover", "params": {"target": "red_cube"}, "description": "hover over it"},
    ]
    issues = issues_of(data)
    assert [i.code for i in issues] == ["reference_held"]


def test_extra_check_hook_runs_after_builtins() -> None:
    plan = compile_plan(load("06_wait_then_go_home.json"), CATALOG, SCENE)
    seen: list[Plan] = []

    def reviewer(p: Plan, scene) -> list[Issue]:
        seen.append(p)
        return [Issue("$.subtasks[0]", "llm_review", "waiting is pointless", "a useful step",
                      "wait", "drop it")]

    issues = check_consistency(plan, SCENE, extra_checks=[reviewer])
    assert seen == [plan]
    assert [i.code for i in issues] == ["llm_review"]


def test_a_speed_limit_alone_stretches_the_default_budget_and_raises_no_timing_issue() -> None:
    # issue 13 / heldout2 x080: "put the green cube in the tray at no more than 5 cm/s" has no
    # window; the 6 s default budget is one for the platform's top speed, not for 5 cm/s
    data = {"instruction": "the green cube slowly into the tray", "subtasks": [
        {"skill": "pick", "params": {"object": "green_cube"}, "description": "pick it"},
        {"skill": "place", "params": {"object": "green_cube", "reference": "tray"},
         "description": "put it in the tray"}],
        "constraints": [{"kind": "speed_limit", "max_speed": 0.05}]}
    plan = compile_plan(data, CATALOG, SCENE)
    stretch = SCENE.platform.max_speed / 0.05
    for sub in plan.subtasks:
        assert math.isclose(sub.window.hi_s, CATALOG.get(sub.skill).duration * stretch)
    cube, tray = SCENE.get("green_cube").position, SCENE.get("tray").position
    assert math.dist(cube, tray) / 0.05 > CATALOG.get("place").duration  # the old false alarm
    assert [i.code for i in check_consistency(plan, SCENE)
            if i.code == "window_too_early"] == []


def test_a_speed_limit_at_or_above_top_speed_keeps_the_default_budget() -> None:
    data = {"instruction": "the green cube slowly into the tray", "subtasks": [{"skill": "pick", "params": {"object": "green_cube"}, "description": "pick it"}],
            "constraints": [{"kind": "speed_limit", "max_speed": SCENE.platform.max_speed * 2}]}
    plan = compile_plan(data, CATALOG, SCENE)
    assert plan.subtasks[0].window.hi_s == CATALOG.get("pick").duration


def test_a_user_deadline_too_short_for_the_speed_limit_is_still_reported() -> None:
    data = {"instruction": "the green cube slowly into the tray", "subtasks": [
        {"skill": "pick", "params": {"object": "green_cube"}, "description": "pick it"},
        {"skill": "place", "params": {"object": "green_cube", "reference": "tray"},
         "description": "put it in the tray", "constraints": [{"kind": "deadline", "by": 6}]}],
        "constraints": [{"kind": "speed_limit", "max_speed": 0.05}]}
    issues = issues_of(data)
    assert [i.code for i in issues if i.code == "window_too_early"] == ["window_too_early"]
