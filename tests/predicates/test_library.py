"""Predicate library: numpy == torch, torch gradients == finite differences, semantics."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from stepstl.errors import PredicateError, RegistryError, UnknownEntityError
from stepstl.predicates import REGISTRY, evaluate_channels, get_predicate, instance
from stepstl.predicates.library import grasp_point
from stepstl.world import Pose, RobotState, tabletop_scene

torch = pytest.importorskip("torch")

SCENE = tabletop_scene()

# One instance per predicate, chosen so the state below is away from kinks (min/max/abs ties).
INSTANCES = {
    "goal_position": instance("goal_position", target=(0.05, 0.45, 0.12), tolerance=0.02),
    "at_offset": instance("at_offset", subject="red_cube", reference="pink_mug",
                          offset=(-0.08, 0.0, 0.0)),
    "in_region": instance("in_region", subject="red_cube", region="tray", margin=0.01),
    "avoid": instance("avoid", obstacle="stove", margin=0.05),
    "carry_clear": instance("carry_clear", entities=("pink_mug", "plate"), clearance=0.01),
    "lifted": instance("lifted", object="red_cube", height=0.02),
    "clear_of": instance("clear_of", subject="red_cube", entity="pink_mug", margin=0.005),
    "holding": instance("holding", object="green_cube"),
    "released": instance("released", object="green_cube"),
    "above": instance("above", subject="red_cube", reference="blue_cube", clearance=0.01),
    "on_top_of": instance("on_top_of", subject="red_cube", reference="blue_cube"),
    "safe_end_effector": instance("safe_end_effector", entities=("plate", "blue_bowl"),
                                  clearance=0.05),
    "gripper_open": instance("gripper_open", min_width=0.07),
    "speed_below": instance("speed_below", limit=0.2),
    "hold_still": instance("hold_still", tolerance=0.01),
    "below_height": instance("below_height", height=0.15),
    "raised": instance("raised", object="red_cube", height=0.08, surface=0.0),
    "distance_band": instance("distance_band", subject="red_cube", entity="pink_mug", lo=0.1,
                              hi=0.2),
    "in_box": instance("in_box", subject="red_cube", x_lo=-0.1, x_hi=0.1, y_lo=None, y_hi=0.4),
    "set_down": instance("set_down", object="red_cube", support="white_bowl", rest=0.005,
                         height=0.9),
    "enter_from_above": instance("enter_from_above", entity="white_bowl", opening=0.065),
}


def _states(batch: tuple[int, ...], seed: int = 0) -> tuple[RobotState, RobotState]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform([-0.3, 0.2, 0.05], [0.3, 0.7, 0.35], size=batch + (3,))
    vel = rng.uniform(-0.3, 0.3, size=batch + (3,))
    width = rng.uniform(0.0, 0.08, size=batch)
    np_state = RobotState(pos, vel, width, held="red_cube")
    t_state = RobotState(
        torch.tensor(pos, dtype=torch.float64, requires_grad=True),
        torch.tensor(vel, dtype=torch.float64, requires_grad=True),
        torch.tensor(width, dtype=torch.float64, requires_grad=True),
        held="red_cube",
    )
    return np_state, t_state


def test_every_registered_predicate_is_tested() -> None:
    assert set(INSTANCES) == set(REGISTRY)
    assert len(REGISTRY) >= 12


def test_import_does_not_load_torch() -> None:
    code = "import sys, stepstl.predicates, stepstl.world; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("name", sorted(INSTANCES))
def test_numpy_and_torch_agree(name: str) -> None:
    np_state, t_state = _states((4, 7))
    a = INSTANCES[name].evaluate(np_state, SCENE)
    b = INSTANCES[name].evaluate(t_state, SCENE)
    assert isinstance(a, np.ndarray) and isinstance(b, torch.Tensor)
    assert a.shape == (4, 7) and tuple(b.shape) == (4, 7)
    np.testing.assert_allclose(a, b.detach().numpy(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", sorted(INSTANCES))
def test_single_sample_shape(name: str) -> None:
    np_state, _ = _states(())
    out = INSTANCES[name].evaluate(np_state, SCENE)
    assert np.shape(out) == ()
    assert np.isfinite(out)


@pytest.mark.parametrize("name", sorted(INSTANCES))
def test_torch_gradient_matches_finite_differences(name: str) -> None:
    _, t_state = _states((5,), seed=3)
    inst = INSTANCES[name]
    inputs = (t_state.ee_position, t_state.ee_velocity, t_state.gripper_width)

    def f(pos, vel, width):
        return inst.evaluate(RobotState(pos, vel, width, held="red_cube"), SCENE)

    assert torch.autograd.gradcheck(f, inputs, eps=1e-6, atol=1e-5, rtol=1e-4)


def _one(pos, vel=(0.0, 0.0, 0.0), width=0.08, held=None) -> RobotState:
    return RobotState(np.array(pos, float), np.array(vel, float), np.array(width, float), held)


def test_at_offset_rebinds_to_live_pose() -> None:
    inst = instance("at_offset", subject="red_cube", reference="pink_mug", offset=(-0.08, 0, 0))
    mug = SCENE.get("pink_mug").position
    target = (mug[0] - 0.08, mug[1], 0.1)
    held = _one(target, held="red_cube")
    assert float(inst.evaluate(held, SCENE)) == pytest.approx(0.02, abs=1e-5)
    moved = SCENE.with_poses({"pink_mug": Pose((mug[0] + 0.1, mug[1], mug[2]))})
    assert float(inst.evaluate(held, moved)) == pytest.approx(0.02 - 0.1, abs=1e-5)


def test_clear_of_measures_the_subject_footprint_only() -> None:
    mug = SCENE.get("pink_mug")
    cube = SCENE.get("red_cube").geometry.radius
    inst = instance("clear_of", subject="red_cube", entity="pink_mug", margin=0.005)
    # carried: the cube is at the end effector, 8 cm left of the mug's centre, 30 cm up
    p = (mug.position[0] - 0.08, mug.position[1], 0.3)
    expected = 0.08 - mug.geometry.radius - cube - 0.005
    assert float(inst.evaluate(_one(p, held="red_cube"), SCENE)) == pytest.approx(expected, abs=1e-6)
    # not carried: the cube's own pose counts and the gripper's position does not
    on_table = SCENE.get("red_cube").position
    d = float(np.hypot(on_table[0] - mug.position[0], on_table[1] - mug.position[1]))
    assert float(inst.evaluate(_one(p), SCENE)) == pytest.approx(
        d - mug.geometry.radius - cube - 0.005, abs=1e-6)


def test_avoid_counts_the_held_object() -> None:
    stove = SCENE.get("stove")
    palm = SCENE.platform.ee_radius
    cube = SCENE.get("red_cube").geometry.radius
    p = (stove.position[0] + stove.geometry.radius + palm + 0.05 + 0.01, stove.position[1], 0.2)
    avoid = instance("avoid", obstacle="stove", margin=0.05)
    empty = float(avoid.evaluate(_one(p), SCENE))
    assert empty == pytest.approx(0.01, abs=1e-5)
    # The tabletop's palm footprint is wider than a cube's, so the palm sets the margin ...
    assert cube < palm
    with_cube = float(avoid.evaluate(_one(p, held="red_cube"), SCENE))
    assert with_cube == pytest.approx(0.01, abs=1e-5)
    # ... and a held object that sticks out beyond a narrower gripper sets it instead.
    narrow = 0.02
    assert narrow < cube
    slim = dataclasses.replace(SCENE, platform=dataclasses.replace(SCENE.platform, ee_radius=narrow))
    q = (stove.position[0] + stove.geometry.radius + narrow + 0.05 + 0.01, stove.position[1], 0.2)
    assert float(avoid.evaluate(_one(q), slim)) == pytest.approx(0.01, abs=1e-5)
    with_cube = float(avoid.evaluate(_one(q, held="red_cube"), slim))
    assert with_cube == pytest.approx(0.01 - (cube - narrow), abs=1e-5)


def test_holding_and_released_signs() -> None:
    cube = SCENE.get("red_cube").position
    h, r = instance("holding", object="red_cube"), instance("released", object="red_cube")
    assert float(h.evaluate(_one(cube, held="red_cube"), SCENE)) == pytest.approx(0.01)
    assert float(r.evaluate(_one(cube, held="red_cube"), SCENE)) == pytest.approx(-0.01)
    far = (cube[0], cube[1], cube[2] + 0.2)
    # the pull goes to the grasp point: the centre, raised so the fingertips clear the table
    grip = SCENE.platform.table_height + SCENE.platform.finger_depth + 0.005
    assert grasp_point("red_cube", SCENE) == pytest.approx((cube[0], cube[1], grip))
    assert float(h.evaluate(_one(far), SCENE)) == pytest.approx(-(0.01 + far[2] - grip), abs=1e-5)
    assert float(r.evaluate(_one(far), SCENE)) > 0


def test_on_top_of_and_above_for_stacking() -> None:
    base = SCENE.get("blue_cube")
    half = 0.5 * SCENE.get("red_cube").geometry.height
    resting = (base.position[0], base.position[1], base.top + half)
    on = instance("on_top_of", subject="red_cube", reference="blue_cube")
    assert float(on.evaluate(_one(resting, held="red_cube"), SCENE)) == pytest.approx(0.01, abs=1e-5)
    high = (resting[0], resting[1], resting[2] + 0.05)
    assert float(on.evaluate(_one(high, held="red_cube"), SCENE)) < 0
    ab = instance("above", subject="red_cube", reference="blue_cube", clearance=0.01)
    # Centred and 4 cm above the clearance: the lateral term (the base's inscribed radius) binds.
    assert base.geometry.inner_radius < 0.05 - 0.01
    assert float(ab.evaluate(_one(high, held="red_cube"), SCENE)) == pytest.approx(
        base.geometry.inner_radius, abs=1e-5)


def test_safe_end_effector_beside_or_above() -> None:
    plate = SCENE.get("plate")
    inst = instance("safe_end_effector", entities=("plate",), clearance=0.05)
    over_low = (plate.position[0], plate.position[1], plate.top + 0.03)
    over_high = (plate.position[0], plate.position[1], plate.top + 0.08)
    assert float(inst.evaluate(_one(over_low), SCENE)) == pytest.approx(-0.02, abs=1e-5)
    assert float(inst.evaluate(_one(over_high), SCENE)) == pytest.approx(0.03, abs=1e-5)
    beside = (plate.position[0] + 0.5, plate.position[1], 0.01)
    assert float(inst.evaluate(_one(beside), SCENE)) > 0


def test_goal_position_axes() -> None:
    inst = instance("goal_position", target=(0.1, 0.4, 0.0), tolerance=0.01, axes="xy")
    assert float(inst.evaluate(_one((0.1, 0.4, 0.3)), SCENE)) == pytest.approx(0.01, abs=1e-5)


def test_speed_and_gripper() -> None:
    assert float(instance("speed_below", limit=0.2).evaluate(
        _one((0, 0.4, 0.2), vel=(0.3, 0.4, 0.0)), SCENE)) == pytest.approx(-0.3)
    assert float(instance("gripper_open").evaluate(_one((0, 0.4, 0.2), width=0.03), SCENE)) == (
        pytest.approx(-0.04)
    )


def test_instance_errors() -> None:
    with pytest.raises(RegistryError, match=r"no predicate named 'near'; registered predicates: .*'avoid'"):
        instance("near")
    with pytest.raises(PredicateError, match=r"predicate 'avoid' needs parameter 'obstacle'"):
        instance("avoid")
    with pytest.raises(PredicateError, match=r"predicate 'avoid' has no parameter\(s\) 'radius'"):
        instance("avoid", obstacle="stove", radius=0.1)
    with pytest.raises(PredicateError, match=r"'margin' must be >= 0 .*got -0.1"):
        instance("avoid", obstacle="stove", margin=-0.1)
    with pytest.raises(PredicateError, match=r"'offset' must be \[x, y, z\] in metres"):
        instance("at_offset", reference="pink_mug", offset=(1, 2))
    with pytest.raises(PredicateError, match=r"'axes' must be a non-empty subset of 'xyz'"):
        instance("goal_position", target=(0, 0, 0), axes="xw")


def test_unknown_entity_at_evaluation() -> None:
    with pytest.raises(UnknownEntityError, match=r"channel 'avoid.fire': no entity named 'fire'"):
        evaluate_channels({"avoid.fire": instance("avoid", obstacle="fire")}, _one((0, .4, .2)), SCENE)


def test_bad_state_shapes() -> None:
    with pytest.raises(PredicateError, match=r"ee_position must be an array of shape \(\.\.\., 3\)"):
        RobotState(np.zeros(2), np.zeros(3), np.array(0.0))
    with pytest.raises(PredicateError, match=r"RobotState shapes disagree"):
        RobotState(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(3))


def test_describe_mentions_units() -> None:
    text = get_predicate("avoid").describe()
    assert text.startswith("avoid(obstacle: entity, margin: length = 0.0)")
    assert "m" in text


# --- the constraint predicates of max_height, min_lift, distance_band and region ---------------


def test_below_height_counts_the_gripper_and_the_carried_objects_top() -> None:
    low = instance("below_height", height=0.15)
    assert float(low.evaluate(_one((0.0, 0.3, 0.10)), SCENE)) == pytest.approx(0.05)
    half = 0.5 * SCENE.get("red_cube").geometry.height
    # holding the cube, its top (above the tool point) is what comes closest to the ceiling
    held = float(low.evaluate(_one((0.0, 0.3, 0.10), held="red_cube"), SCENE))
    assert held == pytest.approx(0.05 - half)
    assert float(low.evaluate(_one((0.0, 0.3, 0.16)), SCENE)) < 0


def test_raised_measures_the_bottom_above_the_surface_and_pulls_before_the_grasp() -> None:
    up = instance("raised", object="red_cube", height=0.08, surface=0.0)
    half = 0.5 * SCENE.get("red_cube").geometry.height
    at = float(up.evaluate(_one((0.0, 0.3, 0.08 + half + 0.01), held="red_cube"), SCENE))
    assert at == pytest.approx(0.01)
    assert float(up.evaluate(_one((0.0, 0.3, 0.08 + half - 0.01), held="red_cube"), SCENE)) < 0
    # not held: negative, and more so the farther the gripper is from the grasp point
    near = float(up.evaluate(_one(grasp_point("red_cube", SCENE)), SCENE))
    far = float(up.evaluate(_one((0.2, 0.5, 0.3)), SCENE))
    assert near == pytest.approx(-0.08, abs=1e-5) and far < near


def test_distance_band_is_centre_to_centre_with_open_sides() -> None:
    mug = SCENE.get("pink_mug").position
    band = instance("distance_band", subject="end_effector", entity="pink_mug", lo=0.1, hi=0.2)

    def at(d: float) -> float:
        return float(band.evaluate(_one((mug[0] + d, mug[1], 0.2)), SCENE))

    assert at(0.15) == pytest.approx(0.05, abs=1e-5)
    assert at(0.12) == pytest.approx(0.02, abs=1e-5)
    assert at(0.05) == pytest.approx(-0.05, abs=1e-5) and at(0.25) == pytest.approx(-0.05, abs=1e-5)
    open_hi = instance("distance_band", subject="end_effector", entity="pink_mug", lo=0.1)
    assert float(open_hi.evaluate(_one((mug[0] + 0.3, mug[1], 0.2)), SCENE)) == pytest.approx(0.2)
    with pytest.raises(PredicateError, match="needs lo or hi"):
        instance("distance_band", entity="pink_mug").evaluate(_one(mug), SCENE)


def test_in_box_is_the_least_room_to_the_bounds_given() -> None:
    box = instance("in_box", x_lo=-0.1, x_hi=0.1, y_hi=0.4)
    assert float(box.evaluate(_one((0.05, -5.0, 0.2)), SCENE)) == pytest.approx(0.05)
    assert float(box.evaluate(_one((0.0, 0.38, 0.2)), SCENE)) == pytest.approx(0.02)
    assert float(box.evaluate(_one((0.15, 0.3, 0.2)), SCENE)) == pytest.approx(-0.05)
    assert instance("in_box", x_lo=-1.0).kwargs["x_lo"] == -1.0  # coordinates may be negative
    with pytest.raises(PredicateError, match="at least one bound"):
        instance("in_box").evaluate(_one((0.0, 0.3, 0.2)), SCENE)
def test_set_down_measures_the_object_bottom_above_its_resting_surface() -> None:
    cube = SCENE.get("red_cube")
    half = 0.5 * cube.geometry.height
    table = SCENE.platform.table_height
    on_table = instance("set_down", object="red_cube")
    # held 8 mm above the table: inside the 1.5 cm default, with 7 mm to spare
    assert float(on_table.evaluate(_one((0.0, 0.3, table + half + 0.008), held="red_cube"),
                                   SCENE)) == pytest.approx(0.007, abs=1e-9)
    # held at a 6 cm carry height: 4.5 cm too high
    assert float(on_table.evaluate(_one((0.0, 0.3, table + half + 0.06), held="red_cube"),
                                   SCENE)) == pytest.approx(-0.045, abs=1e-9)
    # not held: the object's own pose counts, with the landed tolerance (7 mm)
    assert float(on_table.evaluate(_one((0.0, 0.3, 0.3)), SCENE)) == pytest.approx(
        0.007 - abs(cube.position[2] - half - table), abs=1e-9)
    falling = SCENE.with_poses({"red_cube": type(cube.pose)((0.0, 0.3, table + half + 0.012))})
    assert float(on_table.evaluate(_one((0.0, 0.3, 0.3)), falling)) == pytest.approx(
        -0.005, abs=1e-9)  # let go of 12 mm up: not down yet
    bowl = SCENE.get("white_bowl")
    floor = bowl.position[2] - 0.5 * bowl.geometry.height + 0.005
    into = instance("set_down", object="red_cube", support="white_bowl", rest=0.005)
    assert into.stem() == "set_down.red_cube.white_bowl"
    assert on_table.stem() == "set_down.red_cube" and on_table.entities() == ("red_cube",)
    at = (bowl.position[0], bowl.position[1], floor + half + 0.004)
    assert float(into.evaluate(_one(at, held="red_cube"), SCENE)) == pytest.approx(0.011, abs=1e-9)


def test_enter_from_above_allows_the_opening_and_refuses_the_wall() -> None:
    bowl = SCENE.get("white_bowl")
    cube = SCENE.get("red_cube").geometry
    inst = instance("enter_from_above", entity="white_bowl", opening=0.065)
    cx, cy, cz = bowl.position
    low = cz  # the cube's centre at the bowl's mid-height: its bottom is below the rim
    # centred over the floor, low: inside the opening
    assert float(inst.evaluate(_one((cx, cy, low), held="red_cube"), SCENE)) == pytest.approx(
        0.065 - cube.radius, abs=1e-5)
    # at the wall, low: neither over, beside nor inside
    wall = (cx + bowl.geometry.radius, cy, low)
    assert float(inst.evaluate(_one(wall, held="red_cube"), SCENE)) < 0
    # over the wall with the bottom above the rim
    high = (cx + bowl.geometry.radius, cy, bowl.top + 0.5 * cube.height + 0.01)
    assert float(inst.evaluate(_one(high, held="red_cube"), SCENE)) == pytest.approx(0.01, abs=1e-5)
    # beside the bowl, low
    out = (cx + bowl.geometry.radius + cube.radius + 0.02, cy, low)
    assert float(inst.evaluate(_one(out, held="red_cube"), SCENE)) == pytest.approx(0.02, abs=1e-5)
