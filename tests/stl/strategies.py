"""hypothesis strategies for STL formulas and traces (depth up to 4, zero-width intervals,
windows that run past the end of the trace, shared subformulas)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from stepstl.stl.ast import (
    COMPARISONS, TRUE, Always, And, Eventually, Implies, Not, Or, Predicate, Until,
)

NAMES = ("x", "y")
_coef = st.sampled_from([1.0, -1.0, 2.0, 0.5, -1.5])
_threshold = st.integers(-20, 20).map(lambda v: v / 10)


@st.composite
def _terms(draw):
    names = draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=2, unique=True))
    return tuple((n, draw(_coef)) for n in names)


predicates = st.builds(Predicate, _terms(), st.sampled_from(COMPARISONS), _threshold)
atoms = st.one_of(predicates, predicates, predicates, st.just(TRUE))


@st.composite
def intervals(draw, bounded: bool):
    lo = draw(st.integers(0, 5))
    if not bounded and draw(st.integers(0, 6)) == 0:
        return lo, math.inf
    return lo, lo + draw(st.integers(0, 6))  # zero width included


def formulas(depth: int = 4, bounded: bool = False):
    """Random formulas of nesting depth <= ``depth``; ``bounded`` excludes infinite intervals."""
    if depth == 0:
        return atoms
    sub = formulas(depth - 1, bounded)
    iv = intervals(bounded)
    pairs = st.lists(sub, min_size=2, max_size=3).map(tuple)
    return st.one_of(
        atoms,
        st.builds(Not, sub),
        st.builds(And, pairs),
        st.builds(Or, pairs),
        st.builds(Implies, sub, sub),
        st.builds(lambda a, i: Eventually(a, *i), sub, iv),
        st.builds(lambda a, i: Always(a, *i), sub, iv),
        st.builds(lambda a, b, i: Until(a, b, *i), sub, sub, iv),
        # the same subformula twice exercises memoized evaluation
        sub.map(lambda a: And((a, Not(a)))),
    )


@st.composite
def traces(draw, min_len: int = 1, max_len: int = 25):
    """A trace over NAMES; values on a 0.1 grid so that ties and exact zeros are common."""
    n = draw(st.integers(min_len, max_len))
    values = st.lists(st.integers(-30, 30).map(lambda v: v / 10), min_size=n, max_size=n)
    return {name: np.array(draw(values), dtype=float) for name in NAMES}
