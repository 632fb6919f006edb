"""The mixed-integer optimizer: global optimum on linear problems, checked against exact
robustness, random search and the SLP on random formulas."""

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stepstl.control import (
    MPC,
    CostConfig,
    DoubleIntegrator,
    MILPConfig,
    MILPOptimizer,
    MPCConfig,
    Problem,
    Unicycle,
)
from stepstl.control.benchmarks import nonlinear_reach_avoid, position_signals, reach_avoid
from stepstl.errors import ControlError
from stepstl.stl import And, F, G, Implies, Not, Or, U, signal
from stepstl.stl.robustness import robustness


def test_milp_finds_reach_avoids_global_optimum():
    # the goal is a unit square: 0.5 is the most any plan can reach
    p = reach_avoid(10)
    cfg = MPCConfig(horizon=10, shrinking=True, optimizer="milp",
                    cost=CostConfig(robustness_weight=10.0))
    r = MPC(p.dynamics, p.formula, p.signals, cfg).solve(p.x0)
    assert r.satisfied and math.isclose(r.robustness, 0.5, abs_tol=1e-4)
    trace = {"px": r.states[:, 0], "py": r.states[:, 1]}
    assert math.isclose(robustness(p.formula, trace), r.robustness, abs_tol=1e-12)


# -- random formulas: the optimum bounds every plan ---------------------------------------------

_PREDICATES = [signal("px") >= 1.0, signal("px") <= 2.0, signal("py") >= 0.5,
               signal("py") <= 1.5, signal("px") + signal("py") >= 2.5,
               signal("px") - signal("py") <= 0.5]


def _formulas():
    leaves = st.sampled_from(_PREDICATES)

    def grow(children):
        window = st.tuples(st.integers(0, 2), st.integers(0, 3)).map(lambda w: (w[0], w[0] + w[1]))
        return st.one_of(
            st.tuples(children, children).map(lambda ab: And(ab)),
            st.tuples(children, children).map(lambda ab: Or(ab)),
            st.tuples(children, children).map(lambda ab: Implies(*ab)),
            children.map(Not),
            st.tuples(children, window).map(lambda a: F(a[0], *a[1])),
            st.tuples(children, window).map(lambda a: G(a[0], *a[1])),
            st.tuples(children, children, window).map(lambda a: U(a[0], a[1], *a[2])),
        )

    return st.recursive(leaves, grow, max_leaves=5)


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(phi=_formulas())
def test_milp_optimum_is_the_exact_robustness_and_beats_every_other_plan(phi):
    H = 5
    model = DoubleIntegrator(2)
    x0 = np.array([0.5, 0.5, 0.0, 0.0])
    problem = Problem(model, phi, position_signals, x0, {}, H, CostConfig(robustness_weight=1.0))
    opt = MILPOptimizer(MILPConfig(mip_rel_gap=0.0))
    out = opt.optimize(problem, None, torch.Generator().manual_seed(0))
    # the program's robustness variable is the plan's exact robustness at the optimum ...
    assert math.isclose(opt.last_bound, out.robustness, abs_tol=1e-5), (opt.last_bound, out.robustness)
    # ... and no plan inside the state box does better: random plans (a naive search) and the
    # local SLP (the program keeps states 1e-5 inside the box: the optimum may trail by that)
    plans = problem.sample_uniform(512, torch.Generator().manual_seed(1))
    ev = problem.exact(plans)
    inside = ev.violation <= 0
    assert inside.any()
    assert ev.robustness[inside].max() <= out.robustness + 1e-4
    slp = MPC(model, phi, position_signals,
              MPCConfig(horizon=H, cost=CostConfig(robustness_weight=1.0))).solve(x0)
    if slp.bound_violation == 0:
        assert slp.robustness <= out.robustness + 1e-4


def test_milp_respects_past_samples_and_the_state_box():
    # a goal already visited in the past: the optimum only has to keep the avoidance
    p = reach_avoid(10)
    past = {"px": np.array([7.5, 7.5]), "py": np.array([8.5, 8.5])}
    problem = Problem(p.dynamics, p.formula, p.signals, np.array([7.5, 8.5, 0.9, 0.0]), past, 8,
                      CostConfig(robustness_weight=10.0))
    out = MILPOptimizer().optimize(problem, None, torch.Generator())
    assert out.violation == 0.0 and out.robustness > 0
    states = p.dynamics.rollout(problem.x0, torch.as_tensor(out.actions[None]))[0].numpy()
    assert np.all(states[1:, 2:] <= 1.0) and np.all(states[1:, :2] <= 10.0)


def test_milp_refuses_nonlinear_models_and_bad_settings():
    p = nonlinear_reach_avoid(15)
    problem = Problem(p.dynamics, p.formula, p.signals, p.x0, {}, 15, CostConfig())
    assert isinstance(p.dynamics, Unicycle)
    with pytest.raises(ControlError, match="needs a linear model"):
        MILPOptimizer().optimize(problem, None, torch.Generator())
    with pytest.raises(ControlError, match="time_limit_s must be a finite number > 0"):
        MILPConfig(time_limit_s=0)
    with pytest.raises(ControlError, match="expected a MILPConfig"):
        MILPOptimizer({"time_limit_s": 1})  # type: ignore[arg-type]
    with pytest.raises(ControlError, match="milp must be a MILPConfig"):
        MPCConfig(milp=3)  # type: ignore[arg-type]
