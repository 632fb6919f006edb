import math

import numpy as np
import pytest
from hypothesis import given

from stepstl.errors import MonitorError, TraceError, UnknownSignalError
from stepstl.stl import horizon, parse
from stepstl.stl.monitor import Monitor, SignalMonitor, Status
from stepstl.stl.robustness import robustness_signal
from tests.stl import naive
from tests.stl.strategies import formulas, traces


def samples(trace):
    n = len(trace["x"])
    return [{k: float(v[i]) for k, v in trace.items()} for i in range(n)]


@given(formulas(bounded=True), traces(max_len=30))
def test_signal_monitor_equals_offline(phi, trace):
    monitor = SignalMonitor(phi)
    emitted = []
    for k, sample in enumerate(samples(trace)):
        value = monitor.update(sample)
        # a value appears exactly when its window is complete
        assert (value is None) == (k < monitor.delay)
        if value is not None:
            emitted.append(value)
    out = np.concatenate([emitted, monitor.finish()])
    np.testing.assert_array_equal(out, robustness_signal(phi, trace))


@given(formulas(bounded=True), traces(max_len=30))
def test_verdict_bounds_contain_offline_and_collapse(phi, trace):
    monitor = Monitor(phi)
    full = robustness_signal(phi, trace)[0]
    rows = samples(trace)
    previous = (-math.inf, math.inf)
    for k, sample in enumerate(rows):
        v = monitor.update(sample)
        # the trace may end now, or go on as recorded: both values are inside the bounds
        now = robustness_signal(phi, {n: a[: k + 1] for n, a in trace.items()})[0]
        assert v.rho_lo <= now <= v.rho_hi
        assert v.rho_lo <= full <= v.rho_hi
        # bounds only tighten
        assert v.rho_lo >= previous[0] and v.rho_hi <= previous[1]
        previous = (v.rho_lo, v.rho_hi)
        if k >= horizon(phi):
            assert v.final and v.rho_lo == v.rho_hi == full
        else:
            assert not v.final


@given(formulas(bounded=True), traces(max_len=30))
def test_verdict_bounds_equal_the_substitution_reference_on_every_prefix(phi, trace):
    # the incremental interval is exactly the from-scratch one (atoms not seen yet at -inf
    # for the lower bound, +inf for the upper one), after every sample
    monitor = Monitor(phi)
    rows = samples(trace)
    hrz = int(horizon(phi))
    for k, sample in enumerate(rows[: hrz + 1]):
        v = monitor.update(sample)
        assert (v.rho_lo, v.rho_hi) == naive.verdict_bounds(phi, rows[: k + 1], hrz)


def test_verdict_statuses_and_early_decision():
    phi = parse("G[0,10](x >= 0) & F[0,10](x > 2)")
    m = Monitor(phi)
    assert m.update({"x": 1.0}).status is Status.PENDING
    v = m.update({"x": 3.0})
    assert v.status is Status.PENDING and v.rho_lo == -math.inf and v.rho_hi == 1.0
    v = m.update({"x": -0.5})
    assert v.status is Status.VIOLATED and v.rho_hi == -0.5 and v.step == 2
    m = Monitor(parse("F[0,10](x > 2)"))
    m.update({"x": 0.0})
    v = m.update({"x": 2.5})
    assert v.status is Status.SATISFIED and v.rho_lo == 0.5 and not v.final


def test_threshold():
    m = Monitor(parse("G[0,5](x > 0)"), threshold=0.2)
    assert m.update({"x": 0.5}).status is Status.PENDING
    assert m.update({"x": 0.1}).status is Status.VIOLATED
    m = Monitor(parse("F[0,5](x > 0)"), threshold=0.2)
    assert m.update({"x": 0.1}).status is Status.PENDING
    assert m.update({"x": 0.3}).status is Status.SATISFIED


def test_samples_after_the_horizon_change_nothing():
    m = Monitor(parse("G[0,2](x > 0)"))
    for value in (1.0, 2.0, 3.0):
        v = m.update({"x": value})
    assert v.final and v.rho_lo == 1.0
    v = m.update({"x": -100.0})
    assert v.rho_lo == v.rho_hi == 1.0 and v.step == 3 and m.steps_seen == 4


def test_memory_is_bounded_by_the_horizon():
    phi = parse("G[0,20]((x > 0) -> F[0,5](y > 0)) & ((x > 0) U[0,7] (y > 1))")
    m, s = Monitor(phi), SignalMonitor(phi)
    rng = np.random.default_rng(0)
    for _ in range(500):
        sample = {"x": float(rng.standard_normal()), "y": float(rng.standard_normal())}
        m.update(sample)
        s.update(sample)
    assert len(s._recent) == s.delay
    for node in m._anchor.nodes:  # each subformula keeps at most the steps it is needed at
        assert len(node.fin) <= node.f - node.s + 1 <= horizon(phi) + 1
        assert len(node.idx) <= horizon(phi) + 1 and not node.cache


def test_true_only_formula():
    s = SignalMonitor(parse("F[2,3] true"))
    outs = [s.update({}) for _ in range(5)]
    assert outs == [None, None, None, math.inf, math.inf]
    np.testing.assert_array_equal(s.finish(), [math.inf, -math.inf, -math.inf])


def test_rtamt_pastify_regression():
    # rtamt's online monitor disagrees with its own offline result on this formula
    phi = parse("(x >= 0) | F[0,1](y >= 0)")
    trace = {"x": np.array([-1.0, -2.0, 0.5, -1.0]), "y": np.array([-3.0, -0.5, -4.0, 2.0])}
    s = SignalMonitor(phi)
    out = [s.update({"x": a, "y": b}) for a, b in zip(trace["x"], trace["y"])]
    np.testing.assert_array_equal(out[1:] + list(s.finish()), robustness_signal(phi, trace))


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_sample_errors(cls):
    m = cls(parse("G[0,3](x - y > 0)"))
    with pytest.raises(UnknownSignalError, match=r"lacks signal 'y'; the formula reads 'x', 'y'"):
        m.update({"x": 1.0})
    with pytest.raises(TraceError, match=r"'x' has a non-finite sample \(nan\)"):
        m.update({"x": float("nan"), "y": 0.0})
    with pytest.raises(TraceError, match="must be a number, got str"):
        m.update({"x": "a", "y": 0.0})
    with pytest.raises(TraceError, match="must be a mapping"):
        m.update([1.0, 2.0])


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_unbounded_formulas_are_rejected(cls):
    with pytest.raises(MonitorError, match="needs a bounded formula.*G\\[0,100\\] instead of G"):
        cls(parse("G(x > 0)"))


def test_finished_signal_monitor_refuses_samples():
    s = SignalMonitor(parse("F[0,2](x > 0)"))
    s.update({"x": 1.0})
    s.finish()
    with pytest.raises(MonitorError, match="has finished"):
        s.update({"x": 1.0})
