"""Regression: the MPC's scored trace was as long as the task's windows (a 200 s window at
dt 0.02 is 10 000 steps; scoring a batch of plans over it took gigabytes). ``clip_windows``
bounds it by past + horizon without changing the robustness on a held-terminal trace."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.control.problem import clip_windows
from stepstl.stl import Always, And, Eventually, Not, Or, Until, horizon, signal
from stepstl.stl.robustness import robustness

ATOMS = [signal("x") >= 0.1, signal("y") <= 0.3, signal("x") - signal("y") > 0]


def formulas(depth: int = 3):
    leaf = st.sampled_from(ATOMS)

    def grow(children):
        bounds = st.tuples(st.integers(0, 40), st.integers(0, 60)).map(sorted)
        return st.one_of(
            st.tuples(children, bounds).map(lambda t: Eventually(t[0], t[1][0], t[1][1])),
            st.tuples(children, bounds).map(lambda t: Always(t[0], t[1][0], t[1][1])),
            st.tuples(children, children, bounds).map(lambda t: Until(t[0], t[1], t[2][0], t[2][1])),
            st.tuples(children, children).map(lambda t: And((t[0], t[1]))),
            st.tuples(children, children).map(lambda t: Or((t[0], t[1]))),
            children.map(Not),
        )

    return st.recursive(leaf, grow, max_leaves=6)


@settings(max_examples=150, deadline=None)
@given(formulas(), st.integers(0, 25), st.integers(0, 2 ** 31 - 1))
def test_clipping_keeps_the_robustness_of_a_held_trace(phi, last, seed):
    rng = np.random.default_rng(seed)
    head = {k: rng.normal(0.2, 0.3, last + 1) for k in ("x", "y")}

    def held(n):
        return {k: np.concatenate([v, np.full(max(n - v.size, 0), v[-1])]) for k, v in head.items()}

    clipped = clip_windows(phi, last)
    assert horizon(clipped) <= max(horizon(phi), 0)
    long = held(int(horizon(phi)) + last + 2)
    short = held(int(horizon(clipped)) + last + 2)
    assert robustness(clipped, short) == robustness(phi, long)


def test_a_long_window_becomes_one_the_horizon_long():
    phi = And((Eventually(Always(ATOMS[0], 0, 25), 0, 10_000), Always(ATOMS[1], 0, 10_025)))
    clipped = clip_windows(phi, 20)
    assert horizon(clipped) == 40
    small = Always(ATOMS[0], 0, 5)
    assert clip_windows(small, 20) is small
