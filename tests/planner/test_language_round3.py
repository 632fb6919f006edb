"""Issue 13, round 3: the plan-wide timing check, "at t=3", bare gripper moves, hand-overs, rows
and swaps (conventions: docs/semantics.md, "What the offline formalizer reads")."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.errors import FormalizationError, PlannerError
from stepstl.planner import PlanRequest
from stepstl.planner.rules import RuleBasedPlanner
from stepstl.planner.rules.timeline import check_timeline, earliest_end
from stepstl.skills import DEFAULT_CATALOG
from stepstl.spec import validate
from stepstl.world import tabletop_scene

SCENE = tabletop_scene()
PLANNER = RuleBasedPlanner()


def plan(text: str, scene=SCENE):
    return PLANNER.plan(PlanRequest(text, scene))


def _sub(skill, *cons, **params):
    return {"skill": skill, "params": params, "constraints": list(cons), "description": skill}


@pytest.mark.parametrize("text", [
    "Wait 4 s and then put the red cube in the tray within 3 s.",
    "Put the red cube in the tray between 5 and 8 s, then put the blue cube on the plate by 4 s.",
    "Put the red cube on the plate and hold it there for 5 s, then put the blue cube in the tray "
    "within 4 s.",
])
def test_windows_that_cannot_be_met_in_order_are_refused(text):
    with pytest.raises(PlannerError, match="cannot all be met in order"):
        plan(text)


def test_waits_longer_than_the_episode_together_are_refused_though_each_fits():
    with pytest.raises(PlannerError, match="episode length"):
        plan("Wait 300 seconds, then wait 301 seconds.")
    spec = plan("Wait 300 seconds, then wait 299 seconds.")
    assert [s.skill for s in spec.subtasks] == ["wait", "wait"]


def test_earliest_end_against_a_hand_count():
    drafts = [_sub("wait", duration=2.0),
              _sub("place", {"kind": "time_window", "start": 5.0, "end": 8.0}),
              _sub("place", {"kind": "hold_for", "duration": 3.0}),
              _sub("place", {"kind": "deadline", "by": 8.0})]
    assert earliest_end(drafts) == [(0.0, 2.0), (5.0, 5.0), (5.0, 8.0), (8.0, 8.0)]
    check_timeline(drafts, 600.0)  # 8 s deadline met exactly: fine
    drafts[-1]["constraints"][0]["by"] = 7.9
    with pytest.raises(PlannerError, match="ends at 7.9 s"):
        check_timeline(drafts, 600.0)


@given(st.lists(st.floats(0.1, 100.0), min_size=1, max_size=6))
def test_waits_alone_end_at_their_sum(ds):
    ends = earliest_end([_sub("wait", duration=d) for d in ds])
    assert ends[-1][1] == pytest.approx(math.fsum(ds))


@pytest.mark.parametrize("text, start, end", [
    ("Put the red cube in the tray at t=3.", 2.5, 3.5),
    ("Put the red cube in the tray at 4 seconds.", 3.5, 4.5),
    ("Put the red cube in the tray at t = 0.2 s.", 0.0, 0.7),
])
def test_at_a_time_is_a_one_second_window_around_it(text, start, end):
    c = plan(text).subtasks[1].constraints[0]
    assert (c.kind, c.start, c.end) == ("time_window", pytest.approx(start), pytest.approx(end))


def test_a_bare_gripper_move_goes_from_where_the_tool_is():
    spec = plan("Move the gripper 10 cm down, then move the gripper 5 cm to the left, then go home.")
    home = SCENE.platform.home
    pts = [s.params.get("point") for s in spec.subtasks]
    assert pts[0] == pytest.approx([home[0], home[1], home[2] - 0.1])
    assert pts[1] == pytest.approx([home[0] - 0.05, home[1], home[2] - 0.1])
    assert spec.subtasks[-1].skill == "go_home"
    assert validate(spec, DEFAULT_CATALOG, SCENE) == []


def test_a_bare_gripper_move_after_a_place_is_refused_and_one_out_of_the_workspace_too():
    with pytest.raises(FormalizationError, match="does not fix where the gripper is"):
        plan("Put the red cube in the tray, then move the gripper 5 cm down.")
    with pytest.raises(PlannerError, match="outside the workspace"):
        plan("Raise the gripper by 10 cm.")


@pytest.mark.parametrize("text", ["Hand me the red cube.", "Hand over the red cube, please.",
                                  "Give the red cube to me."])
def test_hand_over_holds_the_object_at_the_hand_over_pose(text):
    spec = plan(text)
    assert [s.skill for s in spec.subtasks] == ["pick", "move_to"]
    assert spec.subtasks[1].params["point"] == pytest.approx([0.0, 0.45, 0.20])
    assert validate(spec, DEFAULT_CATALOG, SCENE) == []


def test_a_row_goes_left_to_right_from_the_leftmost_at_the_next_to_distance():
    spec = plan("Arrange the cubes in a row.")
    places = [s for s in spec.subtasks if s.skill == "place"]
    assert [(p.params["object"], p.params["reference"]) for p in places] == [
        ("green_cube", "red_cube"), ("blue_cube", "green_cube")]
    r = SCENE.get("red_cube").geometry.radius
    for p in places:
        assert p.params["offset"] == pytest.approx([2 * r + 0.03, 0.0, 0.0])
    assert validate(spec, DEFAULT_CATALOG, SCENE) == []


def _target(spec, k, scene):
    p = spec.subtasks[k].params
    ref = scene.get(p["reference"]).position
    off = p.get("offset") or [0.0, 0.0, 0.0]
    return ref[0] + off[0], ref[1] + off[1]


def test_swap_parks_the_first_object_then_exchanges_the_positions():
    spec = plan("Swap the red and blue cubes.")
    assert [(s.skill, s.params["object"]) for s in spec.subtasks] == [
        ("pick", "red_cube"), ("place", "red_cube"), ("pick", "blue_cube"),
        ("place", "blue_cube"), ("pick", "red_cube"), ("place", "red_cube")]
    red, blue = SCENE.get("red_cube").position, SCENE.get("blue_cube").position
    assert _target(spec, 3, SCENE) == pytest.approx(red[:2])
    assert _target(spec, 5, SCENE) == pytest.approx(blue[:2])
    assert validate(spec, DEFAULT_CATALOG, SCENE) == []


@settings(max_examples=15, deadline=None)
@given(st.floats(-0.25, 0.25), st.floats(0.2, 0.5), st.floats(-0.25, 0.25), st.floats(0.2, 0.5))
def test_a_swap_parks_on_a_free_spot_in_the_workspace(x1, y1, x2, y2):
    from stepstl.planner.lexicon import Context, Vocabulary
    from stepstl.planner.rules.grounding import Builder
    from stepstl.planner.rules.state import State

    poses = {e.name: e.position for e in SCENE.entities}
    poses["red_cube"] = (x1, y1, 0.02)
    poses["blue_cube"] = (x2, y2, 0.02)
    b = Builder(PlanRequest("swap", SCENE), Vocabulary.of(SCENE))
    stt = State([], None, poses, Context())
    try:
        x, y = b.free_spot(stt, "red_cube", [poses["red_cube"][:2], poses["blue_cube"][:2]])
    except PlannerError:
        return
    p = SCENE.platform
    r = SCENE.get("red_cube").geometry.radius
    assert p.workspace_lo[0] + r <= x <= p.workspace_hi[0] - r
    assert p.workspace_lo[1] + r <= y <= p.workspace_hi[1] - r
    for e in SCENE.entities:
        if e.name != "red_cube":
            assert math.dist((x, y), poses[e.name][:2]) >= e.geometry.radius + r + 0.02 - 1e-9
    assert math.dist((x, y), (x1, y1)) >= 2 * r + 0.02 - 1e-9


@pytest.mark.parametrize("text, words", [
    ("Move the red cube 5 cm up.", "5 cm up"),
    ("Put the red cube 5 cm lower.", "5 cm lower"),
])
def test_a_vertical_move_of_an_object_is_refused_not_planned_in_place(text, words):
    with pytest.raises(FormalizationError) as info:
        plan(text)
    assert words in info.value.unmapped


def test_pass_over_an_entity_is_not_a_hand_over():
    with pytest.raises(FormalizationError):
        plan("Pass the red cube over the stove.")


@pytest.mark.parametrize("text", [
    "Put the red cube on the plate, then within 8 s put the blue cube in the tray.",
    "Put the red cube on the plate and then, within 8 s, put the blue cube in the tray.",
])
def test_a_time_phrase_that_opens_the_next_clause_belongs_to_it(text):
    spec = plan(text)
    assert [c.kind for c in spec.subtasks[1].constraints] == []
    assert [c.kind for c in spec.subtasks[3].constraints] == ["deadline"]


# --- round 4 (issue 13): notebook notation, terse orders, no loop on "let us" ---------------


def test_notebook_notation_reads_as_words() -> None:
    from stepstl.planner.rules.tokens import notation, tokenize

    def words(text: str) -> list[str]:
        return [t.word for t in notation(tokenize(text))]

    assert words("Step 1: red cube -> tray.") == ["red", "cube", "to", "tray", "."]
    assert words("1) wait 2 s; 2) go home") == ["wait", "2", "s", ";", "go", "home"]
    assert words("put it there, t < 8 s") == ["put", "it", "there", ",", "by", "8", "s"]
    assert words("cube to tray (deadline 6 s)") == ["cube", "to", "tray", "by", "6", "s"]
    assert words("Task: go home. Trial 3: wait 1 s") == ["go", "home", ".", "wait", "1", "s"]


def test_a_let_us_clause_is_refused_quickly_not_looped_on() -> None:
    import time

    from stepstl.planner.rules import draft

    t0 = time.perf_counter()
    with pytest.raises(FormalizationError) as exc:
        draft(PlanRequest("Let us tidy up the table: put the red cube in the tray.", SCENE))
    assert time.perf_counter() - t0 < 5.0  # it never returned before the fix
    assert "Let us tidy up the table" in str(exc.value)
