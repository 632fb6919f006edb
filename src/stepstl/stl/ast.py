"""The STL syntax tree: frozen nodes shared by every semantics.

Grammar (intervals in steps of the trace's sample period)::

    phi ::= true | expr >= c | expr <= c | expr > c | expr < c
          | not phi | phi & ... & phi | phi | ... | phi | phi -> phi
          | F[a,b] phi | G[a,b] phi | phi U[a,b] phi

where ``expr`` is a linear combination of signal names, ``sum_i w_i * x_i``. ``b`` may be
``inf`` (the window runs to the end of the trace). Nodes are immutable and hashable; build them
with the classes, with the helpers :func:`F`, :func:`G`, :func:`U`, :func:`signal`, or with the
operators ``&``, ``|``, ``~`` and ``>>`` (implies). ``str(phi)`` prints the canonical text that
:func:`stepstl.stl.parse` reads back to an equal tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

from stepstl.errors import FormulaError

Number = Union[int, float]

#: Comparison operators of a predicate. ``>`` and ``<`` have the same robustness as ``>=``
#: and ``<=``; they are kept so that printing gives back what was written.
COMPARISONS = (">=", ">", "<=", "<")


class Formula:
    """Base class of every STL node. Supports ``&`` (and), ``|`` (or), ``~`` (not), ``>>``."""

    __slots__ = ()

    def __and__(self, other: Formula) -> And:
        _check_formula(other, "&")
        left = self.args if isinstance(self, And) else (self,)
        return And(left + (other,))

    def __or__(self, other: Formula) -> Or:
        _check_formula(other, "|")
        left = self.args if isinstance(self, Or) else (self,)
        return Or(left + (other,))

    def __invert__(self) -> Not:
        return Not(self)

    def __rshift__(self, other: Formula) -> Implies:
        _check_formula(other, ">>")
        return Implies(self, other)

    def __str__(self) -> str:
        from stepstl.stl.printer import to_text

        return to_text(self)

    def children(self) -> tuple[Formula, ...]:
        """The direct subformulas, left to right."""
        return ()

    def signals(self) -> frozenset[str]:
        """Every signal name the formula reads."""
        out: set[str] = set()
        stack: list[Formula] = [self]
        while stack:
            node = stack.pop()
            if isinstance(node, Predicate):
                out.update(node.names)
            stack.extend(node.children())
        return frozenset(out)


def _check_formula(value: object, op: str) -> None:
    if not isinstance(value, Formula):
        raise FormulaError(
            f"operator {op!r} expects an STL formula on both sides, got {type(value).__name__} "
            f"{value!r}; build predicates with signal('x') >= 0 or parse('x >= 0')"
        )


def _as_float(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FormulaError(f"{what} must be a real number, got {type(value).__name__} {value!r}")
    out = float(value)
    if math.isnan(out):
        raise FormulaError(f"{what} must be a real number, got NaN")
    return out


@dataclass(frozen=True, slots=True)
class TrueF(Formula):
    """The constant ``true``; robustness +inf at every step."""

    def __repr__(self) -> str:
        return "TRUE"


TRUE = TrueF()


@dataclass(frozen=True, slots=True)
class Predicate(Formula):
    """Linear predicate ``sum_i coef_i * signal_i  op  threshold``.

    Robustness: ``expr - threshold`` for ``>=``/``>``, ``threshold - expr`` for ``<=``/``<``.

    Args:
        terms: ``((name, coef), ...)`` in the order written; names are unique, coefs nonzero.
        op: one of ``>=``, ``>``, ``<=``, ``<``.
        threshold: the constant ``c``.
    """

    terms: tuple[tuple[str, float], ...]
    op: str
    threshold: float

    def __post_init__(self) -> None:
        if self.op not in COMPARISONS:
            raise FormulaError(
                f"predicate comparison must be one of {', '.join(COMPARISONS)}, got {self.op!r}"
            )
        if not self.terms:
            raise FormulaError(
                "predicate has no signal; write at least one signal name, e.g. 'x >= 0'"
            )
        seen: set[str] = set()
        clean: list[tuple[str, float]] = []
        for item in self.terms:
            if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)):
                raise FormulaError(f"predicate term must be (signal name, coefficient), got {item!r}")
            name, coef = item[0], _as_float(item[1], f"coefficient of {item[0]!r}")
            if not name:
                raise FormulaError("signal name must be a non-empty string")
            if name in seen:
                raise FormulaError(
                    f"signal {name!r} appears twice in one predicate; combine its coefficients"
                )
            if coef == 0.0 or math.isinf(coef):
                raise FormulaError(f"coefficient of {name!r} must be finite and nonzero, got {coef}")
            seen.add(name)
            clean.append((name, coef))
        threshold = _as_float(self.threshold, "predicate threshold")
        if math.isinf(threshold):
            raise FormulaError(f"predicate threshold must be finite, got {threshold}")
        object.__setattr__(self, "terms", tuple(clean))
        object.__setattr__(self, "threshold", threshold)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.terms)

    @property
    def sign(self) -> float:
        """+1 for ``>=``/``>``, -1 for ``<=``/``<``: robustness = sign * (expr - threshold)."""
        return 1.0 if self.op in (">=", ">") else -1.0


@dataclass(frozen=True, slots=True)
class Not(Formula):
    """Negation: rho(not phi) = -rho(phi)."""

    arg: Formula

    def __post_init__(self) -> None:
        _check_formula(self.arg, "not")

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


def _check_args(args: object, op: str) -> tuple[Formula, ...]:
    if not isinstance(args, tuple):
        args = tuple(args)  # type: ignore[arg-type]
    if len(args) < 2:
        raise FormulaError(f"{op!r} needs at least two operands, got {len(args)}")
    for arg in args:
        _check_formula(arg, op)
    return args


@dataclass(frozen=True, slots=True)
class And(Formula):
    """N-ary conjunction: rho = min of the operands."""

    args: tuple[Formula, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", _check_args(self.args, "and"))

    def children(self) -> tuple[Formula, ...]:
        return self.args


@dataclass(frozen=True, slots=True)
class Or(Formula):
    """N-ary disjunction: rho = max of the operands."""

    args: tuple[Formula, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", _check_args(self.args, "or"))

    def children(self) -> tuple[Formula, ...]:
        return self.args


@dataclass(frozen=True, slots=True)
class Implies(Formula):
    """Implication: rho = max(-rho(left), rho(right))."""

    left: Formula
    right: Formula

    def __post_init__(self) -> None:
        _check_formula(self.left, "implies")
        _check_formula(self.right, "implies")

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


def check_interval(lo: object, hi: object, what: str) -> tuple[int, float]:
    """Validate an interval in steps: ``0 <= lo <= hi``, ``lo`` a whole number, ``hi`` whole or inf.

    Returns:
        ``(lo, hi)`` with ``lo`` an int and ``hi`` an int or ``math.inf``.
    """
    for bound, name in ((lo, "start"), (hi, "end")):
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) or bound != bound:
            raise FormulaError(
                f"{what} interval {name} must be a number of steps, got {bound!r}"
            )
    if math.isinf(lo):
        raise FormulaError(f"{what} interval start must be finite, got {lo}")
    shown = f"[{lo:g}, {hi:g}]"
    if lo < 0 or hi < 0:
        raise FormulaError(
            f"{what} interval {shown} has a negative bound; intervals are offsets into the "
            "future, use 0 <= a <= b"
        )
    if lo > hi:
        raise FormulaError(
            f"{what} interval {shown} is unordered; write the smaller bound first"
        )
    for bound in (lo, hi):
        if not math.isinf(bound) and float(bound) != int(bound):
            raise FormulaError(
                f"{what} interval {shown} is not in whole steps; give intervals in steps, "
                "or in seconds together with dt (parse(text, dt=...), F(phi, a, b, dt=...))"
            )
    return int(lo), (math.inf if math.isinf(hi) else int(hi))


@dataclass(frozen=True, slots=True)
class Eventually(Formula):
    """``F[lo,hi] arg``: rho(t) = max over t' in [t+lo, t+hi] of rho(arg, t')."""

    arg: Formula
    lo: int = 0
    hi: float = math.inf

    def __post_init__(self) -> None:
        _check_formula(self.arg, "F")
        lo, hi = check_interval(self.lo, self.hi, "F")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class Always(Formula):
    """``G[lo,hi] arg``: rho(t) = min over t' in [t+lo, t+hi] of rho(arg, t')."""

    arg: Formula
    lo: int = 0
    hi: float = math.inf

    def __post_init__(self) -> None:
        _check_formula(self.arg, "G")
        lo, hi = check_interval(self.lo, self.hi, "G")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


@dataclass(frozen=True, slots=True)
class Until(Formula):
    """``left U[lo,hi] right``.

    rho(t) = max over t' in [t+lo, t+hi] of min(rho(right, t'), min over tau in [t, t'] of
    rho(left, tau)) -- the left operand must hold on the closed interval [t, t'] (the seed's
    semantics; rtamt and stlrom use [t, t')).
    """

    left: Formula
    right: Formula
    lo: int = 0
    hi: float = math.inf

    def __post_init__(self) -> None:
        _check_formula(self.left, "U")
        _check_formula(self.right, "U")
        lo, hi = check_interval(self.lo, self.hi, "U")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


TemporalUnary = (Eventually, Always)


# --------------------------------------------------------------------------------------------
# Building formulas in code


@dataclass(frozen=True, slots=True)
class LinearExpr:
    """A linear combination of signals, ``sum coef * name + offset``, for building predicates.

    ``signal("x") - signal("y") >= 0.1`` gives ``Predicate((("x", 1), ("y", -1)), ">=", 0.1)``.
    """

    terms: tuple[tuple[str, float], ...]
    offset: float = 0.0

    def _combine(self, other: LinearExpr | Number, scale: float) -> LinearExpr:
        if isinstance(other, LinearExpr):
            coefs: dict[str, float] = dict(self.terms)
            for name, coef in other.terms:
                coefs[name] = coefs.get(name, 0.0) + scale * coef
            terms = tuple((n, c) for n, c in coefs.items() if c != 0.0)
            return LinearExpr(terms, self.offset + scale * other.offset)
        return LinearExpr(self.terms, self.offset + scale * _as_float(other, "constant"))

    def __add__(self, other: LinearExpr | Number) -> LinearExpr:
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other: LinearExpr | Number) -> LinearExpr:
        return self._combine(other, -1.0)

    def __rsub__(self, other: Number) -> LinearExpr:
        return (-self)._combine(other, 1.0)

    def __neg__(self) -> LinearExpr:
        return self * -1.0

    def __mul__(self, k: Number) -> LinearExpr:
        k = _as_float(k, "coefficient")
        if k == 0.0:
            raise FormulaError("multiplying a signal by 0 removes it; drop the term instead")
        return LinearExpr(tuple((n, c * k) for n, c in self.terms), self.offset * k)

    __rmul__ = __mul__

    def __truediv__(self, k: Number) -> LinearExpr:
        k = _as_float(k, "divisor")
        if k == 0.0:
            raise FormulaError("division of a signal by 0")
        return self * (1.0 / k)

    def _compare(self, other: LinearExpr | Number, op: str) -> Predicate:
        diff = self - other
        return Predicate(diff.terms, op, -diff.offset)

    def __ge__(self, other: LinearExpr | Number) -> Predicate:  # type: ignore[override]
        return self._compare(other, ">=")

    def __gt__(self, other: LinearExpr | Number) -> Predicate:  # type: ignore[override]
        return self._compare(other, ">")

    def __le__(self, other: LinearExpr | Number) -> Predicate:  # type: ignore[override]
        return self._compare(other, "<=")

    def __lt__(self, other: LinearExpr | Number) -> Predicate:  # type: ignore[override]
        return self._compare(other, "<")


def signal(name: str) -> LinearExpr:
    """A signal as an expression: ``signal("x") >= 0`` is the predicate ``x >= 0``."""
    if not isinstance(name, str) or not name:
        raise FormulaError(f"signal name must be a non-empty string, got {name!r}")
    return LinearExpr(((name, 1.0),))


def to_steps(lo: Number, hi: Number, dt: float | None, what: str = "interval") -> tuple[int, float]:
    """Convert an interval to steps.

    Args:
        lo, hi: bounds, in steps when ``dt`` is None, else in seconds.
        dt: sample period in seconds; each bound must be a whole multiple of it.

    Raises:
        FormulaError: negative or unordered bounds, or a ``dt`` that does not divide a bound.
    """
    if dt is None:
        return check_interval(lo, hi, what)
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0 or math.isinf(dt):
        raise FormulaError(f"dt must be a positive number of seconds, got {dt!r}")
    out = []
    for bound in (lo, hi):
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) or bound != bound:
            raise FormulaError(f"{what} bound must be a number of seconds, got {bound!r}")
        if math.isinf(bound):
            out.append(bound)
            continue
        steps = bound / dt
        if math.isinf(steps):
            raise FormulaError(
                f"{what} bound {bound} s is {steps} steps of dt = {dt} s, beyond float64; "
                "use a shorter interval or a larger dt (write inf for an open end)"
            )
        nearest = round(steps)
        if abs(steps - nearest) > 1e-9 * max(1.0, abs(steps)):
            raise FormulaError(
                f"{what} bound {bound} s is not a whole number of steps of dt = {dt} s "
                f"({steps:.6g} steps); use a bound that is a multiple of dt, or a smaller dt"
            )
        out.append(nearest)
    return check_interval(out[0], out[1], what)


def F(arg: Formula, lo: Number = 0, hi: Number = math.inf, *, dt: float | None = None) -> Eventually:
    """``F[lo,hi] arg`` (eventually). Bounds in steps, or in seconds when ``dt`` is given."""
    a, b = to_steps(lo, hi, dt, "F")
    return Eventually(arg, a, b)


def G(arg: Formula, lo: Number = 0, hi: Number = math.inf, *, dt: float | None = None) -> Always:
    """``G[lo,hi] arg`` (always). Bounds in steps, or in seconds when ``dt`` is given."""
    a, b = to_steps(lo, hi, dt, "G")
    return Always(arg, a, b)


def U(
    left: Formula, right: Formula, lo: Number = 0, hi: Number = math.inf, *, dt: float | None = None
) -> Until:
    """``left U[lo,hi] right`` (until). Bounds in steps, or in seconds when ``dt`` is given."""
    a, b = to_steps(lo, hi, dt, "U")
    return Until(left, right, a, b)


def horizon(phi: Formula) -> float:
    """Number of steps after ``t`` that ``rho(phi, trace, t)`` reads (``inf`` if unbounded).

    hrz(predicate) = hrz(true) = 0; hrz(not p) = hrz(p); and/or/implies: max over operands;
    F/G[a,b] p: b + hrz(p); p U[a,b] q: b + max(hrz(p), hrz(q)).
    """
    match phi:
        case TrueF() | Predicate():
            return 0
        case Not(arg):
            return horizon(arg)
        case And(args) | Or(args):
            return max(horizon(a) for a in args)
        case Implies(left, right):
            return max(horizon(left), horizon(right))
        case Eventually(arg, _, hi) | Always(arg, _, hi):
            return hi + horizon(arg)
        case Until(left, right, _, hi):
            return hi + max(horizon(left), horizon(right))
    raise FormulaError(f"not an STL formula: {phi!r}")


def size(phi: Formula) -> int:
    """Number of nodes in the tree."""
    return 1 + sum(size(c) for c in phi.children())


__all__ = [
    "Formula", "TrueF", "TRUE", "Predicate", "Not", "And", "Or", "Implies", "Eventually",
    "Always", "Until", "LinearExpr", "signal", "F", "G", "U", "horizon", "size", "to_steps",
    "check_interval", "COMPARISONS",
]
