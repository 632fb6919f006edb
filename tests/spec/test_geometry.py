"""Geometric validation: the new constraint kinds' own checks, placement targets, footprints,
reach and heights; each with its pinned code and the numbers of its hint."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.compiler import check_consistency, compile_plan
from stepstl.skills import default_catalog
from stepstl.skills.placement import INSET, Area, Band, Box, choose_point
from stepstl.spec import format_issues, validate
from stepstl.world import tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()


def place(constraints: list[dict[str, Any]], offset: Any = None, obj: str = "red_cube",
          reference: str = "pink_mug") -> dict[str, Any]:
    params: dict[str, Any] = {"object": obj, "reference": reference}
    if offset is not None:
        params["offset"] = offset
    return {"instruction": "test", "subtasks": [
        {"skill": "pick", "params": {"object": obj}, "description": "pick"},
        {"skill": "place", "params": params, "constraints": constraints, "description": "place"}]}


def codes(data: dict[str, Any], scene=SCENE) -> list[str]:
    return [i.code for i in validate(data, CATALOG, scene)]


def one(data: dict[str, Any], scene=SCENE):
    issues = validate(data, CATALOG, scene)
    assert len(issues) == 1, format_issues(issues)
    return issues[0]


# --- the constraints' own parameters -------------------------------------------------------------


def test_an_empty_band_is_an_issue_with_the_fix() -> None:
    issue = one(place([{"kind": "distance_band", "applies_to": ["pink_mug"], "min": "20 cm",
                        "max": "10 cm"}]))
    assert (issue.path, issue.code) == ("$.subtasks[1].constraints[0].max", "empty_band")
    assert "at least 0.2 m and at most 0.1 m" in issue.message
    assert "swap min and max" in issue.hint


def test_a_band_names_exactly_one_entity() -> None:
    two = one(place([{"kind": "distance_band", "applies_to": ["pink_mug", "plate"], "max": 0.3}]))
    assert two.code == "bad_applies_to" and "one distance_band per entity" in two.hint
    none = one(place([{"kind": "distance_band", "max": 0.3}]))
    assert none.code == "missing_applies_to"
    assert one(place([{"kind": "distance_band", "applies_to": ["pink_mug"]}])).code == \
        "empty_constraint"


def test_a_region_outside_the_workspace_or_empty() -> None:
    far = one(place([{"kind": "region", "x": ["40 cm", "60 cm"]}]))
    assert (far.path, far.code) == ("$.subtasks[1].constraints[0].x", "region_outside_workspace")
    assert "x -0.3..0.3 m" in far.message
    flipped = one(place([{"kind": "region", "y": [0.4, 0.3]}]))
    assert flipped.code == "empty_region" and "[0.4, 0.3]" in flipped.message
    assert one(place([{"kind": "region"}])).code == "empty_constraint"


def test_zero_heights_are_rejected() -> None:
    assert one(place([{"kind": "max_height", "height": 0}])).code == "bad_value"
    assert one(place([{"kind": "min_lift", "height": "0 cm"}])).code == "bad_value"


# --- placement targets ----------------------------------------------------------------------------


def test_a_band_that_puts_the_object_onto_its_entity() -> None:
    issue = one(place([{"kind": "distance_band", "applies_to": ["pink_mug"], "max": "5 cm"}]))
    assert issue.code == "band_overlaps_entity"
    # the cube's half-width 2 cm and the mug's radius 4 cm: 6 cm centre to centre
    assert "the smallest feasible max is 0.060 m" in issue.hint
    assert "max is 0.110 m centre to centre" in issue.hint


def test_an_explicit_offset_outside_the_region_gets_the_nearest_admissible_point() -> None:
    issue = one(place([{"kind": "region", "x": [0.0, None]}], offset=["-8 cm", 0, 0]))
    assert (issue.path, issue.code) == ("$.subtasks[1].params", "target_outside_area")
    assert "is 0.050 m outside x in [0, inf] m" in issue.message
    # (0.02, 0.37) would put the cube on the mug: the nearest point clear of it, 2 cm inside
    assert "the nearest admissible point is (0.020, 0.295)" in issue.hint


def test_no_room_in_the_area() -> None:
    issue = one(place([{"kind": "distance_band", "applies_to": ["pink_mug"], "min": 0.1,
                        "max": 0.12}, {"kind": "region", "x": [0.25, 0.3]}]))
    assert issue.code == "no_room"
    assert "at least 0.1 m and at most 0.12 m from pink_mug's centre" in issue.message


def test_the_chosen_target_lies_inside_the_band_and_region_and_clear_of_objects() -> None:
    data = place([{"kind": "distance_band", "applies_to": ["pink_mug"], "min": 0.1, "max": 0.2},
                  {"kind": "region", "x": [None, 0.0], "y": [0.3, None]}])
    assert validate(data, CATALOG, SCENE) == []
    plan = compile_plan(data, CATALOG, SCENE)
    m = plan.subtasks[1].motion
    mug = SCENE.get("pink_mug").position
    d = math.hypot(m.point[0] - mug[0], m.point[1] - mug[1])
    assert 0.1 + INSET - 1e-9 <= d <= 0.2 - INSET + 1e-9
    assert m.point[0] <= -INSET + 1e-9 and m.point[1] >= 0.3 + INSET - 1e-9
    assert m.reference == "pink_mug" and m.offset == pytest.approx(
        (m.point[0] - mug[0], m.point[1] - mug[1], 0.0))
    # the goal is the area, not the mug's centre, and the chosen spot within its room
    chans = plan.subtasks[1].channels
    assert {"distance_band", "in_box"} <= {i.predicate for i in chans.values()}
    (spot,) = [i for i in chans.values() if i.predicate == "at_offset"]
    assert spot.kwargs["offset"] == pytest.approx(m.offset)
    # the spot's room (INSET here), never looser than the place skill's own tolerance
    place_tol = next(p.default for p in CATALOG.get("place").params if p.name == "tolerance")
    assert spot.kwargs["tolerance"] == pytest.approx(min(INSET, place_tol))
    assert check_consistency(plan, SCENE) == []


def test_a_region_on_a_goal_region_keeps_the_object_in_it() -> None:
    data = place([{"kind": "region", "x": [None, 0.24]}], obj="green_cube", reference="tray")
    plan = compile_plan(data, CATALOG, SCENE)
    sub = plan.subtasks[1]
    assert str(sub.clauses[0].formula).startswith(
        "F[0,300]((in_region.green_cube.tray >= 0) & (at_offset.green_cube.tray >= 0) & "
        "(in_box.green_cube >= 0)")
    tray = SCENE.get("tray")
    assert sub.motion.point[0] <= 0.24 - INSET + 1e-9
    assert math.dist(sub.motion.point[:2], tray.position[:2]) <= tray.geometry.inner_radius


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(lo=st.one_of(st.none(), st.floats(0.0, 0.25)), width=st.floats(0.0, 0.3),
       x=st.one_of(st.none(), st.floats(-0.3, 0.3)), y=st.one_of(st.none(), st.floats(0.15, 0.55)))
def test_choose_point_only_returns_admissible_points(lo, width, x, y) -> None:
    a = Area((Band("pink_mug", lo, None if lo is None else lo + width),),
             (Box(x_hi=x, y_lo=y),))
    r = SCENE.get("red_cube").geometry.radius
    got = choose_point(a, SCENE, SCENE.get("pink_mug").position, 0.02, r, ("red_cube",))
    if got is None:
        return
    assert a.margin(np.asarray(got), SCENE)[0] >= -1e-9
    p = SCENE.platform
    assert p.workspace_lo[0] <= got[0] <= p.workspace_hi[0]
    assert p.workspace_lo[1] <= got[1] <= p.workspace_hi[1]
    for e in SCENE.entities:
        if e.name != "red_cube":
            assert math.dist(got, e.position[:2]) >= e.geometry.radius + r - 1e-9, e.name


# --- offsets are centre to centre (found by the consistency check) --------------------------------


def consistency(data: dict[str, Any]):
    assert validate(data, CATALOG, SCENE) == []
    return check_consistency(compile_plan(data, CATALOG, SCENE), SCENE)


def test_four_cm_behind_the_bowl_overlaps_it_with_both_readings_in_the_hint() -> None:
    """Regression (issue 13): '4 cm behind the bowl' read centre to centre lands in the bowl."""
    (issue,) = consistency(place([], offset=[0, "4 cm", 0], reference="blue_bowl"))
    assert (issue.path, issue.code) == ("$.subtasks[1].params.offset", "target_overlaps_reference")
    assert "offsets are centre to centre" in issue.message
    # the bowl's radius 6 cm and the cube's half-width 2 cm
    assert "the smallest feasible distance is 0.080 m" in issue.hint
    assert "the offset is 0.120 m centre to centre" in issue.hint


def test_a_target_on_a_third_object_is_an_issue_but_wholly_on_a_support_is_not() -> None:
    # 10 cm right of the green cube is (0.07, 0.23): the blue cube at (0.09, 0.24) is in the way
    (issue,) = consistency(place([], offset=["10 cm", 0, 0], reference="green_cube"))
    assert issue.code == "target_overlaps" and "blue_cube is in the way" in issue.hint
    # beside the mug, at (-0.05, 0.50): wholly on the plate, which it may rest on
    assert consistency(place([], offset=[-0.08, 0.13, 0])) == []


def test_a_spot_an_earlier_subtask_cleared_is_free() -> None:
    data = place([], offset=["10 cm", 0, 0], reference="green_cube")
    data["subtasks"][:0] = [
        {"skill": "pick", "params": {"object": "blue_cube"}, "description": "pick blue"},
        {"skill": "place", "params": {"object": "blue_cube", "reference": "plate"},
         "description": "blue onto the plate"}]
    assert consistency(data) == []


# --- reach ------------------------------------------------------------------------------------------


def test_a_box_corner_is_not_reachable() -> None:
    reach = SCENE.platform.reach
    assert reach is not None
    corner = {"instruction": "go to the corner", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.3, 0.55, 0.1]}, "description": "corner"}]}
    issue = one(corner)
    assert (issue.path, issue.code) == ("$.subtasks[0].params", "out_of_reach")
    assert f"beyond its reach of {SCENE.platform.reach_at(0.1):.3f} m at height 0.100 m" in \
        issue.message
    unlimited = dataclasses.replace(SCENE, platform=dataclasses.replace(SCENE.platform, reach=None))
    assert validate(corner, CATALOG, unlimited) == []


# --- heights ----------------------------------------------------------------------------------------


def test_a_ceiling_below_what_the_subtask_needs() -> None:
    hover = {"instruction": "hover", "subtasks": [
        {"skill": "hover", "params": {"target": "pink_mug", "height": 0.1},
         "constraints": [{"kind": "max_height", "height": "10 cm"}], "description": "hover"}]}
    issue = one(hover)
    assert (issue.path, issue.code) == ("$.subtasks[0].constraints[0].height", "max_height_too_low")
    # the mug's top (9 cm) plus the hover height
    assert "to 0.190 m above the table" in issue.message


def test_a_lift_above_the_ceiling_is_a_contradiction() -> None:
    pick = {"instruction": "lift", "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick",
         "constraints": [{"kind": "min_lift", "height": 0.15}, {"kind": "max_height", "height": 0.12}]}]}
    issue = one(pick)
    assert issue.code == "lift_above_ceiling"
    assert "a max_height of at least 0.190 m" in issue.expected  # 15 cm + the 4 cm cube


def test_a_ceiling_the_gripper_starts_above_is_found_by_consistency() -> None:
    spec = place([])
    spec["subtasks"][0]["constraints"] = [{"kind": "max_height", "height": 0.15}]
    plan = compile_plan(spec, CATALOG, SCENE)
    issues = check_consistency(plan, SCENE)
    assert [i.code for i in issues] == ["starts_above_ceiling"]
    assert "0.280 m above the table (at home)" in issues[0].message
