"""Traces: named signals sampled at a fixed period, validated once at the boundary.

A trace is any of:

* a mapping from signal name to an array-like of samples, each of shape ``(N,)`` (or, for a
  batch of traces, all of the same shape ``(..., N)``, time on the last axis);
* a NumPy structured / record array with one field per signal, shape ``(N,)``;
* a data frame (anything with ``.columns`` and ``frame[name]``, e.g. pandas or polars).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from stepstl.errors import TraceError, UnknownSignalError, one_of


# dtype kinds read as real numbers: bool, signed and unsigned integers, floats. Complex,
# datetime64 and timedelta64 would be converted silently (imaginary part dropped, dates as
# days since 1970), so they are refused; objects are converted element by element.
_REAL_KINDS = frozenset("biuf")


def as_float_array(raw: Any, name: str) -> np.ndarray:
    """``raw`` as a float64 array, refusing values that are not real numbers.

    Raises:
        TraceError: complex, datetime64, timedelta64, strings, non-numeric objects, or Python
            integers beyond the float64 range.
    """
    kind = getattr(getattr(raw, "dtype", None), "kind", None)
    if kind is None and not isinstance(raw, np.ndarray):
        try:
            probe = np.asarray(raw)
        except (TypeError, ValueError, OverflowError) as exc:
            raise TraceError(
                f"signal {name!r} must hold numbers, got {type(raw).__name__}: {exc}"
            ) from None
        kind = probe.dtype.kind
        if kind in _REAL_KINDS:
            raw = probe
    if kind is not None and kind not in _REAL_KINDS and kind != "O":
        what = {"c": "complex", "M": "datetime64", "m": "timedelta64", "U": "text",
                "S": "bytes"}.get(kind, f"dtype kind {kind!r}")
        raise TraceError(
            f"signal {name!r} must hold numbers (real ones), got {what} samples; convert them "
            "explicitly (e.g. take .real, or seconds since a reference time) before monitoring"
        )
    try:
        return np.asarray(raw, dtype=np.float64)
    except OverflowError:
        raise TraceError(
            f"signal {name!r} has an integer sample beyond the float64 range (about 1.8e308); "
            "rescale the signal"
        ) from None
    except (TypeError, ValueError) as exc:
        raise TraceError(
            f"signal {name!r} must hold numbers, got {type(raw).__name__}: {exc}"
        ) from None


def available_names(trace: Any) -> list[str]:
    """The signal names a trace offers, in its own order."""
    if isinstance(trace, np.ndarray) and trace.dtype.names:
        return list(trace.dtype.names)
    if isinstance(trace, Mapping):
        return [str(k) for k in trace.keys()]
    columns = getattr(trace, "columns", None)
    if columns is not None and hasattr(trace, "__getitem__"):
        return [str(c) for c in columns]
    raise TraceError(
        "a trace must be a mapping from signal name to samples, a structured NumPy array or a "
        f"data frame; got {type(trace).__name__}. Example: {{'x': [0.1, 0.2, 0.3]}}"
    )


def as_signals(
    trace: Any,
    names: Iterable[str],
    window: Callable[[int], tuple[int, int]] | None = None,
) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
    """Extract and validate the signals ``names`` from ``trace``.

    Args:
        trace: see the module docstring.
        names: the signals to extract.
        window: given the number of samples N, returns the ``(start, stop)`` steps to keep (it
            may raise to reject N); only those samples are checked for NaN, so reading a short
            window of a long trace stays cheap.

    Returns:
        ``(signals, shape)``: float64 arrays keyed by name and the shape of the full trace
        (its last axis is time, ``shape[-1] >= 1``); with ``window`` the arrays hold only the
        window's samples.

    Raises:
        UnknownSignalError: a name is missing (the message lists the available ones).
        TraceError: empty trace, arrays of different shapes, zero samples, NaN or infinite
            samples, non-numeric data.
    """
    offered = available_names(trace)
    if not offered:
        raise TraceError("the trace has no signals; give at least one, e.g. {'x': [0.0, 1.0]}")
    wanted = list(dict.fromkeys(names))
    missing = [n for n in wanted if n not in offered]
    if missing:
        raise UnknownSignalError(
            f"the formula reads signal(s) {one_of(missing)} that the trace does not have; "
            f"available: {one_of(offered)}"
        )
    out: dict[str, np.ndarray] = {}
    shape: tuple[int, ...] | None = None
    first = None
    for name in wanted:
        raw = trace[name]
        if hasattr(raw, "to_numpy"):
            raw = raw.to_numpy()
        arr = as_float_array(raw, name)
        if arr.ndim == 0:
            raise TraceError(
                f"signal {name!r} is a single number; give a sequence of samples, e.g. [{arr}]"
            )
        if shape is None:
            shape, first = arr.shape, name
        elif arr.shape != shape:
            raise TraceError(
                f"signals have different lengths: {first!r} has shape {shape}, {name!r} has "
                f"shape {arr.shape}; every signal needs one sample per time step"
            )
        out[name] = arr
    if shape is None:  # a formula with no signals (true/false): take the length from the trace
        raw = trace[offered[0]]
        shape = np.shape(raw.to_numpy() if hasattr(raw, "to_numpy") else raw)
        if not shape:
            raise TraceError(f"signal {offered[0]!r} is a single number; give a sequence")
    if shape[-1] == 0:
        raise TraceError("the trace is empty (0 samples); robustness needs at least one sample")
    start = 0
    if window is not None:
        start, stop = window(shape[-1])
        out = {name: arr[..., start:stop] for name, arr in out.items()}
    for name, arr in out.items():
        # one pass: a sum is NaN or inf when a sample is; a finite-sample sum can overflow too,
        # so the mask decides
        with np.errstate(over="ignore", invalid="ignore"):
            total = np.add.reduce(arr, axis=None) if arr.size else 0.0
        if not np.isfinite(total) and not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr))[0]
            value = arr[tuple(bad)]
            index = tuple(int(i) for i in bad)
            index = index[:-1] + (index[-1] + start,)
            raise TraceError(
                f"signal {name!r} has a non-finite sample ({value}) at index "
                f"{index if arr.ndim > 1 else index[0]}; "
                "drop or interpolate missing samples before monitoring"
            )
    return out, tuple(shape)
