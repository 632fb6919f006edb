"""MpcExecutor's discrete decisions: when the gripper lets go, and the vertical departure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from stepstl.compiler import compile_plan
from stepstl.runtime import MpcExecutor
from stepstl.runtime.executors import release_from
from stepstl.skills import default_catalog
from stepstl.world import RobotState, tabletop_scene

SCENE = tabletop_scene()
SPECS = Path(__file__).parents[1] / "compiler" / "golden" / "specs"
OPEN = SCENE.platform.gripper_max_width


def plan(name: str):
    return compile_plan(json.loads((SPECS / name).read_text()), default_catalog(), SCENE)


def held_at(point, width: float = 0.0) -> RobotState:
    return RobotState(np.array(point, float), np.zeros(3), np.array(width), held="red_cube")


def test_release_waits_for_a_task_anchored_window_to_open() -> None:
    # "within 5 to 8 seconds, put the red cube 8 cm left of the pink mug": the place subtask
    # starts at task step 80, so on its own clock the window opens at step 250 - 80 = 170
    place = plan("01_red_cube_left_of_mug.json").subtasks[1]
    formula = place.formula_at(80)
    assert release_from(formula, place) == 170
    assert release_from(place.formula_at(300), place) == 0  # the window is open already
    ex = MpcExecutor()
    ex.start(place, formula, {})
    mug = SCENE.get("pink_mug").position
    half = 0.5 * SCENE.get("red_cube").geometry.height
    # at the target, the cube's bottom 5 mm above the table: everything but the time holds
    state = held_at((mug[0] - 0.08, mug[1], SCENE.platform.table_height + half + 0.005))
    assert ex._gripper_width(SCENE, state, place, 0.0, step=169) == 0.0
    assert ex._gripper_width(SCENE, state, place, 0.0, step=170) == OPEN


def test_release_waits_until_the_object_is_down_near_its_support() -> None:
    place = plan("01_red_cube_left_of_mug.json").subtasks[1]
    ex = MpcExecutor()
    ex.start(place, place.formula_at(300), {})
    mug = SCENE.get("pink_mug").position
    half = 0.5 * SCENE.get("red_cube").geometry.height
    high = held_at((mug[0] - 0.08, mug[1], SCENE.platform.table_height + half + 0.06))
    assert ex._gripper_width(SCENE, high, place, 0.0, step=0) == 0.0  # 6 cm up: no drop
    low = held_at((mug[0] - 0.08, mug[1], SCENE.platform.table_height + half + 0.008))
    assert ex._gripper_width(SCENE, low, place, 0.0, step=1) == OPEN


def test_departure_rises_straight_up_from_what_was_let_go_then_ends() -> None:
    pick = plan("14_sort_cubes_into_bowls.json").subtasks[2]  # pick up the blue cube
    ex = MpcExecutor()
    ex.start(pick, pick.formula, {})
    cube = SCENE.get("red_cube")
    # the open gripper around the red cube just set down: the fingertips are below its top
    low = RobotState(np.array(cube.position, float) + [0, 0, 0.01], np.zeros(3),
                     np.array(OPEN))
    assert ex._departure(SCENE, low) == pytest.approx(ex.SPEED_FRACTION * ex.config.v_max)
    clear = np.array(cube.position, float) + [0, 0, SCENE.platform.finger_depth
                                               + 0.5 * cube.geometry.height + 0.02]
    assert ex._departure(SCENE, RobotState(clear, np.zeros(3), np.array(OPEN))) is None
    # once done, it does not start again in the subtask
    assert ex._departure(SCENE, low) is None


def test_no_departure_while_holding_or_from_high_up() -> None:
    pick = plan("14_sort_cubes_into_bowls.json").subtasks[2]
    ex = MpcExecutor()
    ex.start(pick, pick.formula, {})
    assert ex._departure(SCENE, held_at(SCENE.get("red_cube").position)) is None
    ex.start(pick, pick.formula, {})
    home = RobotState(np.array(SCENE.platform.home, float), np.zeros(3), np.array(OPEN))
    assert ex._departure(SCENE, home) is None


def test_pick_turns_the_jaws_away_from_a_neighbour_on_their_axis() -> None:
    pick = plan("14_sort_cubes_into_bowls.json").subtasks[0]  # pick up the red cube
    Pose = type(SCENE.get("red_cube").pose)
    yaw = 0.3
    period = np.pi / 2
    ex = MpcExecutor()
    ex.start(pick, pick.formula, {})
    # open space (the mug 7 cm behind, the green cube moved away): the face-aligned yaw
    # nearest the tool's (home yaw 0)
    red = Pose((0.0, 0.30, 0.02), yaw)
    alone = SCENE.with_poses({"red_cube": red, "green_cube": Pose((-0.2, 0.45, 0.02))})
    assert ex._jaw_turns(alone, "red_cube", yaw, period) == 0
    # a cube 6 cm along that jaw axis: the open fingers (5.2 cm out) would land on it
    crowded = alone.with_poses({"green_cube": Pose((0.06 * np.cos(yaw), 0.30 + 0.06 * np.sin(yaw),
                                                    0.02))})
    assert ex._jaw_turns(crowded, "red_cube", yaw, period) == -1  # -90 degrees: the nearer way


def test_a_carry_stalled_behind_the_reference_detours_round_it() -> None:
    # the cube carried from the right toward "8 cm left of the mug", pressed on the mug's
    # clear_of boundary: after STALL_STEPS without progress the executor goes round the mug
    place = plan("01_red_cube_left_of_mug.json").subtasks[1]
    ex = MpcExecutor()
    ex.start(place, place.formula_at(300), {})
    mug = np.asarray(SCENE.get("pink_mug").position, float)
    gap = SCENE.get("pink_mug").geometry.radius + SCENE.get("red_cube").geometry.radius + 0.004
    x = mug + [gap, 0.0, 0.03]
    state = held_at(x)
    steps = [ex._detour(SCENE, state, place, x) for _ in range(ex.STALL_STEPS + 1)]
    assert all(v is None for v in steps[:-1])
    v = steps[-1]
    # round the mug: along y (easing outward, in +x, this close to its boundary), not into it
    assert v is not None and v[0] > 0 and abs(v[1]) >= 2 * v[0] - 1e-9
    assert np.linalg.norm(v) == pytest.approx(ex.DETOUR_SPEED * ex.config.v_max)
    # it goes on while the straight line to the target still crosses the mug ...
    assert np.allclose(ex._detour(SCENE, state, place, x), v)
    # ... and ends once the line passes clear of it: the MPC has the arm again
    side = mug + [-0.07, 0.1, 0.03]  # behind the mug, the target (8 cm left) in a straight line
    assert ex._detour(SCENE, held_at(side), place, side) is None


def test_no_detour_while_the_carry_makes_progress() -> None:
    place = plan("01_red_cube_left_of_mug.json").subtasks[1]
    ex = MpcExecutor()
    ex.start(place, place.formula_at(300), {})
    mug = np.asarray(SCENE.get("pink_mug").position, float)
    for k in range(60):
        x = mug + [0.25 - 0.004 * k, -0.1, 0.03]  # 4 mm a step toward the target
        assert ex._detour(SCENE, held_at(x), place, x) is None
