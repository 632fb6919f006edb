"""A deliberately naive robustness oracle: the semantics table transcribed literally.

One Python function call per (formula node, time step); loops, no vectorization, no sharing.
It exists only to check the fast implementations against.
"""

from __future__ import annotations

import math

from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until,
)


def rho(phi: Formula, trace: dict[str, list[float]], t: int, n: int | None = None) -> float:
    """rho(phi, trace, t) with windows cut at the last sample n-1 (empty max = -inf, min = +inf)."""
    if n is None:
        n = len(next(iter(trace.values())))
    if isinstance(phi, TrueF):
        return math.inf
    if isinstance(phi, Predicate):
        value = sum(coef * trace[name][t] for name, coef in phi.terms)
        return value - phi.threshold if phi.op in (">=", ">") else phi.threshold - value
    if isinstance(phi, Not):
        return -rho(phi.arg, trace, t, n)
    if isinstance(phi, And):
        return min(rho(a, trace, t, n) for a in phi.args)
    if isinstance(phi, Or):
        return max(rho(a, trace, t, n) for a in phi.args)
    if isinstance(phi, Implies):
        return max(-rho(phi.left, trace, t, n), rho(phi.right, trace, t, n))
    if isinstance(phi, (Eventually, Always, Until)):
        last = n - 1 if math.isinf(phi.hi) else min(n - 1, t + int(phi.hi))
        window = range(t + phi.lo, last + 1)
        if isinstance(phi, Eventually):
            return max((rho(phi.arg, trace, s, n) for s in window), default=-math.inf)
        if isinstance(phi, Always):
            return min((rho(phi.arg, trace, s, n) for s in window), default=math.inf)
        best = -math.inf
        for s in window:
            left = min(rho(phi.left, trace, tau, n) for tau in range(t, s + 1))
            best = max(best, min(rho(phi.right, trace, s, n), left))
        return best
    raise TypeError(phi)


def holds(phi: Formula, trace: dict[str, list[float]], t: int, n: int | None = None) -> bool:
    """Boolean semantics, literally (strict comparisons are strict)."""
    if n is None:
        n = len(next(iter(trace.values())))
    if isinstance(phi, TrueF):
        return True
    if isinstance(phi, Predicate):
        value = sum(coef * trace[name][t] for name, coef in phi.terms)
        return {">=": value >= phi.threshold, ">": value > phi.threshold,
                "<=": value <= phi.threshold, "<": value < phi.threshold}[phi.op]
    if isinstance(phi, Not):
        return not holds(phi.arg, trace, t, n)
    if isinstance(phi, And):
        return all(holds(a, trace, t, n) for a in phi.args)
    if isinstance(phi, Or):
        return any(holds(a, trace, t, n) for a in phi.args)
    if isinstance(phi, Implies):
        return (not holds(phi.left, trace, t, n)) or holds(phi.right, trace, t, n)
    last = n - 1 if math.isinf(phi.hi) else min(n - 1, t + int(phi.hi))
    window = range(t + phi.lo, last + 1)
    if isinstance(phi, Eventually):
        return any(holds(phi.arg, trace, s, n) for s in window)
    if isinstance(phi, Always):
        return all(holds(phi.arg, trace, s, n) for s in window)
    return any(
        holds(phi.right, trace, s, n) and all(holds(phi.left, trace, tau, n) for tau in range(t, s + 1))
        for s in window
    )


def verdict_bounds(phi: Formula, samples: list[dict[str, float]], horizon: int) -> tuple[float, float]:
    """The robust satisfaction interval at step 0 by substitution, recomputed from scratch:
    every atom at a step not seen yet is -inf for the lower bound and +inf for the upper one
    (negation swaps them), evaluated literally over the horizon + 1 steps."""
    known = len(samples)

    def bound(node: Formula, t: int, upper: bool) -> float:
        if isinstance(node, (TrueF, Predicate)) and t >= known:
            return math.inf if upper else -math.inf
        if isinstance(node, TrueF):
            return math.inf
        if isinstance(node, Predicate):
            value = sum(coef * samples[t][name] for name, coef in node.terms)
            return value - node.threshold if node.op in (">=", ">") else node.threshold - value
        if isinstance(node, Not):
            return -bound(node.arg, t, not upper)
        if isinstance(node, And):
            return min(bound(a, t, upper) for a in node.args)
        if isinstance(node, Or):
            return max(bound(a, t, upper) for a in node.args)
        if isinstance(node, Implies):
            return max(-bound(node.left, t, not upper), bound(node.right, t, upper))
        window = range(t + node.lo, min(t + int(node.hi), horizon) + 1)
        if isinstance(node, Eventually):
            return max((bound(node.arg, k, upper) for k in window), default=-math.inf)
        if isinstance(node, Always):
            return min((bound(node.arg, k, upper) for k in window), default=math.inf)
        if isinstance(node, Until):
            best = -math.inf
            for k in window:
                left = min(bound(node.left, i, upper) for i in range(t, k + 1))
                best = max(best, min(bound(node.right, k, upper), left))
            return best
        raise TypeError(phi)

    return bound(phi, 0, False), bound(phi, 0, True)
