"""Signal Temporal Logic: syntax tree, parser, exact and smooth robustness, online monitor.

This package is the pure core: it knows nothing of robots. ``torch`` is imported only by
:mod:`stepstl.stl.smooth`.
"""

from stepstl.stl.ast import (
    COMPARISONS, TRUE, Always, And, Eventually, F, Formula, G, Implies, LinearExpr, Not, Or,
    Predicate, TrueF, U, Until, horizon, signal, size, to_steps,
)
from stepstl.stl.parser import parse

__all__ = [
    "COMPARISONS", "TRUE", "Always", "And", "Eventually", "F", "Formula", "G", "Implies",
    "LinearExpr", "Not", "Or", "Predicate", "TrueF", "U", "Until", "horizon", "signal", "size",
    "to_steps", "parse",
]
