"""Targeted repair from STL feedback: each feedback kind gets its one change, nothing else moves."""

from __future__ import annotations

import math

import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import ReplanError
from stepstl.planner import PlanRequest, RecallContext, make_planner
from stepstl.planner.repair import SAFETY, repair
from stepstl.runtime.records import Feedback, Reason
from stepstl.skills import default_catalog
from stepstl.spec import TaskSpec, validate
from stepstl.world import Pose, tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()

LOCAL_SAFE = TaskSpec.model_validate({
    "instruction": "put the blue cube on the plate, keeping 5 cm above the other objects, "
                   "then go home",
    "subtasks": [
        {"skill": "pick", "params": {"object": "blue_cube"}, "description": "pick up the blue cube"},
        {"skill": "place", "params": {"object": "blue_cube", "reference": "plate"},
         "description": "put the blue cube on the plate",
         "constraints": [{"kind": "safe_height", "clearance": "5 cm", "text": "keeping 5 cm above"}]},
        {"skill": "go_home", "description": "go home"},
    ],
})
GLOBAL_SAFE = LOCAL_SAFE.model_copy(update={
    "subtasks": [s.model_copy(update={"constraints": []}) for s in LOCAL_SAFE.subtasks],
    "constraints": [LOCAL_SAFE.subtasks[1].constraints[0]],
})
SEED = TaskSpec.model_validate({
    "instruction": "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug, avoiding "
                   "the stove.",
    "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick up the red cube"},
        {"skill": "place", "params": {"object": "red_cube", "reference": "pink_mug",
                                      "offset": ["-8 cm", 0, 0]},
         "constraints": [{"kind": "time_window", "start": 5, "end": 8}],
         "description": "put the red cube 8 cm left of the pink mug"},
    ],
    "constraints": [{"kind": "avoid", "applies_to": ["stove"], "text": "avoiding the stove"}],
})


def feedback(spec: TaskSpec, subtask: int, kind: str, *, margin: float = -0.004, step: int = 80,
             ee=(0.0, 0.3, 0.2), held: str | None = None, reason: Reason = Reason.VIOLATION,
             scene=SCENE, signals=None) -> Feedback:
    """Feedback for the clause of ``kind`` in ``subtask`` of the plan compiled from ``spec``."""
    sub = compile_plan(spec, CATALOG, SCENE).subtasks[subtask]
    idx = next(i for i, c in enumerate(sub.clauses) if c.kind == kind)
    return Feedback(reason=reason, subtask=subtask, description=sub.description,
                    constraint=sub.clauses[idx], label=f"{idx}.{kind}", rho_lo=margin,
                    rho_hi=margin, margin=margin, threshold=0.0, step=step, local_step=step - 60,
                    signals=signals or {}, robot={"ee_position": list(ee), "ee_velocity": [0, 0, 0],
                                                  "gripper_width": 0.04, "held": held},
                    scene=scene)


def request(spec: TaskSpec, fb: Feedback, completed: int) -> PlanRequest:
    return PlanRequest(spec.instruction, fb.scene,
                       recall=RecallContext(previous=spec, completed=completed, feedback=fb))


def test_local_safe_height_clearance_is_raised_by_the_violated_margin_plus_safety() -> None:
    # beside nothing (far from every entity): no recovery move, only the clearance changes
    fb = feedback(LOCAL_SAFE, 1, "safe_height", margin=-0.004, ee=(0.3, 0.15, 0.25),
                  held="blue_cube")
    out = repair(request(LOCAL_SAFE, fb, completed=1))
    assert [s.skill for s in out.subtasks] == ["place", "go_home"]  # the pick is done
    assert out.subtasks[0].constraints[0].clearance == pytest.approx(0.05 + 0.004 + SAFETY)
    assert out.subtasks[0].params == LOCAL_SAFE.subtasks[1].params  # nothing else moved
    assert out.subtasks[1] == LOCAL_SAFE.subtasks[2]
    (rev,) = out.revisions
    assert rev.path == "$.subtasks[0].constraints[0].clearance"
    assert (rev.old, rev.new) == (pytest.approx(0.05), pytest.approx(0.074))
    assert "margin -0.004" in rev.reason and "step 80" in rev.reason
    assert validate(out, CATALOG, SCENE) == []


def test_gripper_inside_the_zone_rises_first() -> None:
    mug = SCENE.get("pink_mug")
    ee = (mug.position[0] + 0.05, mug.position[1], 0.12)  # over the mug's zone, too low
    fb = feedback(LOCAL_SAFE, 1, "safe_height", margin=-0.002, ee=ee, held="blue_cube")
    out = repair(request(LOCAL_SAFE, fb, completed=1))
    assert [s.skill for s in out.subtasks] == ["move_to", "place", "go_home"]
    rise = out.subtasks[0]
    x, y, z = rise.params["point"]
    assert (x, y) == pytest.approx(ee[:2], abs=1e-4)
    clearance = out.subtasks[1].constraints[0].clearance
    cube = SCENE.get("blue_cube").geometry.height
    # above the mug's top by the new clearance, with the carried cube's bottom below the tool:
    # its lower half, held at most the fingertips' depth under the tool point
    below = cube / 2 + SCENE.platform.finger_depth
    assert z == pytest.approx(mug.top + clearance + below + 0.01, abs=1e-4)
    assert rise.constraints == []
    assert [r.path for r in out.revisions] == ["$.subtasks[0]",
                                               "$.subtasks[1].constraints[0].clearance"]


def test_a_global_constraint_is_made_local_around_the_recovery_move() -> None:
    mug = SCENE.get("pink_mug")
    fb = feedback(GLOBAL_SAFE, 1, "safe_height", ee=(mug.position[0], mug.position[1] - 0.05, 0.1),
                  held="blue_cube")
    out = repair(request(GLOBAL_SAFE, fb, completed=1))
    assert out.constraints == []
    assert [s.skill for s in out.subtasks] == ["move_to", "place", "go_home"]
    assert out.subtasks[0].constraints == []
    for sub in out.subtasks[1:]:
        assert [c.kind for c in sub.constraints] == ["safe_height"]
        assert sub.constraints[0].clearance == pytest.approx(0.05 + 0.004 + SAFETY)
    assert validate(out, CATALOG, SCENE) == []


def test_avoid_violation_backs_out_and_widens_the_margin() -> None:
    stove = SCENE.get("stove")
    ee = (stove.position[0] + 0.12, stove.position[1], 0.05)
    fb = feedback(SEED, 1, "avoid", margin=-0.03, ee=ee, held="red_cube", step=120,
                  signals={"avoid.stove": -0.03})
    out = repair(request(SEED, fb, completed=1))
    assert [s.skill for s in out.subtasks] == ["move_to", "place"]
    back = out.subtasks[0].params["point"]
    margin = out.subtasks[1].constraints[-1].margin
    assert margin == pytest.approx(0.0 + 0.03 + SAFETY)  # the default avoid asks no distance
    r = stove.geometry.radius + SCENE.platform.ee_radius + margin
    assert math.hypot(back[0] - stove.position[0], back[1] - stove.position[1]) > r
    assert back[1] == pytest.approx(stove.position[1], abs=1e-4)  # straight out, same side
    # the time window is the user's and stays exactly as written
    assert out.subtasks[1].constraints[0] == SEED.subtasks[1].constraints[0]


def test_a_dropped_object_is_picked_again_before_the_retry() -> None:
    fb = feedback(SEED, 1, "goal", margin=-0.05, reason=Reason.TIMEOUT, held=None, step=150,
                  ee=(-0.2, 0.2, 0.1))
    out = repair(request(SEED, fb, completed=1))
    assert [(s.skill, s.params.get("object")) for s in out.subtasks] == [
        ("pick", "red_cube"), ("place", "red_cube")]
    assert out.revisions[-1].path == "$.subtasks[1]"  # the retried place, after the new pick
    assert "not in the gripper" in out.revisions[0].reason


def test_a_placement_the_failure_undid_is_redone_first() -> None:
    spec = TaskSpec.model_validate({
        "instruction": "stack green on blue, then red on green",
        "subtasks": [
            {"skill": "pick", "params": {"object": "green_cube"}, "description": "pick green"},
            {"skill": "stack", "params": {"object": "green_cube", "base": "blue_cube"},
             "description": "green on blue"},
            {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick red"},
            {"skill": "stack", "params": {"object": "red_cube", "base": "green_cube"},
             "description": "red on green",
             "constraints": [{"kind": "safe_height", "clearance": 0.01}]},
        ],
    })
    blue = SCENE.get("blue_cube").position
    # the snapshot: green knocked off blue onto the table beside it
    knocked = SCENE.with_poses({"green_cube": Pose((blue[0] - 0.06, blue[1] + 0.02, 0.02))})
    fb = feedback(spec, 3, "safe_height", margin=-0.01, ee=(-0.28, 0.52, 0.25), held="red_cube",
                  scene=knocked)
    out = repair(PlanRequest(spec.instruction, knocked, recall=RecallContext(
        previous=spec, completed=3, feedback=fb)))
    # the red cube in the hand goes down on a free spot, green goes back on blue, red is
    # picked again and stacked with the raised clearance
    assert [(s.skill, s.params.get("object")) for s in out.subtasks] == [
        ("place", "red_cube"), ("pick", "green_cube"), ("stack", "green_cube"),
        ("pick", "red_cube"), ("stack", "red_cube")]
    spot = out.subtasks[0].constraints[0].point
    for e in knocked.entities:
        if e.name != "red_cube":
            assert math.hypot(spot[0] - e.position[0], spot[1] - e.position[1]) > e.geometry.radius
    assert out.subtasks[4].constraints[0].clearance == pytest.approx(0.01 + 0.01 + SAFETY)
    assert any("no longer holds" in r.reason for r in out.revisions)
    assert validate(out, CATALOG, knocked) == []


def test_a_task_window_already_over_is_not_silently_moved() -> None:
    fb = feedback(SEED, 1, "goal", reason=Reason.TIMEOUT, step=450, held="red_cube")
    with pytest.raises(ReplanError, match=r"after its task-anchored time_window ended at 8 s"):
        repair(request(SEED, fb, completed=1))


def test_completion_recall_continues_unchanged_and_the_rules_planner_delegates() -> None:
    fb = feedback(SEED, 0, "goal", reason=Reason.COMPLETED, margin=0.01, held="red_cube")
    out = repair(request(SEED, fb, completed=1))
    assert out.subtasks == SEED.subtasks[1:] and out.revisions == []
    violated = feedback(LOCAL_SAFE, 1, "safe_height", ee=(0.3, 0.15, 0.25), held="blue_cube")
    req = request(LOCAL_SAFE, violated, completed=1)
    assert make_planner("rules").plan(req) == repair(req)


# --- recovery moves stay inside the workspace and the arm's reach ---------------------------------


def test_a_rise_over_the_far_plate_is_clipped_and_pulled_in_and_says_so() -> None:
    plate = SCENE.get("plate")
    ee = (plate.position[0], plate.position[1], 0.05)  # over the plate, 0.51 m from the base
    fb = feedback(LOCAL_SAFE, 1, "safe_height", margin=-0.2, ee=ee, held="blue_cube")
    out = repair(request(LOCAL_SAFE, fb, completed=1))
    rise = out.subtasks[0]
    point = tuple(rise.params["point"])
    p = SCENE.platform
    assert p.contains(point) and p.reaches(point)
    # the wanted rise (0.33 m) is above the box: clipped to its top, where the reach is 0.435 m
    assert point[2] == pytest.approx(p.workspace_hi[2])
    assert math.hypot(point[0], point[1]) == pytest.approx(p.reach_at(0.3) - 0.005, abs=1e-3)
    assert "clipped into the workspace" in rise.description
    assert "pulled in to the arm's reach (0.435 m at 0.300 m)" in rise.description
    assert rise.description in out.revisions[0].reason
    assert validate(out, CATALOG, SCENE) == []


def test_backing_out_at_the_workspace_edge_goes_around_and_says_so() -> None:
    stove = SCENE.get("stove")
    ee = (stove.position[0] - 0.07, stove.position[1], 0.05)  # straight out is left of x = -0.3
    fb = feedback(SEED, 1, "avoid", margin=-0.03, ee=ee, held="red_cube", step=120,
                  signals={"avoid.stove": -0.03})
    out = repair(request(SEED, fb, completed=1))
    back = tuple(out.subtasks[0].params["point"])
    assert SCENE.platform.contains(back) and SCENE.platform.reaches(back)
    margin = out.subtasks[1].constraints[-1].margin
    r = stove.geometry.radius + SCENE.platform.ee_radius + margin
    assert math.hypot(back[0] - stove.position[0], back[1] - stove.position[1]) > r
    assert "straight out would leave the workspace" in out.subtasks[0].description
    assert "straight out would leave the workspace" in out.revisions[0].reason


def test_a_guard_grazed_by_a_hair_is_retried_after_a_rise() -> None:
    ee = (0.1, 0.3, 0.08)
    fb = feedback(LOCAL_SAFE, 1, "guard", margin=-0.0002, ee=ee, held="blue_cube")
    out = repair(request(LOCAL_SAFE, fb, completed=1))
    assert [s.skill for s in out.subtasks] == ["move_to", "place", "go_home"]
    x, y, z = out.subtasks[0].params["point"]
    assert (x, y) == pytest.approx(ee[:2]) and z == pytest.approx(ee[2] + 0.03)
    assert out.subtasks[1] == LOCAL_SAFE.subtasks[1]  # the place itself is retried unchanged
    assert any("would start violated" in r.reason for r in out.revisions)
    assert validate(out, CATALOG, SCENE) == []
    # a deep guard violation is no graze: retried without the rise
    deep = repair(request(LOCAL_SAFE, feedback(LOCAL_SAFE, 1, "guard", margin=-0.02, ee=ee,
                                               held="blue_cube"), completed=1))
    assert [s.skill for s in deep.subtasks] == ["place", "go_home"]
