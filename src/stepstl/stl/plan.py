r"""Compiled evaluation plans: robustness at one step, computing only what that step reads.

``robustness(phi, trace, t)`` reads the samples ``t .. t + horizon(phi)``; inside that window a
subformula is needed only at some steps, fixed by the formula: the root at ``t`` alone, the
operand of ``F[a,b]`` / ``G[a,b]`` over the parent's steps shifted by ``[a, b]``, both operands
of ``U[a,b]`` over the parent's steps extended by ``b``. A :class:`Plan` is built once per
formula (and cached): negations are pushed down to the predicates, each node gets its static
range of steps, and each node becomes a closure that computes its values over that range only.

Two backends, chosen per formula from the amount of work:

* plain Python floats and lists, for small windows, where NumPy's per-call overhead would
  dominate (``G[0,10](x > 0)`` at t is ``min`` of 11 floats);
* NumPy arrays over the ranges otherwise; windows that fit entirely are reduced by doubling
  on shrinking arrays (``O(R log w)`` for ``R`` steps of width ``w``). Where every sample
  ``t .. t + horizon`` exists (the common case), the NumPy plan runs as one generated
  straight-line function: all ranges are constants there, so it is a NumPy call per operation
  and nothing else (see :func:`_generate`); windows cut by the end of the trace take the
  closures. An until at one step is a running minimum, a min and a max.

``F``/``G`` over one signal's predicate on the list backend (``G[0,10](x > 0)``) reads the
window's floats in one ``struct`` call and reduces them with ``min``/``max``.

Both give bit-for-bit the values of :func:`stepstl.stl.robustness.evaluate`: negation pushed
into a predicate (``x*(-k) - (-c)`` for ``-(x*k - c)``) and the min/max dualities are exact in
IEEE arithmetic, and a window over a one-signal predicate is reduced on the raw signal and
mapped afterwards (``max(x - c) = max(x) - c``: the affine map is monotone after rounding too).
Only the sign of a zero robustness may differ.

The plan serves plain inputs (a dict of 1-D float64 NumPy arrays of one length, finite over the
window, and an int ``t``); for anything else it returns None and the caller takes the general,
validating path.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from stepstl.errors import TraceError
from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until, horizon,
)

INF = math.inf
_F64 = np.dtype(np.float64)
_NDARRAY = np.ndarray

def _robustness():
    """stepstl.stl.robustness (imported late: it imports this module)."""
    from stepstl.stl import robustness

    return robustness


# Elements of list work below which the plain-Python backend is used (see _cost).
_LIST_WORK = 400
# Longest window whose finiteness is checked with a dot product (see _generate).
_DOT_MAX = 4096


# --------------------------------------------------------------------------------------------
# Negation normal form (internal; exact, see the module docstring)


@dataclass(frozen=True, slots=True)
class _Pred:
    terms: tuple[tuple[str, float], ...]  # (name, k): value = sum x*k - b, in this order
    b: float
    source: Predicate


@dataclass(frozen=True, slots=True)
class _Const:
    value: float


@dataclass(frozen=True, slots=True)
class _Bool:
    is_min: bool
    args: tuple


@dataclass(frozen=True, slots=True)
class _Win:
    is_max: bool
    arg: Any
    lo: int
    hi: int


@dataclass(frozen=True, slots=True)
class _Until:
    left: Any
    right: Any
    lo: int
    hi: int


@dataclass(frozen=True, slots=True)
class _Neg:
    arg: Any  # negation that cannot be pushed further (above an until)


def _nnf(phi: Formula, neg: bool = False) -> Any:
    match phi:
        case TrueF():
            return _Const(-INF if neg else INF)
        case Predicate(terms, _, threshold):
            s = -phi.sign if neg else phi.sign
            return _Pred(tuple((n, c * s) for n, c in terms), threshold * s, phi)
        case Not(arg):
            return _nnf(arg, not neg)
        case And(args):
            return _Bool(not neg, tuple(_nnf(a, neg) for a in args))
        case Or(args):
            return _Bool(neg, tuple(_nnf(a, neg) for a in args))
        case Implies(left, right):
            return _Bool(neg, (_nnf(left, not neg), _nnf(right, neg)))
        case Eventually(arg, lo, hi):
            return _Win(not neg, _nnf(arg, neg), lo, int(hi))
        case Always(arg, lo, hi):
            return _Win(neg, _nnf(arg, neg), lo, int(hi))
        case Until(left, right, lo, hi):
            node = _Until(_nnf(left), _nnf(right), lo, int(hi))
            return _Neg(node) if neg else node
    raise TypeError(f"not an STL formula: {phi!r}")


def _affine(node: Any) -> tuple[str, float, float] | None:
    """(name, k, b) when ``node`` is a one-signal predicate ``x*k - b``."""
    if isinstance(node, _Pred) and len(node.terms) == 1:
        (name, k), = node.terms
        return name, k, node.b
    return None


def _cost(node: Any, s: int, f: int) -> int:
    """Elements the list backend touches to compute ``node`` on steps s..f."""
    r = f - s + 1
    match node:
        case _Pred() | _Const():
            return r * len(getattr(node, "terms", (0,)))
        case _Bool(_, args):
            return r * len(args) + sum(_cost(a, s, f) for a in args)
        case _Neg(arg):
            return r + _cost(arg, s, f)
        case _Win(_, arg, lo, hi):
            inner = 0 if _affine(arg) else _cost(arg, s + lo, f + hi)
            return r * (hi - lo + 1) + inner
        case _Until(left, right, lo, hi):
            # at one step the NumPy backend needs three calls (running min, min, max) while
            # the list backend loops in Python, about 5x the cost of a min per element
            per = 16 if r == 1 else 3
            return (r * (hi + 1) * per + _cost(left, s, f + hi) + _cost(right, s, f + hi))
    raise TypeError(node)


# --------------------------------------------------------------------------------------------
# Closures. An "array" closure returns the node's values on steps s .. min(f, L-1) (L = samples
# in the window), a "scalar" closure (s == f) the value at s, or None when s >= L.

Cols = dict
ArrayFn = Callable[[Cols, int], Any]
ScalarFn = Callable[[Cols, int], Any]


def _nan_error(pred: _Pred, values: Any, start: int) -> TraceError:
    """Multi-signal predicates can give inf - inf = NaN from finite samples; refuse it."""
    bad = next(i for i, v in enumerate(values) if v != v)
    return TraceError(
        f"predicate {pred.source} is NaN at step {start + bad} of the window although every "
        "sample is finite: its terms overflow float64 (inf - inf); rescale the signals"
    )


def _pred_list_values(pred: _Pred, cols: Cols, s: int, e: int) -> list[float]:
    terms, b = pred.terms, pred.b
    if len(terms) == 1:
        (name, k), = terms
        col = cols[name][s : e + 1]
        if k == 1.0:
            return col if b == 0.0 else [v - b for v in col]
        if b == 0.0:
            return [v * k for v in col]
        return [v * k - b for v in col]
    (n0, k0), *rest = terms
    acc = [v * k0 for v in cols[n0][s : e + 1]]
    for name, k in rest:
        acc = [a + v * k for a, v in zip(acc, cols[name][s : e + 1])]
    if b != 0.0:
        acc = [a - b for a in acc]
    total = sum(acc)
    if total != total:
        raise _nan_error(pred, acc, s)
    return acc


def _pred_array_values(pred: _Pred, cols: Cols, s: int, e: int) -> np.ndarray:
    terms, b = pred.terms, pred.b
    if len(terms) == 1:
        (name, k), = terms
        col = cols[name][s : e + 1]
        if k == 1.0:
            return col if b == 0.0 else col - b
        if k == -1.0:
            return np.subtract(-b, col) if b != 0.0 else np.negative(col)
        return col * k - b if b != 0.0 else col * k
    (n0, k0), *rest = terms
    with np.errstate(over="ignore", invalid="ignore"):
        acc = cols[n0][s : e + 1] * k0
        for name, k in rest:
            acc += cols[name][s : e + 1] * k
        if b != 0.0:
            acc -= b
    total = np.add.reduce(acc)
    if total != total:
        raise _nan_error(pred, acc.tolist(), s)
    return acc


def _shrink_window(c: np.ndarray, w: int, ufunc: np.ufunc) -> np.ndarray:
    """out[i] = reduce c[i : i+w] for i < len(c) - w + 1 (every window complete)."""
    span = 1
    while 2 * span <= w:
        c = ufunc(c[:-span], c[span:])
        span *= 2
    rest = w - span
    if rest:
        c = ufunc(c[:-rest], c[rest:])
    return c


def _window_array(c: np.ndarray, m: int, w: int, is_max: bool) -> np.ndarray:
    """Length-m array: reduce of c[i : i+w] cut at the end of c, identity when empty."""
    ufunc = np.maximum if is_max else np.minimum
    n = c.shape[0]
    if m == 0:
        return c[:0]
    if w == 1:
        out = c[:m]
    elif n >= m + w - 1:
        out = _shrink_window(c[: m + w - 1], w, ufunc)
    else:
        out = _robustness().sliding(c, 0, w - 1, ufunc)[:m] if n else c[:0]
    if out.shape[0] < m:
        out = np.concatenate([out, np.full(m - out.shape[0], -INF if is_max else INF)])
    return out


def _window_list(c: list, m: int, w: int, is_max: bool) -> list:
    red = max if is_max else min
    ident = -INF if is_max else INF
    if w == 1:
        out = c[:m]
    else:
        n = len(c)
        out = [red(c[i : i + w]) for i in range(min(m, n))]
    if len(out) < m:
        out = out + [ident] * (m - len(out))
    return out


class _Compiler:
    def __init__(self, numpy_backend: bool) -> None:
        self.np = numpy_backend

    # ----- array closures (values on steps s .. min(f, L-1)) -----------------------------
    def array(self, node: Any, s: int, f: int) -> ArrayFn:
        use_np = self.np
        match node:
            case _Const(value):
                if use_np:
                    return lambda cols, L: np.full(max(0, min(f, L - 1) - s + 1), value)
                return lambda cols, L: [value] * max(0, min(f, L - 1) - s + 1)
            case _Pred():
                values = _pred_array_values if use_np else _pred_list_values
                return lambda cols, L: values(node, cols, s, min(f, L - 1))
            case _Neg(arg):
                child = self.array(arg, s, f)
                if use_np:
                    return lambda cols, L: np.negative(child(cols, L))
                return lambda cols, L: [-v for v in child(cols, L)]
            case _Bool(is_min, args):
                kids = [self.array(a, s, f) for a in args]
                if use_np:
                    ufunc = np.minimum if is_min else np.maximum

                    def both(cols, L):
                        out = ufunc(kids[0](cols, L), kids[1](cols, L))
                        for kid in kids[2:]:
                            out = ufunc(out, kid(cols, L))
                        return out

                    return both
                red = min if is_min else max
                return lambda cols, L: list(map(red, *(k(cols, L) for k in kids)))
            case _Win(is_max, arg, lo, hi):
                w = hi - lo + 1
                aff = _affine(arg)
                if aff is not None:  # reduce the raw signal, map the result
                    name, k, b = aff
                    raw_max = is_max if k > 0 else not is_max
                    window = _window_array if use_np else _window_list
                    s0, f0 = s + lo, f + hi

                    def affine(cols, L):
                        m = max(0, min(f, L - 1) - s + 1)
                        raw = window(cols[name][s0 : min(f0, L - 1) + 1], m, w, raw_max)
                        return _map_affine(raw, k, b, use_np)

                    return affine
                child = self.array(arg, s + lo, f + hi)
                window = _window_array if use_np else _window_list
                return lambda cols, L: window(
                    child(cols, L), max(0, min(f, L - 1) - s + 1), w, is_max
                )
            case _Until(left, right, lo, hi):
                pl = self.array(left, s, f + hi)
                pr = self.array(right, s, f + hi)
                if use_np:
                    def run(cols, L):
                        m = max(0, min(f, L - 1) - s + 1)
                        if not m:
                            return np.empty(0)
                        return _robustness().until(pl(cols, L), pr(cols, L), lo, hi)[:m]

                    return run

                def run_list(cols, L):
                    m = max(0, min(f, L - 1) - s + 1)
                    p, q = pl(cols, L), pr(cols, L)
                    return [_until_at(p, q, i, lo, hi) for i in range(m)]

                return run_list
        raise TypeError(node)

    # ----- scalar closures (the value at step s, or None when s >= L) ---------------------
    def scalar(self, node: Any, s: int) -> ScalarFn:
        match node:
            case _Const(value):
                return lambda cols, L: value if s < L else None
            case _Neg(arg):
                child = self.scalar(arg, s)

                def neg(cols, L):
                    v = child(cols, L)
                    return None if v is None else -v

                return neg
            case _Bool(is_min, args):
                kids = [self.scalar(a, s) for a in args]
                red = min if is_min else max

                def both(cols, L):
                    if s >= L:
                        return None
                    return red([k(cols, L) for k in kids])

                return both
            case _Win(is_max, arg, lo, hi):
                ident = -INF if is_max else INF
                aff = _affine(arg)
                use_np = self.np
                if aff is not None:
                    name, k, b = aff
                    raw_max = is_max if k > 0 else not is_max
                    start, stop = s + lo, s + hi + 1
                    if use_np:
                        red_np = np.maximum.reduce if raw_max else np.minimum.reduce
                    else:
                        red_py = max if raw_max else min

                    def affine(cols, L):
                        if s >= L:
                            return None
                        if start >= L:
                            return ident
                        col = cols[name]
                        if start or stop < L:
                            col = col[start:stop]
                        v = float(red_np(col)) if use_np else red_py(col)
                        if k != 1.0:
                            v = v * k
                        return v - b if b != 0.0 else v

                    return affine
                child = self.array(arg, s + lo, s + hi)
                if use_np:
                    red_np = np.maximum.reduce if is_max else np.minimum.reduce

                    def win_np(cols, L):
                        if s >= L:
                            return None
                        c = child(cols, L)
                        return float(red_np(c)) if c.shape[0] else ident

                    return win_np
                red_py = max if is_max else min

                def win_py(cols, L):
                    if s >= L:
                        return None
                    return red_py(child(cols, L), default=ident)

                return win_py
            case _Pred() | _Until():
                arr = self.array(node, s, s)

                def one(cols, L):
                    if s >= L:
                        return None
                    return float(arr(cols, L)[0])

                return one
        raise TypeError(node)


def _map_affine(raw: Any, k: float, b: float, use_np: bool) -> Any:
    """x*k - b applied to window extrema. The identity of an empty raw window maps to the
    identity of the node's own operator (-inf*k - b = +inf for k < 0), so no masking."""
    if use_np:
        out = raw * k if k != 1.0 else raw
        return out - b if b != 0.0 else out
    if b == 0.0:
        return raw if k == 1.0 else [v * k for v in raw]
    return [v - b for v in raw] if k == 1.0 else [v * k - b for v in raw]


def _until_at(p: list, q: list, i: int, lo: int, hi: int) -> float:
    """max over j in [i+lo, i+hi] (cut at the end) of min(q[j], min p[i..j])."""
    n = len(p)
    best = -INF
    run = INF
    for j in range(i, min(i + hi, n - 1) + 1):
        pj = p[j]
        if pj < run:
            run = pj
        if j >= i + lo:
            v = q[j] if q[j] < run else run
            if v > best:
                best = v
    return best


# --------------------------------------------------------------------------------------------
# The plan


class Plan:
    """Robustness of one formula at one step, for plain inputs (see the module docstring).

    Attributes:
        phi: the formula.
        names: the signals it reads, sorted.
        horizon: ``horizon(phi)`` as an int, or None when unbounded (no fast path).
        numpy_backend: True for the NumPy closures, False for plain Python.
    """

    __slots__ = ("phi", "names", "horizon", "numpy_backend", "_root", "_at", "_whole")

    def __init__(self, phi: Formula, *, numpy_backend: bool | None = None) -> None:
        """Compile ``phi``; ``numpy_backend`` forces a backend (None: chosen by the work)."""
        self.phi = phi
        self.names = tuple(sorted(phi.signals()))
        hrz = horizon(phi)
        self.horizon = None if math.isinf(hrz) else int(hrz)
        self.numpy_backend = True
        self._root = None
        self._at: Callable[[Any, Any], float | None] = lambda trace, t: None
        if self.horizon is None or not self.names:
            return
        node = _nnf(phi)
        self.numpy_backend = (_cost(node, 0, 0) > _LIST_WORK if numpy_backend is None
                              else bool(numpy_backend))
        self._root = _Compiler(self.numpy_backend).scalar(node, 0)
        self._whole = None
        aff = _affine(node.arg) if isinstance(node, _Win) and node.lo == 0 else None
        if aff is not None:
            name, k, b = aff
            self._whole = ((max if node.is_max == (k > 0) else min), k, b)
        self._at = self._compile_at()
        if self.numpy_backend:
            self._at = _generate(node, self.names, self.horizon + 1, self._at)

    def at(self, trace: Any, t: Any) -> float | None:
        """rho(phi, trace, t), or None when the inputs are not plain (take the general path)."""
        return self._at(trace, t)

    def _compile_at(self) -> Callable[[Any, Any], float | None]:
        root, width, names = self._root, self.horizon + 1, self.names
        as_list = not self.numpy_backend
        ndarray, f64 = _NDARRAY, _F64

        if len(names) == 1 and as_list and self._whole is not None:
            # the root is F or G over one signal's predicate, covering the whole window:
            # reduce the window's floats, then map (the common monitor-style formula). A full
            # window of a contiguous array is read in one call (struct), a cut one by slicing.
            (name,) = names
            red, k, b = self._whole
            lines = [
                "def at_whole(trace, t):",
                "    if type(trace) is not dict or type(t) is not int:",
                "        return None",
                "    arr = trace.get(name)",
                "    if type(arr) is not ndarray or arr.dtype is not f64 or arr.ndim != 1:",
                "        return None",
                "    if not 0 <= t < len(arr):",
                "        return None",
                "    try:",
                "        window = unpack(arr, t << 3)  # a non-contiguous array refuses its buffer",
                "    except (ValueError, BufferError, struct_error):",
                "        window = arr[t : t + width].tolist()",
                "    total = sum(window)",
                "    if total - total != 0.0 and not all_finite(window):",
                "        return None  # the general path names the bad sample",
                "    return " + ("red(window)" if k == 1.0 else "red(window) * k")
                + (" - b" if b != 0.0 else ""),
            ]
            namespace = dict(name=name, ndarray=ndarray, f64=f64, width=width, red=red, k=k, b=b,
                             unpack=struct.Struct(f"={width}d").unpack_from,
                             struct_error=struct.error, all_finite=_all_finite)
            exec(compile("\n".join(lines), "<stepstl plan>", "exec"), namespace)  # noqa: S102
            at_whole = namespace["at_whole"]
            at_whole.source = "\n".join(lines)
            return at_whole

        def windows(trace: Any, t: Any) -> tuple[dict | None, int]:
            """The plain windows of every signal, checked finite, and the samples they hold;
            (None, 0) when the inputs are not plain or not finite (the general path)."""
            if type(trace) is not dict or type(t) is not int:
                return None, 0
            n = -1
            cols = {}
            for name in names:
                arr = trace.get(name)
                if type(arr) is not ndarray or arr.dtype is not f64 or arr.ndim != 1:
                    return None, 0
                if n < 0:
                    n = arr.shape[0]
                    if not 0 <= t < n:
                        return None, 0
                elif arr.shape[0] != n:
                    return None, 0
                cols[name] = arr[t : t + width].tolist() if as_list else arr[t : t + width]
            return cols, min(n - t, width)

        if as_list:
            def at_list(trace: Any, t: Any) -> float | None:
                cols, m = windows(trace, t)
                if cols is None:
                    return None
                for window in cols.values():
                    total = sum(window)
                    if total - total != 0.0 and not _all_finite(window):
                        return None  # the general path names the bad sample
                return root(cols, m)

            return at_list

        def at_numpy(trace: Any, t: Any) -> float | None:
            cols, m = windows(trace, t)
            if cols is None:
                return None
            # a . b is inf or NaN whenever a sample of a or b is (inf * 0 = NaN, and no sum
            # brings an inf or NaN back); a finite overflow only costs the exact check
            ws = list(cols.values())
            for i in range(0, len(ws), 2):
                a = ws[i]
                total = a.dot(ws[i + 1] if i + 1 < len(ws) else a)
                if total - total != 0.0 and not all(_all_finite(w) for w in ws[i : i + 2]):
                    return None  # the general path names the bad sample
            return root(cols, m)

        return at_numpy


def _all_finite(window: Any) -> bool:
    if isinstance(window, list):
        return all(math.isfinite(v) for v in window)
    return bool(np.isfinite(window).all())


# --------------------------------------------------------------------------------------------
# Generated code (NumPy backend, windows that fit in the trace)
#
# When every sample t .. t + horizon exists, every range is a constant and no window is cut, so
# the plan becomes one straight-line Python function: a NumPy call per operation and nothing
# else (no closure calls, no range arithmetic). It performs the same operations in the same
# order as the closures above, so the values are the same bit for bit. Cut windows (t near the
# end of the trace) take the closures.


class _Emitter:
    def __init__(self, names: tuple[str, ...]) -> None:
        self.cols = {name: f"w{i}" for i, name in enumerate(names)}
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {}
        self.n = 0

    def const(self, value: Any) -> str:
        name = f"k{len(self.consts)}"
        self.consts[name] = value
        return name

    def tmp(self, expr: str) -> str:
        self.n += 1
        name = f"v{self.n}"
        self.lines.append(f"    {name} = {expr}")
        return name

    def pred(self, node: _Pred, s: int, f: int) -> str:
        """Values of a predicate on steps s..f (relative to t), as an array variable."""
        if len(node.terms) > 1:
            return self.tmp(f"pred_values({self.const(node)}, cols, {s}, {f})")
        (name, k), = node.terms
        col, b = f"{self.cols[name]}[{s}:{f + 1}]", node.b
        if k == 1.0:
            return col if b == 0.0 else self.tmp(f"sub({col}, {self.const(b)})")
        if k == -1.0:
            return self.tmp(f"sub({self.const(-b)}, {col})" if b != 0.0 else f"neg({col})")
        if b == 0.0:
            return self.tmp(f"mul({col}, {self.const(k)})")
        return self.tmp(f"sub(mul({col}, {self.const(k)}), {self.const(b)})")

    def window(self, c: str, w: int, ufunc: str) -> str:
        """Complete windows of w samples over array c (as _shrink_window)."""
        if not c.isidentifier():
            c = self.tmp(c)
        span = 1
        while 2 * span <= w:
            c = self.tmp(f"{ufunc}({c}[:-{span}], {c}[{span}:])")
            span *= 2
        rest = w - span
        if rest:
            c = self.tmp(f"{ufunc}({c}[:-{rest}], {c}[{rest}:])")
        return c

    def affine(self, v: str, k: float, b: float) -> str:
        if k != 1.0:
            v = self.tmp(f"{v} * {self.const(k)}")
        return self.tmp(f"{v} - {self.const(b)}") if b != 0.0 else v

    def array(self, node: Any, s: int, f: int) -> str:
        m = f - s + 1
        match node:
            case _Const(value):
                return self.tmp(f"full({m}, {self.const(value)})")
            case _Pred():
                return self.pred(node, s, f)
            case _Neg(arg):
                return self.tmp(f"neg({self.array(arg, s, f)})")
            case _Bool(is_min, args):
                op = "mn" if is_min else "mx"
                out = self.array(args[0], s, f)
                for a in args[1:]:
                    out = self.tmp(f"{op}({out}, {self.array(a, s, f)})")
                return out
            case _Win(is_max, arg, lo, hi):
                w = hi - lo + 1
                aff = _affine(arg)
                if aff is not None:
                    name, k, b = aff
                    raw_max = is_max if k > 0 else not is_max
                    col = f"{self.cols[name]}[{s + lo}:{f + hi + 1}]"
                    raw = self.window(col, w, "mx" if raw_max else "mn")
                    return self.affine(raw, k, b)
                return self.window(self.array(arg, s + lo, f + hi), w, "mx" if is_max else "mn")
            case _Until(left, right, lo, hi):
                pl, pr = self.array(left, s, f + hi), self.array(right, s, f + hi)
                return self.tmp(f"until({pl}, {pr}, {lo}, {hi})[:{m}]")
        raise TypeError(node)

    def scalar(self, node: Any, s: int) -> str:
        match node:
            case _Const(value):
                return self.const(value)
            case _Neg(arg):
                return self.tmp(f"-{self.scalar(arg, s)}")
            case _Bool(is_min, args):
                kids = ", ".join(self.scalar(a, s) for a in args)
                return self.tmp(f"{'min' if is_min else 'max'}([{kids}])")
            case _Win(is_max, arg, lo, hi):
                aff = _affine(arg)
                if aff is not None:
                    name, k, b = aff
                    raw_max = is_max if k > 0 else not is_max
                    col = f"{self.cols[name]}[{s + lo}:{s + hi + 1}]"
                    v = self.tmp(f"float({'rmax' if raw_max else 'rmin'}({col}))")
                    return self.affine(v, k, b)
                child = self.array(arg, s + lo, s + hi)
                return self.tmp(f"float({'rmax' if is_max else 'rmin'}({child}))")
            case _Until(left, right, lo, hi):
                # max over t' in [s+lo, s+hi] of min(right(t'), min left[s..t']): the running
                # minimum of the left operand, one min against the right one, one max
                pl, pr = self.array(left, s, s + hi), self.array(right, s, s + hi)
                run = self.tmp(f"acc_min({pl})")
                if lo:
                    pr, run = self.tmp(f"{pr}[{lo}:]"), self.tmp(f"{run}[{lo}:]")
                return self.tmp(f"float(rmax(mn({pr}, {run})))")
            case _Pred():
                return self.tmp(f"float({self.array(node, s, s)}[0])")
        raise TypeError(node)


def _generate(node: Any, names: tuple[str, ...], width: int,
              cut: Callable[[Any, Any], float | None]) -> Callable[[Any, Any], float | None]:
    """The plan as one generated function for windows that fit; ``cut`` serves the rest."""
    em = _Emitter(names)
    result = em.scalar(node, 0)
    cols = list(em.cols.values())
    head = ["def at(trace, t):",
            "    if type(trace) is not dict or type(t) is not int:",
            "        return None"]
    for i, col in enumerate(cols):
        head += [f"    a{i} = trace.get(names[{i}])",
                 f"    if type(a{i}) is not ndarray or a{i}.dtype is not f64 or a{i}.ndim != 1:",
                 "        return None"]
    head += ["    n = len(a0)"]
    if len(cols) > 1:
        head += ["    if " + " or ".join(f"len(a{i}) != n" for i in range(1, len(cols))) + ":",
                 "        return None"]
    head += ["    if not 0 <= t or t + width > n:",
             "        return cut(trace, t)"]
    head += [f"    {col} = a{i}[t:t + width]" for i, col in enumerate(cols)]
    # a . b is inf or NaN whenever a sample of a or b is (inf * 0 = NaN, and no sum brings an
    # inf or NaN back); a finite overflow only costs the exact check
    # (a BLAS dot only on short windows: OpenBLAS splits long ones over threads, which costs
    # far more than it saves on a busy machine)
    for i in range(0, len(cols), 2 if width <= _DOT_MAX else 1):
        pair = cols[i : i + 2] if width <= _DOT_MAX else cols[i : i + 1]
        check = f"{pair[0]}.dot({pair[-1]})" if width <= _DOT_MAX else f"add({pair[0]})"
        head += [f"    total = {check}",
                 "    if total - total != 0.0 and not ("
                 + " and ".join(f"all_finite({c})" for c in pair) + "):",
                 "        return None  # the general path names the bad sample"]
    if "cols" in "\n".join(em.lines):
        head += ["    cols = {" + ", ".join(f"names[{i}]: {c}" for i, c in enumerate(cols)) + "}"]
    source = "\n".join(head + em.lines + [f"    return {result}", ""])
    namespace: dict[str, Any] = dict(
        em.consts, names=names, width=width, cut=cut, ndarray=_NDARRAY, f64=_F64,
        all_finite=_all_finite, pred_values=_pred_array_values, until=_robustness().until,
        mn=np.minimum, mx=np.maximum, rmin=np.minimum.reduce, rmax=np.maximum.reduce,
        acc_min=np.minimum.accumulate,
        sub=np.subtract, mul=np.multiply, neg=np.negative, full=np.full, add=np.add.reduce,
    )
    exec(compile(source, "<stepstl plan>", "exec"), namespace)  # noqa: S102 -- our own source
    fn = namespace["at"]
    fn.source = source
    return fn


#: id(phi) -> (phi, plan, plan's evaluation function); holding phi keeps the id from reuse.
_PLANS: dict[int, tuple[Formula, Plan, Callable[[Any, Any], float | None]]] = {}
_PLANS_MAX = 512


def plan_for(phi: Formula) -> Plan:
    """The cached plan of ``phi`` (keyed by identity; the cache keeps ``phi`` alive)."""
    entry = _PLANS.get(id(phi))
    if entry is not None and entry[0] is phi:
        return entry[1]
    plan = Plan(phi)
    if len(_PLANS) >= _PLANS_MAX:
        _PLANS.pop(next(iter(_PLANS)))
    _PLANS[id(phi)] = (phi, plan, plan._at)
    return plan


__all__ = ["Plan", "plan_for"]
