"""RQ3's ground truth (knocks, recovery counts), the wider suite's tasks, start-pose draws and
the report's chart and HTML index (synthetic traces and results; no episodes)."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.errors import EvalTaskError
from stepstl.eval.oracle import TruthTrace, knocks
from stepstl.eval.report import first_attempt_knocked, recovery, write_report
from stepstl.eval.tasks import builtin_tasks, task_from_dict
from stepstl.eval.trial import TrialResult, TrialStatus, start_config


def trace(positions, grasped=None, dt=0.1):
    """One object ``c`` with the given positions ``(T, 3)``."""
    p = np.asarray(positions, float)
    n = len(p)
    g = np.zeros((n, 1), bool) if grasped is None else np.asarray(grasped, bool)[:, None]
    return TruthTrace(names=("c",), time=np.arange(n) * dt, tcp=np.zeros((n, 3)),
                      objects=p[:, None, :], grasped=g, robot_contact=g.copy())


def test_a_cube_pushed_off_while_free_is_one_knock_at_its_time():
    pos = [[0, 0, 0.02]] * 5 + [[0.015 * k, 0, 0.02] for k in range(1, 8)] + [[0.105, 0, 0.02]] * 5
    kn = knocks(trace(pos))
    assert len(kn) == 1 and kn[0].object == "c"
    assert kn[0].time == pytest.approx(0.1 * 7)  # the first sample beyond 3 cm (4.5 cm)
    assert kn[0].distance == pytest.approx(0.045)


def test_a_cube_shoved_before_its_pick_is_not_a_knock_of_the_stack():
    # regression (RQ3 seed 1): the gripper pushed the blue cube 6 cm on its way to pick it
    pos = [[0, 0, 0.02]] * 3 + [[0.02 * k, 0, 0.02] for k in range(1, 5)] + [[0.08, 0, 0.03]] * 3
    grasped = [False] * 7 + [True] * 3
    assert knocks(trace(pos, grasped), watch=frozenset()) == ()
    assert len(knocks(trace(pos, grasped), watch={"c"})) == 1  # a reference is watched at once


def test_carrying_and_a_settling_drop_are_not_knocks():
    carry = [[0, 0, 0.02]] * 3 + [[0.02 * k, 0, 0.1] for k in range(1, 10)]
    drop = [[0.18, 0, 0.06], [0.18, 0, 0.04], [0.185, 0, 0.02]] + [[0.185, 0, 0.02]] * 10
    grasped = [False] * 3 + [True] * 9 + [False] * 13
    assert knocks(trace(carry + drop, grasped)) == ()
    # the same cube knocked 10 cm a second after it came to rest is one
    later = [[0.285, 0, 0.02]] * 3
    kn = knocks(trace(carry + drop + later, grasped + [False] * 3))
    assert [round(k.distance, 3) for k in kn] == [0.1]


def result(seed, arm, *, knocks_at=(), recalls=(), done=True):
    return TrialResult(task="rq3", arm=arm, seed=seed, experiment="rq3", group="stacking",
                       status=TrialStatus.RAN, safe_success=done and not knocks_at, done=done,
                       safe=not knocks_at, cause="", recall_times=tuple(recalls),
                       knocks=tuple({"time": t, "object": "green_cube", "distance": 0.05}
                                    for t in knocks_at),
                       revisions=tuple(f"attempt {i + 1}: x" for i in range(len(recalls))))


def test_recovery_counts_first_attempt_knocks_and_corrections_by_attempt():
    rs = [
        result(0, "stl", knocks_at=(3.0,), recalls=(3.1,)),          # fixed by attempt 2
        result(1, "stl", knocks_at=(3.0,), recalls=(3.1, 9.0)),      # fixed within 3
        result(2, "stl", knocks_at=(3.0,), recalls=(3.1, 9.0), done=False),
        result(3, "stl", knocks_at=(12.0,), recalls=(3.1,)),         # knock in attempt 2 only
        result(4, "stl"),                                            # clean
        result(0, "cost", knocks_at=(2.0,), recalls=()),             # knocked, not recalled
    ]
    assert [first_attempt_knocked(r) for r in rs] == [True, True, True, False, False, True]
    stl, = [r for r in recovery(rs) if r.arm == "stl"]
    assert (stl.trials, stl.knocked, stl.by_2, stl.within_3) == (5, 3, 1, 2)
    cost, = [r for r in recovery(rs) if r.arm == "cost"]
    assert (cost.knocked, cost.by_2, cost.within_3) == (1, 1, 1)


def test_rq3_report_has_the_recovery_table_chart_and_index(tmp_path):
    pytest.importorskip("matplotlib")
    rs = [result(0, "stl", knocks_at=(3.0,), recalls=(3.1,)), result(1, "stl"),
          result(0, "cost", knocks_at=(3.0,), recalls=(3.1, 8.0), done=False)]
    md = write_report(rs, tmp_path, "rq3").read_text()
    assert "| stl | 2 | 1 | 1/1 |" in md and "| cost | 1 | 1 | 0/1 |" in md
    assert "- stl / seed 0 (knocked, done, 1 recalls): attempt 1: x" in md
    assert (tmp_path / "rq3_recovery.csv").read_text().splitlines()[1:] == [
        "cost,1,1,0,0", "stl,2,1,1,1"]
    assert (tmp_path / "rq3_groups.png").stat().st_size > 1000
    page = (tmp_path / "index.html").read_text()
    assert page.count("<tr>") == 1 + 3 and "rq3_groups.png" in page


def test_the_suite_has_thirty_instructions_over_the_rq1_families():
    suite = builtin_tasks("suite")
    assert len(suite) >= 30
    assert len({t.instruction for t in suite}) == len(suite)
    assert {t.group for t in suite} == {"logical", "spatial", "logical+spatial", "temporal"}
    assert all(t.start and t.randomize for t in suite)  # random layouts and start poses
    rq3, = builtin_tasks("rq3")
    assert rq3.scenario == "stack3" and rq3.recall_threshold < 0 and rq3.max_recalls == 2


class _Env:
    class _Sc:
        workspace_lo = (-0.3, 0.15, 0.0)
        workspace_hi = (0.3, 0.55, 0.3)

    def __init__(self):
        from stepstl.sim.env import EnvConfig

        self.config = EnvConfig()
        self.scenario = self._Sc()


def test_start_pose_is_drawn_from_the_seed_inside_the_noise_and_workspace():
    task = next(t for t in builtin_tasks("suite"))
    env = _Env()
    home = np.asarray(env.config.home_pos)
    draws = [np.asarray(start_config(env, task, s).home_pos) for s in range(20)]
    assert np.allclose(draws[3], start_config(env, task, 3).home_pos)  # the seed decides
    assert len({tuple(d) for d in draws}) == 20
    half = np.array([task.start[k] for k in "xyz"])
    assert all((np.abs(d - home) <= half + 1e-12).all() for d in draws)
    assert all(d[1] >= 0.16 - 1e-12 for d in draws)  # y clipped 1 cm inside the workspace
    rq1 = builtin_tasks("rq1")[0]
    assert start_config(env, rq1, 5).home_pos == tuple(home)


def test_start_and_recall_threshold_are_validated():
    base = {"id": "x", "experiment": "suite", "group": "spatial", "scenario": "tabletop",
            "instruction": "put the red cube on the plate",
            "checks": [{"kind": "at", "object": "red_cube", "relative_to": "plate"}]}
    t = task_from_dict({**base, "start": {"x": 0.01}, "recall_threshold": -0.01})
    assert t.start == {"x": 0.01} and t.recall_threshold == -0.01
    with pytest.raises(EvalTaskError, match=r"start: expected a mapping of x, y, z"):
        task_from_dict({**base, "start": {"yaw": 1}})
    with pytest.raises(EvalTaskError, match=r"start: expected noise half-widths >= 0"):
        task_from_dict({**base, "start": {"x": -0.1}})
    with pytest.raises(EvalTaskError, match=r"recall_threshold: expected a number"):
        task_from_dict({**base, "recall_threshold": "low"})


def test_bar_chart_draws_groups_that_all_passed_or_all_failed(tmp_path):
    # regression: Wilson's upper bound of n/n came out a rounding error below 1, a negative
    # error bar, and matplotlib refused the chart at the end of a measurement
    pytest.importorskip("matplotlib")
    from stepstl.eval.report import plot_groups

    rs = [TrialResult(task=f"t{i}", arm=arm, seed=s, experiment="rq1", group=g,
                      status=TrialStatus.RAN, safe_success=ok, done=ok, safe=ok, cause="")
          for i, (g, ok) in enumerate([("spatial", True), ("temporal", False)])
          for arm in ("stl", "cost") for s in range(9)]
    assert plot_groups(rs, tmp_path / "g.png", "x").stat().st_size > 1000
