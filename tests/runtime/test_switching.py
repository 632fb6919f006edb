"""Plan-derived switching between a learned policy and MPC: rules from the plan's safety
clauses, the pre-grasp hand-back channel, hysteresis, switch events with clause and margin,
visible fallbacks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import RuntimeLoopError
from stepstl.runtime import EventKind, MpcExecutor, run
from stepstl.runtime.executors import Switcher, SwitchRule
from stepstl.runtime.switching import (
    RecoveryMpc,
    SwitchConfig,
    bind_policies,
    emphasized,
    plan_switching,
    pregrasp_channel,
    recovery_subtask,
    switch_rule,
    triggers,
)
from stepstl.skills import default_catalog
from stepstl.stl.robustness import robustness
from stepstl.world import tabletop_scene

from .fakes import PointEnv, Straight
from .test_loop import TARGET, reach_avoid_spec


def pick_spec(obj: str = "red_cube"):
    return {"instruction": f"pick up the {obj} avoiding the stove",
            "subtasks": [{"skill": "pick", "params": {"object": obj},
                          "description": f"pick up the {obj}"}],
            "constraints": [{"kind": "avoid", "applies_to": ["stove"],
                             "text": "avoiding the stove"}]}


@pytest.fixture(scope="module")
def pick_plan():
    return compile_plan(pick_spec(), default_catalog(), tabletop_scene())


def test_policy_subtask_gets_a_rule_per_safety_clause_and_a_pregrasp_channel(pick_plan):
    sub = pick_plan.subtasks[0]
    assert sub.executor == "policy" and triggers(sub) == ("avoid.stove",)
    plan, rules = plan_switching(pick_plan, SwitchConfig(threshold=0.04, hysteresis=0.02))
    new = plan.subtasks[0]
    assert str(new.formula) == str(sub.formula)  # the monitored formula is unchanged
    assert pregrasp_channel("red_cube") in new.channels
    rule = rules(new)
    assert rule.triggers == ("avoid.stove",) and rule.below == 0.04 and rule.rearm == 0.02
    assert rule.hand_back == "pregrasp.red_cube" and (rule.primary, rule.fallback) == (
        "policy", "mpc")


def test_mpc_subtasks_and_subtasks_without_safety_clauses_get_no_rule(pick_plan):
    mpc_sub = dataclasses.replace(pick_plan.subtasks[0], executor="mpc")
    assert switch_rule(mpc_sub, SwitchConfig()) is None
    bare = compile_plan({"instruction": "pick up the red cube",
                         "subtasks": [{"skill": "pick", "params": {"object": "red_cube"},
                                       "description": "pick"}]},
                        default_catalog(), tabletop_scene())
    assert switch_rule(bare.subtasks[0], SwitchConfig()) is None


def test_bound_checkpoints_rename_only_their_skills(pick_plan):
    bound = bind_policies(pick_plan, {"pick"})
    assert bound.subtasks[0].executor == "policy:pick"
    assert bind_policies(pick_plan, {"push"}).subtasks[0].executor == "policy"
    plan, rules = plan_switching(bound)
    assert rules(plan.subtasks[0]).primary == "policy:pick"


def test_recovery_plans_the_pregrasp_goal_with_the_safety_clauses(pick_plan):
    plan, _ = plan_switching(pick_plan)
    sub = plan.subtasks[0]
    rec, phi = recovery_subtask(sub, sub.formula_at(0))
    kinds = [c.kind for c in rec.clauses]
    assert kinds[0] == "goal" and "avoid" in kinds and "pregrasp.red_cube" in phi.signals()
    assert "holding.red_cube" not in phi.signals()


def test_emphasized_safety_keeps_the_satisfaction_set_and_scales_robustness(pick_plan):
    sub = pick_plan.subtasks[0]
    phi = sub.formula_at(0)
    heavy = emphasized(sub, phi, 20.0, 0.0)
    idx = [c.kind for c in sub.clauses].index("avoid")
    names = sorted(phi.signals())
    for clear in (0.05, -0.01):
        trace = {n: np.full(5, 1.0) for n in names}
        trace["avoid.stove"] = np.full(5, clear)
        assert robustness(heavy.args[idx], trace) == pytest.approx(20 * clear)
        assert robustness(phi.args[idx], trace) == pytest.approx(clear)


def test_switcher_takes_the_least_trigger_and_rearms_with_hysteresis():
    sw = Switcher(SwitchRule("policy", "mpc", trigger=("a", "b"), below=0.02,
                             hand_back="pre", reached=0.0, rearm=0.03))
    seq = [(0.1, 0.5, -1), (0.3, 0.01, -1), (0.3, 0.01, 0.0), (0.3, 0.04, 0.0),
           (0.3, 0.06, 0.0), (0.3, 0.01, 0.0)]
    got = []
    for a, b, pre in seq:
        got.append(sw.update({"a": a, "b": b, "pre": pre})[1])
    # trigger on b; hand back; b at 0.04 < 0.02 + 0.03 keeps the trigger disarmed; 0.06 re-arms
    assert got == [None, "trigger", "hand_back", None, None, "trigger"]
    assert sw.blame == ("b", 0.01)
    with pytest.raises(RuntimeLoopError, match="rearm must be >= 0"):
        SwitchRule("p", "m", trigger="a", rearm=-0.1)


def test_switch_events_name_the_clause_its_margin_and_the_step():
    plan = compile_plan(reach_avoid_spec(), default_catalog(), tabletop_scene())
    plan = dataclasses.replace(plan, subtasks=tuple(
        dataclasses.replace(s, executor="policy") for s in plan.subtasks))
    plan, rules = plan_switching(plan, SwitchConfig(threshold=0.06))
    ep = run(plan, PointEnv(), {"policy": Straight(TARGET),
                                "mpc": RecoveryMpc(MpcExecutor())},
             switches=rules)
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    (sw,) = ep.events_of(EventKind.SWITCH)  # move_to has no object: no hand-back
    assert sw.data["clause"] == "1.avoid" and sw.data["channel"] == "avoid.stove"
    assert 0 <= sw.data["margin"] < 0.06 and sw.data["why"] == "trigger"
    rec = next(r for r in ep.history if r.step == sw.step)
    assert rec.signals["avoid.stove"] == pytest.approx(sw.data["margin"])
    assert "1.avoid at +" in sw.detail
    assert min(r.signals["avoid.stove"] for r in ep.history) >= 0


def test_a_missing_policy_falls_back_visibly_or_raises(pick_plan):
    plan = compile_plan(reach_avoid_spec(), default_catalog(), tabletop_scene())
    plan = dataclasses.replace(plan, subtasks=tuple(
        dataclasses.replace(s, executor="policy") for s in plan.subtasks))
    ep = run(plan, PointEnv(), {"mpc": MpcExecutor()})
    (fb,) = ep.events_of(EventKind.FALLBACK)
    assert fb.data == {"named": "policy", "executor": "mpc"} and "not given" in fb.detail
    assert ep.history[0].executor == "mpc"
    with pytest.raises(RuntimeLoopError, match="no executor named 'policy'"):
        run(plan, PointEnv(), {"mpc": MpcExecutor()}, substitute=None)
