r"""Exact (max/min) robustness, vectorized over whole traces.

Semantics, for a trace of N samples and a step t in [0, N):

* rho(true, t) = +inf;  rho(sum_i w_i x_i >= c, t) = sum_i w_i x_i(t) - c  (``>`` alike);
  rho(sum_i w_i x_i <= c, t) = c - sum_i w_i x_i(t)  (``<`` alike);
* rho(not p) = -rho(p);  and / or = min / max over operands;
  rho(p -> q) = max(-rho(p), rho(q));
* rho(F[a,b] p, t) = max over t' in W;  rho(G[a,b] p, t) = min over t' in W, where
  W = [t+a, t+b] cut at the last sample N-1;
* rho(p U[a,b] q, t) = max over t' in W of min(rho(q, t'), min over tau in [t, t'] of rho(p, tau)).

Finite traces: a window that runs past the last sample is cut there; an empty window gives the
identity of its operator (max over nothing = -inf, min over nothing = +inf).

Cost: every sliding window and bounded until costs O(N log w) with w the window width, in a
handful of whole-array NumPy passes (windows are built by doubling: the extremum over 2^k
samples from those over 2^(k-1)). For w >= 2^15 sliding windows switch to the van Herk /
Gil-Werman block algorithm, O(N) whatever w.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from stepstl.errors import TraceError
from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until, horizon,
)
from stepstl.stl.plan import _PLANS, plan_for
from stepstl.stl.trace import as_signals

INF = math.inf
Atom = Callable[[Formula], np.ndarray]
Neg = Callable[[np.ndarray], np.ndarray]

# Widths from which sliding windows use the O(N) block algorithm instead of doubling.
_BLOCK_WIDTH = 1 << 15
# Samples per chunk of whole-trace evaluation, overlap included, while the horizon allows:
# every temporary of a chunk stays cache-sized and is reused by the next chunk (see Arena).
# Chunks grow to 4x the horizon for long horizons, keeping the recomputed overlap under 25 %.
_CHUNK = 32768


def _negate(x: np.ndarray) -> np.ndarray:
    return np.negative(x)


# --------------------------------------------------------------------------------------------
# Sliding windows


class Arena:
    """Scratch arrays reused across the chunks of one whole-trace evaluation.

    Every chunk asks for the same sequence of arrays (same formula, same chunk length), so
    request k of a chunk reuses buffer k of the previous one: no allocation, no page faults
    (freed temporaries are otherwise handed back to the OS and faulted in again). Buffers of a
    chunk stay distinct, so results held in the memo are never overwritten within a chunk.
    """

    __slots__ = ("_bufs", "_next")

    def __init__(self) -> None:
        self._bufs: list[np.ndarray] = []
        self._next = 0

    def reset(self) -> None:
        self._next = 0

    def take(self, shape: tuple[int, ...]) -> np.ndarray:
        i = self._next
        self._next = i + 1
        if i < len(self._bufs):
            buf = self._bufs[i]
            if buf.shape == shape:
                return buf
            self._bufs[i] = buf = np.empty(shape)
            return buf
        buf = np.empty(shape)
        self._bufs.append(buf)
        return buf


def _forward_doubling(
    x: np.ndarray, width: int, ufunc: np.ufunc, arena: Arena | None = None
) -> np.ndarray:
    """out[..., i] = ufunc-reduce of x[..., i : i+width], cut at the end (a new array, or one
    of ``arena``'s).

    Two buffers take turns as input and output: an in-place update of shifted, overlapping
    slices would make NumPy copy its input first.
    """
    n = x.shape[-1]
    width = min(width, n)
    if arena is None:
        a, b = np.empty_like(x), np.empty_like(x)
    else:
        a, b = arena.take(x.shape), arena.take(x.shape)
    if width < 2:
        a[...] = x
        return a
    # the first level reads x itself (no copy of the input)
    ufunc(x[..., : n - 1], x[..., 1:], out=a[..., : n - 1])
    a[..., n - 1 :] = x[..., n - 1 :]
    span = 2
    while 2 * span <= width:
        ufunc(a[..., : n - span], a[..., span:], out=b[..., : n - span])
        b[..., n - span :] = a[..., n - span :]
        a, b = b, a
        span *= 2
    rest = width - span
    if rest:  # combine two overlapping windows of `span` samples; the tail already covers
        ufunc(a[..., : n - rest], a[..., rest:], out=b[..., : n - rest])
        b[..., n - rest :] = a[..., n - rest :]
        a = b
    return a


def _forward_blocks(x: np.ndarray, width: int, ufunc: np.ufunc, ident: float) -> np.ndarray:
    """van Herk / Gil-Werman: prefix and suffix scans inside blocks of ``width`` samples."""
    n = x.shape[-1]
    nb = -(-n // width) + 1
    buf = np.full(x.shape[:-1] + (nb * width,), ident)
    buf[..., :n] = x
    blocks = buf.reshape(x.shape[:-1] + (nb, width))
    prefix = ufunc.accumulate(blocks, axis=-1).reshape(buf.shape)
    suffix = ufunc.accumulate(blocks[..., ::-1], axis=-1)[..., ::-1].reshape(buf.shape)
    return ufunc(suffix[..., :n], prefix[..., width - 1 : width - 1 + n])


def sliding(
    x: np.ndarray, lo: int, hi: float, ufunc: np.ufunc, arena: Arena | None = None
) -> np.ndarray:
    """out[..., t] = reduce of x[..., t+lo : t+hi+1] cut at the end; identity when empty.

    Args:
        x: samples, shape ``(..., N)``.
        lo, hi: window offsets in steps (``hi`` may be inf).
        ufunc: ``np.minimum`` (always) or ``np.maximum`` (eventually).
    """
    n = x.shape[-1]
    ident = INF if ufunc is np.minimum else -INF
    if lo >= n:
        return np.full(x.shape, ident)
    width = int(min(hi, n - 1) - lo + 1)
    if width >= _BLOCK_WIDTH and width < n:
        m = _forward_blocks(x, width, ufunc, ident)
    else:
        m = _forward_doubling(x, width, ufunc, arena)
    if lo:
        m[..., : n - lo] = m[..., lo:]
        m[..., n - lo :] = ident
    return m


# --------------------------------------------------------------------------------------------
# Bounded until


def _until_window(phi: np.ndarray, psi: np.ndarray, length: int) -> np.ndarray:
    """V(s) = max over k < length, s+k < N, of min(psi(s+k), min phi[s..s+k]).

    Segments [s, s+L) are summarized by (V_L, M_L) with M_L(s) = min phi[s..s+L-1]; two
    consecutive segments combine as V = max(V1, min(M1, V2 shifted by L1)), M = min(M1, M2
    shifted by L1) -- so V for any length is built from power-of-two segments by doubling.
    """
    n = phi.shape[-1]
    length = min(length, n)
    lv, lm, span = np.minimum(phi, psi), phi.copy(), 1  # the current power-of-two segment
    tmp, spare = np.empty_like(lv), np.empty_like(lm)
    av = am = None  # the accumulated segment, covering `alen` samples
    alen = 0
    remaining = length
    while True:
        if remaining & 1:
            if av is None:
                av, am = lv.copy(), lm.copy()
            else:
                k = n - alen
                if k > 0:
                    np.minimum(am[..., :k], lv[..., alen:], out=tmp[..., :k])
                    np.maximum(av[..., :k], tmp[..., :k], out=av[..., :k])
                    np.minimum(am[..., :k], lm[..., alen:], out=am[..., :k])
            alen += span
        remaining >>= 1
        if not remaining:
            return av
        k = n - span
        if k > 0:  # same-region updates in place; shifted reads come from other buffers
            np.minimum(lm[..., :k], lv[..., span:], out=tmp[..., :k])
            np.maximum(lv[..., :k], tmp[..., :k], out=lv[..., :k])
            np.minimum(lm[..., :k], lm[..., span:], out=spare[..., :k])
            spare[..., k:] = lm[..., k:]
            lm, spare = spare, lm
        span *= 2


def until(phi: np.ndarray, psi: np.ndarray, lo: int, hi: float) -> np.ndarray:
    """Bounded until ``phi U[lo,hi] psi`` on robustness signals of shape ``(..., N)``.

    rho(t) = min(min phi[t..t+lo], V(t+lo)) with V the until over a window of hi-lo+1 steps
    starting at t+lo (see :func:`_until_window`); -inf when t+lo is past the last sample.
    """
    n = phi.shape[-1]
    if lo >= n:
        return np.full(phi.shape, -INF)
    width = int(min(hi, n - 1) - lo + 1)
    out = _until_window(phi, psi, width)
    if lo:
        out[..., : n - lo] = out[..., lo:]
        out[..., n - lo :] = -INF
        np.minimum(out, sliding(phi, 0, lo, np.minimum), out=out)
    return out


# --------------------------------------------------------------------------------------------
# The evaluator


def evaluate(
    phi: Formula, atom: Atom, neg: Neg = _negate, arena: Arena | None = None
) -> np.ndarray:
    """Robustness signal of ``phi`` given the signal of each atom (predicate or ``true``).

    Args:
        phi: the formula.
        atom: returns the robustness signal, shape ``(..., N)``, of a predicate or ``true``.
        neg: negation of a robustness signal (plain ``-x``; the online monitor swaps bounds).

    Shared subformulas are evaluated once.
    """
    return evaluate_nodes(phi, atom, neg, arena)[phi]


def evaluate_nodes(
    phi: Formula, atom: Atom, neg: Neg = _negate, arena: Arena | None = None
) -> dict[Formula, np.ndarray]:
    """The robustness signal of every subformula of ``phi`` (see :func:`evaluate`); with an
    ``arena`` the and / or / F / G results live in its buffers."""
    memo: dict[Formula, np.ndarray] = {}

    def ev(node: Formula) -> np.ndarray:
        hit = memo.get(node)
        if hit is not None:
            return hit
        match node:
            case TrueF() | Predicate():
                out = atom(node)
            case Not(arg):
                out = neg(ev(arg))
            case And(args):
                out = ev(args[0])
                for a in args[1:]:
                    other = ev(a)
                    out = np.minimum(out, other, out=None if arena is None else
                                     arena.take(np.broadcast_shapes(out.shape, other.shape)))
            case Or(args):
                out = ev(args[0])
                for a in args[1:]:
                    other = ev(a)
                    out = np.maximum(out, other, out=None if arena is None else
                                     arena.take(np.broadcast_shapes(out.shape, other.shape)))
            case Implies(left, right):
                out = np.maximum(neg(ev(left)), ev(right))
            case Eventually(arg, lo, hi):
                out = sliding(ev(arg), lo, hi, np.maximum, arena)
            case Always(arg, lo, hi):
                out = sliding(ev(arg), lo, hi, np.minimum, arena)
            case Until(left, right, lo, hi):
                out = until(ev(left), ev(right), lo, hi)
            case _:
                raise TypeError(f"not an STL formula: {node!r}")
        memo[node] = out
        return out

    ev(phi)
    return memo


def predicate_values(
    pred: Predicate, signals: dict[str, np.ndarray], arena: Arena | None = None
) -> np.ndarray:
    """``sign * (sum_i w_i x_i - c)``: the robustness signal of a predicate."""
    (name, coef), *rest = pred.terms
    if not rest:
        x = signals[name]
        if arena is not None and coef * pred.sign == 1.0 and not pred.threshold:
            return x  # x > 0 itself: a view of the chunk, read only (results are copied out)
        acc = np.multiply(x, coef * pred.sign, out=None if arena is None else arena.take(x.shape))
        if pred.threshold:
            acc = np.subtract(acc, pred.threshold * pred.sign, out=None if arena is None else acc)
        return acc
    # terms that overflow to +inf and -inf give NaN from finite samples: refuse it
    with np.errstate(over="ignore", invalid="ignore"):
        acc = signals[name] * (coef * pred.sign)
        for name, coef in rest:
            acc = acc + signals[name] * (coef * pred.sign)
        if pred.threshold:
            acc = acc - pred.threshold * pred.sign
    total = np.add.reduce(acc, axis=None)
    if total != total and np.isnan(acc).any():
        index = tuple(int(i) for i in np.argwhere(np.isnan(acc))[0])
        raise TraceError(
            f"predicate {pred} is NaN at index {index if acc.ndim > 1 else index[0]} although "
            "every sample is finite: its terms overflow float64 (inf - inf); rescale the signals"
        )
    return acc


def _atoms(
    signals: dict[str, np.ndarray], shape: tuple[int, ...], arena: Arena | None = None
) -> Atom:
    def atom(node: Formula) -> np.ndarray:
        if isinstance(node, TrueF):
            return np.full(shape, INF)
        return predicate_values(node, signals, arena)  # type: ignore[arg-type]

    return atom


def _check_formula(phi: object) -> Formula:
    if not isinstance(phi, Formula):
        raise TypeError(
            f"expected an STL formula (stepstl.stl.Formula or parse(text)), got "
            f"{type(phi).__name__}"
        )
    return phi


def robustness_signal(phi: Formula, trace: Any) -> np.ndarray:
    """Robustness of ``phi`` at every step of ``trace``.

    Args:
        phi: the formula (intervals in steps).
        trace: signals of shape ``(N,)`` or a batch ``(..., N)`` (see :mod:`stepstl.stl.trace`).

    Returns:
        float64 array of the trace's shape; entry ``t`` is rho(phi, trace, t) under the
        finite-trace convention.
    """
    phi = _check_formula(phi)
    fast = _window_signal(phi, trace)
    if fast is not None:
        return fast
    signals, shape = as_signals(trace, sorted(phi.signals()))
    n = shape[-1]
    hrz = horizon(phi)
    chunk = max(_CHUNK - int(hrz), 4 * int(hrz)) if not math.isinf(hrz) else n
    if n <= chunk + hrz:
        return evaluate(phi, _atoms(signals, shape))
    # rho at t reads only samples t .. t + hrz: evaluate in overlapping chunks so that every
    # temporary stays small and cache-resident (large fresh arrays cost page faults).
    out = np.empty(shape)
    arena = Arena()
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        end = min(stop + int(hrz), n)
        part = {k: v[..., start:end] for k, v in signals.items()}
        arena.reset()
        value = evaluate(phi, _atoms(part, shape[:-1] + (end - start,), arena), arena=arena)
        out[..., start:stop] = value[..., : stop - start]
    return out


# Samples from which F[0,b] / G[0,b] over a one-signal predicate takes the direct path below.
_DIRECT_MIN = 4 * _CHUNK


def _window_signal(phi: Formula, trace: Any) -> np.ndarray | None:
    """``F[0,b]`` / ``G[0,b]`` over a one-signal predicate ``k*x - c`` on a long plain trace,
    computed in the fewest passes: per cache-sized chunk, one sum (the finiteness check), the
    doubling steps on the raw samples with the last one written straight into the result, and
    the affine map in place (``max(k*x - c) = k*max(x) - c`` for k > 0, exact because rounding
    is monotone; min and max swap for k < 0). None when the case or the input does not apply
    (a non-finite sample included): the general path then computes it or names the error.
    """
    if not isinstance(phi, (Always, Eventually)) or phi.lo != 0 or math.isinf(phi.hi):
        return None
    pred = phi.arg
    if not isinstance(pred, Predicate) or len(pred.terms) != 1 or type(trace) is not dict:
        return None
    (name, coef), = pred.terms
    x = trace.get(name)
    if (type(x) is not np.ndarray or x.dtype != np.float64 or x.ndim != 1
            or x.shape[0] < _DIRECT_MIN):
        return None
    k, b = coef * pred.sign, pred.threshold * pred.sign
    is_max = isinstance(phi, Eventually) == (k > 0)
    ufunc = np.maximum if is_max else np.minimum
    n, w = x.shape[0], int(phi.hi) + 1
    out = np.empty(n)
    chunk = max(_CHUNK, 4 * w)
    bufs = (np.empty(chunk + w), np.empty(chunk + w))
    add = np.add.reduce  # not a BLAS dot: OpenBLAS threads long ones, badly on a busy machine
    start = 0
    with np.errstate(over="ignore", invalid="ignore"):
        while start < n:
            stop = min(start + chunk, n)
            end = min(stop + w - 1, n)
            c = x[start:end]
            total = add(c)  # inf or NaN when a sample is (or on overflow: then the mask)
            if total - total != 0.0 and not np.isfinite(c).all():
                return None
            o = out[start:stop]
            if end - start < stop - start + w - 1:  # the windows cut at the end of the trace
                o[...] = sliding(c, 0, w - 1, ufunc)[: stop - start]
            elif w == 1:
                o[...] = c
            else:
                m, span, i = end - start, 1, 0
                while True:
                    step = span if 2 * span <= w else w - span
                    if span + step == w:  # the last step: straight into the result
                        ufunc(c[: m - step], c[step:m], out=o)
                        break
                    dst = bufs[i][: m - step]
                    ufunc(c[: m - step], c[step:m], out=dst)
                    c, m, span, i = dst, m - step, span + step, 1 - i
            if k != 1.0:
                np.multiply(o, k, out=o)
            if b != 0.0:
                np.subtract(o, b, out=o)
            start = stop
    return out


def _check_t(t: object, n: int) -> int:
    if isinstance(t, bool) or not isinstance(t, (int, np.integer)):
        raise TraceError(f"t must be an integer step index, got {type(t).__name__} {t!r}")
    if not 0 <= t < n:
        raise TraceError(f"t = {t} is outside the trace, which has steps 0..{n - 1}")
    return int(t)


def robustness(phi: Formula, trace: Any, t: int = 0) -> float | np.ndarray:
    """Robustness of ``phi`` at step ``t``, reading only samples ``t .. t + horizon(phi)``.

    Plain inputs (a dict of 1-D float64 arrays, an int ``t``) go through the formula's cached
    evaluation plan (:mod:`stepstl.stl.plan`), which computes each subformula only at the steps
    ``t`` depends on; anything else through the general path, which validates and converts.

    Returns:
        a float for a single trace, an array of shape ``(...)`` for a batch.
    """
    entry = _PLANS.get(id(phi))
    if entry is not None and entry[0] is phi:
        value = entry[2](trace, t)
    else:
        value = plan_for(_check_formula(phi)).at(trace, t)
    if value is not None:
        return value
    window, sub = _window(phi, trace, t)
    value = evaluate(phi, _atoms(window, sub))[..., 0]
    return float(value) if value.ndim == 0 else value


def _window(phi: Formula, trace: Any, t: object) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
    """The samples t .. t + horizon(phi) of the signals phi reads, validated, and their shape."""
    hrz = horizon(phi)

    def span(n: int) -> tuple[int, int]:
        start = _check_t(t, n)
        return start, n if math.isinf(hrz) else min(n, start + int(hrz) + 1)

    window, shape = as_signals(trace, sorted(phi.signals()), window=span)
    start, stop = span(shape[-1])
    return window, shape[:-1] + (stop - start,)


def satisfies(phi: Formula, trace: Any, t: int = 0) -> bool | np.ndarray:
    """Boolean satisfaction of ``phi`` at step ``t`` (strict ``>``/``<`` are strict here).

    Evaluated exactly, not from the sign of robustness: each predicate becomes +1 where it
    holds and -1 where it does not, and the min/max semantics above then compute the Boolean
    semantics. Robustness > 0 implies satisfaction and robustness < 0 implies violation.
    """
    phi = _check_formula(phi)
    window, sub = _window(phi, trace, t)

    def atom(node: Formula) -> np.ndarray:
        if isinstance(node, TrueF):
            return np.full(sub, INF)
        value = predicate_values(node, window)  # type: ignore[arg-type]
        holds = value > 0 if node.op in (">", "<") else value >= 0  # type: ignore[union-attr]
        return np.where(holds, 1.0, -1.0)

    value = evaluate(phi, atom)[..., 0] > 0
    return bool(value) if value.ndim == 0 else value
