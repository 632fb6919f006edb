"""The VLM-MPC-Cost baseline: the cost compile target, the cost MPC objective against a naive
reference, and the loop with cost-threshold recall and scalar feedback (kinematic point robot,
no simulator)."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.compiler.cost import CostWeights, atemporal, cost_objective
from stepstl.errors import SpecError
from stepstl.planner.base import PlanRequest
from stepstl.runtime import (
    Check,
    EpisodeStatus,
    Feedback,
    Reason,
    RunConfig,
    SubtaskStatus,
    read_history,
    run,
)
from stepstl.runtime.cost import (
    CostFeedback,
    CostMpcExecutor,
    CostReplanner,
    CostSupervisor,
    cost_feedback,
    cost_history,
)
from stepstl.stl import parse
from stepstl.stl.ast import Always, Eventually
from stepstl.world import tabletop_scene

from .fakes import PointEnv, Straight
from .test_loop import TARGET, plan_of, reach_avoid_spec


@pytest.fixture(scope="module")
def plan():
    return plan_of(reach_avoid_spec())


# --- the compile target --------------------------------------------------------------------

def test_atemporal_strips_every_temporal_operator():
    phi = parse("F[2,5](a >= 0 & G[0,3](b <= 1)) | (c >= 0 U[0,4] d >= 2)")
    assert atemporal(phi) == parse("(a >= 0 & b <= 1) | d >= 2")
    assert atemporal(parse("!(x >= 1)")) == parse("!(x >= 1)")


def test_goal_becomes_a_progress_term_with_a_deadline_and_the_avoid_a_safety_term(plan):
    sub = plan.subtasks[0]
    obj = cost_objective(sub, 0, CostWeights(goal=2.0, safety=30.0))
    goal, avoid = obj.terms
    assert (goal.label, goal.kind, goal.weight, goal.deadline) == ("0.goal", "goal", 2.0, 250)
    assert (avoid.label, avoid.kind, avoid.weight, avoid.deadline) == ("1.avoid", "safety",
                                                                      30.0, None)
    assert goal.body == parse("goal_position.end_effector >= 0")
    # a subtask activated at step 100 has 150 steps left of its task-anchored deadline
    assert cost_objective(sub, 100).terms[0].deadline == 150


def test_sample_costs_are_weighted_hinges_and_lateness_is_a_failure(plan):
    obj = cost_objective(plan.subtasks[0], 0, CostWeights(goal=2.0, safety=30.0, deadline=5.0))
    z = {"goal_position.end_effector": -0.1, "avoid.stove": -0.01}
    costs = obj.sample_costs(z, 10)
    assert costs == pytest.approx({"0.goal": 0.2, "1.avoid": 0.3})
    assert obj.failure_cost(z, 10) == pytest.approx(0.3)  # the goal's distance is progress
    late = obj.sample_costs(z, 260)  # 10 steps (0.2 s) after the deadline
    assert late["0.goal.late"] == pytest.approx(5.0 * 0.1 * 10 * 0.02)
    assert obj.failure_cost(z, 260) == pytest.approx(0.3 + 0.1)
    ok = {"goal_position.end_effector": 0.003, "avoid.stove": 0.2}
    assert obj.failure_cost(ok, 400) == 0.0 and sum(obj.sample_costs(ok, 400).values()) == 0.0


def test_not_before_is_dropped_with_its_label():
    spec = reach_avoid_spec()
    spec["subtasks"][0]["constraints"] = [{"kind": "time_window", "start": 2, "end": 3}]
    sub = plan_of(spec).subtasks[0]
    kinds = [c.kind for c in sub.clauses]
    obj = cost_objective(sub)
    if "not_before" in kinds:
        assert obj.dropped == (f"{kinds.index('not_before')}.not_before",)
    assert all(t.kind in ("goal", "safety") for t in obj.terms)
    assert [t.deadline for t in obj.terms if t.kind == "goal"] == [150]


def test_weights_and_formula_shape_are_checked(plan):
    with pytest.raises(SpecError, match=r"CostWeights.safety must be a finite number >= 0, "
                                        r"got -1"):
        CostWeights(safety=-1)
    with pytest.raises(SpecError, match=r"the formula has 1 conjuncts for 2 clauses"):
        cost_objective(plan.subtasks[0], formula=parse("a >= 0"))


# --- the objective ----------------------------------------------------------------------------

def naive_cost(obj, z_rows, P, dt, w_late):
    """Sum over predicted samples 1..H of weighted hinges, in plain Python."""
    total = 0.0
    for k, z in enumerate(z_rows):
        if k == 0:
            continue
        for t in obj.terms:
            h = max(-obj.margins({n: np.array([z[n]]) for n in obj.names})[t.label][0], 0.0)
            w = t.weight
            if t.deadline is not None:
                w += w_late * max(P + k - t.deadline, 0) * dt
            total += w * h
    return total


@functools.lru_cache(maxsize=1)
def _reach_avoid_parts():
    from stepstl.control import EndEffectorConfig, EndEffectorKinematics

    sub = plan_of(reach_avoid_spec()).subtasks[0]
    obj = cost_objective(sub, 0, CostWeights(goal=1.0, safety=20.0, deadline=4.0))
    return sub, obj, EndEffectorKinematics(EndEffectorConfig(dt=0.02, v_max=0.25))


@settings(max_examples=8, deadline=None)
@given(st.lists(st.floats(-0.25, 0.25), min_size=9, max_size=9), st.integers(0, 300))
def test_cost_problem_matches_the_naive_sum_and_smooth_converges(flat, P):
    import torch

    from stepstl.control import CostConfig
    from stepstl.control.cost import CostProblem

    sub, obj, model = _reach_avoid_parts()
    scene = tabletop_scene()

    def signals(states, actions):
        from stepstl.world import RobotState

        p = states[..., :3]
        rs = RobotState(p, torch.zeros_like(p), torch.zeros(p.shape[:-1], dtype=p.dtype))
        return dict(sub.signals(rs, scene))

    x0 = np.array([-0.2, 0.3, 0.2])
    H = 3
    acts = torch.tensor(flat, dtype=torch.float64).reshape(1, H, 3)
    past = {n: np.zeros(P) for n in sub.formula.signals()}
    prob = CostProblem(model, sub.formula, signals, x0, past, H,
                       CostConfig(beta=500.0, bound_weight=0.0), obj)
    acts = prob.clamp(acts)
    ev = prob.exact(acts)
    states = prob.rollout(acts)
    sig = signals(states, acts)
    rows = [{n: float(v[0, k]) for n, v in sig.items()} for k in range(H + 1)]
    assert ev.objective[0] == pytest.approx(naive_cost(obj, rows, P, 0.02, 4.0), abs=1e-9)
    fail = max(sum(obj.sample_costs(r, P + k).get(lab, 0.0)
                   for lab in ("1.avoid", "0.goal.late")) for k, r in enumerate(rows) if k)
    assert -ev.robustness[0] == pytest.approx(fail, abs=1e-9)
    J, _ = prob.smooth(acts)
    # softplus_beta(x) - max(x, 0) <= log(2) / beta per sample and term
    gap = (H * (1 + 20 + 4 * 0.02 * (P + H))) * math.log(2) / 500.0 + 1e-9
    assert 0.0 <= float(J[0]) - ev.objective[0] <= gap


# --- the loop ---------------------------------------------------------------------------------

def test_without_clause_recall_a_violated_clause_does_not_end_the_episode(plan):
    config = RunConfig(clause_recall=False, completion="reached")
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, config=config, supervisors=[])
    assert ep.succeeded  # drove through the keep-out: only a supervisor could have objected
    assert min(r.signals["avoid.stove"] for r in ep.history) < 0
    # with clause recall the same drive fails on the avoid clause
    assert run(plan, PointEnv(), {"mpc": Straight(TARGET)}).feedback.constraint.kind == "avoid"


def test_reached_completion_ignores_the_window_the_goal_formula_has():
    spec = reach_avoid_spec()
    spec["subtasks"][0]["constraints"] = [{"kind": "time_window", "start": 2, "end": 3}]
    spec["constraints"] = []
    plan = plan_of(spec)
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)},
             config=RunConfig(completion="reached", clause_recall=False), supervisors=[])
    assert ep.succeeded and ep.outcomes[0].end_step < 100  # long before the window opens
    # under STL the completion belongs in the window (docs/timing.md): arriving before it
    # opens breaks the not_before clause G[0,99](!goal)
    ep2 = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, supervisors=[])
    assert not ep2.succeeded and ep2.feedback.constraint.kind == "not_before"
    assert ep2.feedback.step < 100


def test_cost_supervisor_recalls_with_the_scalar_cost_only(plan, tmp_path):
    path = tmp_path / "h.jsonl"
    weights = CostWeights(safety=50.0)
    sup = CostSupervisor([], weights)
    seen = []

    def handler(recall):
        seen.append(recall)
        return None

    replanner_like = handler
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, supervisors=[sup], recall=replanner_like,
             config=RunConfig(clause_recall=False, completion="reached", history_path=path))
    assert ep.status is EpisodeStatus.FAILED
    recs = read_history(path)
    first_bad = next(r for r in recs if r.signals["avoid.stove"] < 0)
    assert ep.steps == first_bad.step  # the first sample inside the keep-out
    assert recs[-1].invariants["cost"] == pytest.approx(50.0 * first_bad.signals["avoid.stove"])
    assert all(r.invariants["cost"] == 0.0 for r in recs[:-1])
    fb = cost_feedback(seen[0].feedback, sup.cost, weights.threshold)
    assert isinstance(fb, CostFeedback) and fb.constraint is None and fb.signals == {}
    assert fb.step == -1 and fb.cost == pytest.approx(-50.0 * first_bad.signals["avoid.stove"])
    assert "avoid" not in fb.text() and "stove" not in fb.text() and "cost" in fb.text()
    d = fb.to_dict()
    assert set(d) == {"reason", "subtask", "description", "cost", "threshold", "robot", "scene"}
    json.dumps(d, allow_nan=False)
    hist = cost_history(seen[0].history)
    assert all(h["signals"] == {} and h["robustness"] == {} and h["events"] == []
               for h in hist)
    assert hist[-1]["invariants"] == {"cost": pytest.approx(-sup.cost)}


def test_inner_supervisor_margins_are_priced_into_the_cost(plan):
    class Broken:
        def start(self, *a, **k):
            pass

        def complete(self, *a, **k):
            pass

        def check(self, obs):
            return [Check("kept.0.goal", -0.02, None), Check("undisturbed.mug", 0.5, None)]

    sup = CostSupervisor([Broken()], CostWeights(safety=10.0, threshold=0.1))
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET, speed=0.0)}, supervisors=[sup],
             config=RunConfig(clause_recall=False, completion="reached"))
    assert ep.status is EpisodeStatus.FAILED and ep.steps == 0
    assert sup.cost == pytest.approx(0.2) and sup.costs["undisturbed.mug"] == 0.0
    assert ep.feedback.label == "cost" and ep.feedback.margin == pytest.approx(0.1 - 0.2)


def test_cost_replanner_gives_the_planner_no_clause(plan):
    from stepstl.planner import make_planner

    sup = CostSupervisor([], CostWeights())
    asked = []

    class Spy:
        def plan(self, request):
            asked.append(request.recall)
            return make_planner("rules").plan(request)

    spec_req = PlanRequest("Move to the point.", tabletop_scene())
    from stepstl.spec import TaskSpec

    spec = TaskSpec.model_validate(reach_avoid_spec())
    rp = CostReplanner(Spy(), spec_req, spec, supervisor=sup)
    ep = run(plan, PointEnv(), {"mpc": Straight(TARGET)}, supervisors=[sup], recall=rp,
             config=RunConfig(clause_recall=False, completion="reached", max_recalls=1))
    assert asked, "the planner was never recalled"
    ctx = asked[0]
    assert isinstance(ctx.feedback, CostFeedback) and ctx.feedback.constraint is None
    # its own plan comes back as cost terms over the predicates, without temporal operators
    assert all("hinge" in f and "F[" not in f and "G[" not in f for f in ctx.formulas)
    assert all(h["signals"] == {} for h in ctx.history)
    assert rp.attempts and rp.attempts[0].feedback.cost > 0
    # a retry with references re-bound is all a scalar cost supports
    revs = rp.attempts[0].to_dict()["revisions"]
    assert revs and all(r["old"] is None and r["new"] is None for r in revs)
    assert ep.status is EpisodeStatus.FAILED


def test_cost_mpc_reaches_the_point_clear_of_the_keep_out(plan, tmp_path):
    path = tmp_path / "h.jsonl"
    sup = CostSupervisor([], CostWeights())
    ep = run(plan, PointEnv(), {"mpc": CostMpcExecutor()}, supervisors=[sup],
             config=RunConfig(clause_recall=False, completion="reached", history_path=path))
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    assert ep.outcomes[0].status is SubtaskStatus.COMPLETED
    recs = read_history(path)
    assert min(r.signals["avoid.stove"] for r in recs) >= 0
    assert min(r.signals["avoid.stove"] for r in recs) < 0.05  # the detour was needed
    assert recs[-1].signals["goal_position.end_effector"] > 0
