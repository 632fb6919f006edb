r"""Mixed-integer encoding of the MPC problem: a global optimizer for linear models.

For linear dynamics and signals that are affine in the state and action (the double
integrators of :mod:`stepstl.control.benchmarks`, the end-effector model), every predicate
sample of the predicted trace is an affine function g . u + c of the plan u, exactly. The
robustness of a formula in negation normal form is then the value of a mixed-integer program
(Raman et al., "Model predictive control with signal temporal logic specifications", CDC 2014;
the encoding stlpy's ``DrakeMICPSolver`` uses):

* a predicate sample is its affine expression (a recorded sample is a constant);
* a min node (``and``, ``G``; ``or`` / ``F`` under a negation) gets a variable r with
  r <= child for every child: maximizing pushes r up to the least child;
* a max node (``or``, ``F``, the witness of ``U``) gets r and one binary z_i per child with
  r <= child_i + M (1 - z_i) and sum z_i = 1: the chosen child bounds r;
* ``a U[lo,hi] b`` at t is the max over t' in [t+lo, t+hi] of min(b(t'), a(t..t')) (the
  left operand on the closed interval, as :mod:`stepstl.stl.robustness`).

Every r is a lower bound of the true robustness of its node for any assignment, and equal to it
at the optimum, so a solution with r_root > 0 certifies the plan (which is re-scored by exact
robustness anyway). The objective is the SLP's: lambda r_root minus the running cost as the L1
cost R * half-width * |a|; state bounds are hard constraints. HiGHS (through
``scipy.optimize.milp``) solves it to a relative gap, within a time limit.

It is exact but exponential in the worst case: use it where the local optimizers fail and the
horizon is short (bench/mpc_speed.py: DoorPuzzle, which defeats every local and sampling method,
is solved here). Nonlinear models or signals raise :class:`~stepstl.errors.ControlError`.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from stepstl.control.linearized import linearize
from stepstl.control.optimizers import OptimizerOutput, _pos
from stepstl.control.problem import Problem
from stepstl.errors import ControlError, require_package
from stepstl.stl.ast import (
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)

torch = require_package("torch", extra="torch", purpose="the 'milp' MPC optimizer")


@dataclass(frozen=True)
class MILPConfig:
    """Settings of :class:`MILPOptimizer`.

    Args:
        time_limit_s: HiGHS's wall-clock limit per solve (> 0); the best plan found by then is
            returned (an exact-robustness check decides whether it is certified).
        mip_rel_gap: relative optimality gap at which HiGHS stops (>= 0).
        robustness_cap: upper bound of the robustness variables (> 0, signal units), which
            keeps the program bounded when a formula is trivially true.
        linearity_tol: largest disagreement allowed between the model's rollout and its affine
            expansion before the problem is declared nonlinear (>= 0).
    """

    time_limit_s: float = 60.0
    mip_rel_gap: float = 1e-3
    robustness_cap: float = 100.0
    linearity_tol: float = 1e-7

    def __post_init__(self) -> None:
        for name, zero_ok in (("time_limit_s", False), ("mip_rel_gap", True),
                              ("robustness_cap", False), ("linearity_tol", True)):
            _pos(getattr(self, name), f"MILPConfig.{name}", zero_ok=zero_ok)


@contextlib.contextmanager
def _quiet_stdout():
    """Silence file descriptor 1 for the duration: HiGHS's MIP solver prints debugging lines
    ("HighsMipSolverData::...") from C++ even with ``disp=False``."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (an embedded interpreter): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class _Program:
    """Rows ``lo <= A x <= hi`` over columns (the plan first), built sparsely."""

    def __init__(self, nu: int) -> None:
        self.n = nu
        self.integer: list[int] = [0] * nu
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.rows: list[tuple[dict[int, float], float, float]] = []

    def var(self, lo: float, hi: float, integer: bool = False) -> int:
        self.integer.append(1 if integer else 0)
        self.lower.append(lo)
        self.upper.append(hi)
        self.n += 1
        return self.n - 1

    def row(self, coefs: dict[int, float], lo: float, hi: float) -> None:
        self.rows.append((coefs, lo, hi))


# an expression: (coefficients {column: value}, constant)
_Expr = tuple[dict[int, float], float]


class MILPOptimizer:
    """Global optimizer by mixed-integer programming; see the module docstring.

    ``optimize`` solves from scratch: the warm start and the random generator are not used, and
    the result is deterministic. After a solve, ``last_status`` (HiGHS: 0 optimal, 1 time limit),
    ``last_bound`` (the program's robustness variable), ``last_size`` (columns, binaries, rows)
    and ``last_solve_s`` describe it.
    """

    def __init__(self, config: MILPConfig = MILPConfig()) -> None:
        if not isinstance(config, MILPConfig):
            raise ControlError(f"expected a MILPConfig, got {type(config).__name__}")
        self.config = config
        self.last_status: int | None = None
        self.last_bound: float | None = None
        self.last_size: tuple[int, int, int] | None = None
        self.last_solve_s: float | None = None
        opt = require_package("scipy.optimize", extra="torch",
                              purpose="the 'milp' MPC optimizer (HiGHS)")
        self._milp, self._constraint, self._bounds = opt.milp, opt.LinearConstraint, opt.Bounds
        self._sparse = require_package("scipy.sparse", extra="torch", purpose="the 'milp' optimizer")

    # -- the affine trace ---------------------------------------------------------------------
    def _affine(self, problem: Problem):
        """Signals ``{name: (H+1,)}`` at u = 0 and their Jacobians ``(H+1, H*m)``, states and
        theirs; checked against the rollout at a random plan."""
        H, m = problem.H, problem.dynamics.action_dim
        zero = torch.zeros((H, m), dtype=problem.dtype)
        z, Jz, x, Jx = linearize(problem, zero)
        gen = torch.Generator().manual_seed(0)
        probe = problem.sample_uniform(1, gen)
        flat = probe[0].reshape(-1).numpy()
        with torch.no_grad():
            states = problem.rollout(probe)
            sig = problem.signals(states, probe)
        worst = max(float(np.max(np.abs(sig[k][0].numpy() - (z[k] + Jz[k] @ flat))))
                    for k in problem.names)
        worst = max(worst, float(np.max(np.abs(states[0].numpy().reshape(-1)
                                               - (x.reshape(-1) + Jx.reshape(-1, H * m) @ flat)))))
        if not worst <= self.config.linearity_tol * max(1.0, float(np.max(np.abs(x)))):
            raise ControlError(
                "the 'milp' optimizer needs a linear model with signals affine in the state and "
                f"action; this problem's rollout differs from its affine expansion by {worst:.3g}. "
                "Use the 'slp' optimizer for nonlinear models"
            )
        return z, Jz, x, Jx

    # -- the encoding -------------------------------------------------------------------------
    def optimize(self, problem: Problem, init: np.ndarray | None,
                 generator: torch.Generator) -> OptimizerOutput:
        cfg = self.config
        H, m = problem.H, problem.dynamics.action_dim
        nu = H * m
        z, Jz, x, Jx = self._affine(problem)
        P, N = problem.P, problem.length
        prog = _Program(nu)
        cap = cfg.robustness_cap

        def sample(pred: Predicate, t: int) -> _Expr:
            # value = sign * (sum_k c_k z_k - threshold), as stepstl.stl.robustness
            const = -pred.threshold
            if t < P:
                v = sum(c * problem.past_np[k][t] for k, c in pred.terms) - pred.threshold
                return {}, pred.sign * float(v)
            k = min(t - P, H)
            g = np.zeros(nu)
            for name, c in pred.terms:
                const += c * float(z[name][k])
                g += c * Jz[name][k]
            coefs = {i: pred.sign * float(g[i]) for i in np.flatnonzero(g)}
            return coefs, pred.sign * const

        # interval bounds of an expression over the action box: for big-M
        lo_u = np.tile(problem.dynamics.action_low, H)
        hi_u = np.tile(problem.dynamics.action_high, H)

        def span(e: _Expr) -> tuple[float, float]:
            coefs, c = e
            lo = hi = c
            for i, g in coefs.items():
                if i < nu:
                    a, b = g * lo_u[i], g * hi_u[i]
                    lo, hi = lo + min(a, b), hi + max(a, b)
                else:
                    a, b = g * prog.lower[i - nu], g * prog.upper[i - nu]
                    lo, hi = lo + min(a, b), hi + max(a, b)
            return lo, hi

        memo: dict[tuple[Formula, int, float], _Expr | None] = {}

        def new_min(children: list[_Expr]) -> _Expr | None:
            children = [e for e in children if e is not None]
            if not children:
                return None  # +inf: no constraint
            if len(children) == 1:
                return children[0]
            consts = [e for e in children if not e[0]]
            if any(e[1] == -math.inf for e in consts):
                return {}, -math.inf
            if len(consts) == len(children):
                return {}, min(e[1] for e in consts)
            r = prog.var(-cap, cap)
            for coefs, c in children:
                # r - child <= 0
                row = {r: 1.0}
                for i, g in coefs.items():
                    row[i] = row.get(i, 0.0) - g
                prog.row(row, -math.inf, c)
            return {r: 1.0}, 0.0

        def new_max(children: list[_Expr | None]) -> _Expr | None:
            if any(e is None for e in children):
                return None  # a +inf operand: the max is +inf
            if not children:
                return {}, -math.inf
            if len(children) == 1:
                return children[0]
            consts = [e for e in children if not e[0]]
            best_const = max((e[1] for e in consts), default=-math.inf)
            free = [e for e in children if e[0]]
            if not free:
                return {}, best_const
            if best_const > -math.inf:
                free.append(({}, best_const))
            if len(free) == 1:
                return free[0]
            r = prog.var(-cap, cap)
            zs = []
            for coefs, c in free:
                zi = prog.var(0.0, 1.0, integer=True)
                zs.append(zi)
                # with z_i = 0 the row must not bind: r - child <= cap - (least child) = M
                big = cap - span((coefs, c))[0] + 1.0
                # r - child + M z <= M
                row = {r: 1.0, zi: big}
                for i, g in coefs.items():
                    row[i] = row.get(i, 0.0) - g
                prog.row(row, -math.inf, c + big)
            prog.row({zi: 1.0 for zi in zs}, 1.0, 1.0)
            return {r: 1.0}, 0.0

        def window(lo: int, hi: float, at: int) -> range:
            return range(at + lo, int(min(at + hi, N - 1)) + 1)

        def enc(node: Formula, t: int, sign: float) -> _Expr | None:
            key = (node, t, sign)
            if key in memo:
                return memo[key]
            match node:
                case TrueF():
                    out = None if sign > 0 else ({}, -math.inf)
                case Predicate():
                    coefs, c = sample(node, t)
                    out = ({i: sign * g for i, g in coefs.items()}, sign * c)
                case Not(arg):
                    out = enc(arg, t, -sign)
                case And(args) | Or(args):
                    kids = [enc(a, t, sign) for a in args]
                    out = new_min(kids) if isinstance(node, And) == (sign > 0) else new_max(kids)
                case Implies(left, right):
                    kids = [enc(left, t, -sign), enc(right, t, sign)]
                    out = new_max(kids) if sign > 0 else new_min(kids)
                case Always(arg, lo, hi) | Eventually(arg, lo, hi):
                    kids = [enc(arg, k, sign) for k in window(lo, hi, t)]
                    if isinstance(node, Always) == (sign > 0):
                        out = new_min(kids)
                    else:
                        out = new_max(kids) if kids else ({}, -math.inf)
                case Until(left, right, lo, hi):
                    ks = list(window(lo, hi, t))
                    options = []
                    for k in ks:
                        lefts = [enc(left, s, sign) for s in range(t, k + 1)]
                        if sign > 0:
                            options.append(new_min([enc(right, k, 1.0)] + lefts))
                        else:
                            options.append(new_max([enc(right, k, -1.0)] + lefts))
                    if sign > 0:
                        out = new_max(options) if options else ({}, -math.inf)
                    else:
                        out = new_min(options) if options else None
                case _:
                    raise ControlError(f"the 'milp' optimizer cannot encode {type(node).__name__}")
            memo[key] = out
            return out

        root = enc(problem.formula, 0, 1.0)
        if root is None:
            root = ({}, cap)
        if root[1] == -math.inf and not root[0]:
            raise ControlError(
                "the formula's robustness is -inf on every plan (an empty window or a false "
                "constant); there is nothing for the 'milp' optimizer to maximize"
            )
        rho = prog.var(-cap, cap)
        # rho <= root
        row = {rho: 1.0}
        for i, g in root[0].items():
            row[i] = row.get(i, 0.0) - g
        prog.row(row, -math.inf, root[1])
        # the L1 action cost: w_i >= |u_i|
        ws = [prog.var(0.0, math.inf) for _ in range(nu)]
        for i, w in enumerate(ws):
            prog.row({w: 1.0, i: -1.0}, 0.0, math.inf)
            prog.row({w: 1.0, i: 1.0}, 0.0, math.inf)
        # state bounds on the predicted states after the current one (hard)
        Jflat = Jx.reshape(-1, nu)
        xflat = x.reshape(-1)
        # a hair inside the box, wider than HiGHS's feasibility tolerances (1e-6), so that a
        # solution on a face is inside the box when re-rolled
        slow, shigh = problem.dynamics.state_low, problem.dynamics.state_high
        low = np.tile(slow + 1e-5 * np.maximum(1.0, np.abs(slow)), H + 1)
        high = np.tile(shigh - 1e-5 * np.maximum(1.0, np.abs(shigh)), H + 1)
        n = problem.dynamics.state_dim
        for j in range(n, len(xflat)):
            if not (math.isfinite(low[j]) or math.isfinite(high[j])):
                continue
            coefs = {i: float(Jflat[j, i]) for i in np.flatnonzero(Jflat[j])}
            if coefs:
                prog.row(coefs, low[j] - xflat[j], high[j] - xflat[j])
        lam = problem.cost.robustness_weight
        c = np.zeros(prog.n)
        c[rho] = -1.0
        half = 0.5 * (hi_u - lo_u)
        c[ws] = np.tile(problem.R.numpy(), H) * half / lam
        ri, ci, vals = [], [], []
        for r_i, (coefs, _, _) in enumerate(prog.rows):
            ri.extend([r_i] * len(coefs))
            ci.extend(coefs)
            vals.extend(coefs.values())
        A = self._sparse.coo_matrix((vals, (ri, ci)), shape=(len(prog.rows), prog.n))
        lb = np.array([lo for _, lo, _ in prog.rows])
        ub = np.array([hi for _, _, hi in prog.rows])
        bounds = self._bounds(np.concatenate([lo_u, prog.lower]), np.concatenate([hi_u, prog.upper]))
        t0 = time.perf_counter()
        with _quiet_stdout():
            res = self._milp(c, integrality=np.asarray(prog.integer), bounds=bounds,
                             constraints=self._constraint(A.tocsr(), lb, ub),
                             options={"time_limit": cfg.time_limit_s,
                                      "mip_rel_gap": cfg.mip_rel_gap, "disp": False})
        self.last_solve_s = time.perf_counter() - t0
        self.last_status = res.status
        self.last_size = (prog.n, int(sum(prog.integer)), len(prog.rows))
        self.last_bound = float(res.x[rho]) if res.x is not None else -math.inf
        if res.x is None:
            plan = problem.clamp(torch.zeros((1, H, m), dtype=problem.dtype))
        else:
            plan = problem.clamp(torch.as_tensor(res.x[:nu].reshape(1, H, m), dtype=problem.dtype))
        ev = problem.exact(plan)
        return OptimizerOutput(plan[0].numpy(), float(ev.objective[0]), float(ev.robustness[0]),
                               float(ev.violation[0]), float(ev.cost[0]), 1)


__all__ = ["MILPConfig", "MILPOptimizer"]
