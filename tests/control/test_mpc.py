"""STL-guided MPC: solves small problems, certifies them exactly, warm-starts, rejects bad input."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from stepstl.control import (
    MPC,
    CostConfig,
    EndEffectorConfig,
    EndEffectorKinematics,
    GradientConfig,
    GripperState,
    MPCConfig,
    Problem,
    SamplingConfig,
    SolveResult,
    Status,
    Unicycle,
    gripper_command,
)
from stepstl.control.benchmarks import (
    PROBLEMS,
    either_or,
    get_problem,
    position_signals,
    reach_avoid,
)
from stepstl.control.dynamics import DoubleIntegrator
from stepstl.control.linearized import LinearizedConfig, active_pieces, linearize, node_values
from stepstl.errors import ControlError, RegistryError
from stepstl.stl import And, F, G, Not, Or, U, parse, signal
from stepstl.stl.robustness import predicate_values, robustness
from stepstl.stl.smooth import smooth_robustness


def _config(p, optimizer="slp", **kw):
    cost = CostConfig(robustness_weight=10.0, action_weight=p.action_weight,
                      state_weight=p.state_weight)
    return MPCConfig(horizon=p.T, shrinking=True, optimizer=optimizer, cost=cost, **kw)


def _trace(p, states, actions):
    x = torch.as_tensor(states[None])
    a = torch.as_tensor(actions[None])
    return {k: v[0].numpy() for k, v in p.signals(x, a).items()}


def _inside_bounds(model, states, actions):
    return bool((states >= model.state_low - 1e-9).all() and (states <= model.state_high + 1e-9).all()
                and (actions >= model.action_low - 1e-12).all()
                and (actions <= model.action_high + 1e-12).all())


# -- solving ---------------------------------------------------------------------------------


def test_reach_avoid_T10_cold_solve_is_certified_by_exact_robustness():
    p = reach_avoid(10)
    mpc = MPC(p.dynamics, p.formula, p.signals, _config(p))
    r = mpc.solve(p.x0)
    assert isinstance(r, SolveResult) and r.status is Status.SATISFIED and r.satisfied
    # re-roll the plan independently of the controller and certify it
    states = p.dynamics.rollout(torch.as_tensor(p.x0), torch.as_tensor(r.actions[None]))[0].numpy()
    np.testing.assert_allclose(states, r.states)
    rho = robustness(p.formula, _trace(p, states, r.actions))
    assert rho > 0 and math.isclose(rho, r.robustness, rel_tol=1e-9)
    assert _inside_bounds(p.dynamics, states, r.actions)
    assert r.actions.shape == (10, 2) and r.iterations >= 1 and r.solve_time_s > 0
    assert not r.warm_started and r.step == 0


def test_reach_avoid_T10_closed_loop_satisfies_the_executed_trace():
    p = reach_avoid(10)
    mpc = MPC(p.dynamics, p.formula, p.signals, _config(p))
    x = p.x0.copy()
    states, actions = [x], []
    for k in range(p.T):
        r = mpc.step(x)
        assert r.step == k and r.warm_started == (k > 0)
        assert r.actions.shape == (p.T - k, 2)  # shrinking horizon
        x = p.dynamics.step(torch.as_tensor(x[None]), torch.as_tensor(r.action[None]))[0].numpy()
        states.append(x)
        actions.append(r.action)
    S, A = np.asarray(states), np.asarray(actions)
    assert robustness(p.formula, _trace(p, S, A)) > 0
    assert _inside_bounds(p.dynamics, S, A)
    # what the controller recorded is the executed trace (the last state is never a "current" one)
    np.testing.assert_allclose(mpc.past["px"], S[:-1, 0])


def _keep_out_task():
    """3-D reach with a keep-out circle in the plane, 10 Hz, 3 s."""
    dt = 0.1
    model = EndEffectorKinematics(EndEffectorConfig(dt=dt, v_max=0.5))
    ex, ey, ez = signal("ee_x"), signal("ee_y"), signal("ee_z")
    goal = And((ex >= 0.34, ex <= 0.36, ey >= 0.24, ey <= 0.26, ez >= 0.14, ez <= 0.16))
    phi = And((F(goal, 0, 3.0, dt=dt), G(signal("clear") >= 0, 0, 3.0, dt=dt)))
    c, radius = (0.2, -0.07), 0.1

    def signals(states, actions):
        p = states[..., :3]
        d = torch.sqrt((p[..., 0] - c[0]) ** 2 + (p[..., 1] - c[1]) ** 2 + 1e-12) - radius
        return {"ee_x": p[..., 0], "ee_y": p[..., 1], "ee_z": p[..., 2], "clear": d}

    return model, phi, signals, np.array([0.0, -0.3, 0.3])


def test_3d_reach_avoid_with_keep_out_circle_closed_loop():
    model, phi, signals, x = _keep_out_task()
    cfg = MPCConfig(horizon=10, optimizer="slp",
                    cost=CostConfig(robustness_weight=10.0, action_weight=1e-3),
                    linearized=LinearizedConfig(warm_iters=2, trust_region=0.5,
                                                spread_weight=0.05, keep_margin=0.005))
    mpc = MPC(model, phi, signals, cfg)
    xs = [x]
    for _ in range(31):
        r = mpc.step(x)
        assert np.all(np.abs(r.action) <= 0.5 + 1e-12)
        x = x + 0.1 * r.action
        xs.append(x)
    rho = robustness(phi, mpc.past)
    assert rho > 0, rho
    # the straight line passes through the circle: the executed path went around it
    assert min(mpc.past["clear"]) > 0


@pytest.mark.parametrize("optimizer", ["sampling", "gradient"])
def test_other_optimizers_keep_the_action_box_and_improve(optimizer):
    p = reach_avoid(10)
    cfg = _config(p, optimizer, sampling=SamplingConfig(samples=128, cold_iters=8),
                  gradient=GradientConfig(max_iters=15, cold_starts=4))
    mpc = MPC(p.dynamics, p.formula, p.signals, cfg)
    problem = Problem(p.dynamics, p.formula, p.signals, p.x0, {}, p.T, cfg.cost)
    start = problem.exact(problem.clamp(torch.zeros((1, p.T, 2), dtype=torch.float64)))
    r = mpc.solve(p.x0)
    assert np.all(r.actions >= -0.5) and np.all(r.actions <= 0.5)
    assert r.cost < float(start.objective[0])  # never worse than the zero plan, here better
    assert r.robustness > float(start.robustness[0])


def test_sampling_is_deterministic_given_the_seed():
    p = reach_avoid(10)
    cfg = _config(p, "sampling", sampling=SamplingConfig(samples=64, cold_iters=4))
    a = MPC(p.dynamics, p.formula, p.signals, cfg).solve(p.x0).actions
    b = MPC(p.dynamics, p.formula, p.signals, cfg).solve(p.x0).actions
    c = MPC(p.dynamics, p.formula, p.signals, dataclasses.replace(cfg, seed=1)).solve(p.x0).actions
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


# -- warm start ------------------------------------------------------------------------------


class _Recorder:
    """An optimizer that records the initial plan it is given and returns it unchanged."""

    def __init__(self):
        self.inits = []

    def optimize(self, problem, init, generator):
        from stepstl.control.optimizers import OptimizerOutput

        self.inits.append(None if init is None else np.array(init))
        plan = np.zeros((problem.H, problem.dynamics.action_dim)) if init is None else np.array(init)
        plan[:, 0] = 0.1 if init is None else plan[:, 0]
        plan = problem.clamp(torch.as_tensor(plan)[None])
        ev = problem.exact(plan)
        return OptimizerOutput(plan[0].numpy(), float(ev.objective[0]), float(ev.robustness[0]),
                               float(ev.violation[0]), float(ev.cost[0]), 1)


def test_warm_start_is_the_shifted_previous_plan():
    p = reach_avoid(10)
    rec = _Recorder()
    cfg = MPCConfig(horizon=5, optimizer="slp")
    mpc = MPC(p.dynamics, p.formula, p.signals, cfg, optimizer=rec)
    plan = np.linspace(-0.4, 0.4, 10).reshape(5, 2)
    first = mpc.solve(p.x0, init=plan)
    mpc.commit(first)
    expected = np.concatenate([plan[1:], np.zeros((1, 2))])
    np.testing.assert_allclose(mpc.warm_start, expected)
    second = mpc.step(first.states[1])
    np.testing.assert_allclose(rec.inits[-1], expected)
    assert second.warm_started and second.step == 1
    mpc.reset()
    assert mpc.warm_start is None and mpc.steps == 0
    assert not mpc.solve(p.x0).warm_started and rec.inits[-1] is None


def test_slp_warm_replan_starts_from_the_shift_and_stays_certified():
    p = reach_avoid(10)
    mpc = MPC(p.dynamics, p.formula, p.signals, _config(p))
    r0 = mpc.step(p.x0)
    x1 = r0.states[1]
    r1 = mpc.solve(x1)
    # the shifted plan is already certified, so the re-plan is too, from the recorded sample on
    assert r1.warm_started and r1.status is Status.SATISFIED
    assert r1.actions.shape == (9, 2)


# -- pieces of the mode-fixed robustness ------------------------------------------------------

X, Y = signal("x"), signal("y")
FORMULAS = [
    And((G(X >= 0.0, 0, 5), F(Y <= 1.0, 2, 8))),
    Or((G(X >= 0.5, 1, 3), F(And((X <= -0.2, Y >= 0.3)), 0, 6))),
    U(X >= -0.5, Y >= 0.8, 0, 7),
    Not(U(X >= -0.5, Y >= 0.8, 1, 7)),
    Not(And((F(X >= 0.7, 0, 4), G(Y >= -0.9, 0, 9)))),
    parse("G[0,4] (x >= 0 -> F[0,3] y >= 0.5)"),
]


@pytest.mark.parametrize("phi", FORMULAS, ids=[str(f) for f in FORMULAS])
def test_min_over_active_pieces_is_the_exact_robustness(phi):
    rng = np.random.default_rng(0)
    for _ in range(25):
        n = int(rng.integers(4, 14))
        trace = {"x": rng.normal(size=n), "y": rng.normal(size=n)}
        values = node_values(phi, trace, n)
        rho = robustness(phi, trace)
        pieces = active_pieces(phi, values, n)
        if not math.isfinite(rho):
            continue
        got = min(s * predicate_values(pred, trace)[t] for pred, t, s in pieces)
        assert math.isclose(got, rho, rel_tol=0, abs_tol=1e-12), (got, rho)


def test_problem_exact_scores_past_plus_prediction_plus_hold():
    p = reach_avoid(10)
    past = {"px": np.array([1.0, 1.0]), "py": np.array([2.0, 2.0])}
    problem = Problem(p.dynamics, p.formula, p.signals, p.x0, past, 3, CostConfig())
    # 2 past + 4 predicted: the formula's windows are clipped to the held trace (the
    # robustness below is that of the unclipped formula on the trace held to its horizon)
    assert problem.length == 6
    plan = torch.full((1, 3, 2), 0.5, dtype=torch.float64)
    states = p.dynamics.rollout(torch.as_tensor(p.x0), plan)[0].numpy()
    held = np.concatenate([states[:, :2], np.repeat(states[-1:, :2], 5, axis=0)])
    trace = {"px": np.concatenate([past["px"], held[:, 0]]),
             "py": np.concatenate([past["py"], held[:, 1]])}
    assert math.isclose(float(problem.exact(plan).robustness[0]), robustness(p.formula, trace))


def test_slp_linearizes_a_stepped_rollout_like_forward_mode_through_it():
    # the unicycle's rollout loops over step(), so the SLP linearizes it by the chain rule over
    # per-step Jacobians; the reference differentiates rollout and signal map in one piece. One
    # signal reads the actions, so that dz/du counts too.
    model, H = Unicycle(0.1), 6

    def signals(states, actions):
        stop = torch.zeros_like(actions[:, :1, 0])
        return {"r": states[..., 0] ** 2 + torch.sin(states[..., 1]) * states[..., 2],
                "speed": torch.cat([actions[..., 0], stop], dim=1)}

    phi = And((G(signal("r") >= 0.5, 0, H), F(signal("speed") <= 3.0, 0, H)))
    problem = Problem(model, phi, signals, np.array([1.0, 2.0, 0.3]), {}, H, CostConfig())
    u = problem.sample_uniform(1, torch.Generator().manual_seed(0))[0]

    def reference(flat):
        a = flat.reshape(1, H, 2)
        x = model.rollout(problem.x0, a)
        sig = signals(x, a)
        return torch.cat([sig["r"].reshape(-1), sig["speed"].reshape(-1), x.reshape(-1)])

    jac = torch.func.jacfwd(reference)(u.reshape(-1)).numpy()
    z, Jz, x, Jx = linearize(problem, u)
    L = H + 1
    np.testing.assert_allclose(Jz["r"], jac[:L], atol=1e-12)
    np.testing.assert_allclose(Jz["speed"], jac[L:2 * L], atol=1e-12)
    np.testing.assert_allclose(Jx.reshape(L * 3, H * 2), jac[2 * L:], atol=1e-12)
    with torch.no_grad():
        value = reference(u.reshape(-1)).numpy()
    np.testing.assert_allclose(z["r"], value[:L], atol=1e-12)
    np.testing.assert_allclose(x.reshape(-1), value[2 * L:], atol=1e-12)


# -- typed results, configs and errors --------------------------------------------------------


def test_result_is_frozen_with_a_status_enum():
    p = reach_avoid(10)
    r = MPC(p.dynamics, p.formula, p.signals, _config(p)).solve(p.x0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.cost = 0.0  # type: ignore[misc]
    assert r.status in set(Status) and set(r.sample) == {"px", "py"}


@pytest.mark.parametrize("make, match", [
    (lambda: MPCConfig(horizon=0), "horizon must be an integer number of steps >= 1"),
    (lambda: MPCConfig(optimizer="ipopt"), "optimizer must be one of 'gradient', 'milp', 'sampling', 'slp'"),
    (lambda: MPCConfig(cost={"beta": 1}), "cost must be a CostConfig"),
    (lambda: CostConfig(beta=0), "beta must be a finite number > 0"),
    (lambda: CostConfig(robustness_weight=-1), "robustness_weight"),
    (lambda: CostConfig(action_weight=(-1.0, 0.0)), "action_weight must be a number"),
    (lambda: CostConfig(method="max"), "method must be one of 'softmax', 'logsumexp'"),
    (lambda: GradientConfig(lr=0), "lr must be a finite number > 0"),
    (lambda: GradientConfig(max_iters=0), "max_iters must be an integer >= 1"),
    (lambda: SamplingConfig(samples=1), "samples must be an integer >= 2"),
    (lambda: SamplingConfig(elite_frac=0.9), r"elite_frac must be in \(0, 0.5\]"),
    (lambda: SamplingConfig(method="pso"), "method must be one of 'cem', 'mppi'"),
    (lambda: LinearizedConfig(knots=1), "knots must be 0 or >= 2"),
    (lambda: LinearizedConfig(trust_region=0), "trust_region must be a finite number > 0"),
    (lambda: CostConfig(margin=-0.1), "margin must be a finite number >= 0"),
    (lambda: CostConfig(margin_weight=math.nan), "margin_weight must be a finite number >= 0"),
])
def test_bad_configs_raise_control_error(make, match):
    with pytest.raises(ControlError, match=match):
        make()


def test_bad_calls_raise_control_error():
    p = reach_avoid(10)
    mpc = MPC(p.dynamics, p.formula, p.signals, _config(p))
    with pytest.raises(ControlError, match=r"state must be 4 finite numbers \(shape \(4,\)\)"):
        mpc.solve(np.zeros(3))
    with pytest.raises(ControlError, match="with NaN or inf"):
        mpc.solve(np.array([1.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ControlError, match=r"initial plan must have shape \(H, m\) = \(10, 2\)"):
        mpc.solve(p.x0, init=np.zeros((3, 2)))
    with pytest.raises(ControlError, match="gave no channel 'py'"):
        mpc.solve(p.x0, signals=lambda x, a: {"px": x[..., 0]})
    with pytest.raises(ControlError, match="shrinking needs a bounded formula"):
        MPC(p.dynamics, G(X >= 0), position_signals, MPCConfig(shrinking=True))
    with pytest.raises(ControlError, match="signals must be a callable"):
        MPC(p.dynamics, p.formula, {"px": 1}, MPCConfig())
    with pytest.raises(ControlError, match="past samples lack signal 'py'"):
        mpc.reset(past={"px": [1.0]})
    with pytest.raises(RegistryError, match="unknown benchmark problem 'Nope'"):
        get_problem("Nope")


def test_gripper_switches_only_when_the_precondition_holds():
    assert gripper_command(GripperState.OPEN, GripperState.CLOSED, -0.01) is GripperState.OPEN
    assert gripper_command(GripperState.OPEN, GripperState.CLOSED, 0.0) is GripperState.CLOSED
    assert gripper_command(GripperState.CLOSED, GripperState.OPEN, 0.02) is GripperState.OPEN
    with pytest.raises(ControlError, match="NaN"):
        gripper_command(GripperState.OPEN, GripperState.CLOSED, float("nan"))


def test_benchmark_problems_are_stlpys_instances():
    assert len(PROBLEMS) == 11
    e = either_or()
    assert e.T == 20 and e.x0.tolist() == [2.0, 2.0, 0.0, 0.0]
    rm = get_problem("RandomMultitarget(seed=0,T=25)")
    # stlpy's draw for seed 0: first obstacle corner = 9 * (0.5488135, 0.71518937)
    (_, obs), *_ = rm.regions
    assert np.allclose(obs[:1] + obs[2:3], [9 * 0.5488135039273248, 9 * 0.7151893663724195])


def test_warm_fallback_recovers_from_a_broken_shifted_plan():
    p = reach_avoid(10)
    bad = np.full((10, 2), -0.5)  # drives into the lower-left wall of the box
    cfg = _config(p, linearized=LinearizedConfig(warm_iters=1, warm_fallback=True))
    r = MPC(p.dynamics, p.formula, p.signals, cfg).solve(p.x0, init=bad)
    assert r.warm_started and r.status is Status.SATISFIED and r.iterations > 1
    with pytest.raises(ControlError, match="warm_fallback must be True or False"):
        LinearizedConfig(warm_fallback=1)


def test_acceleration_model_reaches_and_keeps_its_velocity_bound():
    dt = 0.1
    model = EndEffectorKinematics(EndEffectorConfig(dt=dt, v_max=0.3, accel_limit=2.0))
    ex, ey, ez = signal("ee_x"), signal("ee_y"), signal("ee_z")
    goal = And((ex >= 0.19, ex <= 0.21, ey >= 0.09, ey <= 0.11, ez >= 0.19, ez <= 0.21))
    phi = F(G(goal, 0, 0.3, dt=dt), 0, 2.0, dt=dt)

    def signals(states, actions):
        return {"ee_x": states[..., 0], "ee_y": states[..., 1], "ee_z": states[..., 2]}

    mpc = MPC(model, phi, signals, MPCConfig(horizon=10, cost=CostConfig(robustness_weight=10.0)))
    x = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    for _ in range(24):
        r = mpc.step(x)
        assert np.all(np.abs(r.action) <= 2.0 + 1e-12)
        with torch.no_grad():
            x = model.step(torch.as_tensor(x[None]), torch.as_tensor(r.action[None]))[0].numpy()
        assert np.all(np.abs(x[3:]) <= 0.3 + 1e-6)
    assert robustness(phi, mpc.past) > 0


# -- robustness margin (constraint tightening for disturbed loops) ----------------------------


def test_margin_hinge_adds_mu_times_each_conjuncts_shortfall_to_both_objectives():
    p = either_or(20)  # three conjuncts: F(either target), G(avoid), F(goal)
    base = CostConfig(robustness_weight=10.0, action_weight=1.0)
    tight = dataclasses.replace(base, margin=0.3, margin_weight=5.0)
    plain = Problem(p.dynamics, p.formula, p.signals, p.x0, {}, 20, base)
    hinged = Problem(p.dynamics, p.formula, p.signals, p.x0, {}, 20, tight)
    plans = plain.sample_uniform(32, torch.Generator().manual_seed(3))
    e0, e1 = plain.exact(plans), hinged.exact(plans)
    np.testing.assert_allclose(e1.robustness, e0.robustness)
    with torch.no_grad():
        states = p.dynamics.rollout(torch.as_tensor(p.x0), plans)
        traces = plain.trace(states, plans)
    for b in range(32):
        trace = {k: v[b].numpy() for k, v in traces.items()}
        shortfall = sum(max(0.3 - robustness(c, trace), 0.0) for c in p.formula.args)
        assert math.isclose(e1.objective[b] - e0.objective[b], 5.0 * shortfall,
                            rel_tol=1e-9, abs_tol=1e-9)
    (s0, _), (s1, _) = plain.smooth(plans), hinged.smooth(plans)
    parts = torch.stack([smooth_robustness(c, traces, beta=10.0, method="logsumexp")
                         for c in p.formula.args])
    torch.testing.assert_close(s1 - s0, 5.0 * torch.clamp(0.3 - parts, min=0.0).sum(dim=0))


def _two_targets():
    # target a is 0.4 wide (robustness at most 0.2: the bottleneck), b is 1 wide
    a, b = (4.0, 4.4, 4.0, 4.4), (6.0, 7.0, 2.0, 3.0)
    return F(_inside(a), 0, 12), F(_inside(b), 0, 12)


def _inside(box):
    x0, x1, y0, y1 = box
    return And((signal("px") >= x0, signal("px") <= x1, signal("py") >= y0, signal("py") <= y1))


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_margin_lifts_the_conjuncts_other_than_the_bottleneck(weight):
    # the LP's vertex solution leaves every conjunct at the bottleneck's value; under noise such
    # a conjunct is the near miss that breaks the loop. With a margin in the cost, target b is
    # lifted to it while a stays the bottleneck.
    fa, fb = _two_targets()
    phi = And((fa, fb))
    cost = CostConfig(robustness_weight=10.0, action_weight=0.1, margin=0.3, margin_weight=weight)
    cfg = MPCConfig(horizon=12, shrinking=True, cost=cost)
    r = MPC(DoubleIntegrator(2), phi, position_signals, cfg).solve(np.array([2.0, 2.0, 0.0, 0.0]))
    trace = {"px": r.states[:, 0], "py": r.states[:, 1]}
    assert math.isclose(r.robustness, 0.2, abs_tol=1e-6)
    assert math.isclose(robustness(fa, trace), 0.2, abs_tol=1e-6)
    if weight > 0:
        assert robustness(fb, trace) >= 0.3 - 1e-6
    else:
        assert robustness(fb, trace) < 0.3 - 1e-3


def _noisy_loop(p, seed, margin):
    sigma = 0.05
    planner = DoubleIntegrator(2, v_max=1.0 - 2 * sigma)
    cost = CostConfig(robustness_weight=10.0, action_weight=p.action_weight,
                      state_weight=p.state_weight, margin=margin,
                      margin_weight=3.0 if margin > 0 else 0.0)
    cfg = MPCConfig(horizon=p.T, shrinking=True, cost=cost,
                    linearized=LinearizedConfig(starts=4, warm_fallback=True))
    mpc = MPC(planner, p.formula, p.signals, cfg, generator=torch.Generator().manual_seed(seed))
    rng = np.random.default_rng(1000 + seed)
    x, states = p.x0.copy(), [p.x0.copy()]
    for _ in range(p.T):
        a = mpc.step(x).action
        with torch.no_grad():
            x = p.dynamics.step(torch.as_tensor(x[None]), torch.as_tensor(a[None]))[0].numpy()
        x[2:] += rng.normal(0.0, sigma, size=2)
        states.append(x.copy())
    S = np.asarray(states)
    return robustness(p.formula, {"px": S[:, 0], "py": S[:, 1]})


@pytest.mark.parametrize("seed", [3, 5])
def test_a_margin_of_four_sigma_keeps_a_noisy_either_or_loop_satisfied(seed):
    # bench/mpc_speed.py's noisy closed loop (sigma = 0.05 on the velocity) on two of the seeds
    # whose plans grazed a region without a margin and ended violated
    p = either_or(20)
    assert _noisy_loop(p, seed, 0.0) < 0
    assert _noisy_loop(p, seed, 0.2) > 0
