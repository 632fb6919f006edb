r"""Sequential linear programming on mode-fixed robustness (the ``"slp"`` optimizer).

Exact robustness is a max-min tree over predicate values. At a plan u0, fix every max (``or``,
``F``, the witness time of ``U``; every min under negation) to the branch that attains it; what
is left is a min over a set of *pieces* -- (predicate, time, sign) with value
sign * (w . z(t) - c). Linearizing the signals z around u0 (z(t) ~ z0(t) + Jz(t) du; exact for
linear dynamics and linear signal maps) turns "maximize the mode-fixed robustness" into a
linear program:

    maximize r + eps mean_{i violated} p_i(du) - M s - sum_j c_j |u0_j + du_j|
    over du, r, s >= 0 (c_j = R_j * half box width / lambda: the running cost in L1 form)
    s.t.  r <= p_i(du) = sign_i * (w_i . (z0(t_i) + Jz(t_i) du) - c_i)   for every piece i
          p_i(du) >= min(p_i(0), kappa)  where p_i(0) >= 0          (what holds keeps holding)
          x_low - s <= x0_k + Jx_k du <= x_high + s               (state box, soft)
          a_low <= u0 + du <= a_high,  |du|_inf <= Delta            (action box, trust region)

solved with HiGHS (``scipy.optimize.linprog``). The fixed branch attains the max at u0, so the
true robustness of the new plan is at least the LP's r (for linear models), and the step is a
strict ascent unless u0 is already optimal for its modes; new modes are read off the new plan
and the loop repeats. Steps are accepted by a line search on the exact objective J; a rejected
step halves the trust region. Cold starts pick the best few of a batch of smooth random plans
(scored by exact robustness in one call) and run the loop from each.

Pieces of the past samples are constants; pieces after the prediction read the held terminal
sample and share its rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stepstl.control.dynamics import _Base
from stepstl.control.optimizers import (
    OptimizerOutput,
    SamplingConfig,
    SamplingOptimizer,
    _Best,
    _count,
    _interpolation,
    _pos,
)
from stepstl.control.problem import Evaluation, Problem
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
from stepstl.stl.robustness import evaluate_nodes, predicate_values

torch = require_package("torch", extra="torch", purpose="STL-guided MPC")
Tensor = torch.Tensor

Piece = tuple[Predicate, int, float]


def node_values(phi: Formula, signals: dict[str, np.ndarray], n: int) -> dict[Formula, np.ndarray]:
    """Exact robustness signal ``(n,)`` of every node of ``phi`` on one trace."""

    def atom(node: Formula) -> np.ndarray:
        if isinstance(node, TrueF):
            return np.full(n, math.inf)
        return predicate_values(node, signals)  # type: ignore[arg-type]

    return evaluate_nodes(phi, atom)


def active_pieces(phi: Formula, values: dict[Formula, np.ndarray], n: int, t: int = 0,
                  free_from: int = 0) -> list[Piece]:
    """The pieces whose minimum is the mode-fixed robustness of ``phi`` at ``t``.

    Returned in the order the formula is walked, without repeats: the LP built from them must
    not depend on Python's per-process string hashing, or runs stop being reproducible.

    Under sign +1 a min (``and``, ``G``) keeps every operand and a max (``or``, ``F``, ``U``'s
    witness) keeps the one attaining it; under sign -1 (below a negation) the roles swap.
    Operands that are +-inf (empty windows, ``true``) carry no piece.

    Samples before ``free_from`` are recorded (constants): a temporal max picks its witness
    among the later times when there are any, since only those can be improved, and the true
    max is at least the chosen one.
    """
    out: dict[Piece, None] = {}  # an ordered set

    def window(lo: int, hi: float, at: int) -> range:
        return range(at + lo, int(min(at + hi, n - 1)) + 1)

    def go(node: Formula, at: int, sign: float) -> None:
        if not math.isfinite(values[node][at]):
            return
        match node:
            case TrueF():
                return
            case Predicate():
                out[(node, at, sign)] = None
            case Not(arg):
                go(arg, at, -sign)
            case And(args) | Or(args):
                keep_all = isinstance(node, And) == (sign > 0)
                if keep_all:
                    for a in args:
                        go(a, at, sign)
                else:
                    # a max under +, or a min under -: the attaining operand
                    _extreme([(a, at) for a in args], isinstance(node, Or), sign)
            case Implies(left, right):
                vals = [-values[left][at], values[right][at]]
                if sign > 0:
                    go(left, at, -1.0) if vals[0] >= vals[1] else go(right, at, 1.0)
                else:
                    go(left, at, 1.0)
                    go(right, at, -1.0)
            case Eventually(arg, lo, hi) | Always(arg, lo, hi):
                ks = window(lo, hi, at)
                keep_all = isinstance(node, Always) == (sign > 0)
                if keep_all:
                    for k in ks:
                        go(arg, k, sign)
                else:
                    _extreme([(arg, k) for k in ks], isinstance(node, Eventually), sign)
            case Until(left, right, lo, hi):
                ks = list(window(lo, hi, at))
                if not ks:
                    return
                lv, rv = values[left], values[right]
                if sign > 0:
                    # witness t' = argmax min(right(t'), min left[at..t'])
                    best_k, best_v = None, -math.inf
                    run = math.inf
                    first = ks[0] if ks[-1] < free_from else max(ks[0], free_from)
                    for k in range(at, ks[-1] + 1):
                        run = min(run, lv[k])
                        if k >= first:
                            v = min(rv[k], run)
                            if v >= best_v:  # ties: the latest witness
                                best_k, best_v = k, v
                    if best_k is None or not math.isfinite(best_v):
                        return
                    go(right, best_k, 1.0)
                    for k in range(at, best_k + 1):
                        go(left, k, 1.0)
                else:
                    # -U = min over t' of max(-right(t'), -left[at..t']): per t', the smallest
                    run_k = at
                    for k in range(at, ks[-1] + 1):
                        if lv[k] < lv[run_k]:
                            run_k = k
                        if k >= ks[0]:
                            if rv[k] <= lv[run_k]:
                                go(right, k, -1.0)
                            else:
                                go(left, run_k, -1.0)

    def _extreme(cands: list[tuple[Formula, int]], is_max: bool, sign: float) -> None:
        # the operand the mode fixes: argmax of values for a max node, argmin for a min node
        vals = [values[f][k] for f, k in cands]
        finite = [i for i, v in enumerate(vals) if math.isfinite(v)]
        free = [i for i in finite if cands[i][1] >= free_from]
        if free:
            finite = free
        if not finite:
            return
        # ties go to the last candidate: for a witness time, the latest is the most reachable
        # (a plan that has not moved yet ties every time of its window)
        if is_max:
            i = max(finite, key=lambda j: (vals[j], j))
        else:
            i = min(finite, key=lambda j: (vals[j], -j))
        go(cands[i][0], cands[i][1], sign)

    go(phi, t, 1.0)
    return list(out)


@dataclass(frozen=True)
class LinearizedConfig:
    """Settings of :class:`LinearizedOptimizer`.

    Args:
        max_iters: LP iterations per start (>= 1).
        warm_iters: LP iterations from a warm start (>= 1).
        trust_region: initial |du|_inf bound as a fraction of the action box width (> 0);
            1 or more leaves linear models unrestricted.
        min_trust: stop when the trust region falls below this fraction (> 0).
        starts: cold starts at most (>= 1): the explorer's plan, the zero plan, then the best
            random plans.
        presample: smooth random plans scored to choose the cold starts (>= 0).
        knots: knots of the random plans' interpolation (0 or >= 2).
        slack_weight: M, the price of violating the state box in the LP (> 0).
        spread_weight: weight of the mean of the violated active pieces (all of them when none
            is violated) in the LP objective, a tie-break that lifts the pieces other than the
            bottleneck (>= 0); steps are accepted by J minus lambda times this term.
        stall: stop a start after this many iterations without improvement (>= 1).
        explore_iters: CEM iterations (``presample`` plans each) whose best plan is the first
            cold start (0: none); further starts run only while no certified plan is found.
        warm_fallback: when a warm start ends uncertified (a disturbance, a new observation),
            also run the first cold round, keeping the better plan. Off by default: with a
            receding horizon shorter than the task a plan is uncertified until the goal comes
            within reach, and a cold round every step would be wasted.
        retry_presample, retry_explore_iters, retry_starts: a second, larger cold round run
            only when the first finds no certified plan (``retry_starts = 0``: none).
        floor_weight: weight, in the merit that accepts steps, of the least changeable piece
            (the LP's own bottleneck over predicted samples) (>= 0). When the exact robustness
            is capped by a recorded sample -- a past near-miss of an avoidance keeps
            ``G(avoid)`` at its old minimum -- every plan ties on it and only this term lets
            the plan keep climbing toward the goal.
        drop_constant_rows: leave pieces whose gradient is zero (a signal the model holds
            constant, e.g. an assumed release) out of the LP, where they would only cap r and
            leave the tie-break to steer. Off by default: on the stlpy problems under noise the
            capped rows steady the plan (see bench/README.md); the tabletop executor turns it on.
        keep_satisfied: add ``piece_i >= min(piece_i(u0), keep_margin)`` for every active piece
            that holds at u0, so a step that lifts the bottleneck never breaks a constraint that
            holds (without it the LP may trade a satisfied avoidance for progress toward a
            distant goal, since only the minimum counts). Violated pieces are left free, so that
            a detour (a goal face that first gets worse) stays possible.
        keep_margin: the floor is ``min(piece_i(u0), keep_margin)`` (>= 0, signal units): a
            margin that a holding constraint keeps while other pieces improve.
        target: exact robustness a plan must exceed to count as certified.
        tol: stop when an iteration improves J by less than this, relatively (>= 0).
    """

    max_iters: int = 8
    warm_iters: int = 1
    trust_region: float = 1.0
    min_trust: float = 0.01
    starts: int = 3
    presample: int = 256
    knots: int = 6
    slack_weight: float = 1e3
    spread_weight: float = 1e-3
    floor_weight: float = 0.0
    drop_constant_rows: bool = False
    stall: int = 2
    explore_iters: int = 8
    warm_fallback: bool = False
    retry_presample: int = 1024
    retry_explore_iters: int = 15
    retry_starts: int = 16
    keep_satisfied: bool = True
    keep_margin: float = 0.0
    target: float = 0.0
    tol: float = 1e-4

    def __post_init__(self) -> None:
        _count(self.max_iters, "LinearizedConfig.max_iters")
        _count(self.warm_iters, "LinearizedConfig.warm_iters")
        _pos(self.trust_region, "LinearizedConfig.trust_region")
        _pos(self.min_trust, "LinearizedConfig.min_trust")
        _count(self.starts, "LinearizedConfig.starts")
        _count(self.presample, "LinearizedConfig.presample", minimum=0)
        _count(self.knots, "LinearizedConfig.knots", minimum=0)
        if self.knots == 1:
            raise ControlError("LinearizedConfig.knots must be 0 or >= 2, got 1")
        _pos(self.slack_weight, "LinearizedConfig.slack_weight")
        _pos(self.spread_weight, "LinearizedConfig.spread_weight", zero_ok=True)
        _pos(self.floor_weight, "LinearizedConfig.floor_weight", zero_ok=True)
        _count(self.stall, "LinearizedConfig.stall")
        _count(self.explore_iters, "LinearizedConfig.explore_iters", minimum=0)
        _pos(self.keep_margin, "LinearizedConfig.keep_margin", zero_ok=True)
        _count(self.retry_presample, "LinearizedConfig.retry_presample", minimum=0)
        _count(self.retry_explore_iters, "LinearizedConfig.retry_explore_iters", minimum=0)
        _count(self.retry_starts, "LinearizedConfig.retry_starts", minimum=0)
        if not isinstance(self.warm_fallback, bool):
            raise ControlError(
                f"LinearizedConfig.warm_fallback must be True or False, got {self.warm_fallback!r}"
            )
        if not isinstance(self.keep_satisfied, bool):
            raise ControlError(
                f"LinearizedConfig.keep_satisfied must be True or False, got {self.keep_satisfied!r}"
            )
        if not isinstance(self.target, (int, float)) or not math.isfinite(self.target):
            raise ControlError(f"LinearizedConfig.target must be a finite number, got {self.target!r}")
        _pos(self.tol, "LinearizedConfig.tol", zero_ok=True)


def linearize(problem: Problem, u: Tensor):
    """Signals ``{name: (H+1,)}`` along plan ``u (H, m)``, their Jacobians
    ``{name: (H+1, H*m)}``, the states ``(H+1, n)`` and theirs ``(H+1, n, H*m)``."""
    if type(problem.dynamics).rollout is _Base.rollout:
        return _linearize_by_steps(problem, u)
    # a closed-form rollout (one einsum or cumsum): forward mode through it is cheap
    H, m = problem.H, problem.dynamics.action_dim
    names = problem.names

    def f(flat: Tensor) -> Tensor:
        a = flat.reshape(1, H, m)
        x = problem.rollout(a)
        sig = problem.signals(x, a)
        return torch.cat([sig[k].reshape(-1) for k in names] + [x.reshape(-1)])

    flat = u.reshape(-1).detach()
    with torch.no_grad():
        val = f(flat)
    jac = torch.func.jacfwd(f)(flat)
    L = H + 1
    z = {k: val[i * L:(i + 1) * L].numpy() for i, k in enumerate(names)}
    Jz = {k: jac[i * L:(i + 1) * L].numpy() for i, k in enumerate(names)}
    off = len(names) * L
    n = problem.dynamics.state_dim
    x = val[off:].reshape(L, n).numpy()
    Jx = jac[off:].reshape(L, n, H * m).numpy()
    return z, Jz, x, Jx


def _linearize_by_steps(problem: Problem, u: Tensor):
    """:func:`linearize` for a rollout that loops over ``step``, by the chain rule.

    With A_k = dx_{k+1}/dx_k and B_k = dx_{k+1}/du_k along the plan, the state Jacobian is
    Jx_0 = 0, Jx_{k+1} = A_k Jx_k + [B_k at the columns of u_k], and the signals' is
    Jz = dz/dx Jx + dz/du. Forward mode through the loop would instead pay torch.func's
    per-operation overhead H times over H*m tangents (17 ms against 2 ms for the unicycle
    at H = 15); the two agree to rounding.
    """
    H, m, n = problem.H, problem.dynamics.action_dim, problem.dynamics.state_dim
    L = H + 1
    names = problem.names
    a = u.reshape(1, H, m).detach()
    with torch.no_grad():
        x = problem.rollout(a)[0]
    # one batched step over the horizon; rows do not interact, so the gradient of output j
    # summed over the rows holds row j of [A_k | B_k] for every k: n reverse passes in all
    xs = x[:H].clone().requires_grad_(True)
    us = a[0].clone().requires_grad_(True)
    A, B = np.zeros((H, n, n)), np.zeros((H, n, m))
    with torch.enable_grad():
        y = problem.dynamics.step(xs, us)
        for j in range(n if y.requires_grad else 0):
            gx, gu = torch.autograd.grad(y[:, j].sum(), (xs, us), retain_graph=j < n - 1,
                                         allow_unused=True)
            if gx is not None:
                A[:, j] = gx.numpy()
            if gu is not None:
                B[:, j] = gu.numpy()
    Jx = np.zeros((L, n, H * m))
    for k in range(H):
        Jx[k + 1] = A[k] @ Jx[k]
        Jx[k + 1, :, k * m:(k + 1) * m] += B[k]

    def signals(flat_x: Tensor, flat_a: Tensor) -> Tensor:
        sig = problem.signals(flat_x.reshape(1, L, n), flat_a.reshape(1, H, m))
        return torch.cat([sig[k].reshape(-1) for k in names])

    flat_x, flat_a = x.reshape(-1), a.reshape(-1)
    with torch.no_grad():
        val = signals(flat_x, flat_a).numpy()
    dz_dx, dz_du = torch.func.jacrev(signals, argnums=(0, 1))(flat_x, flat_a)
    jac = dz_dx.numpy() @ Jx.reshape(L * n, H * m) + dz_du.numpy()
    z = {k: val[i * L:(i + 1) * L] for i, k in enumerate(names)}
    Jz = {k: jac[i * L:(i + 1) * L] for i, k in enumerate(names)}
    return z, Jz, x.numpy(), Jx


class LinearizedOptimizer:
    """Sequential LP on mode-fixed exact robustness; see the module docstring."""

    def __init__(self, config: LinearizedConfig = LinearizedConfig()) -> None:
        if not isinstance(config, LinearizedConfig):
            raise ControlError(f"expected a LinearizedConfig, got {type(config).__name__}")
        self.config = config
        self._delta: float | None = None  # the trust region the last solve ended with
        self._linprog = require_package(
            "scipy.optimize", extra="torch", purpose="the 'slp' MPC optimizer (HiGHS LPs)"
        ).linprog

    def _lp_step(self, problem: Problem, u: Tensor, delta: float) -> tuple[np.ndarray, list] | None:
        """Solve the LP at plan ``u (H, m)``.

        Returns:
            the step ``du (H, m)`` and the changeable pieces ``(predicate, time, sign)`` it was
            built from, or None when there is no changeable piece or the LP fails.
        """
        H, m = problem.H, problem.dynamics.action_dim
        P = problem.P
        z, Jz, x, Jx = linearize(problem, u)
        N = problem.length
        trace = {}
        for k in problem.names:
            parts = [problem.past_np[k]] if P else []
            parts.append(z[k])
            pad = N - P - H - 1
            if pad > 0:
                parts.append(np.repeat(z[k][-1:], pad))
            trace[k] = np.concatenate(parts)
        values = node_values(problem.formula, trace, N)
        by_conjunct = None  # each conjunct's pieces, for the margin hinges
        if problem.cost.margin_weight > 0:
            by_conjunct = [active_pieces(c, values, N, 0, free_from=P) for c in problem.conjuncts]
        if by_conjunct is not None and math.isfinite(values[problem.formula][0]):
            # an `and` walks its operands in order: its pieces are theirs, joined
            pieces = list(dict.fromkeys(p for part in by_conjunct for p in part))
        else:
            pieces = active_pieces(problem.formula, values, N, 0, free_from=P)
        nu = H * m
        rows: dict[tuple, tuple[np.ndarray, float]] = {}
        for pred, t, sign in pieces:
            if t < P:
                continue  # a recorded sample: a constant the plan cannot change
            k = min(t - P, H)
            key = (pred, P + k, sign)
            if key in rows:
                continue
            grad = sum(Jz[name][k] * coef for name, coef in pred.terms) * (pred.sign * sign)
            if self.config.drop_constant_rows and not np.any(grad):
                # a piece no action moves (a signal the model holds constant): as a row it would
                # only cap r, and with r capped every step ties and the tie-break alone steers
                continue
            rows[key] = (grad, sign * float(values[pred][min(t, N - 1)]))
        if not rows:
            return None
        # variables: du (nu), r, s, w (nu) with w >= |u0 + du| (the L1 action cost), then the
        # margin hinges' h (below)
        zeros = np.zeros(nu)
        A, b = [], []
        for grad, value in rows.values():
            # r - grad . du <= value
            A.append(np.concatenate([-grad, [1.0, 0.0], zeros]))
            b.append(value)
            if self.config.keep_satisfied and value >= 0.0:
                # a piece that holds keeps holding, with margin min(value, kappa):
                # -grad . du <= value - min(value, kappa)
                A.append(np.concatenate([-grad, [0.0, 0.0], zeros]))
                b.append(value - min(value, self.config.keep_margin))
        low, high = problem.dynamics.state_low, problem.dynamics.state_high
        Jflat = Jx.reshape(-1, nu)
        xflat = x.reshape(-1)
        # keep the LP a hair inside the box, so that its vertex solutions hold the bounds exactly
        lows = np.tile(low + 1e-7 * np.maximum(1.0, np.abs(low)), H + 1)
        highs = np.tile(high - 1e-7 * np.maximum(1.0, np.abs(high)), H + 1)
        sel_hi = np.isfinite(highs)
        sel_lo = np.isfinite(lows)
        sel_hi[: len(high)] = False  # the current state cannot be changed
        sel_lo[: len(low)] = False
        if sel_hi.any():
            k = int(sel_hi.sum())
            A.extend(np.hstack([Jflat[sel_hi], np.zeros((k, 1)), -np.ones((k, 1)), np.zeros((k, nu))]))
            b.extend(highs[sel_hi] - xflat[sel_hi])
        if sel_lo.any():
            k = int(sel_lo.sum())
            A.extend(np.hstack([-Jflat[sel_lo], np.zeros((k, 1)), -np.ones((k, 1)), np.zeros((k, nu))]))
            b.extend(xflat[sel_lo] - lows[sel_lo])
        u0 = u.reshape(-1).numpy()
        eye = np.eye(nu)
        # u0 + du <= w and -(u0 + du) <= w
        A.extend(np.hstack([eye, np.zeros((nu, 2)), -eye]))
        b.extend(-u0)
        A.extend(np.hstack([-eye, np.zeros((nu, 2)), -eye]))
        b.extend(u0)
        width = np.tile(problem.dynamics.action_high - problem.dynamics.action_low, H)
        lo = np.maximum(np.tile(problem.dynamics.action_low, H) - u0, -delta * width)
        hi = np.minimum(np.tile(problem.dynamics.action_high, H) - u0, delta * width)
        bounds = list(zip(lo, hi)) + [(None, 1e6), (0.0, None)] + [(0.0, None)] * nu
        c = np.zeros(2 * nu + 2)
        c[nu] = -1.0
        c[nu + 1] = self.config.slack_weight
        # the running cost sum R a^2, as the L1 cost R * half-width * |a| in units of lambda
        half = 0.5 * np.tile(problem.dynamics.action_high - problem.dynamics.action_low, H)
        c[nu + 2:] = np.tile(problem.R.numpy(), H) * half / problem.cost.robustness_weight
        # tie-break among the LP's many optima: lift the mean of the violated pieces a little,
        # so pieces other than the bottleneck move toward satisfaction too
        lift = self._lifted(rows)
        c[:nu] = -self.config.spread_weight * sum(rows[k][0] for k in lift) / len(lift)
        A, b = np.asarray(A), np.asarray(b)
        hinges = self._hinges(problem, values, rows, by_conjunct) if by_conjunct else []
        if hinges:
            # the cost's margin hinge, mu * max(m - rho_i, 0) per conjunct i, as variables
            # h_i >= 0 with h_i >= m - piece for each of the conjunct's changeable pieces
            k_h = len(hinges)
            extra = []
            for i, keys in enumerate(hinges):
                for key in keys:
                    row = np.zeros(A.shape[1] + k_h)
                    row[:nu] = -rows[key][0]
                    row[A.shape[1] + i] = -1.0
                    extra.append(row)
                    b = np.append(b, rows[key][1] - problem.cost.margin)
            A = np.vstack([np.hstack([A, np.zeros((A.shape[0], k_h))]), np.asarray(extra)])
            bounds.extend([(0.0, None)] * k_h)
            c = np.concatenate([c, np.full(k_h, problem.cost.margin_weight
                                           / problem.cost.robustness_weight)])
        res = self._linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs")
        if res.status != 0 or res.x is None:
            return None
        return res.x[:nu].reshape(H, m), (lift, list(rows))

    @staticmethod
    def _hinges(problem: Problem, values: dict, rows: dict, parts: list) -> list[list]:
        """Per conjunct under twice the margin, the keys of its changeable pieces (the LP rows
        its hinge bounds). Left out: a conjunct whose value is a recorded sample (a past near
        miss of a ``G``, a past visit that keeps an ``F`` at the margin), since no step changes
        its hinge, and conjuncts further above the margin, to keep the LP small. ``parts``
        holds each conjunct's active pieces."""
        m, P, H = problem.cost.margin, problem.P, problem.H
        out = []
        for conj, part in zip(problem.conjuncts, parts):
            value = float(values[conj][0])
            if not value < 2 * m:
                continue
            keys = list(dict.fromkeys(
                (pred, P + min(t - P, H), sign) for pred, t, sign in part if t >= P))
            keys = [k for k in keys if k in rows]
            if not keys:
                continue
            low = min(rows[k][1] for k in keys)
            if low > value + 1e-9:
                continue  # a recorded sample below the pieces caps it (a past near miss)
            if low < value - 1e-9 and value >= m:
                continue  # a recorded witness above the margin holds it (a past visit)
            out.append(keys)
        return out

    @staticmethod
    def _lifted(rows: dict) -> list:
        """The pieces the tie-break lifts: the violated ones, or all when none is violated."""
        bad = [k for k, (_, v) in rows.items() if v < 0.0]
        return bad or list(rows)

    # -- the loop -----------------------------------------------------------------------------
    def _merit(self, problem: Problem, plans: Tensor, pieces: list,
               floor: list = ()) -> tuple[np.ndarray, Evaluation]:
        """Exact J minus lambda * (spread_weight * mean of ``pieces`` + floor_weight * min of
        ``floor``), for plans ``(B, H, m)``.

        The LP maximizes the bottleneck plus the tie-break; accepting steps by this merit (rather
        than by J alone) lets a step count that lifts the other pieces while the bottleneck
        is capped, e.g. moving around an obstacle that blocks the straight way to a goal.
        """
        ev = problem.exact(plans)
        w, wf = self.config.spread_weight, self.config.floor_weight
        pieces = pieces if w > 0 else []
        floor = floor if wf > 0 else []
        if not pieces and not floor:
            return ev.objective, ev
        with torch.no_grad():
            states = problem.rollout(plans)
            trace = {k: v.numpy() for k, v in problem.trace(states, plans).items()}
        cache: dict = {}

        def value(pred, t, sign):
            vals = cache.get(pred)
            if vals is None:
                vals = cache[pred] = predicate_values(pred, trace)
            return sign * vals[:, t]

        merit = ev.objective.copy()
        lam = problem.cost.robustness_weight
        if pieces:
            merit -= lam * w * sum(value(*p) for p in pieces) / len(pieces)
        if floor:
            merit -= lam * wf * np.min(np.stack([value(*p) for p in floor]), axis=0)
        return merit, ev

    def _descend(self, problem: Problem, u: Tensor, iters: int, best: _Best,
                 delta: float | None = None) -> int:
        """LP iterations from plan ``u``, starting with trust region ``delta`` (default the
        configured one); the final trust region is left in ``self._delta``."""
        cfg = self.config
        best.offer(u[None], problem.exact(u[None]))
        delta = cfg.trust_region if delta is None else delta
        done = 0
        stalled = 0
        alphas = torch.tensor([0.0, 1.0, 0.5, 0.25, 0.1], dtype=problem.dtype)
        for _ in range(iters):
            if delta < cfg.min_trust or stalled >= cfg.stall:
                break
            done += 1
            found = self._lp_step(problem, u, delta)
            if found is None:
                delta *= 0.5
                stalled += 1
                continue
            du, (pieces, floor) = found
            step = torch.as_tensor(du, dtype=problem.dtype)
            cand = problem.clamp(u[None] + alphas[:, None, None] * step[None])
            merit, ev = self._merit(problem, cand, pieces, floor)
            best.offer(cand[1:], _slice(ev, 1))
            i = 1 + int(np.argmin(merit[1:]))
            if merit[i] < merit[0] - cfg.tol * max(1.0, abs(merit[0])):
                u = cand[i]
                stalled = 0
                if i > 1:
                    delta *= 0.5
            else:
                delta *= 0.5
                stalled += 1
        self._delta = delta
        return done

    @torch.no_grad()
    def _starts(self, problem: Problem, generator: torch.Generator, presample: int,
                count: int) -> list[Tensor]:
        cfg = self.config
        zero = problem.clamp(torch.zeros((1, problem.H, problem.dynamics.action_dim),
                                         dtype=problem.dtype))[0]
        starts = [zero]
        if count > 1 and presample > 0:
            H, m = problem.H, problem.dynamics.action_dim
            W = _interpolation(H, cfg.knots, problem.dtype)
            K = H if W is None else W.shape[1]
            knots = torch.rand((presample, K, m), generator=generator, dtype=problem.dtype)
            knots = problem.low + (problem.high - problem.low) * knots
            plans = knots if W is None else torch.einsum("hk,bkm->bhm", W, knots)
            plans = problem.clamp(plans)
            ev = problem.exact(plans)
            order = np.argsort(ev.objective)[: count - 1]
            starts.extend(plans[i] for i in order)
        return starts

    def optimize(self, problem: Problem, init: np.ndarray | None,
                 generator: torch.Generator) -> OptimizerOutput:
        cfg = self.config
        best = _Best(cfg.target)
        iterations = 0
        if init is not None:
            arr = np.asarray(init, dtype=np.float64)
            if arr.shape != (problem.H, problem.dynamics.action_dim):
                raise ControlError(
                    f"initial plan must have shape (H, m) = ({problem.H}, "
                    f"{problem.dynamics.action_dim}), got {arr.shape}"
                )
            u = problem.clamp(torch.as_tensor(arr, dtype=problem.dtype)[None])[0]
            # the trust region carries over between warm solves (growing by half toward the
            # configured one at each call, so a rejected step still nets a shrink), so that a
            # linearization too coarse for the configured step is not retried at full size
            # every control step
            start = self._delta if self._delta is not None else cfg.trust_region
            iterations += self._descend(problem, u, cfg.warm_iters, best,
                                        min(cfg.trust_region, 1.5 * start))
            if best.certified or not cfg.warm_fallback:
                return best.output(iterations)
            # a disturbance or a new observation broke the shifted plan: one cold round
            rounds = [(cfg.presample, cfg.explore_iters, cfg.starts)]
        else:
            rounds = [(cfg.presample, cfg.explore_iters, cfg.starts)]
            if cfg.retry_starts > 0:
                rounds.append((cfg.retry_presample, cfg.retry_explore_iters, cfg.retry_starts))
        for presample, explore_iters, count in rounds:
            iterations += self._cold_round(problem, generator, best, presample, explore_iters,
                                           count)
            if best.certified:
                break
        return best.output(iterations)

    def _cold_round(self, problem: Problem, generator: torch.Generator, best: _Best,
                    presample: int, explore_iters: int, count: int) -> int:
        cfg = self.config
        iterations = 0
        starts = []
        if explore_iters > 0 and presample >= 2:
            explorer = SamplingOptimizer(SamplingConfig(
                samples=presample, cold_iters=explore_iters, knots=cfg.knots, target=cfg.target))
            found = explorer.optimize(problem, None, generator)
            iterations += found.iterations
            starts.append(torch.as_tensor(found.actions, dtype=problem.dtype))
        starts += self._starts(problem, generator, presample, count)
        for u in starts[:count]:
            iterations += self._descend(problem, u, cfg.max_iters, best)
            if best.certified:
                break
        return iterations


def _slice(ev, start: int):
    return type(ev)(ev.objective[start:], ev.robustness[start:], ev.violation[start:],
                    ev.cost[start:])


__all__ = ["LinearizedConfig", "LinearizedOptimizer", "active_pieces", "linearize", "node_values"]
