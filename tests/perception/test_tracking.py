"""PerceivedEnv: the loop's environment with perceived poses, updated at a set rate, the
carried object following the gripper."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.errors import PerceptionError
from stepstl.perception import PerceivedEnv, PerceptionConfig, TableLabeler, pose_errors
from stepstl.sim import ScriptedSkills
from stepstl.sim.env import make_env


@pytest.fixture
def env():
    e = make_env("pick_place")
    yield e
    e.close()


def test_updates_come_every_n_steps_and_estimates_are_held_in_between(env):
    penv = PerceivedEnv(env, PerceptionConfig(every=4))
    penv.reset(seed=0)
    first = penv.observe()
    assert pose_errors(first, env.observe())["red_cube"] < 0.005
    hold = env.observe().get("red_cube").pose.position
    for _ in range(9):
        penv.step(np.array([0.05, 0.2, 0.2, 0.0, 0.084]))  # the arm moves, the cube stays
    assert [u.step for u in penv.updates] == [0, 4, 8]
    assert penv.observe().get("red_cube").pose.position == pytest.approx(hold, abs=0.005)
    assert penv.config.control == "position"  # the wrapped env's attributes pass through


def test_the_carried_object_follows_the_gripper_and_is_seen_again_after_release(env):
    penv = PerceivedEnv(env, PerceptionConfig(every=5))
    penv.reset(seed=0)
    skills = ScriptedSkills(penv)
    assert skills.pick("red_cube").ok
    state = penv.robot_state()
    assert state.held == "red_cube"
    perceived = np.asarray(penv.observe().get("red_cube").pose.position)
    true = env.observe().get("red_cube").pose.position
    # follows the tcp with the offset perceived at the grasp
    np.testing.assert_allclose(perceived, np.asarray(state.ee_position) + state.held_offset)
    assert np.linalg.norm(perceived - true) < 0.01
    assert any(u.followed == "red_cube" for u in penv.updates)
    plate = penv.observe().get("plate").pose.position
    assert skills.place("red_cube", plate[:2], support_z=0.012).ok
    for _ in range(10):
        penv.step(np.array([*env.tcp_pose()[0] + [0, 0, 0.01], 0.0, 0.084]))
    assert penv.robot_state().held is None
    assert pose_errors(penv.observe(), env.observe())["red_cube"] < 0.006
    assert penv.updates[-1].followed is None and "red_cube" in penv.updates[-1].seen


def test_a_first_frame_without_objects_is_an_error(env):
    penv = PerceivedEnv(env, labeler=TableLabeler({}))  # a labeler that knows nothing
    with pytest.raises(PerceptionError, match="found no object at reset"):
        penv.reset(seed=0)
    with pytest.raises(PerceptionError, match="every must be an integer >= 1"):
        PerceptionConfig(every=0)
