import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import stepstl.stl.smooth as smooth
from stepstl.errors import FormulaError, TraceError, UnknownSignalError
from stepstl.stl import parse
from stepstl.stl.robustness import robustness_signal
from stepstl.stl.smooth import smooth_robustness, smooth_robustness_signal
from tests.stl.strategies import formulas, traces


@pytest.fixture(autouse=True, scope="module", params=["band", "doubling"])
def window_path(request):
    """Run every test twice: windows as banded matrix products, and by doubling."""
    saved = smooth._BAND_MAX_STEPS
    smooth._BAND_MAX_STEPS = saved if request.param == "band" else 0
    yield request.param
    smooth._BAND_MAX_STEPS = saved


def as_tensors(trace):
    return {k: torch.tensor(v, dtype=torch.float64) for k, v in trace.items()}


def smooth_error(phi, trace, beta, method):
    exact = robustness_signal(phi, trace)
    approx = smooth_robustness_signal(phi, as_tensors(trace), beta=beta, method=method).numpy()
    finite = np.isfinite(exact)
    # identities are exact: no sentinel leaks out where a window is empty
    np.testing.assert_array_equal(approx[~finite], exact[~finite])
    assert np.isfinite(approx[finite]).all()
    return np.abs(approx[finite] - exact[finite]).max(initial=0.0)


@pytest.mark.parametrize("method", smooth.METHODS)
@given(phi=formulas(depth=3), trace=traces(max_len=15))
def test_converges_to_exact_robustness(method, phi, trace):
    errors = [smooth_error(phi, trace, beta, method) for beta in (1.0, 30.0, 3000.0)]
    assert errors[2] <= errors[0] + 1e-12
    assert errors[2] < 0.05


@pytest.mark.parametrize("method", smooth.METHODS)
def test_error_shrinks_with_beta(method):
    rng = np.random.default_rng(0)
    trace = {"x": rng.standard_normal(60), "y": rng.standard_normal(60)}
    phi = parse("G[0,20]((x > -1) -> F[0,10](y > 0)) & ((x > 0) U[2,8] (y > 0.5))")
    errors = [smooth_error(phi, trace, beta, method) for beta in (1, 10, 100, 1000)]
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 0.02


def test_softmax_mean_is_the_seeds_formula():
    x = torch.tensor([0.3, -1.0, 2.0, 0.5], dtype=torch.float64)
    beta = 2.0
    expected = (x * torch.exp(beta * x)).sum() / torch.exp(beta * x).sum()
    got = smooth_robustness(parse("F[0,3](x > 0)"), {"x": x}, beta=beta)
    assert torch.allclose(got, expected)
    lse = torch.logsumexp(beta * x, 0) / beta
    got = smooth_robustness(parse("F[0,3](x > 0)"), {"x": x}, beta=beta, method="logsumexp")
    assert torch.allclose(got, lse)
    # min(x) = -max(-x)
    got = smooth_robustness(parse("G[0,3](x > 0)"), {"x": x}, beta=beta)
    assert torch.allclose(got, (x * torch.exp(-beta * x)).sum() / torch.exp(-beta * x).sum())


@pytest.mark.parametrize("method", smooth.METHODS)
@pytest.mark.parametrize(
    "text",
    [
        "G[0,100]((x > -1) -> F[0,20](y > 0))",
        "(x > 0) U[1,5] (y > 0.2)",
        "G[0,3](x - 2*y >= 0.1) | F[2,6](y < 0.3) & !(x > 1)",
    ],
)
def test_gradients_match_finite_differences(method, text):
    phi = parse(text)
    gen = torch.Generator().manual_seed(3)
    x = torch.randn(2, 24, dtype=torch.float64, generator=gen, requires_grad=True)
    y = torch.randn(2, 24, dtype=torch.float64, generator=gen, requires_grad=True)

    def f(a, b):
        return smooth_robustness(phi, {"x": a, "y": b}, beta=3.0, method=method)

    assert torch.autograd.gradcheck(f, (x, y), eps=1e-6, atol=1e-6)


def test_no_nan_gradients_when_windows_pass_the_end():
    phi = parse("G[0,10](F[5,30](x > 0) | true) & F[20,40](y > 0)")
    x = torch.randn(3, 16, requires_grad=True)
    y = torch.randn(3, 16, requires_grad=True)
    rho = smooth_robustness_signal(phi, {"x": x, "y": y}, beta=5.0)
    assert torch.isneginf(rho).all()  # F[20,40] is empty on 16 samples: the exact identity
    rho2 = smooth_robustness(parse("G[0,10](F[5,30](x > 0))"), {"x": x}, beta=5.0)
    assert torch.isfinite(rho2).all()
    rho2.sum().backward()
    assert torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0


@given(formulas(depth=2), traces(min_len=2, max_len=12))
def test_fast_path_equals_general_path(phi, trace):
    x = torch.tensor(trace["x"], dtype=torch.float64)
    for lo, hi in ((0, 3), (1, 1), (2, 30)):
        fast = smooth._window_max(x, lo, hi, 4.0, "softmax")
        length = int(min(hi, x.shape[-1] - 1) - lo + 1) if lo < x.shape[-1] else 0
        if length:
            general = smooth._window_max_general(x, length, 4.0, "softmax")[lo:]
            assert torch.allclose(fast[: x.shape[-1] - lo], general, rtol=1e-12, atol=1e-12)


def test_batched_and_unbatched_agree():
    gen = torch.Generator().manual_seed(0)
    x, y = torch.randn(5, 40, generator=gen), torch.randn(5, 40, generator=gen)
    phi = parse("G[0,10]((x > 0) -> F[0,5](y > 0))")
    batch = smooth_robustness(phi, {"x": x, "y": y}, beta=8.0, t=2)
    assert batch.shape == (5,)
    for b in range(5):
        single = smooth_robustness(phi, {"x": x[b], "y": y[b]}, beta=8.0, t=2)
        assert torch.allclose(batch[b], single, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"beta": 0.0}, FormulaError, "beta must be a positive finite number"),
        ({"beta": math.inf}, FormulaError, "beta must be a positive finite number"),
        ({"method": "max"}, FormulaError, "method must be one of softmax, logsumexp"),
        ({"t": 9}, TraceError, "t must be an integer step in 0..3"),
    ],
)
def test_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        smooth_robustness(parse("x > 0"), {"x": torch.zeros(4)}, **kwargs)


@pytest.mark.parametrize(
    "trace, error, message",
    [
        ({"y": torch.zeros(3)}, UnknownSignalError, "available: 'y'"),
        ({"x": torch.zeros(3), "z": torch.zeros(2)}, TraceError, "different shapes"),
        ({"x": torch.tensor([0.0, float("nan")])}, TraceError, "NaN or infinite"),
        ({"x": torch.zeros(0)}, TraceError, "the trace is empty"),
        ({"x": torch.tensor(1.0)}, TraceError, "single number"),
        ([torch.zeros(3)], TraceError, "needs a mapping"),
    ],
)
def test_bad_traces(trace, error, message):
    phi = parse("x > 0 & z < 1") if "z" in trace else parse("x > 0")
    with pytest.raises(error, match=message):
        smooth_robustness_signal(phi, trace)


def test_accepts_numpy_and_keeps_float32():
    out = smooth_robustness_signal(parse("F[0,2](x > 0)"), {"x": np.array([0.0, 1.0, 2.0])})
    assert out.dtype == torch.float64
    out = smooth_robustness_signal(parse("F[0,2](x > 0)"), {"x": torch.zeros(3)})
    assert out.dtype == torch.float32


@given(st.floats(0.5, 50.0))
def test_softmax_stays_between_mean_and_max(beta):
    x = torch.tensor([0.1, -2.0, 1.5, 0.7], dtype=torch.float64)
    v = float(smooth_robustness(parse("F[0,3](x > 0)"), {"x": x}, beta=beta))
    assert float(x.mean()) - 1e-12 <= v <= float(x.max()) + 1e-12


def test_band_path_falls_back_to_doubling_when_window_sums_underflow():
    # one window's values lie 1000 below the row's max: exp(beta * -1000) underflows
    x = torch.tensor([[0.0, 0.1, -1000.0, -1000.2, -999.9, -1000.0]], dtype=torch.float64,
                     requires_grad=True)
    phi = parse("G[0,1](x > 0)")
    got = smooth_robustness_signal(phi, {"x": x}, beta=10.0)
    saved = smooth._BAND_MAX_STEPS
    smooth._BAND_MAX_STEPS = 0
    try:
        expected = smooth_robustness_signal(phi, {"x": x}, beta=10.0)
    finally:
        smooth._BAND_MAX_STEPS = saved
    assert torch.isfinite(got).all()
    assert torch.allclose(got, expected, rtol=1e-12, atol=1e-12)
    got.sum().backward()
    assert torch.isfinite(x.grad).all()
