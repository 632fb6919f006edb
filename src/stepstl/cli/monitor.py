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
            "which an online monitor decides it (with --online), and the steps where the "
            "formula is violated. Exit status: 0 satisfied, 1 violated or undecided, 2 bad "
            "input (one line; a formula syntax error adds a caret excerpt and a hint)."
        ),
        epilog=(
            "examples:\n"
            "  stepstl monitor \"G[0,2](x >= 0)\" trace.csv --dt 0.05\n"
            "  stepstl monitor \"F[0,10](y - x > 0.5)\" trace.json --json\n"
            "TRACE is a CSV file with a header row of signal names (a column named 't' or "
            "'time' holds time stamps and gives dt when --dt is absent), or a JSON object "
            "mapping signal names to lists of numbers; '-' reads CSV from standard input. "
            "UTF-8 (with or without a byte-order mark) or UTF-16 with a byte-order mark. "
            "Without a time column or --dt, a formula with time bounds needs --steps."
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
    p.add_argument(
        "--steps", action="store_true",
        help="interval bounds in FORMULA are sample counts (needed when the trace has no time "
             "column and --dt is absent, so that steps are never mistaken for seconds)",
    )
    p.add_argument(
        "--online", action="store_true",
        help="also run the online monitor step by step and report the step at which it "
             "decides the verdict (the offline evaluation alone is O(N))",
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=run)


def read_trace(path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """Read a trace file: CSV (header row) or JSON (object of lists).

    The file may be UTF-8 (with or without the byte-order mark spreadsheets write) or UTF-16
    with a byte-order mark; anything else is a :class:`TraceError` naming the file.

    Returns:
        ``(signals, times)`` where ``times`` is the time column if the trace has one.
    """
    from stepstl.textio import decode, read_text

    if path == "-":
        stream = getattr(sys.stdin, "buffer", None)
        raw = stream.read() if stream is not None else sys.stdin.read()
        text = decode(raw, "standard input", TraceError) if isinstance(raw, bytes) else raw
        return _read_csv(text, "<stdin>")
    file = Path(path)
    if not file.is_file():
        raise TraceError(f"trace file {path!r} does not exist; give a CSV or JSON file")
    text = read_text(file, f"trace file {path!r}", TraceError)
    if file.suffix.lower() == ".json":
        return _read_json(text, path)
    return _read_csv(text, path)


def _read_json(text: str, path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    from stepstl.textio import loads_json

    data = loads_json(text, path, TraceError)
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
        try:
            signals[str(name)] = np.asarray(values, dtype=float)
        except OverflowError:
            raise TraceError(f"{path}: signal {name!r} holds an integer beyond the float "
                             "range; write realistic numbers") from None
    return signals, _time_column(signals)


def _time_column(signals: dict[str, np.ndarray]) -> np.ndarray | None:
    """Pop and return the time column ('t' or 'time', any case), if there is one."""
    for name in list(signals):
        if name.strip().lower() in TIME_COLUMNS:
            return signals.pop(name)
    return None


def _read_csv(text: str, path: str) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    fast = _read_plain_csv(text)
    if fast is not None:
        return fast
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(cell.strip() for cell in r)]
    if not rows:
        raise TraceError(f"{path}: the file is empty; expected a header row of signal names")
    header = [h.strip().removeprefix("\ufeff").strip() for h in rows[0]]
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
    return signals, _time_column(signals)


def _read_plain_csv(text: str) -> tuple[dict[str, np.ndarray], np.ndarray | None] | None:
    """Fast path for the common CSV (no quotes, same number of cells on every row, every cell a
    number): one vectorized conversion instead of a Python loop over cells, so a million rows
    read in well under a second. None when anything is unusual: the careful reader then finds
    the first bad line and says what is wrong with it."""
    if '"' in text:
        return None
    lines = [line for line in text.splitlines() if line.strip(" \t,")]
    if len(lines) < 2:
        return None
    header = [h.strip().removeprefix("\ufeff").strip() for h in lines[0].split(",")]
    if len(set(header)) != len(header) or not all(header):
        return None
    body = lines[1:]
    commas = len(header) - 1
    if any(line.count(",") != commas for line in body):
        return None
    try:
        values = np.array(",".join(body).split(","), dtype=float)
    except ValueError:
        return None
    columns = values.reshape(len(body), len(header)).T
    signals = {h: np.ascontiguousarray(c) for h, c in zip(header, columns)}
    return signals, _time_column(signals)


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

    if args.dt is not None and not (math.isfinite(args.dt) and args.dt > 0):
        raise TraceError(f"--dt must be a positive number of seconds, got {args.dt:g}")
    if not math.isfinite(args.threshold):
        raise TraceError(f"--threshold must be a finite number, got {args.threshold:g}")
    if args.steps and args.dt is not None:
        raise TraceError("--steps and --dt contradict each other: bounds are either sample "
                         "counts (--steps) or seconds (--dt); give one")
    signals, times = read_trace(args.trace)
    dt = args.dt
    if dt is None and times is not None and not args.steps:
        dt = _dt_from_times(times)
    phi = parse(args.formula, dt=dt)
    hrz = horizon(phi)
    rho = robustness_signal(phi, signals)  # offline, O(N) whatever the window width
    if dt is None and not args.steps and hrz > 0:
        raise TraceError(
            f"the formula has time bounds but {args.trace!r} gives no sample period (no 't' or "
            "'time' column); pass --dt SECONDS if the bounds are seconds, or --steps if they "
            "count samples"
        )
    n = rho.shape[-1]
    if not 0 <= args.t < n:
        raise TraceError(f"--t {args.t} is outside the trace, which has steps 0..{n - 1}")
    value = float(rho[args.t])
    violated = _ranges(np.flatnonzero(rho < args.threshold))
    status = (
        Status.VIOLATED if value < args.threshold
        else Status.SATISFIED if value > max(args.threshold, 0.0) else Status.PENDING
    )
    decided = None
    covered = math.isinf(hrz) or args.t + hrz < n
    if args.online and not math.isinf(hrz):
        # Step verdicts were asked for: feed the samples of rho(t)'s window one at a time.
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
