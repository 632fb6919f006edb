"""Regression tests for inputs that escaped as foreign errors or wrong values (issue 17).

Each test is named after what broke.
"""

import math

import numpy as np
import pytest
import torch

from stepstl.errors import FormulaError, MonitorError, StlSyntaxError, TraceError
from stepstl.stl import Eventually, horizon, parse
from stepstl.stl.monitor import MAX_HORIZON, Monitor, SignalMonitor
from stepstl.stl.parser import MAX_NESTING
from stepstl.stl.robustness import robustness, robustness_signal
from stepstl.stl import smooth
from stepstl.stl.smooth import MAX_BETA, smooth_robustness, smooth_robustness_signal


# --- parser ---------------------------------------------------------------------------------


def test_nesting_500_deep_raised_recursion_error():
    with pytest.raises(StlSyntaxError, match=f"more than {MAX_NESTING} deep") as info:
        parse("!" * 500 + "(x > 0)")
    assert info.value.column == MAX_NESTING + 1
    with pytest.raises(StlSyntaxError, match="deep"):
        parse("(" * 300 + "x > 0" + " & y > 0)" * 300)


def test_nesting_at_the_limit_still_parses_prints_and_evaluates():
    phi = parse("!" * MAX_NESTING + "(x > 0)")
    assert parse(str(phi)) == phi
    assert robustness(phi, {"x": np.array([0.5])}) == 0.5  # an even number of negations
    phi = parse("F[0,1]" * MAX_NESTING + "(x > 0)")
    assert horizon(phi) == MAX_NESTING
    assert robustness(phi, {"x": np.arange(3.0)}) == 2.0


def test_bound_overflowing_with_dt_raised_visit_error():
    with pytest.raises(StlSyntaxError, match="inf steps of dt = 0.1 s") as info:
        parse("F[0,1e308](x > 0)", dt=0.1)
    assert (info.value.line, info.value.column) == (1, 2)


def test_threshold_1e400_raised_formula_error_without_position():
    with pytest.raises(StlSyntaxError, match="'1e400' is too large") as info:
        parse("x > 1e400")
    assert info.value.column == 5
    with pytest.raises(StlSyntaxError, match="too large"):
        parse("1e400*x > 0")


def test_interval_end_1e400_silently_became_inf():
    with pytest.raises(StlSyntaxError, match="(?s)'1e400' is too large.*'inf'") as info:
        parse("F[0,1e400](x > 0)")
    assert info.value.column == 5
    assert parse("F[0,inf](x > 0)") == Eventually(parse("x > 0"))


def test_coefficients_overflowing_when_combined_raised_formula_error_without_position():
    with pytest.raises(StlSyntaxError, match="coefficient of 'x' must be finite") as info:
        parse("1e308*x + 1e308*x > 0")
    assert info.value.column == 19
    with pytest.raises(StlSyntaxError, match="threshold must be finite"):
        parse("x + 1e308 + 1e308 > 0")
    with pytest.raises(StlSyntaxError, match="overflows"):
        parse("x / 1e-320 > 0")


# --- monitors -------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_huge_finite_horizon_failed_inside_numpy(cls):
    with pytest.raises(MonitorError, match=r"horizon is 5e\+09 steps, above max_horizon"):
        cls(parse("F[0,5](x > 0)", dt=1e-9))
    with pytest.raises(MonitorError, match=r"horizon is 1e\+23 steps"):
        cls(parse("F[0,1e23](x > 0)"))
    with pytest.raises(MonitorError, match="max_horizon must be"):
        cls(parse("F[0,5](x > 0)"), max_horizon=-1)
    # a caller with the memory may raise the limit
    assert cls(parse(f"F[0,{MAX_HORIZON + 1}](x > 0)"), max_horizon=MAX_HORIZON + 1)


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_signal_monitor_array_sample_raised_index_error(cls):
    m = cls(parse("F[0,2](x > 0)"))
    with pytest.raises(TraceError, match=r"must be a mapping.*dict\(zip\(names, row\)\)"):
        m.update(np.array([0.5]))


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
@pytest.mark.parametrize(
    "value, message",
    [
        pytest.param(10**400, "beyond the float64 range.*401 digits", id="int-1e400"),
        (1 + 2j, "must be a number, got complex.*take .real"),
        (np.complex128(1 + 2j), "must be a number, got complex128"),
        (np.datetime64("2020-01-01"), "must be a number, got datetime64"),
        ("1.5", "must be a number, got str"),
        (math.inf, "non-finite sample"),
    ],
)
def test_samples_that_were_converted_silently_or_overflowed(cls, value, message):
    m = cls(parse("F[0,2](x > 0)"))
    with pytest.raises(TraceError, match=message):
        m.update({"x": value})


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_monitors_accept_the_same_number_types(cls):
    m = cls(parse("F[0,1](x > 0)"))
    for value in (1, True, np.float32(0.5), np.int64(2), np.bool_(False), 0.25):
        m.update({"x": value})


@pytest.mark.parametrize("cls", [Monitor, SignalMonitor])
def test_nan_from_finite_samples_was_silent_in_monitors(cls):
    m = cls(parse("F[0,2](2*x + 2*y > 0)"))
    with pytest.raises(TraceError, match="NaN at step 0 although every sample is finite"):
        m.update({"x": 1e308, "y": -1e308})


# --- offline robustness ----------------------------------------------------------------------


def test_nan_from_finite_samples_was_silent_offline():
    phi = parse("2*x + 2*y > 0")
    trace = {"x": np.array([1.0, 1e308]), "y": np.array([1.0, -1e308])}
    with pytest.raises(TraceError, match=r"NaN at index 1 although every sample is finite"):
        robustness_signal(phi, trace)
    with pytest.raises(TraceError, match="NaN at step 1 of the window"):
        robustness(parse("F[0,1](2*x + 2*y > 0)"), trace, 0)


@pytest.mark.parametrize(
    "samples, message",
    [
        pytest.param([10**400, 1], "integer sample beyond the float64 range", id="int-1e400"),
        (np.array([1 + 2j, 0j]), "got complex samples"),
        ([1 + 2j, 0], "got complex samples"),
        (np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[D]"), "got datetime64"),
        (np.array([1, 2], dtype="timedelta64[s]"), "got timedelta64"),
    ],
)
def test_trace_values_converted_silently_or_overflowing(samples, message):
    with pytest.raises(TraceError, match=message):
        robustness(parse("x > 0"), {"x": samples})


# --- smooth robustness ------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["softmax", "logsumexp"])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_sentinel_won_over_large_beta_times_rho_at_the_trace_end(method, dtype):
    # beta * |rho| >= 1e30 made the -1e30 padding the window maximum: NaN / -inf at the end
    x = torch.full((600,), -1e29, dtype=torch.float64)
    x[::7] = -2e29
    x = x.to(dtype).requires_grad_()
    out = smooth_robustness_signal(parse("F[0,5](x > 0)"), {"x": x}, beta=100.0, method=method)
    assert torch.isfinite(out).all()
    assert torch.allclose(out[-3:].double(), torch.tensor([-1e29] * 3, dtype=torch.float64),
                          rtol=1e-6)
    out.sum().backward()
    assert torch.isfinite(x.grad).all()


@pytest.mark.parametrize("beta", [1e308, MAX_BETA * 10, 1e-9])
def test_beta_up_to_1e308_was_accepted(beta):
    with pytest.raises(FormulaError, match=r"beta must be a positive finite number in \["):
        smooth_robustness(parse("F[0,3](x > 0)"), {"x": torch.zeros(4)}, beta=beta)


@pytest.mark.parametrize(
    "value, message",
    [
        (["a", "b"], "must hold real numbers"),
        ([[1.0, 2.0], [3.0]], "must hold real numbers"),
        pytest.param([10**400], "must hold real numbers", id="int-1e400"),
        (torch.tensor([1 + 2j]), "complex tensor"),
        (np.array(["2020-01-01"], dtype="datetime64[D]"), "dtype datetime64"),
    ],
)
def test_non_numeric_lists_leaked_torch_errors(value, message):
    with pytest.raises(TraceError, match=message):
        smooth_robustness_signal(parse("x > 0"), {"x": value})


def test_nan_from_finite_samples_was_silent_in_smooth_robustness():
    x = torch.tensor([1e308, 1.0], dtype=torch.float64)
    with pytest.raises(TraceError, match="NaN although every sample is finite"):
        smooth_robustness_signal(parse("2*x + 2*y > 0"), {"x": x, "y": -x})


def test_thread_policy_is_a_setting():
    before = torch.get_num_threads()
    try:
        smooth_robustness(parse("x > 0"), {"x": torch.zeros(3)}, threads=1)
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        smooth_robustness(parse("x > 0"), {"x": torch.zeros(3)}, threads=None)
        assert torch.get_num_threads() == 2
        with pytest.raises(FormulaError, match="threads must be a positive int"):
            smooth_robustness(parse("x > 0"), {"x": torch.zeros(3)}, threads=0)
        # the module setting is read at call time
        saved = smooth.THREADS_DEFAULT
        smooth.THREADS_DEFAULT = None
        try:
            smooth_robustness(parse("x > 0"), {"x": torch.zeros(3)})
            assert torch.get_num_threads() == 2
        finally:
            smooth.THREADS_DEFAULT = saved
        smooth_robustness(parse("x > 0"), {"x": torch.zeros(3)})
        assert torch.get_num_threads() == smooth.THREADS_DEFAULT
    finally:
        torch.set_num_threads(before)
