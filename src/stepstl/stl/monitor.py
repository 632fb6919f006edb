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

How the interval is computed: every atom (predicate or ``true``) at a step not yet seen is
replaced by -inf for the lower bound and +inf for the upper one, negation swaps the bounds, and
the exact vectorized semantics run on the ``horizon + 1`` stored steps. Every other operator is
monotone, so this yields bounds over all continuations; a window cut by an early end of the
trace only drops unknown operands, which the substitution already bounds.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from stepstl.errors import MonitorError, TraceError, UnknownSignalError, one_of
from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until, horizon,
)
from stepstl.stl.robustness import evaluate, predicate_values, robustness_signal

INF = math.inf


class Status(str, Enum):
    """Verdict of a monitor at the formula's anchor time."""

    SATISFIED = "satisfied"
    VIOLATED = "violated"
    PENDING = "pending"


@dataclass(frozen=True, slots=True)
class Verdict:
    """Robust satisfaction interval after ``step + 1`` samples.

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


def _bounded_horizon(phi: Formula, who: str) -> int:
    if not isinstance(phi, Formula):
        raise TypeError(f"{who} expects an STL formula, got {type(phi).__name__}")
    hrz = horizon(phi)
    if math.isinf(hrz):
        raise MonitorError(
            f"{who} needs a bounded formula, but {phi} has an unbounded interval (inf); give "
            "every F, G and U a finite end, e.g. G[0,100] instead of G"
        )
    return int(hrz)


def _read(sample: Mapping[str, Any], names: tuple[str, ...]) -> list[float]:
    """Validate one sample: every needed name present, each value a finite number."""
    if not isinstance(sample, Mapping):
        raise TraceError(
            f"a sample must be a mapping from signal name to number, got {type(sample).__name__}"
        )
    out = []
    for name in names:
        try:
            value = float(sample[name])
        except KeyError:
            raise UnknownSignalError(
                f"the sample lacks signal {name!r}; the formula reads {one_of(names)}, the "
                f"sample has {one_of(map(str, sample.keys()))}"
            ) from None
        except (TypeError, ValueError):
            raise TraceError(
                f"signal {name!r} must be a number, got {type(sample[name]).__name__} "
                f"{sample[name]!r}"
            ) from None
        if not math.isfinite(value):
            raise TraceError(
                f"signal {name!r} has a non-finite sample ({value}); drop or interpolate "
                "missing samples before monitoring"
            )
        out.append(value)
    return out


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

    def __init__(self, phi: Formula, *, threshold: float = 0.0) -> None:
        self.phi = phi
        self.horizon = _bounded_horizon(phi, "Monitor")
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or threshold != threshold:
            raise MonitorError(f"threshold must be a number, got {threshold!r}")
        self.threshold = float(threshold)
        self.names = tuple(sorted(phi.signals()))
        self._length = self.horizon + 1
        self._data = {n: np.zeros(self._length) for n in self.names}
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
        values = _read(sample, self.names)
        k = self._seen
        self._seen += 1
        if self._verdict is not None and self._verdict.final:
            v = self._verdict
            self._verdict = Verdict(v.rho_lo, v.rho_hi, v.status, k, True)
            return self._verdict
        for name, value in zip(self.names, values):
            self._data[name][k] = value
        lo, hi = self._bounds(k + 1)
        self._verdict = Verdict(lo, hi, self._status(lo, hi), k, k + 1 >= self._length)
        return self._verdict

    def _status(self, lo: float, hi: float) -> Status:
        if hi < self.threshold:
            return Status.VIOLATED
        if lo > max(self.threshold, 0.0):
            return Status.SATISFIED
        return Status.PENDING

    def _bounds(self, known: int) -> tuple[float, float]:
        length = self._length
        data = self._data

        def atom(node: Formula) -> np.ndarray:
            out = np.empty((2, length))
            if isinstance(node, TrueF):
                out[:, :known] = INF
            else:
                out[:, :known] = predicate_values(node, data)[:known]  # type: ignore[arg-type]
            out[0, known:] = -INF
            out[1, known:] = INF
            return out

        rho = evaluate(self.phi, atom, lambda x: -x[::-1])
        return float(rho[0, 0]), float(rho[1, 0])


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

    def __init__(self, phi: Formula) -> None:
        self.phi = phi
        self.delay = _bounded_horizon(phi, "SignalMonitor")
        self.names = tuple(sorted(phi.signals()))
        comp = _Compiler()
        self._root, _ = comp.add(phi)
        self._vals = comp.vals
        self._steps = comp.steps
        self._preds = [
            (slot, [(n, c * p.sign) for n, c in p.terms], p.threshold * p.sign)
            for slot, p in comp.pred_slots
        ]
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
        try:
            row = {name: float(sample[name]) for name in self.names}
        except (KeyError, TypeError, ValueError):
            _read(sample, self.names)  # raises the precise error
            raise
        for value in row.values():
            if value - value != 0.0:  # NaN or inf
                _read(sample, self.names)
        vals = self._vals
        for slot, terms, offset in self._preds:
            acc = 0.0
            for name, coef in terms:  # same operation order as the offline evaluator
                acc += row[name] * coef
            vals[slot] = acc - offset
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
