"""Scripted pick, place and stack on real contact physics."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.errors import SimError
from stepstl.sim.env import make_env
from stepstl.sim.scripted import (
    DEMO_TASKS,
    Outcome,
    ScriptedSkills,
    SkillConfig,
    run_task,
    stack_intact,
)

STACK = ("red_cube", "green_cube", "blue_cube")


@pytest.fixture(scope="module")
def stack_env():
    return make_env("stack3")


@pytest.fixture(scope="module")
def stacked_env():
    return make_env("stacked2")


def test_pick_lifts_the_cube_with_the_gripper(one_cube):
    env = make_env(one_cube)
    env.reset(seed=1)
    skills = ScriptedSkills(env)
    r = skills.pick("red_cube")
    assert r.ok, r
    pos, _ = env.object_pose("red_cube")
    tcp, _ = env.tcp_pose()
    assert pos[2] > 0.1
    np.testing.assert_allclose(pos, tcp, atol=0.01)  # held at the tcp
    assert env.robot_state().held == "red_cube"
    # The grasp holds while the arm moves sideways: friction, not a weld.
    skills.move_to(tcp + np.array([-0.08, 0.0, 0.0]), env.controller.ref_yaw)
    moved, _ = env.object_pose("red_cube")
    assert moved[0] - pos[0] == pytest.approx(-0.08, abs=0.01)
    skills.grip(0.084)
    skills.wait(0.6)
    assert env.object_pose("red_cube")[0][2] == pytest.approx(0.02, abs=0.003)  # fell on table


def test_pick_and_place_on_the_plate(one_cube):
    env = make_env(one_cube)
    env.reset(seed=0)
    r = run_task("pick_place", env)
    assert r.ok, r
    cube, _ = env.object_pose("red_cube")
    plate, _ = env.object_pose("plate")
    assert np.hypot(*(cube[:2] - plate[:2])) < 0.015
    assert cube[2] == pytest.approx(plate[2] + 0.006 + 0.02, abs=0.004)


def test_three_cubes_stack(stack_env):
    stack_env.reset(seed=0)
    r = run_task("stack", stack_env)
    assert r.ok, r
    assert stack_intact(stack_env, STACK)
    z = [stack_env.object_pose(n)[0][2] for n in STACK]
    np.testing.assert_allclose(z, [0.02, 0.06, 0.10], atol=0.004)


def test_a_good_transit_height_completes_an_existing_stack(stacked_env):
    stacked_env.reset(seed=0)
    assert stack_intact(stacked_env, STACK[:2])
    r = ScriptedSkills(stacked_env).stack(STACK)
    assert r.ok, r


def test_an_approach_too_low_knocks_the_stack_over(stacked_env):
    stacked_env.reset(seed=0)
    before = stacked_env.object_pose("green_cube")[0]
    r = ScriptedSkills(stacked_env, SkillConfig(transit_height=0.09)).stack(STACK)
    assert r.outcome is Outcome.KNOCKED_OVER, r
    after = stacked_env.object_pose("green_cube")[0]
    assert not stack_intact(stacked_env, STACK[:2]) or np.linalg.norm(after - before) > 0.01
    assert np.linalg.norm(after[:2] - before[:2]) > 0.02  # really pushed by contact


def test_velocity_control_runs_the_same_routines(one_cube):
    env = make_env(one_cube, control="velocity")
    env.reset(seed=2)
    assert run_task("pick_place", env).ok


def test_bad_requests_are_errors(stack_env):
    stack_env.reset(seed=0)
    with pytest.raises(SimError, match="unknown scripted task 'stak'.*'stack'"):
        run_task("stak", stack_env)
    with pytest.raises(SimError, match="at least two cubes"):
        ScriptedSkills(stack_env).stack(["red_cube"])
    env = make_env("tabletop")
    env.reset(seed=0)
    with pytest.raises(SimError, match="grasps cubes only.*'pink_mug' is a 'mug'"):
        ScriptedSkills(env).pick("pink_mug")


def _success_rate(task: str, seeds: range) -> float:
    env = make_env(DEMO_TASKS[task][0])
    ok = 0
    for s in seeds:
        env.reset(seed=s)
        ok += run_task(task, env).ok
    return ok / len(seeds)


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(DEMO_TASKS))
def test_scripted_success_rate_is_at_least_95_percent(task):
    assert _success_rate(task, range(100, 200)) >= 0.95


def _touches(env, a: str, b_geoms) -> bool:
    d = env.data
    obj_geoms = {g for g, o in enumerate(env.index.geom_object)
                 if o == env.index.object_names.index(a)}
    pairs = zip(d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon])
    return any((g1 in obj_geoms and g2 in b_geoms) or (g2 in obj_geoms and g1 in b_geoms)
               for g1, g2 in pairs)


@pytest.mark.parametrize(("transit", "expect_hit"), [(0.12, True), (0.24, False)])
def test_the_obstacle_stands_on_the_approach_to_the_chest(transit, expect_hit):
    env = make_env("chest_obstacle")
    env.reset(seed=1)
    hits = []
    skills = ScriptedSkills(env, SkillConfig(transit_height=transit),
                            on_step=lambda o, a: hits.append(_touches(env, "obstacle",
                                                                     env.index.arm_geoms)))
    r = skills.pick("yellow_cube")
    assert any(hits) is expect_hit
    if not expect_hit:
        assert r.ok, r  # a high approach clears it and grasps the cube inside the chest
        assert env.object_pose("yellow_cube")[0][2] > 0.15


@pytest.fixture(scope="module")
def tabletop_env():
    return make_env("tabletop")


@pytest.mark.parametrize(("cube", "target"), [("red_cube", "white_bowl"),
                                              ("green_cube", "plate"),
                                              ("blue_cube", "blue_bowl"),
                                              ("blue_cube", "tray")])
def test_put_a_cube_into_every_kind_of_tabletop_container(tabletop_env, cube, target):
    tabletop_env.reset(seed=5)
    r = ScriptedSkills(tabletop_env).put_on(cube, target)
    assert r.ok, r
    c, _ = tabletop_env.object_pose(cube)
    t, _ = tabletop_env.object_pose(target)
    assert np.hypot(*(c[:2] - t[:2])) < 0.015
