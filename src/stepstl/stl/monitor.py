r"""Online STL monitoring, one sample at a time, in memory bounded by the horizon.

Two monitors over the same syntax tree:

* :class:`Monitor` -- the robust satisfaction interval of ``phi`` at its anchor time (the first
  sample). Samples not seen yet are unknown, in [-inf, +inf]; after each sample the monitor
  returns ``Verdict(rho_lo, rho_hi, status)`` with rho_lo <= rho(phi, z, 0) <= rho_hi for every
  trace z that starts with the samples seen so far -- including the trace that ends right now,
  under the finite-trace convention. Once ``horizon(phi) + 1`` samples are in, the bounds equal
  the offline robustness. Status: ``violated`` when rho_hi < threshold, ``satisfied`` when
  rho_lo > max(threshold, 0), ``pending`` otherwise; both decided statuses are final, because
  the bounds only tighten.

* :class:`SignalMonitor` -- the robustness signal rho(phi, t) for every t, each value emitted as
  soon as it is determined: rho(phi, k - d) at sample k, d = ``horizon(phi)``. Amortized O(1)
  work per operator and sample: sliding windows use monotone deques (Lemire's ascending
  minima), bounded until a block decomposition, and shorter-delay operands a delay line.
  ``finish()`` returns the values left when the trace ends, under the finite-trace convention.

What the interval is: every atom (predicate or ``true``) at a step not yet seen is replaced by
-inf for the lower bound and +inf for the upper one, negation swaps the bounds, and the exact
semantics are evaluated over the ``horizon + 1`` steps. Every other operator is monotone, so
this yields bounds over all continuations; a window cut by an early end of the trace only drops
unknown operands, which the substitution already bounds.

How it is computed, incrementally (the from-scratch substitution is the reference in
``tests/stl/naive.py``): negations are pushed to the predicates, and every occurrence of a
subformula is needed at a static range of steps (the root at 0). At sample j a node is *final*
at the steps t <= j - hrz (it reads only known samples), *blank* at t > j - e (it reads none:
its value is the all-unknown one) and partial in between. Each node takes its one new final
value per sample (windows through an amortized O(1) monotone list, until through a resumable
running minimum); the bounds then come from a walk from the root that stops at final values,
at blank ones, at values that are one constant whenever a node is not final (e.g. ``F`` over a
predicate is +inf in the upper bound until its window is seen), at static tails (steps where
unknown samples alone decide a bound, e.g. the upper bound of ``F[5,15] p`` at t once ``p`` at
t + 15 is unknown: see ``_tail``), and at alpha-beta cuts (a subformula under a min is only
refined while it can lower it). Once the bounds are equal, they stay. Memory: O(horizon) per subformula; horizons above ``max_horizon`` (default
:data:`MAX_HORIZON` steps) are refused with a :class:`~stepstl.errors.MonitorError`.

Samples are mappings from signal name to a real number (``int``, ``float``, ``bool``, NumPy
real scalars); strings, complex numbers, datetimes, integers beyond the float64 range and
non-finite values are refused with a :class:`~stepstl.errors.TraceError`, alike in both
monitors.
"""

from __future__ import annotations

import math
import numbers
from bisect import bisect_left
from collections import deque
from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any, NamedTuple

import numpy as np

from stepstl.errors import MonitorError, TraceError, UnknownSignalError, one_of
from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until, horizon,
)
from stepstl.stl.plan import _Bool, _Const, _Neg, _nnf, _Pred, _Win
from stepstl.stl.robustness import robustness_signal

INF = math.inf


class Status(str, Enum):
    """Verdict of a monitor at the formula's anchor time."""

    SATISFIED = "satisfied"
    VIOLATED = "violated"
    PENDING = "pending"


class Verdict(NamedTuple):
    """Robust satisfaction interval after ``step + 1`` samples (an immutable record; a named
    tuple rather than a frozen dataclass because one is built per sample, and a frozen
    dataclass costs several microseconds to construct).

    Attributes:
        rho_lo, rho_hi: bounds on the robustness at the anchor time.
        status: satisfied / violated / pending (see the module docstring).
        step: index of the last sample taken into account.
        final: the horizon is covered, so ``rho_lo == rho_hi`` is the offline robustness.
    """

    rho_lo: float
    rho_hi: float
    status: Status
    step: int
    final: bool


#: Longest horizon (in steps) a monitor accepts unless told otherwise: both monitors keep
#: O(horizon) values per subformula in memory (Python floats, about 32 bytes each).
MAX_HORIZON = 1_000_000


def _bounded_horizon(phi: Formula, who: str, max_horizon: int) -> int:
    if not isinstance(phi, Formula):
        raise TypeError(f"{who} expects an STL formula, got {type(phi).__name__}")
    if isinstance(max_horizon, bool) or not isinstance(max_horizon, int) or max_horizon < 0:
        raise MonitorError(f"max_horizon must be a non-negative int of steps, got {max_horizon!r}")
    hrz = horizon(phi)
    if math.isinf(hrz):
        raise MonitorError(
            f"{who} needs a bounded formula, but {phi} has an unbounded interval (inf); give "
            "every F, G and U a finite end, e.g. G[0,100] instead of G"
        )
    if hrz > max_horizon:
        raise MonitorError(
            f"{who} would keep {hrz:g} steps per subformula in memory: the formula's horizon "
            f"is {hrz:g} steps, above max_horizon = {max_horizon:,}; sample less often (a "
            "larger dt), shorten the intervals, or pass a larger max_horizon if the memory "
            "(about 32 bytes x steps x subformulas) is there"
        )
    return int(hrz)


def _number(value: Any, name: str) -> float:
    """A sample value as a finite float; real numbers only (no str, complex, datetime)."""
    if type(value) is not float:
        if not isinstance(value, (numbers.Real, np.bool_)):
            raise TraceError(
                f"signal {name!r} must be a number, got {type(value).__name__} {value!r}"
                + ("; take .real explicitly" if isinstance(value, (complex, np.complexfloating))
                   else "")
            )
        try:
            value = float(value)
        except OverflowError:
            raise TraceError(
                f"signal {name!r} has a sample beyond the float64 range (an integer of "
                f"{len(str(abs(int(value))))} digits); rescale the signal"
            ) from None
    if value - value != 0.0:  # NaN or inf
        raise TraceError(
            f"signal {name!r} has a non-finite sample ({value}); drop or interpolate "
            "missing samples before monitoring"
        )
    return value


def _read(sample: Mapping[str, Any], names: tuple[str, ...]) -> dict[str, float]:
    """Validate one sample: every needed name present, each value a finite real number."""
    if type(sample) is not dict and not isinstance(sample, Mapping):
        raise TraceError(
            f"a sample must be a mapping from signal name to number, got {type(sample).__name__}"
            + (" (for arrays, zip them with the names: dict(zip(names, row)))"
               if isinstance(sample, np.ndarray) else "")
        )
    row = {}
    for name in names:
        try:
            value = sample[name]
        except KeyError:
            raise UnknownSignalError(
                f"the sample lacks signal {name!r}; the formula reads {one_of(names)}, the "
                f"sample has {one_of(map(str, sample.keys()))}"
            ) from None
        row[name] = _number(value, name)
    return row


# --------------------------------------------------------------------------------------------
# Incremental robust satisfaction interval at the anchor step 0

_LIT, _MIN, _MAX, _WMIN, _WMAX, _UNTIL, _NEG = range(7)


class _Node:
    """One occurrence of a subformula (negation normal form) in the anchored evaluation.

    Its values are needed at the steps s .. f (static). At sample j it is final at the steps
    <= j - hrz and blank (reads no known sample: the all-unknown value) at steps > j - e.
    """

    __slots__ = ("kind", "kids", "a", "b", "s", "f", "hrz", "e", "blank", "nf", "fin", "value",
                 "terms", "bias", "source", "idx", "val", "head", "cache", "key", "tc", "tk")

    def __init__(self, kind: int, kids: tuple = (), a: int = 0, b: int = 0) -> None:
        self.kind, self.kids, self.a, self.b = kind, kids, a, b
        self.fin: list[float] = []  # final values at steps s, s+1, ...
        self.idx: list[int] = []  # windows: monotone list of the operand's final values
        self.val: list[float] = []
        self.head = 0
        self.cache: dict[int, list] = {}  # until: per step, progress over final operands


def _anchored(node: Any, s: int, f: int, out: list[_Node]) -> _Node:
    """Build the node tree for the NNF ``node`` needed at steps s..f (post-order in ``out``)."""
    if isinstance(node, _Pred):
        n = _Node(_LIT)
        n.terms, n.bias, n.source = node.terms, node.b, node.source
        n.hrz, n.e, n.blank = 0, 0, (-INF, INF)
    elif isinstance(node, _Const):  # true / false: unknown too until its step is seen (the
        n = _Node(_LIT)  # trace may end before it, and an empty window is an identity)
        n.terms, n.value, n.source = (), node.value, node
        n.hrz, n.e, n.blank = 0, 0, (-INF, INF)
    elif isinstance(node, _Neg):
        kid = _anchored(node.arg, s, f, out)
        n = _Node(_NEG, (kid,))
        n.hrz, n.e, n.blank = kid.hrz, kid.e, (-kid.blank[1], -kid.blank[0])
    elif isinstance(node, _Bool):
        kids = tuple(_anchored(a, s, f, out) for a in node.args)
        n = _Node(_MIN if node.is_min else _MAX, kids)
        red = min if node.is_min else max
        n.hrz, n.e = max(k.hrz for k in kids), min(k.e for k in kids)
        n.blank = (red(k.blank[0] for k in kids), red(k.blank[1] for k in kids))
    elif isinstance(node, _Win):
        kid = _anchored(node.arg, s + node.lo, f + node.hi, out)
        n = _Node(_WMAX if node.is_max else _WMIN, (kid,), node.lo, node.hi)
        n.hrz, n.e, n.blank = node.hi + kid.hrz, node.lo + kid.e, kid.blank
    else:  # _Until
        left = _anchored(node.left, s, f + node.hi, out)
        right = _anchored(node.right, s + node.lo, f + node.hi, out)
        n = _Node(_UNTIL, (left, right), node.lo, node.hi)
        n.hrz = node.hi + max(left.hrz, right.hrz)
        n.e = min(left.e, node.lo + right.e)
        n.blank = (min(left.blank[0], right.blank[0]), min(left.blank[1], right.blank[1]))
    n.nf = _nonfinal(n)
    n.tc, n.tk = _tail(n)
    n.s, n.f = s, f
    n.key = len(out)
    out.append(n)
    return n


def _nonfinal(n: _Node) -> tuple[float | None, float | None]:
    """Per bound, the value the node has at every step where it is not final, when that is
    one constant (else None). A literal is then unknown (-inf / +inf); a window whose operand is
    then absorbing for it (+inf under F, -inf under G) is too, as is an and / or with such an
    operand of the same horizon (it is then not final either)."""
    kind = n.kind
    if kind == _LIT:
        return n.blank
    if kind == _NEG:
        lo, hi = n.kids[0].nf
        return (None if hi is None else -hi, None if lo is None else -lo)
    out: list[float | None] = [None, None]
    for b in (0, 1):
        if kind == _WMAX or kind == _WMIN:
            absorbing = INF if kind == _WMAX else -INF
            if n.kids[0].nf[b] == absorbing:
                out[b] = absorbing
        elif kind == _MIN or kind == _MAX:
            absorbing = INF if kind == _MAX else -INF
            same = [k.nf[b] for k in n.kids if k.hrz == n.hrz]
            if absorbing in same:
                out[b] = absorbing
            elif len(same) == len(n.kids) and None not in same:
                out[b] = (max if kind == _MAX else min)(same)
    return out[0], out[1]


#: Tail offset of a node that has none (t + _NO_TAIL > j never holds).
_NO_TAIL = -(1 << 62)


def _tail(n: _Node) -> tuple[tuple[int, int], tuple[float, float]]:
    """Per bound, ``(c, K)``: at sample j the bound of the node at step t is K whenever
    t + c > j -- the steps whose value is already decided by unknown samples alone, e.g. the
    upper bound of F[5,15] p is +inf as soon as p at t + 15 is unknown. ``c = _NO_TAIL`` when
    there is no such constant. Exact under the substitution semantics (unknown atoms are -inf /
    +inf), and c <= hrz, so a final value is never overridden."""
    cs, ks = [_NO_TAIL, _NO_TAIL], [0.0, 0.0]
    kind = n.kind
    for b in (0, 1):
        c, k = _NO_TAIL, 0.0
        if kind == _LIT:
            c, k = 0, n.blank[b]
        elif kind == _NEG:
            kid = n.kids[0]
            c, k = kid.tc[1 - b], -kid.tk[1 - b]
        elif kind == _WMAX or kind == _WMIN:
            kid = n.kids[0]
            absorbing = INF if kind == _WMAX else -INF
            kc, kk = kid.tc[b], kid.tk[b]
            if kc != _NO_TAIL:
                # an absorbing operand value decides the window once its last step is in the
                # tail; any other constant only once every step is
                c, k = (n.b + kc, kk) if kk == absorbing else (n.a + kc, kk)
        elif kind == _MIN or kind == _MAX:
            absorbing = INF if kind == _MAX else -INF
            tails = [(k_.tc[b], k_.tk[b]) for k_ in n.kids]
            hits = [tc for tc, tk in tails if tc != _NO_TAIL and tk == absorbing]
            if hits:  # one operand in its absorbing tail decides
                c, k = max(hits), absorbing
            elif all(tc != _NO_TAIL for tc, _ in tails):  # else all of them must be in theirs
                red = max if kind == _MAX else min
                c, k = min(tc for tc, _ in tails), red(tk for _, tk in tails)
        else:  # until: -inf once the left operand at t is, or the right one over the window
            left, right = n.kids
            options = []
            if left.tc[b] != _NO_TAIL and left.tk[b] == -INF:
                options.append(left.tc[b])
            if right.tc[b] != _NO_TAIL and right.tk[b] == -INF:
                options.append(n.a + right.tc[b])
            if options:
                c, k = max(options), -INF
        cs[b], ks[b] = c, k
    return (cs[0], cs[1]), (ks[0], ks[1])


def _suffix(n: _Node, start: int, is_max: bool) -> float:
    """Extremum of the operand's final values from step ``start`` on (window nodes)."""
    idx = n.idx
    p = bisect_left(idx, start, n.head)
    if p == len(idx):
        return -INF if is_max else INF
    return n.val[p]


def _push(n: _Node, step: int, v: float, is_max: bool) -> None:
    """Add the operand's final value at ``step`` to the monotone list of window node ``n``."""
    idx, val = n.idx, n.val
    if is_max:
        while len(val) > n.head and val[-1] <= v:
            val.pop()
            idx.pop()
    else:
        while len(val) > n.head and val[-1] >= v:
            val.pop()
            idx.pop()
    idx.append(step)
    val.append(v)
    first = step - (n.b - n.a)  # older entries serve no window any more
    head = n.head
    while idx[head] < first:
        head += 1
    if head > 64 and 2 * head > len(idx):
        del idx[:head], val[:head]
        head = 0
    n.head = head


class _Anchor:
    """Robust satisfaction interval of the root at step 0, updated per sample.

    Cost per sample: each node takes its one new final value (windows: an amortized O(1)
    monotone list; until: O(b) per final value); the bounds then come from a walk that stops
    at final values, at blank subtrees (their all-unknown value) and at absorbing values
    (-inf under a min, +inf under a max), memoized within the sample.
    """

    def __init__(self, phi: Formula) -> None:
        self.nodes: list[_Node] = []
        self.root = _anchored(_nnf(phi), 0, 0, self.nodes)
        self.j = -1
        self.collapsed: tuple[float, float] | None = None
        self.memo: dict[int, float] = {}
        self.stride = 2 * (self.root.hrz + 2)

    def add(self, sample: dict[str, float]) -> tuple[float, float]:
        j = self.j = self.j + 1
        if self.collapsed is not None:  # bounds only tighten: once equal, they stay
            return self.collapsed
        for n in self.nodes:
            kind = n.kind
            t = j - n.hrz
            if kind == _LIT:
                if n.s <= t <= n.f:
                    if not n.terms:
                        n.fin.append(n.value)
                        continue
                    (name, k), *rest = n.terms
                    v = sample[name] * k
                    for name, k in rest:
                        v = v + sample[name] * k
                    if n.bias != 0.0:
                        v = v - n.bias
                    if v != v:
                        raise TraceError(
                            f"predicate {n.source} is NaN at step {j} although every sample is "
                            "finite: its terms overflow float64 (inf - inf); rescale the signals"
                        )
                    n.fin.append(v)
                continue
            if kind == _WMAX or kind == _WMIN:
                kid = n.kids[0]
                tk = j - kid.hrz
                if kid.s <= tk <= kid.f:
                    _push(n, tk, _final(kid, tk), kind == _WMAX)
                if n.s <= t <= n.f:
                    n.fin.append(_suffix(n, t + n.a, kind == _WMAX))
                continue
            if n.s <= t <= n.f:
                if kind == _MIN:
                    n.fin.append(min([_final(k, t) for k in n.kids]))
                elif kind == _MAX:
                    n.fin.append(max([_final(k, t) for k in n.kids]))
                elif kind == _NEG:
                    n.fin.append(-_final(n.kids[0], t))
                else:
                    n.fin.append(self._until(n, t, 0))
                    n.cache.pop(t, None)
        root = self.root
        if j >= root.hrz:
            v = _final(root, 0)
            return v, v
        self.memo.clear()
        lo, hi = self._p(root, 0, 0), self._p(root, 0, 1)
        if lo == hi:
            self.collapsed = (lo, hi)
        return lo, hi

    def _p(self, n: _Node, t: int, hi: int, floor: float = -INF, ceil: float = INF) -> float:
        """Bound (hi = 0: lower, 1: upper) of node n at step t given the samples so far.

        Alpha-beta cuts: the caller only needs the value when it lies strictly between
        ``floor`` and ``ceil``; otherwise any value on the same side is returned. Values
        strictly inside are exact, and only those are memoized.
        """
        j = self.j
        if t + n.hrz <= j:
            return n.fin[t - n.s]
        if t + n.e > j:
            return n.blank[hi]
        if t + n.tc[hi] > j:
            return n.tk[hi]
        nf = n.nf[hi]
        if nf is not None:
            return nf
        key = (n.key * self.stride + t) * 2 + hi
        memo = self.memo
        hit = memo.get(key)
        if hit is not None:
            return hit
        kind = n.kind
        if kind == _MIN:
            out = INF
            for k in n.kids:
                if t + k.hrz <= j:  # the trivial cases inline: final, blank, constant
                    v = k.fin[t - k.s]
                elif t + k.e > j:
                    v = k.blank[hi]
                elif t + k.tc[hi] > j:
                    v = k.tk[hi]
                else:
                    v = k.nf[hi]
                    if v is None:
                        v = self._p(k, t, hi, floor, ceil if ceil < out else out)
                if v < out:
                    out = v
                    if out <= floor:
                        break
        elif kind == _MAX:
            out = -INF
            for k in n.kids:
                if t + k.hrz <= j:
                    v = k.fin[t - k.s]
                elif t + k.e > j:
                    v = k.blank[hi]
                elif t + k.tc[hi] > j:
                    v = k.tk[hi]
                else:
                    v = k.nf[hi]
                    if v is None:
                        v = self._p(k, t, hi, floor if floor > out else out, ceil)
                if v > out:
                    out = v
                    if out >= ceil:
                        break
        elif kind == _NEG:
            out = -self._p(n.kids[0], t, 1 - hi, -ceil, -floor)
        elif kind == _WMAX or kind == _WMIN:
            is_max = kind == _WMAX
            kid = n.kids[0]
            last_final = j - kid.hrz
            first_blank = j - kid.e + 1
            end = t + n.b
            out = -INF if is_max else INF
            if end >= first_blank:
                out = kid.blank[hi]
            start = t + n.a
            if start <= last_final:
                v = _suffix(n, start, is_max)
                out = max(out, v) if is_max else min(out, v)
            band = range(max(start, last_final + 1), min(end, first_blank - 1) + 1)
            tail = j - kid.tc[hi] + 1  # the operand's steps from here on have the value kid.tk
            if band and band.stop > tail:
                v = kid.tk[hi]
                out = max(out, v) if is_max else min(out, v)
                band = range(band.start, max(band.start, tail))
            nf = kid.nf[hi]
            if nf is not None:  # the operand is the same constant all over its partial band
                if band:
                    out = max(out, nf) if is_max else min(out, nf)
                band = ()
            # the band is partial for the operand: only its memo is worth checking inline
            kkey = (kid.key * self.stride) * 2 + hi
            if is_max:
                if out < ceil:
                    for tk in band:
                        v = memo.get(kkey + 2 * tk)
                        if v is None:
                            v = self._p(kid, tk, hi, floor if floor > out else out, ceil)
                        if v > out:
                            out = v
                            if out >= ceil:
                                break
            elif out > floor:
                for tk in band:
                    v = memo.get(kkey + 2 * tk)
                    if v is None:
                        v = self._p(kid, tk, hi, floor, ceil if ceil < out else out)
                    if v < out:
                        out = v
                        if out <= floor:
                            break
        else:
            out = self._until(n, t, hi, partial=True)
        if floor < out < ceil:
            memo[key] = out
        return out

    def _until(self, n: _Node, t: int, hi: int, partial: bool = False) -> float:
        """max over t' in [t+a, t+b] of min(right(t'), min left[t..t']); the prefix over final
        operand values is kept per t and resumed, the rest is evaluated as bounds."""
        left, right = n.kids
        j = self.j
        state = n.cache.get(t)
        if state is None:
            state = n.cache[t] = [t, INF, -INF]  # next t', running min of left, best
        nxt, run, best = state
        end = t + n.b
        ready = min(j - left.hrz, j - right.hrz, end)
        a = t + n.a
        while nxt <= ready:  # both operands final at nxt
            v = left.fin[nxt - left.s]
            if v < run:
                run = v
            if nxt >= a:
                w = right.fin[nxt - right.s]
                w = w if w < run else run
                if w > best:
                    best = w
            nxt += 1
        state[0], state[1], state[2] = nxt, run, best
        if not partial:
            return best
        for tk in range(nxt, end + 1):
            # the trivial cases inline (as in _p): final, blank, constant while not final
            if tk + left.hrz <= j:
                v = left.fin[tk - left.s]
            elif tk + left.e > j:
                v = left.blank[hi]
            else:
                v = left.nf[hi]
                if v is None:
                    v = self._p(left, tk, hi)
            if v < run:
                run = v
            if tk >= a:
                if tk + right.hrz <= j:
                    w = right.fin[tk - right.s]
                elif tk + right.e > j:
                    w = right.blank[hi]
                else:
                    w = right.nf[hi]
                    if w is None:
                        w = self._p(right, tk, hi)
                w = w if w < run else run
                if w > best:
                    best = w
            if run <= best or run == -INF:
                break  # later terms are <= run <= best
            if tk + left.e > j and tk + right.e > j and tk >= a:
                break  # both operands blank from here on: every later term is the same
        return best


def _final(n: _Node, t: int) -> float:
    return n.fin[t - n.s]


# --------------------------------------------------------------------------------------------
# Anchor-time verdicts


class Monitor:
    """Robust satisfaction interval of ``phi`` at its first sample, updated per sample.

    Args:
        phi: bounded formula (intervals in steps).
        threshold: ``violated`` when rho_hi falls below it (default 0).

    Example:
        >>> m = Monitor(parse("G[0,2](x >= 0)"))
        >>> m.update({"x": 1.0}).status
        <Status.PENDING: 'pending'>
    """

    def __init__(
        self, phi: Formula, *, threshold: float = 0.0, max_horizon: int = MAX_HORIZON
    ) -> None:
        self.phi = phi
        self.horizon = _bounded_horizon(phi, "Monitor", max_horizon)
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or threshold != threshold:
            raise MonitorError(f"threshold must be a number, got {threshold!r}")
        self.threshold = float(threshold)
        self.names = tuple(sorted(phi.signals()))
        self._length = self.horizon + 1
        self._anchor = _Anchor(phi)
        self._seen = 0
        self._verdict: Verdict | None = None

    @property
    def steps_seen(self) -> int:
        return self._seen

    @property
    def verdict(self) -> Verdict | None:
        """The latest verdict (None before the first sample)."""
        return self._verdict

    def update(self, sample: Mapping[str, Any]) -> Verdict:
        """Take the next sample (signal name -> number) and return the current verdict.

        Samples after the horizon is covered are validated and counted but cannot change the
        verdict, so nothing more is stored.
        """
        row = _read(sample, self.names)
        k = self._seen
        self._seen = k + 1
        v = self._verdict
        if v is not None and v.final:
            self._verdict = v = Verdict(v.rho_lo, v.rho_hi, v.status, k, True)
            return v
        lo, hi = self._anchor.add(row)
        self._verdict = v = Verdict(lo, hi, self._status(lo, hi), k, k + 1 >= self._length)
        return v

    def _status(self, lo: float, hi: float) -> Status:
        if hi < self.threshold:
            return Status.VIOLATED
        if lo > max(self.threshold, 0.0):
            return Status.SATISFIED
        return Status.PENDING


# --------------------------------------------------------------------------------------------
# The streaming robustness signal

class _Compiler:
    """Turns a formula into per-sample steps.

    Each node owns a slot in ``vals``; its step, called once per sample in post-order, reads
    its operands' slots and writes its own output (None while undetermined). Predicates are
    evaluated by the monitor itself, before the steps run.
    """

    def __init__(self) -> None:
        self.steps: list[Callable[[], None]] = []
        self.vals: list[float | None] = []
        self.memo: dict[Formula, tuple[int, int]] = {}
        self.pred_slots: list[tuple[int, Predicate]] = []

    def add(self, node: Formula) -> tuple[int, int]:
        """Compile ``node``; return (slot of its output in vals, its delay)."""
        hit = self.memo.get(node)
        if hit is not None:
            return hit
        match node:
            case TrueF():
                out = self._const(INF)
            case Predicate():
                out = self._predicate(node)
            case Not(arg):
                out = self._not(self.add(arg))
            case And(args):
                out = self._nary([self.add(a) for a in args], min, [False] * len(args))
            case Or(args):
                out = self._nary([self.add(a) for a in args], max, [False] * len(args))
            case Implies(left, right):
                out = self._nary([self.add(left), self.add(right)], max, [True, False])
            case Eventually(arg, lo, hi):
                out = self._window(self.add(arg), lo, int(hi), is_max=True)
            case Always(arg, lo, hi):
                out = self._window(self.add(arg), lo, int(hi), is_max=False)
            case Until(left, right, lo, hi):
                out = self._until(self.add(left), self.add(right), lo, int(hi))
            case _:
                raise TypeError(f"not an STL formula: {node!r}")
        self.memo[node] = out
        return out

    def _slot(self) -> int:
        self.vals.append(None)
        return len(self.vals) - 1

    def _const(self, value: float) -> tuple[int, int]:
        slot, vals = self._slot(), self.vals

        def step() -> None:
            vals[slot] = value

        self.steps.append(step)
        return slot, 0

    def _predicate(self, pred: Predicate) -> tuple[int, int]:
        slot = self._slot()
        self.pred_slots.append((slot, pred))
        return slot, 0

    def _not(self, child: tuple[int, int]) -> tuple[int, int]:
        src, delay = child
        slot, vals = self._slot(), self.vals

        def step() -> None:
            v = vals[src]
            vals[slot] = None if v is None else -v

        self.steps.append(step)
        return slot, delay

    def _nary(self, kids: list[tuple[int, int]], op, negate: list[bool]) -> tuple[int, int]:
        delay = max(d for _, d in kids)
        slot, vals = self._slot(), self.vals
        # operands with a shorter delay wait in a delay line until the slowest catches up
        lines = [deque(maxlen=delay - d + 1) if d < delay else None for _, d in kids]
        srcs = [s for s, _ in kids]
        if len(kids) == 2 and lines == [None, None]:
            a, b = srcs
            na, nb = negate

            def step2() -> None:
                x, y = vals[a], vals[b]
                if x is None or y is None:
                    vals[slot] = None
                    return
                vals[slot] = op(-x if na else x, -y if nb else y)

            self.steps.append(step2)
            return slot, delay
        spec = list(zip(srcs, lines, negate))

        def step() -> None:
            out = None
            ready = True
            for src, line, neg in spec:  # feed every delay line before deciding
                v = vals[src]
                if line is not None:
                    if v is not None:
                        line.append(v)
                    v = line[0] if len(line) == line.maxlen else None
                if v is None:
                    ready = False
                elif ready:
                    v = -v if neg else v
                    out = v if out is None else op(out, v)
            vals[slot] = out if ready else None

        self.steps.append(step)
        return slot, delay

    def _window(self, child: tuple[int, int], lo: int, hi: int, is_max: bool) -> tuple[int, int]:
        src, cdelay = child
        slot, vals = self._slot(), self.vals
        width = hi - lo + 1
        dq: deque = deque()  # (index, value), values monotone: decreasing for max
        count = [0]  # child values received so far

        def step() -> None:
            v = vals[src]
            if v is None:
                vals[slot] = None
                return
            j = count[0]
            count[0] = j + 1
            if is_max:
                while dq and dq[-1][1] <= v:
                    dq.pop()
            else:
                while dq and dq[-1][1] >= v:
                    dq.pop()
            dq.append((j, v))
            if dq[0][0] <= j - width:
                dq.popleft()
            vals[slot] = dq[0][1] if j >= hi else None

        self.steps.append(step)
        return slot, cdelay + hi

    def _until(
        self, left: tuple[int, int], right: tuple[int, int], lo: int, hi: int
    ) -> tuple[int, int]:
        (sp, dp), (sq, dq_) = left, right
        base = max(dp, dq_)
        slot, vals = self._slot(), self.vals
        line_p = deque(maxlen=base - dp + 1) if dp < base else None
        line_q = deque(maxlen=base - dq_ + 1) if dq_ < base else None
        length = hi - lo + 1  # until window, also the block size
        # A(t) = min phi[t .. t+lo], emitted at t+lo, consumed hi-lo steps later
        amin: deque = deque()
        aline: deque = deque(maxlen=hi - lo + 1)
        state = {"j": 0, "pmin": INF, "pq": -INF, "block": [], "p1": None, "suf": None,
                 "start": 0}

        def aligned(src: int, line: deque | None) -> float | None:
            v = vals[src]
            if line is None:
                return v
            if v is not None:
                line.append(v)
            return line[0] if len(line) == line.maxlen else None

        def step() -> None:
            p = aligned(sp, line_p)
            q = aligned(sq, line_q)
            if p is None or q is None:
                vals[slot] = None
                return
            st = state
            j = st["j"]
            st["j"] = j + 1
            if lo:
                while amin and amin[-1][1] >= p:
                    amin.pop()
                amin.append((j, p))
                if amin[0][0] <= j - (lo + 1):
                    amin.popleft()
                if j >= lo:
                    aline.append(amin[0][1])
            # bounded until over `length` steps, blocks of `length` aligned at 0
            if j % length == 0:
                st["pmin"], st["pq"], st["block"] = INF, -INF, []
            st["pmin"] = pmin = min(st["pmin"], p)
            st["pq"] = pq = max(st["pq"], min(q, pmin))
            block = st["block"]
            block.append((p, q))
            s = j - length + 1
            if s < 0:
                vals[slot] = None
                return
            if s % length == 0:  # the block of s ends now: backward pass over it
                p1 = [0.0] * length
                suf = [0.0] * length
                acc_u, acc_m = -INF, INF
                for i in range(length - 1, -1, -1):
                    bp, bq = block[i]
                    acc_u = min(bp, max(bq, acc_u))
                    acc_m = min(bp, acc_m)
                    p1[i] = acc_u
                    suf[i] = acc_m
                st["p1"], st["suf"], st["start"] = p1, suf, s
                v = p1[0]
            else:
                i = s - st["start"]
                v = max(st["p1"][i], min(st["suf"][i], pq))
            if s < lo:  # V(s) is only needed from s = t + lo with t >= 0
                vals[slot] = None
                return
            if lo:
                v = min(v, aline[0])
            vals[slot] = v

        self.steps.append(step)
        return slot, base + hi


class SignalMonitor:
    """Exact robustness signal, each value emitted as soon as it is determined.

    ``update(sample)`` at sample k returns rho(phi, k - delay) once k >= delay (None before),
    with ``delay = horizon(phi)``; ``finish()`` returns the values for the last ``delay`` steps
    under the finite-trace convention. Memory: O(horizon).

    Args:
        phi: bounded formula (intervals in steps).
    """

    def __init__(self, phi: Formula, *, max_horizon: int = MAX_HORIZON) -> None:
        self.phi = phi
        self.delay = _bounded_horizon(phi, "SignalMonitor", max_horizon)
        self.names = tuple(sorted(phi.signals()))
        comp = _Compiler()
        self._root, _ = comp.add(phi)
        self._vals = comp.vals
        self._steps = comp.steps
        self._preds = [
            (slot, [(n, c * p.sign) for n, c in p.terms], p.threshold * p.sign)
            for slot, p in comp.pred_slots
        ]
        self._sources = {slot: p for slot, p in comp.pred_slots}
        self._recent: deque = deque(maxlen=max(self.delay, 1))
        self._seen = 0
        self._finished = False

    @property
    def steps_seen(self) -> int:
        return self._seen

    def update(self, sample: Mapping[str, Any]) -> float | None:
        """Take sample k; return rho(phi, k - delay), or None while k < delay."""
        if self._finished:
            raise MonitorError("this SignalMonitor has finished; start a new one for a new trace")
        row = _read(sample, self.names)
        vals = self._vals
        for slot, terms, offset in self._preds:
            acc = 0.0
            for name, coef in terms:  # same operation order as the offline evaluator
                acc += row[name] * coef
            acc -= offset
            if acc != acc:
                raise TraceError(
                    f"predicate {self._sources[slot]} is NaN at step {self._seen} although every "
                    "sample is finite: its terms overflow float64 (inf - inf); rescale the signals"
                )
            vals[slot] = acc
        for step in self._steps:
            step()
        self._recent.append(row)
        self._seen += 1
        return vals[self._root]

    def finish(self) -> np.ndarray:
        """Values for the steps not yet emitted, the trace ending at the last sample.

        Returns:
            array of shape ``(min(delay, steps_seen),)``: rho(phi, t) for the remaining t.
        """
        self._finished = True
        pending = min(self.delay, self._seen)
        if pending == 0:
            return np.empty(0)
        rows = list(self._recent)[-pending:]
        if not self.names:
            trace = {"_": np.zeros(pending)}
        else:
            trace = {n: np.fromiter((r[n] for r in rows), float, pending) for n in self.names}
        return robustness_signal(self.phi, trace)


__all__ = ["Monitor", "SignalMonitor", "Status", "Verdict"]
