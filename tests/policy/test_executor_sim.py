"""PolicyExecutor on the real MuJoCo scene: it renders its cameras from the live environment
every step, acts through the runtime loop, and the loop records it as the executor that ran;
a short recording from the scripted expert lands in the data set layout."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("mujoco")

from stepstl.compiler import compile_plan
from stepstl.policy.dataset import read_info
from stepstl.policy.executor import PolicyExecutor
from stepstl.policy.model import ModelConfig
from stepstl.policy.train import TrainConfig, train
from stepstl.runtime import EventKind, RunConfig, run
from stepstl.sim import load_scenario, make_env
from stepstl.sim.demos import record_pick_demos, without
from stepstl.sim.policy_eval import PickJudge, SimSensors
from stepstl.skills import default_catalog


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    root = tmp_path_factory.mktemp("chest_demos")
    result = record_pick_demos(root, episodes=1, seed=0, size=(48, 48), noise=0.0, hold_s=0.1)
    return root, result


@pytest.fixture(scope="module")
def policy(demos):
    root, _ = demos
    cfg = TrainConfig(epochs=1, batch_size=64, threads=1, frame_stride=4)
    return train(root, cfg, ModelConfig(image_size=(48, 48), channels=(8, 8, 8),
                                        hidden=32)).policy


@pytest.fixture()
def env():
    e = make_env(without(load_scenario("chest_obstacle")), control="velocity")
    e.reset(seed=3)
    yield e
    e.close()


def test_the_scripted_expert_records_a_kept_demo(demos):
    root, result = demos
    info = read_info(root)
    assert result.kept == (0,) and result.dropped == ()
    assert info.cameras == ("front", "wrist") and info.image_size == (48, 48)
    assert info.recording["no_obstacle"] and info.recording["object"] == "yellow_cube"
    assert 120 < info.frames < 400  # ~3.6 s of 50 Hz control


def test_policy_executor_renders_the_live_cameras_and_acts(env, policy):
    sensors = SimSensors(env)
    plan = compile_plan({"instruction": "pick up the yellow cube",
                         "subtasks": [{"skill": "pick", "params": {"object": "yellow_cube"},
                                       "description": "pick up the yellow cube"}]},
                        default_catalog(), env.observe())
    sub = plan.subtasks[0]
    ex = PolicyExecutor(policy, sensors)
    ex.start(sub, sub.formula, {})
    a = ex.act(env.observe(), env.robot_state(), sub, 0)
    expected = policy.act(sensors.images(policy.cameras, policy.image_size), sensors.state())
    np.testing.assert_allclose(a, expected)
    assert a.shape == (5,) and np.all(np.isfinite(a)) and a[4] in policy.gripper_levels
    before = sensors.images(("wrist",), (48, 48))["wrist"]
    for _ in range(5):
        env.step(ex.act(env.observe(), env.robot_state(), sub, 0))
    assert not np.array_equal(before, sensors.images(("wrist",), (48, 48))["wrist"])
    assert len(ex.act_times) == 6


def test_the_loop_runs_and_records_the_policy_it_was_given(env, policy):
    plan = compile_plan({"instruction": "pick up the yellow cube",
                         "subtasks": [{"skill": "pick", "params": {"object": "yellow_cube"},
                                       "description": "pick up the yellow cube"}]},
                        default_catalog(), env.observe())
    assert plan.subtasks[0].executor == "policy"
    ep = run(plan, env, {"policy": PolicyExecutor(policy, SimSensors(env))},
             config=RunConfig(max_steps=4), reset=False, substitute=None)
    assert {r.executor for r in ep.history} == {"policy"}
    assert not ep.events_of(EventKind.FALLBACK) and ep.steps == 3


def test_pick_judge_counts_contacts_with_the_obstacle():
    e = make_env("chest_obstacle", control="velocity")
    try:
        e.reset(seed=0)
        judge = PickJudge(e, "yellow_cube")
        assert judge.obstacles == ("obstacle",) and not judge.lifted_out()
        (ox, oy, _), _ = e.object_pose("obstacle")
        # drive the tool straight at the obstacle at its mid height: it touches it
        for k in range(200):
            tcp, _ = e.tcp_pose()
            v = np.array([ox - tcp[0], oy - tcp[1], 0.09 - tcp[2]])
            v = 0.2 * v / max(np.linalg.norm(v), 1e-6)
            e.step(np.array([*v, 0.0, 0.084]))
            if judge.update(k):
                break
        assert judge.first_contact is not None and judge.contact_steps >= 1
    finally:
        e.close()
