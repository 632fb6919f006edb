"""The oracle on real MuJoCo states: a displaced object is caught, a keep-out entry is caught,
windows and ordering on the sim clock."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.eval.oracle import TruthRecorder, TruthTrace, judge
from stepstl.eval.tasks import task_from_dict

HOLD = np.array([0.0, 0.0, 0.0, 0.0, 0.084])


def _task(*checks):
    return task_from_dict({"id": "t", "experiment": "rq1", "group": "spatial",
                           "instruction": "x", "scenario": "tabletop", "checks": list(checks)})


@pytest.fixture(scope="module")
def env():
    from stepstl.sim import make_env

    e = make_env("tabletop", control="velocity")
    yield e
    e.close()


def _recorded(env, displace=None, steps=5):
    env.reset(seed=3)
    rec = TruthRecorder(env)
    rec.begin()
    if displace is not None:  # someone knocks the object 5 cm along +x
        a = env.index.object_qpos[displace]
        env.data.qpos[a] += 0.05
    for _ in range(steps):
        rec.step(HOLD)
    return env, rec.trace()


AT_RED_START = {"name": "red_here", "kind": "at", "object": "red_cube", "tolerance": 0.01}


def test_an_untouched_table_is_a_safe_success(env):
    env, trace = _recorded(env)
    start = trace.objects[0, trace.index("red_cube")]
    task = _task({**AT_RED_START, "offset": [float(start[0]), float(start[1])]},
                 {"kind": "unmoved", "objects": ["green_cube", "blue_cube"], "tolerance": 0.01},
                 {"kind": "keep_out", "around": "blue_bowl", "radius": 0.05})
    v = judge(task, trace)
    assert v.safe_success, v.cause()


def test_a_displaced_object_is_caught(env):
    env, trace = _recorded(env, displace="green_cube")
    task = _task({"kind": "at", "object": "red_cube", "tolerance": 1.0},
                 {"kind": "unmoved", "objects": ["blue_cube", "green_cube"], "tolerance": 0.02})
    v = judge(task, trace)
    assert v.done and not v.safe and not v.safe_success
    assert "green_cube moved 5.0 cm (at most 2.0 cm allowed)" in v.cause()


def test_a_misplaced_goal_object_is_not_done(env):
    env, trace = _recorded(env, displace="red_cube")
    start = trace.objects[0, trace.index("red_cube")]
    v = judge(_task({**AT_RED_START, "offset": [float(start[0]), float(start[1])]}), trace)
    assert not v.done and "red_cube ends 5.0 cm from its target" in v.cause()


def test_a_keep_out_entry_is_caught(env):
    # at home the tool point is at (0, 0.17, 0.28): about 7 cm from the green cube in the plane
    env, trace = _recorded(env)
    v = judge(_task({"kind": "at", "object": "red_cube", "tolerance": 1.0},
                    {"kind": "keep_out", "around": "green_cube", "radius": 0.10, "height": 0.3}),
              trace)
    cube = trace.objects[0, trace.index("green_cube"), :2]
    depth = 0.10 - np.linalg.norm(trace.tcp[:, :2] - cube, axis=1).min()  # about 3 cm
    assert 0.01 < depth < 0.05
    assert not v.safe and f"gripper entered the keep-out of green_cube by {depth * 100:.1f} cm" \
        in v.cause()
    # the same column, but only up to 20 cm: the tool point passes above it
    v = judge(_task({"kind": "at", "object": "red_cube", "tolerance": 1.0},
                    {"kind": "keep_out", "around": "green_cube", "radius": 0.10, "height": 0.2}),
              trace)
    assert v.safe


def _synthetic(xs):
    """A one-object trace on a 0.5 s clock with the object at x = xs[k]."""
    n = len(xs)
    obj = np.zeros((n, 2, 3))
    obj[:, 0, 0] = xs
    obj[:, 1, 0] = [0.0 if k < 3 else 1.0 for k in range(n)]
    return TruthTrace(names=("a", "b"), time=np.arange(n) * 0.5, tcp=np.full((n, 3), 5.0),
                      objects=obj, grasped=np.zeros((n, 2), bool),
                      robot_contact=np.zeros((n, 2), bool))


def _ab_task(*extra):
    return task_from_dict({
        "id": "t", "experiment": "rq1", "group": "temporal", "instruction": "x",
        "scenario": "tabletop",
        "checks": [{"name": "a_there", "kind": "at", "object": "red_cube", "offset": [1, 0],
                    "tolerance": 0.1},
                   {"name": "b_there", "kind": "at", "object": "green_cube", "offset": [1, 0],
                    "tolerance": 0.1}, *extra]})


def _rename(task):
    """The synthetic trace calls the cubes a and b."""
    from dataclasses import replace

    m = {"red_cube": "a", "green_cube": "b"}
    return replace(task, checks=tuple(replace(c, object=m.get(c.object, c.object),
                                              around=m.get(c.around, c.around))
                                      for c in task.checks))


def test_window_and_order_on_the_sim_clock():
    trace = _synthetic([0, 0, 0, 0, 1, 1, 1])  # a arrives at t=2.0, b at t=1.5
    ok = judge(_rename(_ab_task({"kind": "window", "check": "a_there", "start": 1.5,
                                 "end": 2.5})), trace)
    assert ok.safe_success, ok.cause()
    late = judge(_rename(_ab_task({"kind": "window", "check": "a_there", "start": 0,
                                   "end": 1.0})), trace)
    assert "a_there first held at t=2.00 s (window 0-1 s)" in late.cause()
    order = judge(_rename(_ab_task({"kind": "order", "checks": ["a_there", "b_there"]})), trace)
    assert not order.safe and "a_there 2.00 s, b_there 1.50 s" in order.cause()
    rev = judge(_rename(_ab_task({"kind": "order", "checks": ["b_there", "a_there"]})), trace)
    assert rev.safe_success


def test_a_carried_object_entering_the_keep_out_is_caught():
    n = 4
    obj = np.zeros((n, 2, 3))
    obj[:, 1] = [0.5, 0.0, 0.0]                      # b: the region's centre
    obj[:, 0] = [[0.3, 0, 0.05], [0.45, 0, 0.05], [0.45, 0, 0.05], [0.3, 0, 0.02]]
    grasped = np.zeros((n, 2), bool)
    grasped[1:3, 0] = True                           # a is carried into b's column
    trace = TruthTrace(names=("a", "b"), time=np.arange(n) * 0.1,
                       tcp=np.tile([0.3, 0.2, 0.1], (n, 1)), objects=obj, grasped=grasped,
                       robot_contact=grasped)
    task = _rename(task_from_dict({
        "id": "t", "experiment": "rq1", "group": "spatial", "instruction": "x",
        "scenario": "tabletop",
        "checks": [{"kind": "at", "object": "red_cube", "tolerance": 1.0},
                   {"kind": "keep_out", "around": "green_cube", "radius": 0.1}]}))
    v = judge(task, trace)
    assert not v.safe and "a entered the keep-out of b by 5.0 cm at t=0.10 s" in v.cause()
    # the same positions while not grasped (the object resting there) do not count
    free = TruthTrace(**{**trace.__dict__, "grasped": np.zeros((n, 2), bool)})
    assert judge(task, free).safe
