r"""stlpy 0.3.0's benchmark problems, rebuilt on stepstl's STL and dynamics.

Each :class:`BenchmarkProblem` holds the formula over the signals ``px``, ``py`` (and, for the
unicycle, nothing else), the dynamics with stlpy's examples' bounds, the initial state and the
running cost of the example script. Rectangles ``(xmin, xmax, ymin, ymax)`` follow stlpy's
``inside_rectangle_formula`` (conjunction of four half-planes) and
``outside_rectangle_formula`` (disjunction of the four opposite half-planes); circles follow
``inside_circle_formula``'s margin r^2 - |p - c|^2, which is not linear in the signals, so the
unicycle's signal map provides it as the channels ``goal_margin`` / ``obstacle_margin``.

Regions, horizons and initial states are those of stlpy's ``benchmarks/*.py`` and
``examples/*.py`` (the stored copies of ``narrow_passage``, ``door_puzzle``,
``stepping_stones`` and ``nonlinear_reach_avoid`` are from the repository's history, before
the package was renamed from pySTL to stlpy; the formulas did not change). The random
problems draw with ``np.random.seed(seed)`` followed by ``np.random.uniform(0, 9)`` pairs, in
stlpy's order, so seed 0 / 1 give stlpy's instances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stepstl.control.dynamics import DoubleIntegrator, Dynamics, Unicycle
from stepstl.control.problem import SignalFn
from stepstl.errors import ControlError, RegistryError, one_of, require_package
from stepstl.stl.ast import And, F, Formula, G, Not, Or, U, signal

torch = require_package("torch", extra="torch", purpose="MPC benchmark problems")

Box = tuple[float, float, float, float]

PX, PY = signal("px"), signal("py")


def inside(box: Box) -> Formula:
    """p in [xmin, xmax] x [ymin, ymax]: four half-planes (stlpy's order)."""
    x0, x1, y0, y1 = box
    return And((PX >= x0, -PX >= -x1, PY >= y0, -PY >= -y1))


def outside(box: Box) -> Formula:
    """p outside the rectangle: the disjunction of the four opposite half-planes."""
    x0, x1, y0, y1 = box
    return Or((PX >= x1, -PX >= -x0, PY >= y1, -PY >= -y0))


def _any(fs: list[Formula]) -> Formula:
    return fs[0] if len(fs) == 1 else Or(tuple(fs))


def _all(fs: list[Formula]) -> Formula:
    return fs[0] if len(fs) == 1 else And(tuple(fs))


def position_signals(states, actions) -> dict:
    """``{"px": (B, T), "py": (B, T)}`` from states ``(B, T, n)`` with p first."""
    return {"px": states[..., 0], "py": states[..., 1]}


@dataclass(frozen=True)
class BenchmarkProblem:
    """One problem.

    Args:
        name: e.g. ``"ReachAvoid(T=10)"``.
        formula: the specification (steps of dt = 1).
        dynamics: model with stlpy's example bounds.
        x0: initial state ``(n,)``.
        T: number of steps; a plan has T actions and T + 1 states.
        signals: the signal map.
        action_weight, state_weight: diagonal running cost of the example (R, Q).
        regions: named rectangles, for plots and reports.
    """

    name: str
    formula: Formula
    dynamics: Dynamics
    x0: np.ndarray
    T: int
    signals: SignalFn
    action_weight: tuple[float, ...]
    state_weight: tuple[float, ...]
    regions: tuple[tuple[str, Box], ...] = ()


_R_STD = (0.1, 0.1)
_Q_STD = (0.0, 0.0, 0.1, 0.1)


def reach_avoid(T: int = 10) -> BenchmarkProblem:
    """G[0,T] not O and F[0,T] G; goal (7,8,8,9), obstacle (3,5,4,6), x0 = (1, 2, 0, 0)."""
    goal, obs = (7, 8, 8, 9), (3, 5, 4, 6)
    phi = And((G(outside(obs), 0, T), F(inside(goal), 0, T)))
    return BenchmarkProblem(f"ReachAvoid(T={T})", phi, DoubleIntegrator(2),
                            np.array([1.0, 2.0, 0.0, 0.0]), T, position_signals, _R_STD, _Q_STD,
                            (("goal", goal), ("obstacle", obs)))


def either_or(T: int = 20, dwell: int = 5) -> BenchmarkProblem:
    """F[0,T-tau](G[0,tau] T1 or G[0,tau] T2) and G[0,T] not O and F[0,T] G (tau = 5)."""
    goal, t1, t2, obs = (7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5), (3, 5, 4, 6)
    either = Or((G(inside(t1), 0, dwell), G(inside(t2), 0, dwell)))
    phi = And((F(either, 0, T - dwell), G(outside(obs), 0, T), F(inside(goal), 0, T)))
    return BenchmarkProblem(f"EitherOr(T={T})", phi, DoubleIntegrator(2),
                            np.array([2.0, 2.0, 0.0, 0.0]), T, position_signals, (1.0, 1.0),
                            _Q_STD, (("goal", goal), ("target1", t1), ("target2", t2),
                                     ("obstacle", obs)))


NARROW_OBSTACLES: tuple[Box, ...] = ((2, 5, 4, 6), (5.5, 9, 3.8, 5.7), (4.6, 8, 0.5, 3.5),
                                     (2.2, 4.4, 6.4, 11))
NARROW_GOALS: tuple[Box, ...] = ((7, 8, 8, 9), (9.5, 10.5, 1.5, 2.5))


def narrow_passage(T: int = 25) -> BenchmarkProblem:
    """F[0,T](any goal) and G[0,T](avoid every obstacle); x0 = (3, 3.6, 0, 0)."""
    phi = And((F(_any([inside(g) for g in NARROW_GOALS]), 0, T),
               G(_all([outside(o) for o in NARROW_OBSTACLES]), 0, T)))
    regions = tuple((f"obstacle{i}", o) for i, o in enumerate(NARROW_OBSTACLES)) + tuple(
        (f"goal{i}", g) for i, g in enumerate(NARROW_GOALS))
    return BenchmarkProblem(f"NarrowPassage(T={T})", phi, DoubleIntegrator(2),
                            np.array([3.0, 3.6, 0.0, 0.0]), T, position_signals, _R_STD, _Q_STD,
                            regions)


def random_multitarget(T: int = 25, seed: int = 0, num_obstacles: int = 1, num_groups: int = 5,
                       targets_per_group: int = 2) -> BenchmarkProblem:
    """G[0,T](avoid obstacles) and, for each colour group, F[0,T](any target of the group).

    Obstacles are 2 x 2 and targets 1 x 1 squares with lower-left corners from
    ``np.random.uniform(0, 9)`` after ``np.random.seed(seed)``; x0 = (5, 2, 0, 0); running
    cost 0.01 * (Q, R) of the example.
    """
    state = np.random.get_state()
    try:
        np.random.seed(seed)
        obstacles = []
        for _ in range(num_obstacles):
            x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
            obstacles.append((x, x + 2, y, y + 2))
        groups = []
        for _ in range(num_groups):
            group = []
            for _ in range(targets_per_group):
                x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
                group.append((x, x + 1, y, y + 1))
            groups.append(group)
    finally:
        np.random.set_state(state)
    parts: list[Formula] = [G(_all([outside(o) for o in obstacles]), 0, T)]
    parts += [F(_any([inside(t) for t in group]), 0, T) for group in groups]
    regions = tuple((f"obstacle{i}", o) for i, o in enumerate(obstacles)) + tuple(
        (f"target{i}.{j}", t) for i, g in enumerate(groups) for j, t in enumerate(g))
    return BenchmarkProblem(f"RandomMultitarget(seed={seed},T={T})", And(tuple(parts)),
                            DoubleIntegrator(2), np.array([5.0, 2.0, 0.0, 0.0]), T,
                            position_signals, (1e-3, 1e-3), (0.0, 0.0, 1e-3, 1e-3), regions)


def door_puzzle(T: int = 25, pairs: int = 2) -> BenchmarkProblem:
    """G[0,T](avoid 5 walls) and, per key-door pair, (not door) U[0,T] key, and F[0,T] goal.

    Workspace p in [0, 15] x [0, 10]; x0 = (6, 1, 0, 0); no running cost (the example's is
    commented out).
    """
    if isinstance(pairs, bool) or not isinstance(pairs, int) or not 1 <= pairs <= 4:
        raise ControlError(f"pairs must be an integer in 1..4, got {pairs!r}")
    goal = (14.1, 14.9, 4.1, 5.9)
    walls = [(8, 15.01, -0.01, 4), (8, 15.01, 6, 10.01), (3.5, 5, -0.01, 2.5),
             (-0.01, 2.5, 4, 6), (3.5, 5, 7.5, 10.01)]
    doors = [(12.8, 14, 3.99, 6.01), (11.5, 12.7, 3.99, 6.01), (10.2, 11.4, 3.99, 6.01),
             (8.9, 10.1, 3.99, 6.01)]
    keys = [(1, 2, 1, 2), (1, 2, 8, 9), (6, 7, 8, 9), (6, 7, 1, 2)]
    parts: list[Formula] = [G(_all([outside(w) for w in walls]), 0, T)]
    parts += [U(outside(doors[i]), inside(keys[i]), 0, T) for i in range(pairs)]
    parts.append(F(inside(goal), 0, T))
    regions = (("goal", goal),) + tuple((f"wall{i}", w) for i, w in enumerate(walls)) + tuple(
        (f"door{i}", doors[i]) for i in range(pairs)) + tuple(
        (f"key{i}", keys[i]) for i in range(pairs))
    return BenchmarkProblem(f"DoorPuzzle(N={pairs},T={T})", And(tuple(parts)),
                            DoubleIntegrator(2, p_high=(15.0, 10.0)),
                            np.array([6.0, 1.0, 0.0, 0.0]), T, position_signals, (0.0, 0.0),
                            (0.0, 0.0, 0.0, 0.0), regions)


def stepping_stones(T: int = 15, seed: int = 1, num_stones: int = 15) -> BenchmarkProblem:
    """G[0,T](on any stone) and F[0,T](on the last stone); x0 = (2, 1.3, 0, 0)."""
    state = np.random.get_state()
    try:
        np.random.seed(seed)
        stones = []
        for _ in range(num_stones):
            x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
            stones.append((x, x + 1, y, y + 1))
    finally:
        np.random.set_state(state)
    phi = And((G(_any([inside(s) for s in stones]), 0, T), F(inside(stones[-1]), 0, T)))
    return BenchmarkProblem(f"SteppingStones(seed={seed},T={T})", phi, DoubleIntegrator(2),
                            np.array([2.0, 1.3, 0.0, 0.0]), T, position_signals, _R_STD, _Q_STD,
                            tuple((f"stone{i}", s) for i, s in enumerate(stones)))


def nonlinear_reach_avoid(T: int = 15) -> BenchmarkProblem:
    """Unicycle (dt = 0.1): G[0,T](outside the obstacle circle) and F[0,T](inside the goal circle).

    Goal centre (7.5, 8.5), radius 0.75; obstacle centre (3.5, 5), radius 1.5; margins
    r^2 - |p - c|^2 (stlpy's); x0 = (1, 2, 0); u in [0, 10] x [-5, 5]; R = 1e-3 I.
    """
    goal, goal_r, obs, obs_r = (7.5, 8.5), 0.75, (3.5, 5.0), 1.5

    def signals(states, actions):
        px, py = states[..., 0], states[..., 1]
        return {
            "goal_margin": goal_r ** 2 - (px - goal[0]) ** 2 - (py - goal[1]) ** 2,
            "obstacle_margin": obs_r ** 2 - (px - obs[0]) ** 2 - (py - obs[1]) ** 2,
        }

    phi = And((G(Not(signal("obstacle_margin") >= 0), 0, T), F(signal("goal_margin") >= 0, 0, T)))
    return BenchmarkProblem(f"NonlinearReachAvoid(T={T})", phi, Unicycle(0.1),
                            np.array([1.0, 2.0, 0.0]), T, signals, (1e-3, 1e-3), (0.0, 0.0, 0.0))


#: Name -> builder with the issue's parameters.
PROBLEMS: dict[str, Callable[[], BenchmarkProblem]] = {
    "ReachAvoid(T=10)": lambda: reach_avoid(10),
    "ReachAvoid(T=20)": lambda: reach_avoid(20),
    "ReachAvoid(T=40)": lambda: reach_avoid(40),
    "ReachAvoid(T=80)": lambda: reach_avoid(80),
    "EitherOr(T=20)": lambda: either_or(20),
    "NarrowPassage(T=25)": lambda: narrow_passage(25),
    "RandomMultitarget(seed=0,T=25)": lambda: random_multitarget(25, seed=0),
    "DoorPuzzle(N=2,T=25)": lambda: door_puzzle(25, 2),
    # T = 25 admits no satisfying plan (the mixed-integer optimum is -0.05, see bench/README.md);
    # five more steps make the same puzzle feasible
    "DoorPuzzle(N=2,T=30)": lambda: door_puzzle(30, 2),
    "SteppingStones(seed=1,T=15)": lambda: stepping_stones(15, seed=1),
    "NonlinearReachAvoid(T=15)": lambda: nonlinear_reach_avoid(15),
}


def get_problem(name: str) -> BenchmarkProblem:
    """Build a problem of :data:`PROBLEMS` by name."""
    try:
        return PROBLEMS[name]()
    except KeyError:
        raise RegistryError(
            f"unknown benchmark problem {name!r}; known: {one_of(PROBLEMS)}"
        ) from None


__all__ = [
    "PROBLEMS",
    "BenchmarkProblem",
    "door_puzzle",
    "either_or",
    "get_problem",
    "inside",
    "narrow_passage",
    "nonlinear_reach_avoid",
    "outside",
    "position_signals",
    "random_multitarget",
    "reach_avoid",
    "stepping_stones",
]
