r"""Smooth, differentiable robustness in torch, batched over traces.

The exact semantics of :mod:`stepstl.stl.robustness` with every max / min replaced by a smooth
surrogate of sharpness ``beta`` > 0:

* ``method="softmax"`` (the seed's): smax(x) = sum_i x_i exp(beta x_i) / sum_i exp(beta x_i),
  a softmax-weighted mean, always between the mean and the max;
* ``method="logsumexp"``: smax(x) = log(sum_i exp(beta x_i)) / beta, an upper bound of the max
  by at most log(n) / beta;

and smin(x) = -smax(-x) in both. Both converge to the exact robustness as ``beta`` grows.

Finite traces follow the exact convention: windows are cut at the last sample, and a window or
operand list whose values are all identities gives the identity itself (+inf for G, -inf for
F) -- no -1e9 sentinels. Infinite operands are exact: a +inf operand makes smax +inf, -inf
operands are ignored. Gradients are finite wherever the value is.

Windows of w samples are reduced in O(T log w) whole-tensor operations: a window's summary
(max m, sum of exp(beta (x - m)), sum of x exp(beta (x - m))) merges with the next one's like an
online softmax, so windows are assembled from power-of-two segments.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from stepstl.errors import FormulaError, TraceError, UnknownSignalError, one_of, require_package
from stepstl.stl.ast import (
    Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until,
)

torch = require_package("torch", extra="torch", purpose="smooth robustness")
Tensor = torch.Tensor

METHODS = ("softmax", "logsumexp")

#: Accepted sharpness range. Below MIN_BETA the smooth max of any window is its mean to float
#: precision; above MAX_BETA it is the exact max to float precision (and beta * x overflows
#: sooner).
MIN_BETA = 1e-6
MAX_BETA = 1e12

#: Thread policy: smooth robustness sets torch's intra-op thread count to this many threads
#: (process-wide, so that the backward pass, which runs after the call, uses it too). One
#: thread measured best for the batches MPC evaluates (B up to ~1e3 rollouts, T ~ 1e2 steps)
#: on the project's 2-core machines, loaded or not: the per-op work is too small to amortize
#: torch's thread hand-offs, and under load a second thread waits for a busy core (see
#: bench/README.md, STL section). Pass ``threads=None`` to leave torch's setting alone, or a
#: larger number for large batches on an idle many-core machine.
THREADS_DEFAULT: int | None = 1


def apply_thread_policy(threads: int | None | str = "default") -> None:
    """Set torch's intra-op thread count to ``threads`` (no-op for None or when already set);
    ``"default"`` means :data:`THREADS_DEFAULT`, read at call time so that it is a setting."""
    if threads == "default":
        threads = THREADS_DEFAULT
    if threads is None:
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise FormulaError(f"threads must be a positive int or None, got {threads!r}")
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


@dataclass(frozen=True)
class _Seg:
    """Summary of a set of values for the smooth max.

    m: max of the finite values (0 where there are none); s0 = sum exp(beta (x - m));
    s1 = sum x exp(beta (x - m)); empty: no finite value; pinf: some value is +inf.
    """

    m: Tensor
    s0: Tensor
    s1: Tensor
    empty: Tensor
    pinf: Tensor


def _leaf(x: Tensor, beta: float) -> _Seg:
    finite = torch.isfinite(x)
    xs = torch.where(finite, x, torch.zeros((), dtype=x.dtype))
    m = xs.detach()
    # exp(beta (x - m)) is 1 in value but carries the gradient beta (m is a constant shift)
    w = torch.exp(beta * (xs - m)) * finite.to(x.dtype)
    return _Seg(m, w, xs * w, ~finite, x == math.inf)


def _merge(a: _Seg, b: _Seg, beta: float) -> _Seg:
    m = torch.where(a.empty, b.m, torch.where(b.empty, a.m, torch.maximum(a.m, b.m)))
    zero = torch.zeros((), dtype=m.dtype)
    ca = torch.where(a.empty, zero, torch.exp(beta * torch.where(a.empty, zero, a.m - m)))
    cb = torch.where(b.empty, zero, torch.exp(beta * torch.where(b.empty, zero, b.m - m)))
    return _Seg(m, ca * a.s0 + cb * b.s0, ca * a.s1 + cb * b.s1, a.empty & b.empty, a.pinf | b.pinf)


def _value(seg: _Seg, beta: float, method: str) -> Tensor:
    s0 = torch.where(seg.empty, torch.ones((), dtype=seg.s0.dtype), seg.s0)
    if method == "softmax":
        val = seg.s1 / s0
    else:
        val = seg.m + torch.log(s0) / beta
    inf = torch.full((), math.inf, dtype=val.dtype)
    return torch.where(seg.pinf, inf, torch.where(seg.empty, -inf, val))


def _shift(seg: _Seg, k: int) -> _Seg:
    """Segment summaries starting k samples later; past the end they are empty."""
    n = seg.m.shape[-1]
    k = min(k, n)

    def sh(x: Tensor, fill: bool | float) -> Tensor:
        pad = torch.full(x.shape[:-1] + (k,), fill, dtype=x.dtype)
        return torch.cat([x[..., k:], pad], dim=-1)

    return _Seg(sh(seg.m, 0.0), sh(seg.s0, 0.0), sh(seg.s1, 0.0), sh(seg.empty, True),
                sh(seg.pinf, False))


def _empty(dtype: torch.dtype) -> float:
    """Internal stand-in for "no value" in the fast path: finite so that differences of maxima
    stay finite (exp of a non-positive number), never returned to the caller. It must lie
    below every beta * x, which :func:`_fits` guarantees: half the dtype's largest magnitude,
    while beta * |x| stays under its square root."""
    return -torch.finfo(dtype).max / 2


def _all_finite(x: Tensor) -> bool:
    # x * 0 is NaN exactly where x is +-inf or NaN; one fused reduction, no mask tensor
    return bool(torch.sum(x * 0) == 0)


def _fits(x: Tensor, beta: float) -> bool:
    """x is finite and beta * |x| is far enough from overflow for the fast path's sentinel."""
    if not x.numel():
        return True
    top = float(torch.amax(torch.abs(x.detach())))
    return math.isfinite(top) and beta * top <= math.sqrt(torch.finfo(x.dtype).max) / 4


def _window_max(x: Tensor, lo: int, hi: float, beta: float, method: str) -> Tensor:
    """out[..., t] = smax of x[..., t+lo .. t+hi] cut at the end; -inf for an empty window."""
    n = x.shape[-1]
    if lo >= n:
        return torch.full_like(x, -math.inf)
    length = int(min(hi, n - 1) - lo + 1)
    if _fits(x, beta):
        out = _window_max_finite(x, length, beta, method)[..., lo:n]
    else:
        out = _window_max_general(x, length, beta, method)[..., lo:n]
    if lo:
        out = torch.cat([out, torch.full(x.shape[:-1] + (lo,), -math.inf, dtype=x.dtype)], -1)
    return out


def _forward_windows(m: Tensor, sums: Tensor, length: int, largest: bool) -> tuple:
    """Merge per-sample summaries over forward windows [s, s+length-1], positions 0..n-1.

    A summary ``(m, sums)`` stands for the sums scaled by exp(m) (``largest``) or exp(-m)
    (otherwise); ``sums`` stacks several sums on a leading axis, shape ``(k, ..., n)``.
    Merging two takes the extremum M of m and rescales each side by exp(-|m - M|) <= 1, so
    nothing overflows. The inputs carry ``length - 1`` padding entries at the end; arrays shrink
    instead of being shifted, so a summary of 2^k samples exists at every position whose
    segment fits.
    """
    n = m.shape[-1] - (length - 1)
    level = (m, sums)
    acc = None
    covered, span = 0, 1
    remaining = length
    while True:
        if remaining & 1:
            if acc is None:
                acc = level
            else:
                size = min(acc[0].shape[-1], level[0].shape[-1] - covered)
                acc = _merge_summaries(
                    acc[0][..., :size], acc[1][..., :size],
                    level[0][..., covered : covered + size], level[1][..., covered : covered + size],
                    largest,
                )
            covered += span
        remaining >>= 1
        if not remaining:
            break
        size = level[0].shape[-1] - span
        level = _merge_summaries(
            level[0][..., :size], level[1][..., :size], level[0][..., span:], level[1][..., span:],
            largest,
        )
        span *= 2
    return acc[0][..., :n], acc[1][..., :n]


def _merge_summaries(ma: Tensor, sa: Tensor, mb: Tensor, sb: Tensor, largest: bool) -> tuple:
    # with d = ma - mb: max(ma, mb) - ma = -min(d, 0) and max - mb = max(d, 0); for the min the
    # two factors swap
    d = ma - mb
    near = torch.exp(torch.clamp_max(d, 0.0))
    far = torch.exp(torch.clamp_min(d, 0.0).neg_())
    if largest:
        return torch.maximum(ma, mb), near * sa + far * sb
    return torch.minimum(ma, mb), far * sa + near * sb


def _padded(x: Tensor, pad: int, fill: float) -> Tensor:
    if not pad:
        return x
    return torch.cat([x, torch.full(x.shape[:-1] + (pad,), fill, dtype=x.dtype)], -1)


# Traces of up to this many steps reduce every window at once with a banded matrix product.
_BAND_MAX_STEPS = 512
# ... as long as no window's sum of exp(u - row max) falls below this (else: doubling).
_BAND_MIN_SUM = 1e-120


@lru_cache(maxsize=32)
def _band(n: int, length: int) -> Tensor:
    """(n, n) float64 matrix with band[j, s] = 1 where sample j lies in window [s, s+length-1]."""
    j = torch.arange(n).unsqueeze(1)
    s = torch.arange(n).unsqueeze(0)
    return ((j >= s) & (j <= s + length - 1)).to(torch.float64)


class _WindowMax(torch.autograd.Function):
    """Smooth max over forward windows of finite samples, with an analytic backward pass.

    Forward: u = beta x; for a window W_s, L_s = log sum_W exp(u) (the log partition) and
    V_s = sum_W x exp(u - L_s) (softmax) or V_s = L_s / beta (log-sum-exp).
    Backward: with p_si = exp(u_i - L_s), dV_s/dx_i = p_si (1 + beta (x_i - V_s)) (softmax)
    or p_si (log-sum-exp).

    Two ways to form the window sums, same values:

    * band (short traces): in float64, w = exp(u - max of the row) and every window sum at
      once as ``w @ band``; the backward pass sums over the windows holding i as
      ``(g / s0) @ band.T``. Taken when no window sum underflows below ``_BAND_MIN_SUM``.
    * doubling (otherwise): window summaries merged from power-of-two segments, each rescaled
      by its own maximum; the backward sums are forward windows of the reversed sequence with
      the minimum of L as the shift, so exp(u_i - min L) <= 1 too.
    """

    @staticmethod
    def forward(ctx, x: Tensor, length: int, beta: float, method: str) -> Tensor:
        ctx.length, ctx.beta, ctx.method = length, beta, method
        n = x.shape[-1]
        if n <= _BAND_MAX_STEPS:
            x64 = x.reshape(-1, n).to(torch.float64)
            u = x64 * beta
            w = torch.exp(u - u.amax(-1, keepdim=True))
            band = _band(n, length)
            if method == "softmax":
                s0, s1 = torch.cat([w, x64 * w]).matmul(band).chunk(2)
            else:
                s0 = w.matmul(band)
            if float(s0.min()) >= _BAND_MIN_SUM:
                value = s1 / s0 if method == "softmax" else (
                    u.amax(-1, keepdim=True) + torch.log(s0)) / beta
                ctx.band = True
                ctx.save_for_backward(u, w, s0, value)
                return value.to(x.dtype).reshape(x.shape)
        ctx.band = False
        pad = length - 1
        u = _padded(x * beta, pad, _empty(x.dtype))
        valid = _padded(torch.ones(n, dtype=x.dtype), pad, 0.0).expand_as(u)
        if method == "softmax":
            sums = torch.stack([valid, _padded(x, pad, 0.0) * valid])
        else:
            sums = valid.unsqueeze(0)
        m, (s0, *s1) = _forward_windows(u, sums, length, largest=True)
        log_z = m + torch.log(s0)
        value = s1[0] / s0 if method == "softmax" else log_z / beta
        ctx.save_for_backward(x, value, log_z)
        return value

    @staticmethod
    def backward(ctx, grad: Tensor):
        length, beta = ctx.length, ctx.beta
        if ctx.band:
            u, w, s0, value = ctx.saved_tensors
            g = grad.reshape(s0.shape).to(torch.float64) / s0
            band_t = _band(s0.shape[-1], length).T
            if ctx.method == "softmax":
                a, b = torch.cat([g, g * value]).matmul(band_t).chunk(2)
                out = w * ((1 + u) * a - beta * b)
            else:
                out = w * g.matmul(band_t)
            return out.to(grad.dtype).reshape(grad.shape), None, None, None
        x, value, log_z = ctx.saved_tensors
        pad = length - 1
        c = _padded(log_z.flip(-1), pad, -_empty(log_z.dtype))
        ga = _padded(grad.flip(-1), pad, 0.0)
        u = x * beta
        if ctx.method == "softmax":
            gb = _padded((grad * value).flip(-1), pad, 0.0)
            cmin, (sa, sb) = _forward_windows(c, torch.stack([ga, gb]), length, largest=False)
            out = torch.exp(u - cmin.flip(-1)) * ((1 + u) * sa.flip(-1) - beta * sb.flip(-1))
        else:
            cmin, (sa,) = _forward_windows(c, ga.unsqueeze(0), length, largest=False)
            out = torch.exp(u - cmin.flip(-1)) * sa.flip(-1)
        return out, None, None, None


def _window_max_finite(x: Tensor, length: int, beta: float, method: str) -> Tensor:
    """Smooth max of x[..., s .. s+length-1] cut at the end, for finite x; positions 0..n-1."""
    return _WindowMax.apply(x, length, beta, method)


def _window_max_general(x: Tensor, length: int, beta: float, method: str) -> Tensor:
    """Forward windows for x with infinite entries: +inf wins, -inf is ignored."""
    level, span = _leaf(x, beta), 1
    acc: _Seg | None = None
    covered = 0
    while True:
        if length & 1:
            acc = level if acc is None else _merge(acc, _shift(level, covered), beta)
            covered += span
        length >>= 1
        if not length:
            break
        level = _merge(level, _shift(level, span), beta)
        span *= 2
    assert acc is not None
    return _value(acc, beta, method)


def _window_min(x: Tensor, lo: int, hi: float, beta: float, method: str) -> Tensor:
    return -_window_max(-x, lo, hi, beta, method)


def _list_max(xs: list[Tensor], beta: float, method: str) -> Tensor:
    if all(_fits(x, beta) for x in xs):
        # same summaries as the windows: m is a detached constant shift, w carries the gradient
        ms = [x.detach() for x in xs]
        m = ms[0]
        for other in ms[1:]:
            m = torch.maximum(m, other)
        ws = [torch.exp(beta * (x - m)) for x in xs]
        s0 = sum(ws[1:], ws[0])
        if method == "softmax":
            return sum((x * w for x, w in zip(xs[1:], ws[1:])), xs[0] * ws[0]) / s0
        return m + torch.log(s0) / beta
    seg = _leaf(xs[0], beta)
    for x in xs[1:]:
        seg = _merge(seg, _leaf(x, beta), beta)
    return _value(seg, beta, method)


def _list_min(xs: list[Tensor], beta: float, method: str) -> Tensor:
    return -_list_max([-x for x in xs], beta, method)


def _until(phi: Tensor, psi: Tensor, lo: int, hi: float, beta: float, method: str) -> Tensor:
    """smax over k in [lo, hi] of smin(psi(t+k), smin of phi[t..t+k]), cut at the end."""
    n = phi.shape[-1]
    if lo >= n:
        return torch.full_like(phi, -math.inf)
    last = int(min(hi, n - 1))
    terms = []
    for k in range(lo, last + 1):
        left = _window_min(phi, 0, k, beta, method)
        right = torch.cat(
            [psi[..., k:], torch.full(psi.shape[:-1] + (k,), -math.inf, dtype=psi.dtype)], dim=-1
        )
        terms.append(_list_min([right, left], beta, method))
    return terms[0] if len(terms) == 1 else _list_max(terms, beta, method)


def _as_tensor(value: Any, name: str) -> Tensor:
    """A signal as a real floating tensor; complex, datetime, text and other objects refused."""
    if isinstance(value, Tensor):
        x = value
    else:
        kind = getattr(getattr(value, "dtype", None), "kind", None)
        if kind is not None and kind not in "biuf":
            x = None
        else:
            try:
                x = torch.as_tensor(value, dtype=torch.float64)
            except (TypeError, ValueError, OverflowError, RuntimeError) as exc:
                raise TraceError(
                    f"signal {name!r} must hold real numbers (a tensor, array or nested list of "
                    f"floats), got {type(value).__name__}: {exc}"
                ) from None
        if x is None:
            raise TraceError(
                f"signal {name!r} must hold real numbers, got an array of dtype {value.dtype}; "
                "convert it explicitly first"
            )
    if x.is_complex():
        raise TraceError(
            f"signal {name!r} is a complex tensor; smooth robustness needs real signals (take "
            ".real explicitly)"
        )
    if not x.is_floating_point():
        x = x.to(torch.get_default_dtype())
    return x


def _tensors(phi: Formula, trace: Any) -> tuple[dict[str, Tensor], tuple[int, ...]]:
    if not isinstance(trace, Mapping):
        raise TraceError(
            "smooth robustness needs a mapping from signal name to a tensor of shape (B, T) or "
            f"(T,); got {type(trace).__name__}"
        )
    names = sorted(phi.signals())
    missing = [n for n in names if n not in trace]
    if missing:
        raise UnknownSignalError(
            f"the formula reads signal(s) {one_of(missing)} that the trace does not have; "
            f"available: {one_of(map(str, trace.keys()))}"
        )
    out: dict[str, Tensor] = {}
    shape: tuple[int, ...] | None = None
    for name in names or list(trace)[:1]:
        x = _as_tensor(trace[name], name)
        if x.ndim == 0:
            raise TraceError(f"signal {name!r} is a single number; give a (B, T) or (T,) tensor")
        if shape is None:
            shape = tuple(x.shape)
        elif tuple(x.shape) != shape:
            raise TraceError(
                f"signals have different shapes: {names[0]!r} has {shape}, {name!r} has "
                f"{tuple(x.shape)}; every signal needs the same (B, T)"
            )
        if bool(torch.isnan(x).any()) or bool(torch.isinf(x).any()):
            raise TraceError(f"signal {name!r} has NaN or infinite samples")
        out[name] = x
    if shape is None:
        raise TraceError("the trace has no signals; give at least one tensor")
    if shape[-1] == 0:
        raise TraceError("the trace is empty (0 samples); robustness needs at least one sample")
    return out, shape


def smooth_robustness_signal(
    phi: Formula, trace: Mapping[str, Any], *, beta: float = 10.0, method: str = "softmax",
    threads: int | None | str = "default",
) -> Tensor:
    """Smooth robustness of ``phi`` at every step.

    Args:
        phi: the formula (intervals in steps).
        trace: signal name -> tensor of shape ``(B, T)`` (or ``(T,)``); gradients flow back to
            these tensors.
        beta: sharpness > 0; larger is closer to the exact robustness.
        method: ``"softmax"`` (softmax-weighted mean, the seed's) or ``"logsumexp"``.
        threads: torch's intra-op thread count to use (see :func:`apply_thread_policy`);
            ``"default"`` reads :data:`THREADS_DEFAULT` (1) at call time, None leaves torch's
            setting alone.

    Returns:
        Tensor of shape ``(B, T)`` (or ``(T,)``).

    Raises:
        FormulaError: ``beta`` outside [MIN_BETA, MAX_BETA], an unknown ``method``.
        TraceError: signals that are not real numbers, of different shapes, empty, NaN or inf.
    """
    if not isinstance(phi, Formula):
        raise TypeError(f"expected an STL formula, got {type(phi).__name__}")
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not beta > 0 or math.isinf(beta):
        raise FormulaError(f"beta must be a positive finite number, got {beta!r}")
    if not MIN_BETA <= beta <= MAX_BETA:
        raise FormulaError(
            f"beta must be a positive finite number in [{MIN_BETA:g}, {MAX_BETA:g}], got "
            f"{beta!r}; beyond that the smooth value is the exact one to float precision (use "
            "stepstl.stl.robustness) or carries no information"
        )
    if method not in METHODS:
        raise FormulaError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    apply_thread_policy(threads)
    signals, shape = _tensors(phi, trace)
    dtype = next(iter(signals.values())).dtype
    beta = float(beta)
    memo: dict[Formula, Tensor] = {}

    def ev(node: Formula) -> Tensor:
        hit = memo.get(node)
        if hit is not None:
            return hit
        match node:
            case TrueF():
                out = torch.full(shape, math.inf, dtype=dtype)
            case Predicate(terms, _, threshold):
                out = sum(signals[n] * (c * node.sign) for n, c in terms) - threshold * node.sign
                if len(terms) > 1 and not _all_finite(out.detach()) and bool(
                    torch.isnan(out.detach()).any()
                ):
                    raise TraceError(
                        f"predicate {node} is NaN although every sample is finite: its terms "
                        "overflow (inf - inf); rescale the signals"
                    )
            case Not(arg):
                out = -ev(arg)
            case And(args):
                out = _list_min([ev(a) for a in args], beta, method)
            case Or(args):
                out = _list_max([ev(a) for a in args], beta, method)
            case Implies(left, right):
                out = _list_max([-ev(left), ev(right)], beta, method)
            case Eventually(arg, lo, hi):
                out = _window_max(ev(arg), lo, hi, beta, method)
            case Always(arg, lo, hi):
                out = _window_min(ev(arg), lo, hi, beta, method)
            case Until(left, right, lo, hi):
                out = _until(ev(left), ev(right), lo, hi, beta, method)
            case _:
                raise TypeError(f"not an STL formula: {node!r}")
        memo[node] = out
        return out

    return ev(phi)


def smooth_robustness(
    phi: Formula, trace: Mapping[str, Any], *, beta: float = 10.0, t: int = 0,
    method: str = "softmax", threads: int | None | str = "default",
) -> Tensor:
    """Smooth robustness at step ``t``: shape ``(B,)`` for ``(B, T)`` signals, ``()`` for ``(T,)``.

    Arguments as for :func:`smooth_robustness_signal`.
    """
    sig = smooth_robustness_signal(phi, trace, beta=beta, method=method, threads=threads)
    n = sig.shape[-1]
    if isinstance(t, bool) or not isinstance(t, int) or not 0 <= t < n:
        raise TraceError(f"t must be an integer step in 0..{n - 1}, got {t!r}")
    return sig[..., t]
