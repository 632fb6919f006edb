"""Canonical text of a formula; :func:`stepstl.stl.parse` reads it back to an equal tree.

Rules: operands of unary operators (``!``, ``F``, ``G``) are always parenthesized; operands of
binary and n-ary operators are bare when they are unary or ``true``, parenthesized otherwise.
Numbers print as the shortest text that reads back to the same float.
"""

from __future__ import annotations

import math

from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until,
)


def number(value: float) -> str:
    """Shortest text for ``value`` that parses back to the same float."""
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == int(value) and abs(value) < 1e16:
        return str(int(value)) if value != 0 else "0"
    return repr(float(value))


def interval(lo: int, hi: float) -> str:
    return f"[{lo},{number(hi)}]"


def expression(terms: tuple[tuple[str, float], ...]) -> str:
    parts: list[str] = []
    for i, (name, coef) in enumerate(terms):
        mag = abs(coef)
        body = name if mag == 1.0 else f"{number(mag)}*{name}"
        if i == 0:
            parts.append(body if coef > 0 else f"-{body}")
        else:
            parts.append(f"{'+' if coef > 0 else '-'} {body}")
    return " ".join(parts)


def _operand(phi: Formula) -> str:
    text = to_text(phi)
    if isinstance(phi, (TrueF, Not, Eventually, Always)):
        return text
    return f"({text})"


def to_text(phi: Formula) -> str:
    """The canonical text of ``phi`` (intervals in steps)."""
    match phi:
        case TrueF():
            return "true"
        case Predicate(terms, op, threshold):
            return f"{expression(terms)} {op} {number(threshold)}"
        case Not(arg):
            return f"!({to_text(arg)})"
        case And(args):
            return " & ".join(_operand(a) for a in args)
        case Or(args):
            return " | ".join(_operand(a) for a in args)
        case Implies(left, right):
            return f"{_operand(left)} -> {_operand(right)}"
        case Eventually(arg, lo, hi):
            return f"F{interval(lo, hi)}({to_text(arg)})"
        case Always(arg, lo, hi):
            return f"G{interval(lo, hi)}({to_text(arg)})"
        case Until(left, right, lo, hi):
            return f"{_operand(left)} U{interval(lo, hi)} {_operand(right)}"
    raise TypeError(f"not an STL formula: {phi!r}")
