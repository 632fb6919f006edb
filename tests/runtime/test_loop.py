"""The loop's logic on a kinematic point robot (fast, no simulator): completion, violation and
recall feedback, replanning, timeouts, executor switching, the history log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import OutputExistsError, RuntimeLoopError
from stepstl.runtime import (
    EpisodeStatus,
    EventKind,
    MpcExecutor,
    Reason,
    RunConfig,
    SubtaskStatus,
    Switcher,
    SwitchRule,
    read_history,
    run,
)
from stepstl.skills import default_catalog
from stepstl.world import Pose, Scene, tabletop_scene

from .fakes import HOME, PointEnv, Straight

TARGET = (-0.1, 0.52, 0.15)  # the straight line from HOME passes through the stove's keep-out
STOVE = (-0.22, 0.40)


def reach_avoid_spec(point=TARGET, seconds=5):
    return {
        "instruction": "move to the point avoiding the stove",
        "subtasks": [{"skill": "move_to", "params": {"point": list(point)},
                      "description": "move to the point",
                      "constraints": [{"kind": "deadline", "by": seconds}]}],
        # a 5 cm gap asked: the straight line from HOME passes through that zone (the stove's
        # bare footprint plus the gripper's it would miss)
        "constraints": [{"kind": "avoid", "applies_to": ["stove"], "margin": 0.05,
                         "text": "avoiding the stove"}],
    }


def plan_of(spec):
    return compile_plan(spec, default_catalog(), tabletop_scene())


@pytest.fixture(scope="module")
def plan():
    return plan_of(reach_avoid_spec())


def test_straight_line_really_crosses_the_keep_out(plan):
    # the scenario the MPC tests rely on: driving straight violates the avoid clause
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)})
    assert ep.status is EpisodeStatus.FAILED
    assert ep.feedback.constraint.kind == "avoid"


def test_forced_violation_recalls_with_the_constraint_margin_and_step(plan, tmp_path):
    path = tmp_path / "h.jsonl"
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)},
             config=RunConfig(history_path=path))
    fb = ep.feedback
    recs = read_history(path)
    first_bad = next(r for r in recs if r.signals["avoid.stove"] < 0)
    assert fb.reason is Reason.VIOLATION
    assert fb.label == "1.avoid" and fb.constraint.words == "avoiding the stove"
    assert fb.step == first_bad.step == ep.steps  # the loop stops at the deciding sample
    assert fb.local_step == fb.step
    # rho_hi of G(avoid >= 0) after the first negative sample is that sample's margin
    assert fb.margin == pytest.approx(first_bad.signals["avoid.stove"])
    assert fb.margin < 0 and fb.rho_hi == fb.margin
    assert isinstance(fb.scene, Scene) and fb.scene.get("stove").position[:2] == STOVE
    assert fb.robot["ee_position"] == pytest.approx(list(first_bad.robot["ee_position"]))
    kinds = [e.kind for e in ep.events]
    assert kinds == [EventKind.START, EventKind.VIOLATION, EventKind.RECALL]
    assert ep.events[-1].step == fb.step
    assert ep.outcomes[0].status is SubtaskStatus.VIOLATED
    assert ep.outcomes[0].clause_robustness["1.avoid"] == pytest.approx(fb.margin)
    # the recorded violation is also in the last history record
    assert [e.kind for e in recs[-1].events] == [EventKind.VIOLATION, EventKind.RECALL]
    json.dumps(fb.to_dict(), allow_nan=False)
    assert "avoid" in fb.text() and "avoiding the stove" in fb.text()


def test_recall_threshold_triggers_before_contact(plan):
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)},
             config=RunConfig(recall_threshold=0.05))
    fb = ep.feedback
    assert 0.0 <= fb.margin < 0.05 and fb.threshold == 0.05
    ep0 = run(plan, PointEnv(), {"mpc": Straight(TARGET)})
    assert fb.step < ep0.feedback.step


def test_recall_handler_gets_feedback_and_its_plan_is_executed(plan):
    home = plan_of({"instruction": "go home", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.0, 0.2, 0.25]}, "description": "retreat"}]})
    seen = []

    def handler(rc):
        seen.append(rc)
        return home if rc.attempt == 1 else None

    straight = Straight(TARGET)
    ep = run(plan, PointEnv(), {"mpc": straight}, recall=handler)
    # the replacement plan also runs on "mpc" = Straight(TARGET), which never reaches its point
    assert len(seen) == 2 and seen[0].feedback.constraint.kind == "avoid"
    assert seen[0].plan is plan and seen[1].plan is home
    assert seen[0].history[-1].step == seen[0].feedback.step
    # its goal's 5 s deadline passes: a violation of the goal clause
    second = seen[1].feedback
    assert second.reason is Reason.VIOLATION and second.constraint.kind == "goal"
    assert second.local_step == 250 and second.step == seen[0].feedback.step + 250
    assert ep.status is EpisodeStatus.FAILED and ep.plan is home
    assert [e.kind for e in ep.events].count(EventKind.REPLAN) == 1
    # now with an executor that does reach it: the episode recovers
    ep2 = run(plan, PointEnv(), {"mpc": straight, "retreat": Straight((0.0, 0.2, 0.25))},
              recall=lambda rc: _renamed(home, "retreat"))
    assert ep2.succeeded
    assert [o.status for o in ep2.outcomes] == [SubtaskStatus.VIOLATED, SubtaskStatus.COMPLETED]
    assert ep2.outcomes[1].start_step == ep2.outcomes[0].end_step


def _renamed(plan, executor):
    from dataclasses import replace

    return replace(plan, subtasks=tuple(replace(s, executor=executor) for s in plan.subtasks))


def test_max_recalls_bounds_the_replanning(plan):
    calls = []
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)},
             recall=lambda rc: calls.append(rc) or plan, config=RunConfig(max_recalls=2))
    assert len(calls) == 2 and ep.status is EpisodeStatus.FAILED
    assert len(ep.events_of(EventKind.RECALL)) == 3


def test_timeout_recalls_with_the_unmet_goal():
    plan = plan_of(reach_avoid_spec(point=(0.2, 0.3, 0.2)))
    ep = run(plan, PointEnv(), {"mpc": Straight(HOME, speed=0.0)}, config=RunConfig(max_steps=25))
    assert ep.status is EpisodeStatus.FAILED and ep.steps == 24
    fb = ep.feedback
    assert fb.reason is Reason.TIMEOUT and fb.constraint.kind == "goal"
    assert fb.rho_hi == np.inf  # the goal's window is still open ...
    # ... so the margin is how close it came: tolerance - distance from HOME to the point
    d = np.linalg.norm(np.subtract(HOME, (0.2, 0.3, 0.2)))
    assert fb.margin == pytest.approx(0.01 - d)
    assert ep.outcomes[0].status is SubtaskStatus.TIMED_OUT


def test_mpc_reach_avoid_completes_clear_of_the_keep_out(plan, tmp_path):
    mpc = MpcExecutor()
    path = tmp_path / "h.jsonl"
    ep = run(plan, PointEnv(), {"mpc": mpc}, config=RunConfig(history_path=path))
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    out = ep.outcomes[0]
    assert out.status is SubtaskStatus.COMPLETED and out.robustness > 0
    recs = read_history(path)
    assert len(recs) == ep.steps + 1 and recs == list(ep.history)
    assert recs[-1].events[0].data["robustness"] == pytest.approx(out.robustness)
    assert min(r.signals["avoid.stove"] for r in recs) >= 0
    assert min(r.signals["avoid.stove"] for r in recs) < 0.05  # the detour really was needed
    assert recs[-1].signals["goal_position.end_effector"] > 0
    assert set(recs[-1].robustness) == {"0.goal", "1.avoid", "formula"}


def test_switch_to_mpc_when_the_policy_nears_the_obstacle(plan):
    rule = SwitchRule(primary="policy", fallback="mpc", trigger="avoid.stove", below=0.06)
    policy = Straight(TARGET)
    ep = run(plan, PointEnv(), {"policy": policy, "mpc": MpcExecutor()},
             switches={0: rule})
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    sw = ep.events_of(EventKind.SWITCH)
    assert len(sw) == 1 and sw[0].data["to"] == "mpc" and sw[0].data["why"] == "trigger"
    assert ep.outcomes[0].executors == ("policy", "mpc")
    assert ep.outcomes[0].clause_robustness["1.avoid"] >= 0
    assert [h.executor for h in ep.history][:2] == ["policy", "policy"]


def test_fallback_hands_back_to_the_policy_near_the_goal(plan):
    # MPC takes over at the keep-out's edge and hands back within 5 cm of the target
    rule = SwitchRule(primary="policy", fallback="mpc", trigger="avoid.stove", below=0.06,
                      hand_back="goal_position.end_effector", reached=-0.04)
    policy = Straight(TARGET)
    ep = run(plan, PointEnv(), {"policy": policy, "mpc": MpcExecutor()}, switches={0: rule})
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    whys = [e.data["why"] for e in ep.events_of(EventKind.SWITCH)]
    assert whys == ["trigger", "hand_back"]
    hand_back = ep.events_of(EventKind.SWITCH)[1].step
    assert [h.executor for h in ep.history if h.step > hand_back] == ["policy"] * (
        ep.steps - hand_back)
    assert min(h.signals["avoid.stove"] for h in ep.history) >= 0
    # the policy was restarted with the samples recorded so far
    assert policy.starts[-1][1]["avoid.stove"] == hand_back


def test_switcher_hands_back_once_the_region_is_reached():
    sw = Switcher(SwitchRule("policy", "mpc", trigger="clear", below=0.02,
                             hand_back="pregrasp", reached=0.0))
    seq = [(0.1, -1), (0.01, -1), (0.0, -0.5), (0.05, 0.001), (0.1, 0.2)]
    got = [sw.update({"clear": c, "pregrasp": g}) for c, g in seq]
    assert got == [("policy", None), ("mpc", "trigger"), ("mpc", None), ("policy", "hand_back"),
                   ("policy", None)]
    # handed back inside the trigger zone: no flip back until the channel has recovered
    sw = Switcher(SwitchRule("policy", "mpc", trigger="clear", below=0.02,
                             hand_back="pregrasp", reached=0.0))
    seq = [(0.01, -1), (0.01, 0.1), (0.0, 0.1), (0.03, 0.1), (0.01, 0.1)]
    got = [sw.update({"clear": c, "pregrasp": g})[1] for c, g in seq]
    assert got == ["trigger", "hand_back", None, None, "trigger"]
    with pytest.raises(RuntimeLoopError, match="channel 'nope'"):
        Switcher(SwitchRule("a", "b", trigger="nope")).update({"clear": 1.0})
    with pytest.raises(RuntimeLoopError, match="name two executors"):
        SwitchRule("a", "a", trigger="x")


def test_history_keeps_the_last_L_and_refuses_to_overwrite(plan, tmp_path):
    path = tmp_path / "h.jsonl"
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)},
             config=RunConfig(history_length=5, history_path=path))
    assert len(ep.history) == 5 and ep.history[-1].step == ep.steps
    assert len(path.read_text().splitlines()) == ep.steps + 1
    before = path.read_text()
    with pytest.raises(OutputExistsError, match="already exists"):
        run(plan, PointEnv(), {"mpc": Straight(TARGET)}, config=RunConfig(history_path=path))
    assert path.read_text() == before
    run(plan, PointEnv(), {"mpc": Straight(TARGET)},
        config=RunConfig(history_path=path, overwrite=True))


def test_history_records_round_trip_with_infinite_bounds(plan, tmp_path):
    path = tmp_path / "h.jsonl"
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, config=RunConfig(history_path=path))
    first = json.loads(path.read_text().splitlines()[0])
    assert first["robustness"]["1.avoid"][0] == "-inf"  # G's lower bound before the window ends
    back = read_history(path)
    assert back == list(ep.history)
    assert back[0].robustness["0.goal"][1] == np.inf


def test_on_satisfied_replan_needs_and_calls_the_handler(plan):
    with pytest.raises(RuntimeLoopError, match="recall handler"):
        run(plan, PointEnv(), config=RunConfig(on_satisfied="replan"))
    two = plan_of({"instruction": "a then b", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.0, 0.2, 0.25]}, "description": "a"},
        {"skill": "move_to", "params": {"point": [0.05, 0.2, 0.25]}, "description": "b"}]})
    calls = []
    ep = run(two, PointEnv(), {"mpc": _Goto()}, recall=lambda rc: calls.append(rc) or None,
             config=RunConfig(on_satisfied="replan"))
    assert ep.succeeded and [c.feedback.reason for c in calls] == [Reason.COMPLETED] * 2
    assert [c.attempt for c in calls] == [1, 2]
    assert [c.feedback.subtask for c in calls] == [0, 1]


class _Goto:
    """Goes to the subtask's motion point."""

    def start(self, subtask, formula, past):
        self.inner = Straight(subtask.motion.point, speed=0.2)

    def act(self, scene, state, subtask, step):
        return self.inner.act(scene, state, subtask, step)


def test_only_the_active_subtask_clauses_are_monitored():
    two = plan_of({"instruction": "a then b", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.0, 0.2, 0.25]}, "description": "a"},
        {"skill": "move_to", "params": {"point": [-0.22, 0.25, 0.25]}, "description": "b",
         "constraints": [{"kind": "avoid", "applies_to": ["white_bowl"]}]}]})
    ep = run(two, PointEnv(), {"mpc": _Goto()})
    a = [r for r in ep.history if r.subtask == 0]
    b = [r for r in ep.history if r.subtask == 1]
    assert set(a[0].robustness) == {"0.goal", "formula"}
    assert set(b[0].robustness) == {"0.goal", "1.avoid", "formula"}
    # subtask b goes into the bowl's keep-out: violated, although a never was
    assert ep.feedback.subtask == 1 and ep.feedback.constraint.kind == "avoid"
    assert b[0].step == a[-1].step  # handed over at the completing sample


def test_task_anchored_windows_are_shifted_by_the_start_step():
    spec = {"instruction": "x", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.0, 0.2, 0.25]}, "description": "a"},
        {"skill": "move_to", "params": {"point": [0.05, 0.2, 0.25]}, "description": "b",
         "constraints": [{"kind": "time_window", "start": 0, "end": 1}]}]}
    plan = plan_of(spec)
    # a takes ~0.4 s, so b has ~0.6 s of its task-anchored 1 s window left
    ep = run(plan, PointEnv(), {"mpc": _Goto()})
    start = ep.outcomes[1].start_step
    fmt = str(ep.events_of(EventKind.START)[1].data["formula"])
    assert f"F[0,{50 - start}]" in fmt


def test_config_errors_say_what_to_do():
    with pytest.raises(RuntimeLoopError, match="on_satisfied must be one of 'next', 'replan'"):
        RunConfig(on_satisfied="later")
    with pytest.raises(RuntimeLoopError, match="history_length must be an integer >= 1"):
        RunConfig(history_length=0)
    with pytest.raises(RuntimeLoopError, match="completion must be one of"):
        RunConfig(completion="soon")
    with pytest.raises(RuntimeLoopError, match="no executor named 'mpc'"):
        run(plan_of(reach_avoid_spec()), PointEnv(), {"other": Straight(TARGET)}, substitute=None)


class _MovingBowl(PointEnv):
    """The white bowl slides 6 cm to the right at step 10."""

    def observe(self):
        if self.steps < 10:
            return self.scene
        bowl = self.scene.get("white_bowl")
        x, y, z = bowl.position
        return self.scene.with_poses({"white_bowl": Pose((x + 0.06, y, z), bowl.pose.yaw)})


def test_references_rebind_to_live_poses_every_step():
    plan = plan_of({"instruction": "above the bowl", "subtasks": [
        {"skill": "move_to", "params": {"target": "white_bowl", "offset": [0, 0, "10 cm"]},
         "description": "move 10 cm above the white bowl"}]})
    env = _MovingBowl()
    ep = run(plan, env, {"mpc": MpcExecutor()})
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    moved = np.asarray(env.observe().get("white_bowl").position) + (0, 0, 0.1)
    assert np.linalg.norm(env.p - moved) < 0.01  # where the bowl is now, not where it was
    assert ep.history[-1].observation["white_bowl"][0] == pytest.approx(moved[0])


def test_runs_do_not_depend_on_python_string_hashing():
    # regression: the LP's pieces came from a set, so two processes (different PYTHONHASHSEED)
    # built their constraints in different orders and the same seeded run took different paths
    import os
    import subprocess
    import sys

    code = (
        "from tests.runtime.test_loop import plan_of, reach_avoid_spec\n"
        "from tests.runtime.fakes import PointEnv\n"
        "from stepstl.runtime import MpcExecutor, run\n"
        "ep = run(plan_of(reach_avoid_spec()), PointEnv(), {'mpc': MpcExecutor()})\n"
        "print(ep.steps, [round(float(v), 12) for v in ep.history[-1].robot['ee_position']])\n"
    )
    outs = set()
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env=env, check=True, cwd=os.path.dirname(os.path.dirname(
                                  os.path.dirname(os.path.abspath(__file__)))))
        outs.add(done.stdout.strip())
    assert len(outs) == 1, outs


def test_time_windowed_subtask_completes_inside_its_window():
    # "between 2 and 3 s": reachable in ~1.3 s at full speed, so arriving early must not count
    spec = {
        "instruction": "move to the point between 2 and 3 seconds, avoiding the stove",
        "subtasks": [{"skill": "move_to", "params": {"point": list(TARGET)},
                      "description": "move to the point",
                      "constraints": [{"kind": "time_window", "start": 2, "end": 3}]}],
        "constraints": [{"kind": "avoid", "applies_to": ["stove"]}],
    }
    plan = plan_of(spec)
    window = plan.subtasks[0].window
    assert (window.lo, window.hi) == (100, 150)
    ep = run(plan, PointEnv(), {"mpc": MpcExecutor()})
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    done = ep.outcomes[0]
    assert done.status is SubtaskStatus.COMPLETED and done.robustness > 0
    assert window.lo <= ep.steps <= window.hi
    assert min(r.signals["avoid.stove"] for r in ep.history) >= 0


def test_one_history_length_is_used_all_the_way_to_the_planner(plan):
    # L = 0.2 s = 10 records: the loop's buffer, the recall context and what the planner gets
    from stepstl.errors import PlannerError
    from stepstl.planner import PlanRequest
    from stepstl.runtime import Replanner
    from stepstl.spec import TaskSpec

    seen = []

    class Capture:
        name = "capture"

        def plan(self, request):
            seen.append(request.recall)
            raise PlannerError("no answer")

    spec = TaskSpec.model_validate(reach_avoid_spec())
    replanner = Replanner(Capture(), PlanRequest(spec.instruction, tabletop_scene()), spec)
    contexts = []

    def handler(rc):
        contexts.append(rc)
        return replanner(rc)

    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, recall=handler,
             config=RunConfig(history_length="0.2 s"))
    assert len(ep.history) == 10 and ep.steps > 10
    assert len(contexts[0].history) == 10 and contexts[0].history[-1].step == ep.steps
    assert len(seen[0].history) == 10  # Replanner passes all L records, no cut of its own
    assert seen[0].history[-1]["step"] == ep.steps
    assert RunConfig(history_length=7).history_records(0.02) == 7
