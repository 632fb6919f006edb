import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stepstl.stl.robustness as rob
from stepstl.errors import TraceError, UnknownSignalError
from stepstl.stl import horizon, parse
from stepstl.stl.ast import Always, Not, Predicate
from stepstl.stl.robustness import robustness, robustness_signal, satisfies
from tests.stl import naive
from tests.stl.strategies import formulas, traces


def oracle_signal(phi, trace):
    plain = {k: list(v) for k, v in trace.items()}
    n = len(next(iter(plain.values())))
    return np.array([naive.rho(phi, plain, t) for t in range(n)])


@given(formulas(), traces())
def test_equals_the_naive_semantics(phi, trace):
    np.testing.assert_array_equal(robustness_signal(phi, trace), oracle_signal(phi, trace))


@given(formulas(), traces(), st.data())
def test_robustness_at_t_equals_the_signal(phi, trace, data):
    t = data.draw(st.integers(0, len(trace["x"]) - 1))
    assert robustness(phi, trace, t) == robustness_signal(phi, trace)[t]


@given(formulas(), traces())
def test_negation_flips_the_sign(phi, trace):
    np.testing.assert_array_equal(
        robustness_signal(Not(phi), trace), -robustness_signal(phi, trace)
    )


@given(formulas(), traces(), st.data())
def test_sign_agrees_with_boolean_satisfaction(phi, trace, data):
    t = data.draw(st.integers(0, len(trace["x"]) - 1))
    rho = robustness(phi, trace, t)
    sat = satisfies(phi, trace, t)
    assert sat == naive.holds(phi, {k: list(v) for k, v in trace.items()}, t)
    if rho > 0:
        assert sat
    if rho < 0:
        assert not sat


@given(formulas(bounded=True), traces(min_len=2, max_len=40), st.data())
def test_reads_only_samples_inside_the_horizon(phi, trace, data):
    n = len(trace["x"])
    t = data.draw(st.integers(0, n - 1))
    stop = t + int(horizon(phi)) + 1
    before = robustness(phi, trace, t)
    scrambled = {k: v.copy() for k, v in trace.items()}
    for v in scrambled.values():
        v[:t] = 99.0
        v[stop:] = -99.0
    assert robustness(phi, scrambled, t) == before


@given(formulas(depth=3), traces(min_len=30, max_len=120))
def test_chunked_evaluation_matches(phi, trace):
    whole = robustness_signal(phi, trace)
    saved = rob._CHUNK
    rob._CHUNK = 7
    try:
        np.testing.assert_array_equal(robustness_signal(phi, trace), whole)
    finally:
        rob._CHUNK = saved


@pytest.mark.parametrize("width", [1, 2, 3, 5, 8, 13, 64, 100])
@pytest.mark.parametrize("op", [np.minimum, np.maximum])
def test_block_algorithm_matches_doubling(monkeypatch, width, op):
    x = np.random.default_rng(width).standard_normal(257)
    expected = rob.sliding(x, 2, 2 + width - 1, op)
    monkeypatch.setattr(rob, "_BLOCK_WIDTH", 1)
    np.testing.assert_array_equal(rob.sliding(x, 2, 2 + width - 1, op), expected)


def test_interval_width_does_not_change_the_algorithm_result():
    x = np.random.default_rng(0).standard_normal(50_000)
    for hi in (10, 10_000, 40_000):
        got = robustness_signal(parse(f"G[0,{hi}](x > 0)"), {"x": x})
        # the running minimum from the end is the answer for the last window positions
        np.testing.assert_array_equal(got[-5:], np.minimum.accumulate(x[::-1])[::-1][-5:])
        assert got[0] == x[: hi + 1].min()


def test_finite_trace_convention():
    trace = {"x": np.array([1.0, 2.0, 3.0])}
    # windows cut at the last sample
    np.testing.assert_array_equal(robustness_signal(parse("G[0,5](x > 0)"), trace), [1, 2, 3])
    np.testing.assert_array_equal(robustness_signal(parse("F[1,5](x > 0)"), trace), [3, 3, -math.inf])
    # empty windows give the operator's identity
    assert robustness(parse("G[4,5](x > 0)"), trace) == math.inf
    assert robustness(parse("F[4,5](x > 0)"), trace) == -math.inf
    assert robustness(parse("(x > 0) U[4,5] (x > 0)"), trace) == -math.inf
    assert robustness(parse("true"), trace) == math.inf


def test_until_holds_left_on_the_closed_interval():
    # left fails exactly where right first holds: the seed's [t, t'] semantics says false
    trace = {"a": np.array([1.0, 1.0, -1.0]), "b": np.array([-1.0, -1.0, 1.0])}
    assert robustness(parse("(a > 0) U[0,2] (b > 0)"), trace) == -1.0
    assert not satisfies(parse("(a > 0) U[0,2] (b > 0)"), trace)
    trace["a"][2] = 0.5
    assert robustness(parse("(a > 0) U[0,2] (b > 0)"), trace) == 0.5


def test_strict_comparisons_in_boolean_semantics():
    trace = {"x": np.array([0.0])}
    assert satisfies(parse("x >= 0"), trace)
    assert not satisfies(parse("x > 0"), trace)
    assert robustness(parse("x > 0"), trace) == robustness(parse("x >= 0"), trace) == 0.0


def test_batched_traces():
    rng = np.random.default_rng(1)
    x, y = rng.standard_normal((4, 30)), rng.standard_normal((4, 30))
    phi = parse("G[0,5]((x > 0) -> F[1,3](y > 0.2))")
    batch = robustness_signal(phi, {"x": x, "y": y})
    assert batch.shape == (4, 30)
    for b in range(4):
        np.testing.assert_array_equal(batch[b], robustness_signal(phi, {"x": x[b], "y": y[b]}))
    np.testing.assert_array_equal(robustness(phi, {"x": x, "y": y}, 3), batch[:, 3])


class Frame:
    """A minimal data frame: columns and column access returning an object with to_numpy."""

    class Column:
        def __init__(self, values):
            self.values = values

        def to_numpy(self):
            return np.asarray(self.values)

    def __init__(self, data):
        self.data = data
        self.columns = list(data)

    def __getitem__(self, name):
        return Frame.Column(self.data[name])


def test_trace_kinds():
    phi = parse("F[0,2](x - y > 0)")
    plain = {"x": [0.0, 1.0, 0.5], "y": [0.2, 0.1, 0.0]}
    expected = robustness_signal(phi, plain)
    rec = np.zeros(3, dtype=[("x", float), ("y", float)])
    rec["x"], rec["y"] = plain["x"], plain["y"]
    np.testing.assert_array_equal(robustness_signal(phi, rec), expected)
    np.testing.assert_array_equal(robustness_signal(phi, Frame(plain)), expected)


@pytest.mark.parametrize(
    "trace, error, message",
    [
        ({"x": [1.0], "z": [2.0]}, UnknownSignalError, r"signal\(s\) 'y' .* available: 'x', 'z'"),
        ({"x": [1.0, 2.0], "y": [1.0]}, TraceError, "different lengths: 'x' has shape \\(2,\\), 'y' has shape \\(1,\\)"),
        ({"x": [], "y": []}, TraceError, "the trace is empty"),
        ({}, TraceError, "has no signals"),
        ({"x": [1.0, float("nan")], "y": [0.0, 0.0]}, TraceError, r"'x' has a non-finite sample \(nan\) at index 1"),
        ({"x": [1.0, float("inf")], "y": [0.0, 0.0]}, TraceError, "non-finite sample \\(inf\\)"),
        ({"x": ["a"], "y": [0.0]}, TraceError, "must hold numbers"),
        ({"x": 1.0, "y": 2.0}, TraceError, "single number"),
        ([1.0, 2.0], TraceError, "must be a mapping from signal name"),
    ],
)
def test_bad_traces(trace, error, message):
    with pytest.raises(error, match=message):
        robustness_signal(parse("G[0,1](x - y > 0)"), trace)


def test_bad_anchor_step():
    trace = {"x": [1.0, 2.0]}
    with pytest.raises(TraceError, match=r"t = 2 is outside the trace, which has steps 0..1"):
        robustness(parse("x > 0"), trace, 2)
    with pytest.raises(TraceError, match="t must be an integer"):
        robustness(parse("x > 0"), trace, 0.5)


def test_not_a_formula():
    with pytest.raises(TypeError, match="expected an STL formula"):
        robustness_signal("x > 0", {"x": [1.0]})


def test_unknown_signal_error_is_also_a_key_error():
    with pytest.raises(KeyError):
        robustness(parse("q > 0"), {"x": [1.0]})


def test_robustness_at_t_validates_only_the_samples_it_reads():
    x = np.ones(100)
    x[50] = np.nan
    phi = parse("G[0,10](x > 0)")
    assert robustness(phi, {"x": x}, 0) == 1.0  # reads steps 0..10 only
    with pytest.raises(TraceError, match=r"non-finite sample \(nan\) at index 50"):
        robustness(phi, {"x": x}, 45)
    with pytest.raises(TraceError, match="at index 50"):
        robustness_signal(phi, {"x": x})


# --------------------------------------------------------------------------------------------
# The compiled plan for robustness at one step (both backends, against the whole signal)


@pytest.mark.parametrize("use_numpy", [True, False], ids=["numpy-backend", "list-backend"])
@given(phi=formulas(bounded=True), trace=traces(max_len=40), data=st.data())
def test_plan_equals_the_signal_on_both_backends(use_numpy, phi, trace, data):
    from stepstl.stl.plan import Plan

    p = Plan(phi, numpy_backend=use_numpy)
    t = data.draw(st.integers(0, len(trace["x"]) - 1))
    expected = robustness_signal(phi, trace)[t]
    got = p.at(trace, t)
    if not phi.signals():
        assert got is None  # no signal to take the length from: the general path decides
    else:
        assert got == expected
        assert p.numpy_backend == use_numpy


@given(phi=formulas(bounded=True), trace=traces(min_len=50, max_len=90), data=st.data())
def test_generated_plan_equals_the_signal_where_windows_fit(phi, trace, data):
    """The NumPy backend's generated straight-line function (windows inside the trace) and its
    closures (windows cut at the end) against the whole signal, bit for bit."""
    from stepstl.stl.ast import horizon
    from stepstl.stl.plan import Plan

    p = Plan(phi, numpy_backend=True)
    if not phi.signals():
        return
    assert hasattr(p._at, "source")  # the generated function
    n, h = len(trace["x"]), int(horizon(phi))
    t = data.draw(st.integers(0, max(0, n - 1 - h)) if h < n else st.integers(0, n - 1))
    expected = robustness_signal(phi, trace)
    assert p.at(trace, t) == expected[t]
    assert p.at(trace, n - 1) == expected[n - 1]  # cut window: the closures


def test_plan_reads_non_contiguous_and_oddly_named_signals():
    from stepstl.stl.plan import Plan

    rng = np.random.default_rng(3)
    base = rng.standard_normal(400)
    strided = {"x": base[::2], "y": base[1::2][::-1]}
    for text in ("G[0,10](x > 0)", "G[0,30]((x > -1) -> F[0,8](y > 0))",
                 "(x > 0) U[0,12] (y > 0.5)"):
        phi = parse(text)
        expected = robustness_signal(phi, {k: v.copy() for k, v in strided.items()})
        for use_numpy in (True, False):
            p = Plan(phi, numpy_backend=use_numpy)
            for t in (0, 17, 199):
                assert p.at(strided, t) == expected[t]
    odd = Always(Predicate((("speed of arm", 1.0),), ">", 0.5), 0, 20)
    trace = {"speed of arm": rng.standard_normal(60)}
    p = Plan(odd, numpy_backend=True)
    assert p.at(trace, 3) == robustness_signal(odd, trace)[3]


def test_plan_leaves_non_plain_inputs_to_the_general_path():
    from stepstl.stl.plan import Plan

    p = Plan(parse("G[0,3](x > 0)"))
    x = np.array([1.0, 2.0, 3.0])
    assert p.at({"x": x}, 0) == 1.0
    assert p.at({"x": x.astype(np.float32)}, 0) is None
    assert p.at({"x": [1.0, 2.0]}, 0) is None
    assert p.at({"x": x}, np.int64(0)) is None
    assert p.at({"x": np.array([1.0, np.nan, 2.0])}, 0) is None
    assert p.at({"x": x}, 5) is None
    with pytest.raises(TraceError, match="non-finite sample"):
        robustness(parse("G[0,3](x > 0)"), {"x": np.array([1.0, np.inf])}, 0)


def test_robustness_at_t_nan_from_finite_samples_is_refused():
    phi = parse("2*x + 2*y > 0")
    trace = {"x": np.array([1e308, 1.0]), "y": np.array([-1e308, 1.0])}
    with pytest.raises(TraceError, match="overflow"):
        robustness(phi, trace, 0)
    with pytest.raises(TraceError, match="overflow"):
        robustness_signal(phi, trace)
    with pytest.raises(TraceError, match="overflow"):
        robustness(phi, {k: list(v) for k, v in trace.items()}, 0)


# --------------------------------------------------------------------------------------------
# The direct path for F[0,b] / G[0,b] over one signal's predicate on long traces


@settings(max_examples=12, deadline=None)
@given(op=st.sampled_from(["F", "G"]), b=st.integers(0, 70), k=st.sampled_from([1.0, -1.0, 2.5, -0.5]),
       c=st.sampled_from([0.0, 0.5, -1.25]), cmp=st.sampled_from([">", "<", ">=", "<="]),
       extra=st.integers(0, 3000), seed=st.integers(0, 2**16))
def test_direct_window_signal_equals_the_general_path(op, b, k, c, cmp, extra, seed):
    n = rob._DIRECT_MIN + extra
    x = np.round(np.random.default_rng(seed).standard_normal(n), 1)  # ties are common
    phi = parse(f"{op}[0,{b}]({k}*x {cmp} {c})")
    fast = rob._window_signal(phi, {"x": x})
    assert fast is not None
    saved, rob._DIRECT_MIN = rob._DIRECT_MIN, 10**12  # the general path
    try:
        general = robustness_signal(phi, {"x": x})
    finally:
        rob._DIRECT_MIN = saved
    assert np.array_equal(fast, general)


def test_direct_window_signal_names_a_non_finite_sample():
    x = np.zeros(rob._DIRECT_MIN + 5)
    for bad, where in ((np.inf, 7), (-np.inf, rob._CHUNK + 3), (np.nan, len(x) - 1)):
        y = x.copy()
        y[where] = bad
        for text in ("G[0,10](x > 0)", "F[0,10](x > 0)"):
            with pytest.raises(TraceError, match=f"at index {where}"):
                robustness_signal(parse(text), {"x": y})
