"""Quantities in task specs: a bare number is in SI units (m, s, m/s); a string carries a unit.

Accepted units: lengths ``m``, ``cm``, ``mm``; durations ``s``, ``ms``, ``min``; speeds ``m/s``,
``cm/s``, ``mm/s``. Examples: ``0.08``, ``"8 cm"``, ``"2.5s"``, ``"10 cm/s"``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 0.01, "mm": 0.001},
    "duration": {"s": 1.0, "ms": 0.001, "min": 60.0},
    "speed": {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001},
}
SI = {"length": "m", "duration": "s", "speed": "m/s"}
_QUANTITY = re.compile(r"^\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*([a-z/]+)\s*$")


@dataclass(frozen=True)
class UnitProblem:
    """Why a value is not a quantity of the wanted dimension (no exception: callers collect)."""

    message: str
    expected: str
    hint: str


def expected_text(dimension: str) -> str:
    """How a value of ``dimension`` is written, for messages."""
    units = ", ".join(UNITS[dimension])
    return f"a number in {SI[dimension]} or a string with a unit ({units}), e.g. " + {
        "length": "0.08 or \"8 cm\"",
        "duration": "5 or \"5 s\"",
        "speed": "0.1 or \"10 cm/s\"",
    }[dimension]


def quantity(value: Any, dimension: str) -> float | UnitProblem:
    """``value`` in SI units, or a :class:`UnitProblem` describing what is wrong."""
    if isinstance(value, bool):
        return UnitProblem(f"expected a {dimension}, got a boolean", expected_text(dimension),
                           "write a number")
    if isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:  # an int beyond the float range (about 1.8e308)
            number = math.inf
        if not math.isfinite(number):
            return UnitProblem(f"expected a finite {dimension}", expected_text(dimension),
                               "write a finite number")
        return number
    if isinstance(value, str):
        m = _QUANTITY.match(value)
        if not m:
            return UnitProblem(
                f"cannot read {_cut(value)} as a {dimension}", expected_text(dimension),
                "write a number followed by a unit, e.g. \"8 cm\"",
            )
        number, unit = float(m.group(1)), m.group(2)
        if unit in UNITS[dimension]:
            si = number * UNITS[dimension][unit]
            if not math.isfinite(si):  # "1e400 s" reads as inf, "1e308 min" overflows
                return UnitProblem(f"{_cut(value)} is beyond the float range",
                                   expected_text(dimension), "write a realistic number")
            return si
        for other, table in UNITS.items():
            if unit in table:
                return UnitProblem(
                    f"{_cut(value)} is a {other}, but a {dimension} is needed",
                    expected_text(dimension),
                    f"give a {dimension} in {', '.join(UNITS[dimension])}",
                )
        return UnitProblem(
            f"unknown unit {unit!r} in {_cut(value)}", expected_text(dimension),
            f"use one of {', '.join(UNITS[dimension])}",
        )
    return UnitProblem(
        f"expected a {dimension}, got {type(value).__name__}", expected_text(dimension),
        "write a number or a string such as \"8 cm\"",
    )


def _cut(text: str, limit: int = 60) -> str:
    shown = repr(text)
    return shown if len(shown) <= limit else shown[: limit - 4] + "...'"


def vector(value: Any) -> tuple[float, float, float] | UnitProblem:
    """A 3-vector of lengths (each a number in m or a length string), or a problem."""
    expected = "a list of 3 lengths [x, y, z] in metres, e.g. [-0.08, 0, 0] or [\"-8 cm\", 0, 0]"
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) != 3:
        return UnitProblem("expected a vector of 3 lengths", expected,
                           "write [x, y, z]; +x is right of the robot, +y away from it, +z up")
    out = []
    for v in value:
        q = quantity(v, "length")
        if isinstance(q, UnitProblem):
            return UnitProblem(f"vector component: {q.message}", expected, q.hint)
        out.append(q)
    return (out[0], out[1], out[2])
