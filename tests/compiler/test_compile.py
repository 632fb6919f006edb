"""Compiler: windows, anchors, provenance, channel naming, signals, and robustness end to end."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from stepstl.compiler import TASK, Plan, compile_plan
from stepstl.errors import SpecError
from stepstl.predicates import instance
from stepstl.skills import default_catalog
from stepstl.stl import TRUE, Not, parse
from stepstl.stl.robustness import robustness
from stepstl.world import Pose, RobotState, tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()
SPECS = Path(__file__).parent / "golden" / "specs"


def load(name: str) -> dict:
    return json.loads((SPECS / name).read_text())


def compiled(name: str) -> Plan:
    return compile_plan(load(name), CATALOG, SCENE)


def test_seconds_to_steps_and_anchors() -> None:
    plan = compiled("01_red_cube_left_of_mug.json")
    pick, place = plan.subtasks
    assert plan.dt == 0.02
    assert (pick.window.lo, pick.window.hi, pick.window.anchor) == (0, 300, "subtask")
    assert (place.window.lo, place.window.hi, place.window.anchor) == (250, 400, "task")
    assert str(place.formula) == (
        "F[250,400]((at_offset.red_cube.pink_mug >= 0) & (set_down.red_cube >= 0) & "
        "(released.red_cube >= 0)) & G[0,249](holding.red_cube >= 0) & "
        "G[0,400](carry_clear >= 0) & G[0,400](clear_of.red_cube.pink_mug >= 0) & "
        "G[0,400](avoid.stove >= 0)"
    )
    assert [c.kind for c in place.clauses] == ["goal", "not_before", "guard", "guard", "avoid"]
    assert [c.anchor for c in place.clauses] == [TASK] * 5
    assert place.horizon == 400


def test_provenance_points_at_words_and_paths() -> None:
    place = compiled("01_red_cube_left_of_mug.json").subtasks[1]
    goal, early, carry, guard, avoid = place.clauses
    assert (early.kind, early.source, early.words) == (
        "not_before", "$.subtasks[1].constraints[0]", "within 5 to 8 seconds")
    assert (guard.kind, guard.scope) == ("guard", "skill") == (carry.kind, carry.scope)
    assert (goal.kind, goal.source, goal.scope) == ("goal", "$.subtasks[1].constraints[0]", "skill")
    assert goal.words == "put the red cube 8 cm left of the pink mug (within 5 to 8 seconds)"
    assert (avoid.kind, avoid.source, avoid.scope, avoid.words) == (
        "avoid", "$.constraints[0]", "global", "avoiding the stove")


def test_generated_words_when_spec_has_no_text() -> None:
    data = load("01_red_cube_left_of_mug.json")
    data["constraints"][0].pop("text")
    data["subtasks"][1]["constraints"][0].pop("text")
    place = compile_plan(data, CATALOG, SCENE).subtasks[1]
    assert place.clauses[0].words.endswith("(between 5 and 8 s from task start)")
    assert place.clauses[1].words == "between 5 and 8 s"
    assert place.clauses[4].words == "avoid stove by 0 m"


def test_channels_map_to_predicate_instances() -> None:
    place = compiled("01_red_cube_left_of_mug.json").subtasks[1]
    assert dict(place.channels) == {
        "at_offset.red_cube.pink_mug": instance(
            "at_offset", subject="red_cube", reference="pink_mug", offset=(-0.08, 0, 0),
            tolerance=0.01, planar=True),
        "set_down.red_cube": instance("set_down", object="red_cube"),
        "released.red_cube": instance("released", object="red_cube"),
        "holding.red_cube": instance("holding", object="red_cube"),
        "carry_clear": instance(
            "carry_clear", entities=("green_cube", "blue_cube", "white_bowl", "blue_bowl", "plate"),
            clearance=0.01),
        "clear_of.red_cube.pink_mug": instance(
            "clear_of", subject="red_cube", entity="pink_mug", margin=0.005),
        "avoid.stove": instance("avoid", obstacle="stove", margin=0.0),
    }


def test_second_instance_of_a_predicate_gets_a_suffix() -> None:
    data = load("11_global_speed_and_deadline.json")
    data["subtasks"][1]["constraints"] = [{"kind": "speed_limit", "max_speed": 0.05}]
    place = compile_plan(data, CATALOG, SCENE).subtasks[1]
    assert place.channels["speed_below"] == instance("speed_below", limit=0.05)
    assert place.channels["speed_below.v2"] == instance("speed_below", limit=0.2)
    assert "G[0,600](speed_below.v2 >= 0)" in str(place.formula)


def test_formula_at_shifts_task_anchored_windows_only() -> None:
    pick, place = compiled("01_red_cube_left_of_mug.json").subtasks
    assert str(place.formula_at(150)) == (
        "F[100,250]((at_offset.red_cube.pink_mug >= 0) & (set_down.red_cube >= 0) & "
        "(released.red_cube >= 0)) & G[0,99](holding.red_cube >= 0) & "
        "G[0,250](carry_clear >= 0) & G[0,250](clear_of.red_cube.pink_mug >= 0) & "
        "G[0,250](avoid.stove >= 0)"
    )
    assert str(place.formula_at(300)) == (
        "F[0,100]((at_offset.red_cube.pink_mug >= 0) & (set_down.red_cube >= 0) & "
        "(released.red_cube >= 0)) & true & "
        "G[0,100](carry_clear >= 0) & G[0,100](clear_of.red_cube.pink_mug >= 0) & "
        "G[0,100](avoid.stove >= 0)"
    )
    late = place.formula_at(401)
    assert late.args == (Not(TRUE), TRUE, TRUE, TRUE, TRUE)
    assert pick.formula_at(500) == pick.formula  # subtask-anchored: unchanged
    with pytest.raises(ValueError, match="start_step must be >= 0"):
        place.formula_at(-1)


def test_not_before_keeps_the_object_held_until_the_window_opens() -> None:
    # a placement completes when it lets go: not before the window, so the object stays held
    place = compiled("10_no_sooner_no_later.json").subtasks[1]
    assert (place.window.lo, place.window.hi) == (200, 500)
    nb = place.clauses[1]
    assert nb.kind == "not_before"
    assert str(nb.formula) == "G[0,199](holding.red_cube >= 0)"
    assert nb.reading == "red_cube still held, not released, before 4 s from task start"


def test_time_window_start_forbids_an_early_arrival_of_a_reach() -> None:
    # a reach (no release) completes when it arrives: not before the window opens
    pick = compiled("12_pick_and_hold_in_window.json").subtasks[0]
    assert str(pick.clauses[1].formula) == (
        "G[0,49](!((holding.blue_cube >= 0) & (lifted.blue_cube >= 0)))")


def test_hold_for_and_subtask_anchor() -> None:
    pick = compiled("12_pick_and_hold_in_window.json").subtasks[0]
    assert str(pick.formula) == (
        "F[50,200](G[0,25]((holding.blue_cube >= 0) & (lifted.blue_cube >= 0))) & "
        "G[0,49](!((holding.blue_cube >= 0) & (lifted.blue_cube >= 0)))")
    assert pick.window.anchor == "subtask" and pick.window.hold == 25
    assert pick.executor == "mpc"  # override of the skill's default "policy"


def test_goal_position_override_replaces_spatial_goal() -> None:
    place = compiled("08_place_at_goal_position.json").subtasks[1]
    assert place.channels["goal_position.red_cube"] == instance(
        "goal_position", target=(-0.2, 0.5, 0.02), tolerance=0.015, subject="red_cube")
    assert "at_offset" not in str(place.formula)
    assert place.motion is not None and place.motion.point == (-0.2, 0.5, 0.02)


def test_place_in_goal_region_uses_in_region() -> None:
    place = compiled("07_place_mug_on_plate_then_tray.json").subtasks[1]
    assert set(place.channels) == {"in_region.green_cube.tray", "set_down.green_cube.tray",
                                   "released.green_cube", "carry_clear", "enter_from_above.tray"}
    # the second transport guard brings the object in over the tray's rim and down through
    # its opening onto the floor, where it is set down
    assert place.channels["enter_from_above.tray"] == instance(
        "enter_from_above", entity="tray", opening=0.06)
    assert place.channels["set_down.green_cube.tray"] == instance(
        "set_down", object="green_cube", support="tray", rest=0.01)


def test_safe_height_exempts_own_objects() -> None:
    stack = compiled("02_stack_three_cubes.json").subtasks[1]
    ents = stack.channels["safe_end_effector"].kwargs["entities"]
    assert "green_cube" not in ents and "blue_cube" not in ents
    assert {"red_cube", "pink_mug", "plate"} <= set(ents)
    narrowed = compiled("09_move_above_bowl_safely.json").subtasks[0]
    assert narrowed.channels["safe_end_effector"].kwargs["entities"] == ("plate", "pink_mug")


def test_safe_height_keeps_entities_the_spec_lists_even_its_own_reference() -> None:
    # regression: a listed placement reference was dropped silently, so "keep clear of the
    # mug" compiled to no clause at all
    data = load("01_red_cube_left_of_mug.json")
    data["subtasks"][1]["constraints"].append(
        {"kind": "safe_height", "applies_to": ["pink_mug"], "clearance": "3 cm"})
    place = compile_plan(data, CATALOG, SCENE).subtasks[1]
    inst = place.channels["safe_end_effector"]
    assert inst.kwargs["entities"] == ("pink_mug",) and inst.kwargs["clearance"] == 0.03
    assert "G[0,400](safe_end_effector >= 0)" in str(place.formula)


def test_deterministic() -> None:
    a = compiled("14_sort_cubes_into_bowls.json")
    b = compiled("14_sort_cubes_into_bowls.json")
    assert a == b
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_dt_override_and_rejection() -> None:
    plan = compile_plan(load("01_red_cube_left_of_mug.json"), CATALOG, SCENE, dt=0.1)
    assert str(plan.subtasks[1].formula).startswith("F[50,80](")
    with pytest.raises(SpecError, match=r"dt must be a positive number of seconds, got 0"):
        compile_plan(load("01_red_cube_left_of_mug.json"), CATALOG, SCENE, dt=0)


def test_to_dict_round_trips_formulas() -> None:
    d = compiled("04_hover_over_mug.json").to_dict()
    sub = d["subtasks"][0]
    assert parse(sub["formula"]) == compiled("04_hover_over_mug.json").subtasks[0].formula
    assert sub["window"] == {"lo": 150, "hi": 400, "anchor": "task", "lo_s": 3.0, "hi_s": 8.0,
                             "hold": 100}
    assert sub["channels"]["avoid.stove"] == {
        "predicate": "avoid", "params": {"obstacle": "stove", "margin": 0.0}}


# --- signals and robustness end to end -------------------------------------------------------


def _path(waypoints: list[tuple[float, float, float]], steps_per_leg: int) -> np.ndarray:
    out = [np.array(waypoints[0], float)]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        for k in range(1, steps_per_leg + 1):
            out.append(np.array(a) + (np.array(b) - np.array(a)) * k / steps_per_leg)
    return np.array(out)


def _place_trace(ee: np.ndarray, release_at: int, total: int, sub) -> dict[str, np.ndarray]:
    """Per-step signal samples as System 1 would build them (held object, live poses)."""
    ee = np.concatenate([ee, np.repeat(ee[-1:], total - len(ee), axis=0)])
    target = ee[release_at]
    rest = SCENE.get("red_cube").position[2]  # the cube lands on the table
    after = SCENE.with_poses({"red_cube": Pose((target[0], target[1], rest))})
    samples: dict[str, list[float]] = {name: [] for name in sub.channels}
    for t in range(total):
        held = "red_cube" if t < release_at else None
        pos = ee[t] if held else ee[t] + np.array([0.0, 0.0, 0.1 * min(1.0, (t - release_at) / 10)])
        vel = (ee[min(t + 1, total - 1)] - ee[t]) / 0.02
        state = RobotState(pos, vel, np.array(0.05 if held else 0.08), held)
        for name, value in sub.signals(state, SCENE if held else after).items():
            samples[name].append(float(value))
    return {k: np.array(v) for k, v in samples.items()}


def test_monitor_signals_satisfy_and_violate_the_place_formula() -> None:
    data = load("01_red_cube_left_of_mug.json")
    data["constraints"][0]["margin"] = 0.05  # "keeping 5 cm from the stove"
    place = compile_plan(data, CATALOG, SCENE).subtasks[1]
    rest = SCENE.get("red_cube").position
    start = (rest[0], rest[1], rest[2] + 0.03)  # where the pick leaves it: lifted
    mug = SCENE.get("pink_mug").position
    offset = place.channels["at_offset.red_cube.pink_mug"].kwargs["offset"]
    goal = (mug[0] + offset[0], mug[1] + offset[1], start[2])
    phi = place.formula_at(150)  # the pick took 3 s
    # The stove lies behind the straight line from the cube to the goal: swing out in front of it.
    around = _path([start, (-0.10, 0.18, 0.1), (goal[0], 0.25, 0.1), goal], 60)
    trace = _place_trace(around, release_at=len(around) - 1, total=300, sub=place)
    assert trace["avoid.stove"].min() > 0
    assert robustness(phi, trace) > 0
    straight = _path([start, goal], 180)  # cuts through the stove's keep-out
    trace = _place_trace(straight, release_at=len(straight) - 1, total=300, sub=place)
    assert trace["avoid.stove"].min() < 0
    assert robustness(phi, trace) == pytest.approx(trace["avoid.stove"].min())
    wrong = _path([start, (-0.10, 0.18, 0.1), (0.2, 0.2, 0.1)], 60)  # drops it elsewhere
    trace = _place_trace(wrong, release_at=len(wrong) - 1, total=300, sub=place)
    assert robustness(phi, trace) < 0


def test_torch_signals_for_mpc_have_batch_shape_and_gradients() -> None:
    torch = pytest.importorskip("torch")
    from stepstl.stl.smooth import smooth_robustness

    place = compiled("01_red_cube_left_of_mug.json").subtasks[1]
    pos = torch.tensor(np.tile(SCENE.get("red_cube").position, (4, 50, 1)), dtype=torch.float64,
                       requires_grad=True)
    state = RobotState(pos, torch.zeros(4, 50, 3, dtype=torch.float64),
                       torch.full((4, 50), 0.05, dtype=torch.float64), held="red_cube")
    z = place.signals(state, SCENE)
    assert set(z) == set(place.channels)
    assert all(tuple(v.shape) == (4, 50) for v in z.values())
    rho = smooth_robustness(place.formula_at(250), z, beta=50.0)
    assert tuple(rho.shape) == (4,)
    rho.sum().backward()
    assert pos.grad is not None and float(pos.grad.abs().sum()) > 0


def test_invalid_spec_is_not_compiled() -> None:
    data = copy.deepcopy(load("01_red_cube_left_of_mug.json"))
    data["subtasks"][1]["params"]["reference"] = "pink_cup"
    with pytest.raises(SpecError, match=r"there is no entity named 'pink_cup'"):
        compile_plan(data, CATALOG, SCENE)


def test_clause_readings_paraphrase_the_formula() -> None:
    place = compiled("01_red_cube_left_of_mug.json").subtasks[1]
    assert [c.reading for c in place.clauses] == [
        "at some time in 5..8 s from task start: red_cube at pink_mug + (-0.08, 0, 0) m and "
        "red_cube set down on the table and red_cube released",
        "red_cube still held, not released, before 5 s from task start",
        "throughout 0..8 s from task start: the carried object passes beside or above the "
        "other objects",
        "throughout 0..8 s from task start: red_cube clear of pink_mug",
        ("throughout 0..8 s from task start: the tool point at least 0.112 m from stove's "
         "centre = its radius 0.050 + the gripper's footprint 0.062 + the distance asked "
         "0 m (the footprints are what the geometry adds; the MPC plans with its own small "
         "safety margin on top, which is not checked)"),
    ]


def test_place_beside_a_reference_guards_it_but_not_a_place_onto_it() -> None:
    beside = compiled("01_red_cube_left_of_mug.json").subtasks[1]
    guard = [c for c in beside.clauses if "clear_of" in str(c.formula)]
    assert len(guard) == 1 and guard[0].kind == "guard"
    inst = beside.channels["clear_of.red_cube.pink_mug"]
    # 8 cm from the mug's centre, the cube's footprint (2.83 cm) and the mug's (4 cm) leave 1.2 cm
    assert inst.kwargs["margin"] == 0.005
    onto = {"instruction": "put the red cube on the plate", "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick"},
        {"skill": "place", "params": {"object": "red_cube", "reference": "plate"},
         "description": "place on the plate"}]}
    assert "clear_of" not in str(compile_plan(onto, CATALOG, SCENE).subtasks[1].formula)
    near = {"instruction": "put the red cube 6.5 cm left of the mug", "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick"},
        {"skill": "place", "params": {"object": "red_cube", "reference": "pink_mug",
                                      "offset": [-0.065, 0, 0]}, "description": "beside"}]}
    # 6.5 cm leaves no room between the footprints (circumscribed): no guard to contradict the
    # goal (yet the half-widths, 2 + 4 cm, do not overlap: a valid spec)
    assert "clear_of" not in str(compile_plan(near, CATALOG, SCENE).subtasks[1].formula)
