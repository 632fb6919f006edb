"""``stepstl monitor FORMULA TRACE``: robustness, verdict and violations of a recorded trace."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path

import numpy as np

from stepstl.errors import TraceError

TIME_COLUMNS = ("t", "time")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "monitor",
        help="evaluate an STL formula on a recorded trace (CSV or JSON)",
        description=(
            "Evaluate FORMULA on TRACE: robustness at the anchor step, the verdict, the step at "
            "which an online monitor decides it, and the steps where the formula is violated. "
            "Exit status: 0 satisfied, 1 violated or undecided, 2 bad input."
        ),
        epilog=(
            "examples:\n"
            "  stepstl monitor \"G[0,2](x >= 0)\" trace.csv --dt 0.05\n"
            "  stepstl monitor \"F[0,10](y - x > 0.5)\" trace.json --json\n"
            "TRACE is a CSV file with a header row of signal names (a column named 't' or "
            "'time' holds time stamps and gives dt when --dt is absent), or a JSON object "
            "mapping signal names to lists of numbers; '-' reads CSV from standard input."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("formula", help="STL formula text, e.g. 'G[0,2](x >= 0)'")
    p.add_argument("trace", help="CSV or JSON trace file, or - for CSV on stdin")
    p.add_argument(
        "--dt", type=float, default=None,
        help="sample period in seconds; interval bounds in FORMULA are then seconds",
    )
    p.add_argument("--t", type=int, default=0, dest="t", help="anchor step (default 0)")
    p.add_argument(
        "--threshold", type=float, default=0.0,
        help="violated when robustness is below this (default 0)",
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=run)


def read_trace(path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """Read a trace file: CSV (header row) or JSON (object of lists).

    Returns:
        ``(signals, times)`` where ``times`` is the time column if the CSV has one.
    """
    if path == "-":
        return _read_csv(sys.stdin.read(), "<stdin>")
    file = Path(path)
    if not file.is_file():
        raise TraceError(f"trace file {path!r} does not exist; give a CSV or JSON file")
    text = file.read_text(encoding="utf-8")
    if file.suffix.lower() == ".json":
        return _read_json(text, path)
    return _read_csv(text, path)


def _read_json(text: str, path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TraceError(f"{path}: not valid JSON ({exc}); expected {{\"x\": [0.1, 0.2]}}") from None
    if not isinstance(data, dict) or not data:
        raise TraceError(
            f"{path}: expected a JSON object mapping signal names to lists of numbers, got "
            f"{type(data).__name__}"
        )
    signals = {}
    for name, values in data.items():
        if not isinstance(values, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
        ):
            raise TraceError(f"{path}: signal {name!r} must be a list of numbers")
        signals[str(name)] = np.asarray(values, dtype=float)
    times = signals.pop("t", None)
    if times is None:
        times = signals.pop("time", None)
    return signals, times


def _read_csv(text: str, path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(cell.strip() for cell in r)]
    if not rows:
        raise TraceError(f"{path}: the file is empty; expected a header row of signal names")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header) or not all(header):
        raise TraceError(f"{path}: the header row must hold distinct, non-empty names: {header}")
    columns: list[list[float]] = [[] for _ in header]
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TraceError(
                f"{path}, line {lineno}: {len(row)} values for {len(header)} columns "
                f"({', '.join(header)})"
            )
        for col, cell in enumerate(row):
            try:
                columns[col].append(float(cell))
            except ValueError:
                raise TraceError(
                    f"{path}, line {lineno}, column {header[col]!r}: {cell.strip()!r} is not a "
                    "number"
                ) from None
    signals = {h: np.asarray(c, dtype=float) for h, c in zip(header, columns)}
    times = None
    for name in TIME_COLUMNS:
        if name in signals:
            times = signals.pop(name)
            break
    return signals, times


def _dt_from_times(times: np.ndarray) -> float:
    if times.size < 2:
        raise TraceError("the time column needs at least two samples to give dt; pass --dt")
    steps = np.diff(times)
    dt = float(f"{float(np.median(steps)):.12g}")  # 0.05, not 0.050000000000000044
    if dt <= 0 or not np.allclose(steps, dt, rtol=1e-6, atol=1e-9):
        raise TraceError(
            "the time column is not uniformly sampled (steps from "
            f"{steps.min():g} to {steps.max():g} s); resample the trace or pass --dt"
        )
    return dt


def _ranges(steps: np.ndarray) -> list[tuple[int, int]]:
    """Group sorted step indices into inclusive (first, last) runs."""
    if steps.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(steps) > 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [steps.size - 1]])
    return [(int(steps[a]), int(steps[b])) for a, b in zip(starts, ends)]


def _fmt_ranges(runs: list[tuple[int, int]], dt: float | None, limit: int = 12) -> str:
    parts = []
    for a, b in runs[:limit]:
        text = f"{a}" if a == b else f"{a}-{b}"
        if dt is not None:
            text += f" ({a * dt:.3g} s)" if a == b else f" ({a * dt:.3g}-{b * dt:.3g} s)"
        parts.append(text)
    if len(runs) > limit:
        parts.append(f"... {len(runs) - limit} more")
    return ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    from stepstl.stl import horizon, parse
    from stepstl.stl.monitor import Monitor, Status
    from stepstl.stl.robustness import robustness_signal

    signals, times = read_trace(args.trace)
    dt = args.dt
    if dt is None and times is not None:
        dt = _dt_from_times(times)
    phi = parse(args.formula, dt=dt)
    rho = robustness_signal(phi, signals)
    n = rho.shape[-1]
    if not 0 <= args.t < n:
        raise TraceError(f"--t {args.t} is outside the trace, which has steps 0..{n - 1}")
    value = float(rho[args.t])
    hrz = horizon(phi)
    violated = _ranges(np.flatnonzero(rho < args.threshold))
    status = (
        Status.VIOLATED if value < args.threshold
        else Status.SATISFIED if value > max(args.threshold, 0.0) else Status.PENDING
    )
    decided = None
    covered = math.isinf(hrz) or args.t + hrz < n
    if not math.isinf(hrz):
        monitor = Monitor(phi, threshold=args.threshold)
        names = sorted(phi.signals())
        for k in range(args.t, min(n, args.t + int(hrz) + 1)):
            verdict = monitor.update({name: signals[name][k] for name in names})
            if verdict.status is not Status.PENDING:
                decided = k
                break
    if args.json:
        print(json.dumps({
            "formula": str(phi),
            "dt": dt,
            "samples": n,
            "horizon_steps": None if math.isinf(hrz) else int(hrz),
            "t": args.t,
            "robustness": value if math.isfinite(value) else str(value),
            "verdict": status.value,
            "horizon_covered": covered,
            "decided_at_step": decided,
            "violated_steps": [[a, b] for a, b in violated],
        }, indent=2))
    else:
        span = "unbounded" if math.isinf(hrz) else f"{int(hrz)} steps"
        if dt is not None and not math.isinf(hrz):
            span += f" = {hrz * dt:.6g} s at dt {dt:g} s"
        print(f"formula     {phi}   (horizon {span})")
        print(f"trace       {args.trace}: {n} samples of {', '.join(sorted(signals))}")
        print(f"robustness  {value:.6g} at step {args.t}")
        note = "" if covered else "  (the trace ends before the horizon: windows were cut)"
        print(f"verdict     {status.value}{note}")
        if decided is not None:
            when = f" ({decided * dt:.6g} s)" if dt is not None else ""
            print(f"decided     online at step {decided}{when}")
        print(f"violated at {_fmt_ranges(violated, dt) if violated else 'no step'}")
    return 0 if status is Status.SATISFIED else 1


__all__ = ["read_trace", "register", "run"]
