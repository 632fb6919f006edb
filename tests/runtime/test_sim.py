"""End to end in the MuJoCo tabletop (short horizons): compile a spec against the live scene,
run it with STL-guided MPC, check what the monitor and the history say."""

from __future__ import annotations

import numpy as np
import pytest

# through stepstl.sim._mujoco, which picks a headless GL backend before mujoco is imported
pytest.importorskip("stepstl.sim._mujoco")
pytest.importorskip("torch")

from stepstl.compiler import compile_plan
from stepstl.runtime import (
    EpisodeStatus,
    EventKind,
    MpcExecutor,
    Reason,
    RunConfig,
    SubtaskStatus,
    read_history,
    run,
)
from stepstl.sim import make_env
from stepstl.skills import default_catalog

from .fakes import Straight
from .test_loop import TARGET, reach_avoid_spec


@pytest.fixture(scope="module")
def env():
    e = make_env("tabletop", control="velocity")
    yield e
    e.close()


@pytest.fixture()
def plan(env):
    env.reset(seed=0)
    return compile_plan(reach_avoid_spec(), default_catalog(), env.observe())


def test_reach_avoid_completes_with_positive_robustness_outside_the_keep_out(env, plan, tmp_path):
    path = tmp_path / "history.jsonl"
    mpc = MpcExecutor()
    ep = run(plan, env, {"mpc": mpc}, seed=0, config=RunConfig(history_path=path, max_steps=200))
    assert ep.status is EpisodeStatus.SUCCEEDED, ep.feedback and ep.feedback.text()
    out = ep.outcomes[0]
    assert out.status is SubtaskStatus.COMPLETED and out.robustness > 0
    assert out.clause_robustness["1.avoid"] > 0 and out.clause_robustness["0.goal"] > 0
    assert ep.steps < 150  # about 1.6 s of simulated time
    recs = read_history(path)
    assert [r.step for r in recs] == list(range(ep.steps + 1))
    clearance = [r.signals["avoid.stove"] for r in recs]
    assert min(clearance) > 0  # never inside the keep-out circle ...
    assert min(clearance) < 0.03  # ... though the straight line runs through it
    tcp = np.asarray(env.robot_state().ee_position)
    assert np.linalg.norm(tcp - np.asarray(TARGET)) < 0.01
    assert recs[-1].events[0].kind is EventKind.COMPLETION


def test_forced_violation_in_simulation_recalls_with_constraint_margin_and_step(env, plan):
    ep = run(plan, env, {"mpc": Straight(TARGET)}, seed=0, config=RunConfig(max_steps=200))
    fb = ep.feedback
    assert ep.status is EpisodeStatus.FAILED and fb.reason is Reason.VIOLATION
    assert fb.constraint.kind == "avoid" and fb.label == "1.avoid"
    steps = [r.step for r in ep.history if r.signals["avoid.stove"] < 0]
    assert fb.step == steps[0] == ep.steps
    assert fb.margin == pytest.approx(ep.history[-1].signals["avoid.stove"]) and fb.margin < 0
    assert fb.scene.get("stove") is not None
    assert [e.kind for e in ep.history[-1].events] == [EventKind.VIOLATION, EventKind.RECALL]


def test_pick_then_place_at_offset_ends_within_tolerance(env):
    env.reset(seed=0)
    offset = (0.0, -0.12, 0.0)  # 12 cm in front of the plate
    spec = {"instruction": "put the red cube 12 cm in front of the plate", "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick up the red cube"},
        {"skill": "place", "params": {"object": "red_cube", "reference": "plate",
                                      "offset": list(offset)},
         "description": "put it 12 cm in front of the plate"}]}
    plan = compile_plan(spec, default_catalog(), env.observe())
    assert plan.subtasks[0].executor == "policy"  # MPC-only: the substitute runs it
    ep = run(plan, env, seed=0, config=RunConfig(max_steps=300))
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    pick, place = ep.outcomes
    assert pick.executors == ("mpc",) and pick.robustness > 0
    assert place.start_step == pick.end_step and place.robustness > 0
    assert ep.steps < 200  # the pick lifts the cube clear of the table before the carry
    held = [r.robot["held"] for r in ep.history if r.subtask == 1]
    assert held[0] == "red_cube" and held[-1] is None
    for _ in range(15):  # let the released cube settle
        env.step(np.array([0.0, 0.0, 0.0, 0.0, 0.084]))
    scene = env.observe()
    cube = np.asarray(scene.get("red_cube").position)
    target = np.asarray(scene.get("plate").position) + np.asarray(offset)
    tol = plan.subtasks[1].channels["at_offset.red_cube.plate"].kwargs["tolerance"]
    assert np.linalg.norm((cube - target)[:2]) < tol
    assert abs(cube[2] - 0.02) < 0.005  # standing on the table
