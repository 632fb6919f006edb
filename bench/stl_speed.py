"""STL speed benchmark (issues 2 and 17): stepstl against rtamt 0.4.10, stlrom 0.3.0 and stljax 1.1.3.

Run it in the peers' own environment (a venv with --system-site-packages, see
``bench/setup_peers.sh``; this session's is ``bench/.venv-peers``), with this checkout first on
the path::

    PYTHONPATH=src bench/.venv-peers/bin/python bench/stl_speed.py            # full run
    PYTHONPATH=src bench/.venv-peers/bin/python bench/stl_speed.py --quick    # N <= 1e5
    PYTHONPATH=src bench/.venv-peers/bin/python bench/stl_speed.py --json /tmp/stl_speed.json

With plain ``python`` a missing peer is skipped with a note. Every measurement runs in this one
process, on the same traces, so the printed ratios compare like with like; contenders of one
cell are timed in alternating rounds, so load from other processes hits them alike.

What is measured, each tool in its best use (stated again above every table):

1. full-trace robustness signal of F1-F6 for N = 1e3 .. 1e6: ours ``robustness_signal``;
   stlrom ``eval_rob(0, N-1-H)`` called again and again on one loaded monitor (data added and
   ``get_monitor`` done once, untimed); rtamt ``evaluate`` on its offline spec; and one NumPy
   pass (``np.minimum`` of two arrays of N samples) as the floor. Plus the interval-width sweep
   ``G[0,w](x > 0)`` at the largest N;
2. robustness at t = 0 on the largest trace: ours ``robustness(phi, trace, 0)``; stlrom
   ``eval_rob(0)`` repeated on one loaded monitor (its first call on a fresh monitor is
   reported too); rtamt ``evaluate`` on the H + 1 samples the value depends on;
3. online monitors, per step: our ``SignalMonitor`` against rtamt's online monitor (both emit
   rho(k - H) at step k, 1e4 steps), and our ``Monitor`` (robust satisfaction interval at
   t = 0) over the first H + 1 steps and over 1e4 steps, against stlrom's online loop
   (``add_sample`` + ``get_online_rob``) over the first H + 1 steps;
4. smooth robustness forward + backward on F3, B = 1024, T = 128, with the default thread
   policy (one torch thread) and with two threads, in the same run (ours in torch, stljax in
   jax);
5. value cross-checks against rtamt (and stlrom), with the cause of every disagreement.

Peers' conventions handled here: rtamt intervals are in seconds of a 1 s sampling period (so in
steps); rtamt's until holds its left operand on [t, t') and ours on [t, t'], so ours
``a U[lo,hi] b`` is compared with rtamt's ``a U[lo,hi] (a and b)``; stlrom is dense-time, set to
piecewise-constant interpolation, every subformula parenthesized (its ``and``, ``or``, ``=>``
share one precedence) and only evaluated where windows fit in the data (it can segfault past the
data end).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from stepstl.stl import (
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    Until,
    horizon,
    parse,
)
from stepstl.stl.robustness import robustness, robustness_signal

SEED = 20260213

FORMULAS: dict[str, str] = {
    "F1": "G[0,10](x > 0)",
    "F2": "F[0,50](x > 0.5)",
    "F3": "G[0,100]((x > -1) -> F[0,20](y > 0))",
    "F4": "(x > 0) U[0,30] (y > 0.5)",
    "F5": "G[0,200] F[0,10] (x > 0)",
    "F6": "G[0,50](((x > 0.5) & (y < 0.2)) -> F[5,15](G[0,5](y > -0.5) | ((x < 0) U[0,10] (y > 1))))",
}
WIDTHS = (10, 100, 1000, 10000)

# Targets of issue 2.
TARGET_OFFLINE_MS = 100.0
TARGET_VS_STLROM = 10.0
TARGET_VS_RTAMT = 100.0
TARGET_ONLINE_US = 15.0
TARGET_SMOOTH_MS = 20.0
# Targets of issue 17.
TARGET_T0_VS_STLROM = 2.0  # robustness at t = 0 against stlrom's loaded-monitor eval_rob
TARGET_MONITOR_US = 10.0  # Monitor.update median, first H + 1 steps and 1e4 steps
TARGET_VS_NUMPY_PASS = 3.0  # whole signal of F1, F2 at the largest N against one np.minimum


def note(msg: str) -> None:
    print(f"  note: {msg}", flush=True)


def optional(name: str) -> Any:
    """Import a peer, or return None with a printed note."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return importlib.import_module(name)
    except Exception as exc:  # noqa: BLE001 -- a peer that fails to import is skipped
        note(f"{name} not available ({type(exc).__name__}: {exc}); its columns are skipped")
        return None


def version(dist: str) -> str:
    try:
        from importlib.metadata import version as v

        return v(dist)
    except Exception:  # noqa: BLE001 -- a version is only printed
        return "?"


# --------------------------------------------------------------------------------------------
# Timing


@dataclass
class Timing:
    median: float  # seconds, wall clock (perf_counter)
    min: float
    repeats: int
    extrapolated: bool = False
    note: str = ""
    cpu_median: float | None = None  # seconds of this thread's CPU time (thread_time), same calls


def measure(
    fn: Callable[[], Any], repeats: int, *, warmup: int = 1, budget_s: float = math.inf,
    setup: Callable[[], Any] | None = None,
) -> Timing:
    """Median and min of ``repeats`` timed calls (perf_counter) after ``warmup`` untimed ones.

    ``setup`` runs untimed before each call and its result is passed to ``fn``; the loop stops
    early (after at least one timed call) once ``budget_s`` of timed work is spent.
    """
    call = (lambda: fn(setup())) if setup is not None else fn
    for _ in range(warmup):
        call()
    times: list[float] = []
    for _ in range(repeats):
        arg = setup() if setup is not None else None
        gc_was = gc.isenabled()
        gc.disable()
        t0 = time.perf_counter()
        fn(arg) if setup is not None else fn()
        dt = time.perf_counter() - t0
        if gc_was:
            gc.enable()
        times.append(dt)
        if sum(times) > budget_s:
            break
    return Timing(statistics.median(times), min(times), len(times))


@dataclass
class Contender:
    """One implementation in an interleaved measurement (see :func:`measure_interleaved`)."""

    fn: Callable[..., Any]
    repeats: int
    setup: Callable[[], Any] | None = None
    budget_s: float = math.inf


def measure_interleaved(contenders: dict[str, Contender], warmup: int = 1) -> dict[str, Timing]:
    """Time several implementations in alternating rounds, so a burst of load from other
    processes on this shared machine hits all of them alike (ratios stay fair).

    Each contender is timed up to ``repeats`` times, and no more once its ``budget_s`` of timed
    work is spent (after at least one call).
    """
    def once(c: Contender) -> tuple[float, float]:
        arg = c.setup() if c.setup is not None else None
        gc_was = gc.isenabled()
        gc.disable()
        c0, t0 = time.thread_time(), time.perf_counter()
        c.fn(arg) if c.setup is not None else c.fn()
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if gc_was:
            gc.enable()
        return dt, dc

    for c in contenders.values():
        for _ in range(warmup):
            once(c)
    times: dict[str, list[float]] = {k: [] for k in contenders}
    cpu: dict[str, list[float]] = {k: [] for k in contenders}
    while True:
        active = [k for k, c in contenders.items()
                  if len(times[k]) < c.repeats and not (times[k] and sum(times[k]) > c.budget_s)]
        if not active:
            break
        for k in active:
            dt, dc = once(contenders[k])
            times[k].append(dt)
            cpu[k].append(dc)
    return {k: Timing(statistics.median(v), min(v), len(v), cpu_median=statistics.median(cpu[k]))
            for k, v in times.items()}


def cpu_ratio(peer: Timing | None, ours: Timing | None) -> str:
    """peer / ours on this thread's CPU time (what other processes' load does not inflate)."""
    if peer is None or ours is None or not peer.cpu_median or not ours.cpu_median:
        return "-"
    return f"{peer.cpu_median / ours.cpu_median:.3g}x"


def fmt_s(t: Timing | None, unit: str = "ms") -> str:
    if t is None:
        return "-"
    scale = {"ms": 1e3, "us": 1e6, "s": 1.0}[unit]
    v = t.median * scale
    s = f"{v:.3g}" if v < 1000 else f"{v:,.0f}"
    return ("~" + s + " (extrap.)") if t.extrapolated else s


def ratio(peer: Timing | None, ours: Timing | None) -> str:
    if peer is None or ours is None or ours.median <= 0:
        return "-"
    r = peer.median / ours.median
    s = f"{r:.3g}x" if r < 1000 else f"{r:,.0f}x"
    return ("~" + s) if peer.extrapolated else s


def md_table(headers: list[str], rows: list[list[str]]) -> str:
    rows = [[str(c).replace("|", "\\|") for c in r] for r in rows]  # formulas contain '|'
    widths = [max([len(str(h))] + [len(str(r[i])) for r in rows]) for i, h in enumerate(headers)]
    line = lambda cells: "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(headers), sep] + [line(r) for r in rows])


def section(title: str) -> None:
    print(f"\n## {title}\n", flush=True)


# --------------------------------------------------------------------------------------------
# Formula printers for the peers (from our syntax tree, fully parenthesized)


def _num(c: float) -> str:
    return repr(float(c))


def _expr(pred: Predicate, var: Callable[[str], str]) -> str:
    parts = []
    for i, (name, coef) in enumerate(pred.terms):
        mag = abs(coef)
        term = var(name) if mag == 1.0 else f"{_num(mag)}*{var(name)}"
        if i == 0:
            parts.append(term if coef > 0 else f"-{term}" if mag == 1.0 else f"{_num(coef)}*{var(name)}")
        else:
            parts.append(("+ " if coef > 0 else "- ") + term)
    return " ".join(parts)


def _interval(lo: int, hi: float, sep: str = ",") -> str:
    return f"[{lo}{sep}{'inf' if math.isinf(hi) else int(hi)}]"


def to_rtamt(phi: Formula, *, until_rewrite: bool = False) -> str:
    """rtamt discrete-time syntax. ``until_rewrite``: a U b becomes a U (a and b) (see module doc)."""
    def p(n: Formula) -> str:
        match n:
            case Predicate():
                op = {">=": ">=", ">": ">", "<=": "<=", "<": "<"}[n.op]
                return f"({_expr(n, lambda s: s)} {op} {_num(n.threshold)})"
            case Not(a):
                return f"(not {p(a)})"
            case And(args):
                return "(" + " and ".join(p(a) for a in args) + ")"
            case Or(args):
                return "(" + " or ".join(p(a) for a in args) + ")"
            case Implies(a, b):
                return f"({p(a)} -> {p(b)})"
            case Eventually(a, lo, hi):
                return f"(eventually{_interval(lo, hi)} {p(a)})"
            case Always(a, lo, hi):
                return f"(always{_interval(lo, hi)} {p(a)})"
            case Until(a, b, lo, hi):
                right = f"({p(a)} and {p(b)})" if until_rewrite else p(b)
                return f"({p(a)} until{_interval(lo, hi)} {right})"
        raise NotImplementedError(f"no rtamt form for {n!r}")

    return p(phi)


def to_stlrom(phi: Formula) -> str:
    """stlrom syntax; every binary operator in its own parentheses."""
    def p(n: Formula) -> str:
        match n:
            case Predicate():
                op = ">" if n.sign > 0 else "<"  # same robustness as >= / <=
                return f"({_expr(n, lambda s: s + '[t]')} {op} {_num(n.threshold)})"
            case Not(a):
                return f"(not {p(a)})"
            case And(args):
                out = p(args[0])
                for a in args[1:]:
                    out = f"({out} and {p(a)})"
                return out
            case Or(args):
                out = p(args[0])
                for a in args[1:]:
                    out = f"({out} or {p(a)})"
                return out
            case Implies(a, b):
                return f"({p(a)} => {p(b)})"
            case Eventually(a, lo, hi):
                return f"(ev_{_interval(lo, hi)} {p(a)})"
            case Always(a, lo, hi):
                return f"(alw_{_interval(lo, hi)} {p(a)})"
            case Until(a, b, lo, hi):
                return f"({p(a)} until_{_interval(lo, hi)} {p(b)})"
        raise NotImplementedError(f"no stlrom form for {n!r}")

    return p(phi)


def to_stljax(phi: Formula, names: list[str], stljax: Any) -> Any:
    """stljax mask-variant formula over a signal of shape (T, len(names))."""
    def p(n: Formula) -> Any:
        match n:
            case Predicate():
                if len(n.terms) != 1:
                    raise NotImplementedError("stljax printer: one signal per predicate")
                (name, coef), = n.terms
                idx = names.index(name)
                pred = stljax.Predicate(name, lambda s, i=idx, c=coef: c * s[..., i])
                cls = stljax.GreaterThan if n.sign > 0 else stljax.LessThan
                return cls(pred, float(n.threshold))
            case Not(a):
                return stljax.Negation(p(a))
            case And(args):
                out = p(args[0])
                for a in args[1:]:
                    out = stljax.And(out, p(a))
                return out
            case Or(args):
                out = p(args[0])
                for a in args[1:]:
                    out = stljax.Or(out, p(a))
                return out
            case Implies(a, b):
                return stljax.Implies(p(a), p(b))
            case Eventually(a, lo, hi):
                return stljax.Eventually(p(a), interval=[lo, int(hi)])
            case Always(a, lo, hi):
                return stljax.Always(p(a), interval=[lo, int(hi)])
            case Until(a, b, lo, hi):
                return stljax.Until(p(a), p(b), interval=[lo, int(hi)])
        raise NotImplementedError(f"no stljax form for {n!r}")

    return p(phi)


# --------------------------------------------------------------------------------------------
# Peer adapters


class Rtamt:
    def __init__(self, mod: Any) -> None:
        self.mod = mod

    def offline_spec(self, text: str) -> Any:
        spec = self.mod.StlDiscreteTimeOfflineSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = text
        spec.parse()
        return spec

    def online_spec(self, text: str) -> Any:
        spec = self.mod.StlDiscreteTimeOnlineSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = text
        spec.parse()
        spec.pastify()
        return spec

    @staticmethod
    def dataset(x: np.ndarray, y: np.ndarray) -> dict[str, list]:
        return {"time": list(range(len(x))), "x": x.tolist(), "y": y.tolist()}

    @staticmethod
    def values(out: list) -> np.ndarray:
        return np.array([v for _, v in out], dtype=float)


class Stlrom:
    def __init__(self, mod: Any) -> None:
        self.mod = mod

    def driver(self, specs: dict[str, str], x: np.ndarray | None = None,
               y: np.ndarray | None = None) -> Any:
        d = self.mod.STLDriver()
        d.parse_string("signal x, y\n" + "".join(f"{k} := {v}\n" for k, v in specs.items()))
        d.set_interpol("PREVIOUS")
        if x is not None:
            add = d.add_sample
            for i, (a, b) in enumerate(zip(x.tolist(), y.tolist())):
                add([float(i), a, b])
        return d

    @staticmethod
    def monitor(d: Any, name: str) -> Any:
        return d.get_monitor(name)  # inherits the driver's PREVIOUS interpolation

    @staticmethod
    def signal_values(m: Any, n: int) -> np.ndarray:
        """Decode the piecewise-constant robustness signal at steps 0..n-1."""
        samples = m.get_signal().get_samples_list()
        ts = np.array([s.time for s in samples])
        vs = np.array([s.value for s in samples])
        idx = np.searchsorted(ts, np.arange(n, dtype=float), side="right") - 1
        return vs[idx]


# --------------------------------------------------------------------------------------------
# The benchmark


@dataclass
class Config:
    quick: bool
    sizes: tuple[int, ...]
    rtamt_max_n: int
    reps_ours: int
    reps_peer: int
    peer_budget_s: float  # timed seconds per peer cell before it stops repeating
    peer_max_call_s: float  # a peer call predicted longer than this is extrapolated instead
    online_steps: int
    online_runs: int
    smooth_reps: int


def config(quick: bool) -> Config:
    if quick:
        return Config(True, (10**3, 10**4, 10**5), 10**4, 5, 3, 3.0, 5.0, 2000, 1, 5)
    return Config(False, (10**3, 10**4, 10**5, 10**6), 10**5, 15, 5, 40.0, 60.0, 10**4, 3, 15)


def traces(sizes: tuple[int, ...]) -> dict[int, dict[str, np.ndarray]]:
    out = {}
    for n in sizes:
        rng = np.random.default_rng(SEED + n)
        out[n] = {"x": rng.standard_normal(n), "y": rng.standard_normal(n)}
    return out


def close(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Elementwise equality that treats equal infinities as equal."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(invalid="ignore"):
        return (a == b) | (np.abs(a - b) <= tol * np.maximum(1.0, np.abs(a)))


def mismatch(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> dict[str, Any]:
    ok = close(a, b, tol)
    bad = np.flatnonzero(~ok)
    with np.errstate(invalid="ignore"):
        diff = np.abs(np.asarray(a, float) - np.asarray(b, float))
    finite = np.isfinite(diff)
    out: dict[str, Any] = {
        "n": int(ok.size), "mismatches": int(bad.size),
        "max_abs_diff": float(diff[finite].max()) if finite.any() else 0.0,
    }
    if bad.size:
        i = int(bad[0])
        out.update(first=i, first_a=float(a[i]), first_b=float(b[i]))
    return out


def bench_offline(cfg: Config, data: dict, rt: Rtamt | None, sr: Stlrom | None,
                  res: dict) -> None:
    section("1. Full-trace robustness signal (offline), median ms")
    phis = {k: parse(v) for k, v in FORMULAS.items()}
    res["offline"] = {}
    per_sample: dict[tuple[str, str], float] = {}  # (tool, formula) -> s/sample at largest measured N
    for n in cfg.sizes:
        tr = data[n]
        drv = None
        if sr is not None:
            t0 = time.perf_counter()
            drv = sr.driver({f"phi_{k}": to_stlrom(p) for k, p in phis.items()}, tr["x"], tr["y"])
            res.setdefault("stlrom_load_s", {})[n] = time.perf_counter() - t0
        ds = rt.dataset(tr["x"], tr["y"]) if rt is not None and n <= cfg.rtamt_max_n else None
        for k, phi in phis.items():
            cell: dict[str, Any] = {}
            h = int(horizon(phi))
            ours_fn = lambda phi=phi, tr=tr: robustness_signal(phi, tr)
            contenders = {"ours": Contender(ours_fn, cfg.reps_ours),
                          "numpy": Contender(lambda tr=tr: np.minimum(tr["x"], tr["y"]),
                                             cfg.reps_ours)}
            if drv is not None and n - 1 - h > 0:
                end = float(n - 1 - h)  # only windows that fit in the data (stlrom may crash past it)
                mon = sr.monitor(drv, f"phi_{k}")  # its best use: one loaded monitor, reused
                contenders["stlrom"] = Contender(
                    lambda mon=mon, end=end: mon.eval_rob(0.0, end),
                    max(cfg.reps_peer, cfg.reps_ours), budget_s=cfg.peer_budget_s,
                )
            cell.update(measure_interleaved(contenders))
            if rt is not None:
                prev = per_sample.get(("rtamt", k))
                predicted = prev * n if prev is not None else 0.0
                if n <= cfg.rtamt_max_n and predicted <= cfg.peer_max_call_s:
                    spec = rt.offline_spec(to_rtamt(phi))
                    cell["rtamt"] = measure(
                        lambda: spec.evaluate(ds),
                        max(1, min(cfg.reps_peer, int(cfg.peer_budget_s / max(predicted, 1e-9)))),
                        warmup=1 if n <= 10**3 else 0, budget_s=cfg.peer_budget_s,
                    )
                    per_sample[("rtamt", k)] = cell["rtamt"].median / n
                elif prev is not None:
                    cell["rtamt"] = Timing(predicted, predicted, 0, True, "linear from largest N")
            res["offline"].setdefault(k, {})[n] = {t: asdict(v) for t, v in cell.items()}
        drv = ds = None  # free the large peer copies before the next size
        gc.collect()
    rows = []
    for k in phis:
        for n in cfg.sizes:
            c = {t: Timing(**v) for t, v in res["offline"][k][n].items()}
            rows.append([k, f"{n:.0e}", fmt_s(c["ours"]), fmt_s(c.get("numpy")),
                         (f"{c['ours'].median / c['numpy'].median:.2f}" if "numpy" in c else "-"),
                         (f"{c['ours'].cpu_median / c['numpy'].cpu_median:.2f}"
                          if "numpy" in c and c["numpy"].cpu_median else "-"),
                         fmt_s(c.get("stlrom")),
                         fmt_s(c.get("rtamt")), ratio(c.get("stlrom"), c["ours"]),
                         ratio(c.get("rtamt"), c["ours"])])
    print("ours: robustness_signal(phi, trace); numpy: np.minimum(x, y) on the same N (one pass, "
          "the floor); stlrom: eval_rob(0, N-1-H) repeated on one loaded monitor (add_sample "
          "and get_monitor untimed); rtamt: evaluate(dataset) on its offline spec. 'CPU time': the "
          "ratio on this thread's CPU time (time.thread_time) in the same calls.\n")
    print(md_table(["formula", "N", "ours ms", "numpy pass ms", "ours / numpy pass",
                    "same, CPU time",
                    "stlrom ms", "rtamt ms", "vs stlrom", "vs rtamt"], rows))
    big, prev = cfg.sizes[-1], cfg.sizes[-2]
    rows = []
    span = math.log10(big / prev)
    for k in phis:
        cells = []
        for stat in ("median", "min"):
            a = res["offline"][k][prev]["ours"][stat]
            b = res["offline"][k][big]["ours"][stat]
            cells += [f"{b / a:.2f}", f"{math.log10(b / a) / span:.2f}"]
        rows.append([k] + cells)
    print(f"\nScaling of ours from N = {prev:.0e} to {big:.0e} (linear: ratio {big // prev}, "
          "exponent 1):\n")
    print(md_table(["formula", "ratio of medians", "exponent", "ratio of mins", "exponent"],
                   rows))
    if "stlrom_load_s" in res:
        print("\nstlrom data loading (add_sample per sample, not timed above): " + ", ".join(
            f"N={n:.0e}: {s:.2f} s" for n, s in res["stlrom_load_s"].items()))


def bench_widths(cfg: Config, data: dict, sr: Stlrom | None, res: dict) -> None:
    n = cfg.sizes[-1]
    section(f"2. Interval width: G[0,w](x > 0) at N = {n:.0e}, median ms")
    tr = data[n]
    phis = {w: parse(f"G[0,{w}](x > 0)") for w in WIDTHS}
    drv = sr.driver({f"w{w}": to_stlrom(p) for w, p in phis.items()}, tr["x"], tr["y"]) if sr else None
    res["widths"] = {}
    for w, phi in phis.items():
        contenders = {"ours": Contender(lambda phi=phi: robustness_signal(phi, tr), cfg.reps_ours)}
        if drv is not None:
            mon = sr.monitor(drv, f"w{w}")  # one loaded monitor, reused
            contenders["stlrom"] = Contender(
                lambda mon=mon, w=w: mon.eval_rob(0.0, float(n - 1 - w)), cfg.reps_ours,
                budget_s=cfg.peer_budget_s)
        cell = measure_interleaved(contenders)
        res["widths"][w] = {t: asdict(v) for t, v in cell.items()}
    base = Timing(**res["widths"][WIDTHS[0]]["ours"])
    rows = []
    for w in WIDTHS:
        c = {t: Timing(**v) for t, v in res["widths"][w].items()}
        rows.append([f"G[0,{w}]", fmt_s(c["ours"]), f"{c['ours'].min * 1e3:.3g}",
                     f"{c['ours'].median / base.median:.2f}",
                     f"{c['ours'].min / base.min:.2f}",
                     fmt_s(c.get("stlrom")), ratio(c.get("stlrom"), c["ours"])])
    print(md_table(["formula", "ours ms", "ours min ms", f"ours / G[0,{WIDTHS[0]}]",
                    "same, on mins", "stlrom ms", "vs stlrom"], rows))


def bench_t0(cfg: Config, data: dict, rt: Rtamt | None, sr: Stlrom | None, res: dict) -> None:
    n = cfg.sizes[-1]
    section(f"3. Robustness at t = 0 (trace of N = {n:.0e}), median us")
    print("ours: robustness(phi, trace, 0) on the whole trace (its cached evaluation plan reads "
          "the H + 1 samples t = 0 depends on); stlrom (best use): eval_rob(0) repeated on one "
          "monitor of a driver loaded with the whole trace, and separately its first call on a "
          "fresh get_monitor() (the old column); rtamt: evaluate() on the H + 1 samples (its "
          "offline monitor only computes whole signals). Each cell: median of interleaved "
          "rounds of calls; 'CPU time' is the same ratio on this thread's CPU time "
          "(time.thread_time), which load from other processes does not inflate.\n")
    tr = data[n]
    phis = {k: parse(v) for k, v in FORMULAS.items()}
    drv = sr.driver({f"phi_{k}": to_stlrom(p) for k, p in phis.items()}, tr["x"], tr["y"]) if sr else None
    res["t0"] = {}
    rows = []
    inner = 200  # calls per timed sample: single calls are a few microseconds

    def batch(fn: Callable[[], Any]) -> Callable[[], None]:
        def run() -> None:
            for _ in range(inner):
                fn()
        return run

    for k, phi in phis.items():
        h = int(horizon(phi))
        robustness(phi, tr, 0)  # builds and caches the plan
        contenders = {"ours": Contender(batch(lambda phi=phi: robustness(phi, tr, 0)), 25)}
        values = {"ours": robustness(phi, tr, 0)}
        if drv is not None:
            mon = sr.monitor(drv, f"phi_{k}")
            values["stlrom"] = mon.eval_rob(0.0)
            contenders["stlrom"] = Contender(batch(lambda mon=mon: mon.eval_rob(0.0)), 25)
        cell = {key: Timing(t.median / inner, t.min / inner, t.repeats * inner,
                            cpu_median=t.cpu_median / inner)
                for key, t in measure_interleaved(contenders).items()}
        if drv is not None:
            cell["stlrom_first"] = measure(lambda m: m.eval_rob(0.0), max(cfg.reps_peer, 20),
                                           setup=lambda k=k: sr.monitor(drv, f"phi_{k}"))
        if rt is not None:
            spec = rt.offline_spec(to_rtamt(phi, until_rewrite=True))
            ds = rt.dataset(tr["x"][: h + 1], tr["y"][: h + 1])
            cell["rtamt"] = measure(lambda: spec.evaluate(ds), max(cfg.reps_peer, 20))
            values["rtamt"] = rt.values(spec.evaluate(ds))[0]
        res["t0"][k] = {"times": {t: asdict(v) for t, v in cell.items()}, "values": values}
        agree = {t: bool(close(v, values["ours"], 1e-9)) for t, v in values.items()}
        rows.append([k, h + 1, fmt_s(cell["ours"], "us"), fmt_s(cell.get("stlrom"), "us"),
                     ratio(cell.get("stlrom"), cell["ours"]),
                     cpu_ratio(cell.get("stlrom"), cell["ours"]),
                     fmt_s(cell.get("stlrom_first"), "us"),
                     ratio(cell.get("stlrom_first"), cell["ours"]),
                     fmt_s(cell.get("rtamt"), "us"), ratio(cell.get("rtamt"), cell["ours"]),
                     f"{values['ours']:.4f}",
                     ", ".join(f"{t} {'=' if ok else '!='}" for t, ok in agree.items() if t != "ours")])
    print(md_table(["formula", "samples read", "ours us", "stlrom loaded us", "vs stlrom loaded",
                    "same, CPU time", "stlrom first call us", "vs stlrom first", "rtamt us", "vs rtamt", "rho(0)",
                    "peers' value vs ours"], rows))


def _samples(x: np.ndarray, y: np.ndarray) -> list[dict[str, float]]:
    return [{"x": a, "y": b} for a, b in zip(x.tolist(), y.tolist())]


def _per_step(step: Callable[[Any], Any], inputs: list) -> tuple[np.ndarray, list]:
    out, times = [], np.empty(len(inputs))
    pc = time.perf_counter
    for i, s in enumerate(inputs):
        t0 = pc()
        v = step(s)
        times[i] = pc() - t0
        out.append(v)
    return times, out


def _stats(times: np.ndarray) -> dict[str, float]:
    return {"median_us": float(np.median(times) * 1e6), "mean_us": float(times.mean() * 1e6),
            "p99_us": float(np.percentile(times, 99) * 1e6), "min_us": float(times.min() * 1e6),
            "steps": int(times.size)}


_PROBE = """
import json, sys, stlrom
text, samples = json.load(sys.stdin)
d = stlrom.STLDriver()
d.parse_string("signal x, y\\nphi := " + text + "\\n")
d.set_interpol("PREVIOUS")
for i, s in enumerate(samples):
    d.add_sample([float(i), s["x"], s["y"]])
    d.get_online_rob("phi", 0.0)
"""


def _stlrom_online_crashes(text: str, samples: list[dict[str, float]]) -> str | None:
    """Run stlrom's online loop once in a child process: it segfaults on some formulas."""
    import subprocess

    proc = subprocess.run([sys.executable, "-c", _PROBE], input=json.dumps([text, samples]),
                          capture_output=True, text=True, timeout=120, check=False)
    if proc.returncode == 0:
        return None
    if proc.returncode < 0:
        import signal

        return f"crashed with {signal.Signals(-proc.returncode).name}"
    return f"failed: {proc.stderr.strip().splitlines()[-1:]}"


def _stlrom_online_step(d: Any) -> Callable[[dict[str, float]], list[float]]:
    """One stlrom online step: add the sample, then driver.get_online_rob -> [rob, lo, hi]."""
    clock = iter(range(1 << 62))

    def step(s: dict[str, float]) -> list[float]:
        d.add_sample([float(next(clock)), s["x"], s["y"]])
        return d.get_online_rob("phi", 0.0)[1:]

    return step


def bench_online(cfg: Config, rt: Rtamt | None, sr: Stlrom | None, res: dict) -> None:
    steps = cfg.online_steps
    section(f"4. Online monitors, microseconds per step (median over {steps} steps x "
            f"{cfg.online_runs} runs)")
    try:
        from stepstl.stl.monitor import Monitor, SignalMonitor
    except ImportError as exc:
        note(f"stepstl.stl.monitor not importable ({exc}); online rows skipped")
        return
    rng = np.random.default_rng(SEED + 7)
    x, y = rng.standard_normal(steps), rng.standard_normal(steps)
    samples = _samples(x, y)
    rt_inputs = [[("x", a), ("y", b)] for a, b in zip(x.tolist(), y.tolist())]
    tr = {"x": x, "y": y}
    res["online"] = {}
    rows, vrows = [], []
    for k, text in FORMULAS.items():
        phi = parse(text)
        h = int(horizon(phi))
        offline = robustness_signal(phi, tr)
        cell: dict[str, Any] = {}
        # warm-up: import paths, caches
        wm = SignalMonitor(phi)
        for s in samples[: min(steps, 2 * h + 50)]:
            wm.update(s)
        times, outs = [], None
        for _ in range(cfg.online_runs):
            mon = SignalMonitor(phi)
            t, outs = _per_step(mon.update, samples)
            times.append(t)
            rest = mon.finish()
        ours_t = np.concatenate(times)
        cell["ours"] = _stats(ours_t)
        emitted = [v for v in outs if v is not None]
        if rest is not None:
            emitted += [float(v) for v in (rest if not np.isscalar(rest) else [rest])]
        emitted = np.array(emitted, float)
        cell["ours_check"] = {
            "none_steps": int(sum(v is None for v in outs)), "expected_none": h,
            "vs_offline": mismatch(emitted[: steps], offline[: len(emitted)]),
            "emitted": int(emitted.size),
        }
        if rt is not None:
            rtimes, routs = [], None
            for _ in range(cfg.online_runs):
                spec = rt.online_spec(to_rtamt(phi, until_rewrite=True))
                counter = iter(range(steps))
                t, routs = _per_step(lambda inp: spec.update(next(counter), inp), rt_inputs)
                rtimes.append(t)
            cell["rtamt"] = _stats(np.concatenate(rtimes))
            r_on = np.array(routs[h:], float)  # at step i >= H: rho(i - H)
            r_off = rt.values(rt.offline_spec(to_rtamt(phi, until_rewrite=True)).evaluate(
                rt.dataset(x, y)))
            cell["rtamt_check"] = {
                "online_vs_own_offline": mismatch(r_on, r_off[: r_on.size]),
                "online_vs_ours": mismatch(r_on, offline[: r_on.size]),
                "offline_vs_ours": mismatch(r_off, offline),
            }
        # Monitor: robust satisfaction interval at t = 0, over the first H + 1 steps
        first = samples[: h + 1]
        reps = max(3, 2000 // (h + 1))
        vt = []
        for _ in range(reps):
            m0 = Monitor(phi)
            t, verdicts = _per_step(m0.update, first)
            vt.append(t)
        cell["verdict"] = _stats(np.concatenate(vt))
        lt = []
        for _ in range(cfg.online_runs):
            m1 = Monitor(phi)
            t, _out = _per_step(m1.update, samples)
            lt.append(t)
        cell["verdict_long"] = _stats(np.concatenate(lt))
        rho0 = float(offline[0])
        last = verdicts[-1]
        lo_ok = all(v.rho_lo <= rho0 + 1e-9 and v.rho_hi >= rho0 - 1e-9 for v in verdicts)
        cell["verdict_check"] = {"rho0": rho0, "final": [float(last.rho_lo), float(last.rho_hi)],
                                 "status": str(last.status), "all_contain_rho0": bool(lo_ok)}
        crash = _stlrom_online_crashes(to_stlrom(phi), first) if sr is not None else None
        if crash:
            note(f"{k}: stlrom's online monitor {crash} (probed in a subprocess); row skipped")
            cell["stlrom_online_check"] = {"crash": crash}
        if sr is not None and not crash:
            st, bounds = [], []
            for _ in range(reps):
                d = sr.driver({"phi": to_stlrom(phi)})
                t, bounds = _per_step(_stlrom_online_step(d), first)
                st.append(t)
            cell["stlrom_online"] = _stats(np.concatenate(st))
            excl = [i for i, (lo, hi) in enumerate(bounds) if not lo - 1e-9 <= rho0 <= hi + 1e-9]
            cell["stlrom_online_check"] = {"final": list(bounds[-1]),
                                           "steps_excluding_rho0": len(excl),
                                           "first_excluding": excl[:1]}
        res["online"][k] = cell
        rtm = cell.get("rtamt", {}).get("median_us")
        rself = cell.get("rtamt_check", {}).get("online_vs_own_offline")
        rows.append([k, h, f"{cell['ours']['median_us']:.2f}", f"{cell['ours']['mean_us']:.2f}",
                     f"{rtm:.1f}" if rtm else "-",
                     f"{rtm / cell['ours']['median_us']:.2f}x" if rtm else "-",
                     "ok" if cell["ours_check"]["vs_offline"]["mismatches"] == 0 else "MISMATCH",
                     (f"{rself['mismatches']}/{rself['n']}"
                      + (f" (first t={rself['first']}: {rself['first_a']:.4f} vs "
                         f"{rself['first_b']:.4f})" if rself["mismatches"] else ""))
                     if rself else "-"])
        sm = cell.get("stlrom_online", {}).get("median_us")
        vrows.append([k, h + 1, f"{cell['verdict']['median_us']:.2f}",
                      f"{cell['verdict']['mean_us']:.2f}",
                      f"{cell['verdict_long']['median_us']:.2f}",
                      f"{sm:.2f}" if sm else "-",
                      f"{sm / cell['verdict']['median_us']:.2f}x" if sm else "-",
                      "yes" if lo_ok else "NO",
                      (str(cell["stlrom_online_check"]["steps_excluding_rho0"])
                       if sm else cell.get("stlrom_online_check", {}).get("crash", "-"))])
    print("SignalMonitor (emits rho(k - H) at step k) against rtamt's pastified online monitor "
          "(until rewritten to ours):\n")
    print(md_table(["formula", "H", "ours median us", "ours mean us", "rtamt median us",
                    "rtamt / ours", "ours == offline", "rtamt online != its offline"], rows))
    print("\nMonitor.update (robust satisfaction interval of rho(0)) against stlrom's online "
          "loop (add_sample + get_online_rob on one driver), over the first H + 1 steps; ours "
          f"also over {steps} steps (after H + 1 the verdict is final):\n")
    print(md_table(["formula", "steps", "ours median us", "ours mean us",
                    f"ours median us, {steps} steps", "stlrom median us", "stlrom / ours",
                    "ours contains rho(0)", "stlrom steps excluding rho(0)"], vrows))


def bench_smooth(cfg: Config, res: dict) -> None:
    section("5. Smooth robustness of F3, forward + backward, B = 1024, T = 128, median ms")
    torch = optional("torch")
    try:
        from stepstl.stl.smooth import smooth_robustness
    except ImportError as exc:
        note(f"stepstl.stl.smooth not importable ({exc}); smooth rows skipped")
        return
    if torch is None:
        return
    phi = parse(FORMULAS["F3"])
    B, T, beta = 1024, 128, 10.0
    rng = np.random.default_rng(SEED + 3)
    xn, yn = rng.standard_normal((B, T)), rng.standard_normal((B, T))
    from stepstl.stl.smooth import THREADS_DEFAULT

    res["smooth"] = {"torch_threads_default": THREADS_DEFAULT,
                     "torch_threads_at_start": torch.get_num_threads()}
    rows = []
    for dtype in (torch.float32, torch.float64):
        x = torch.tensor(xn, dtype=dtype, requires_grad=True)
        y = torch.tensor(yn, dtype=dtype, requires_grad=True)
        for method in ("softmax", "logsumexp"):
            def step(threads: int | None | str = "default", method: str = method) -> None:
                x.grad = y.grad = None
                smooth_robustness(phi, {"x": x, "y": y}, beta=beta, method=method,
                                  threads=threads).sum().backward()
            # the default policy and two threads, in alternating rounds (same load)
            cells = measure_interleaved({
                "default": Contender(step, cfg.smooth_reps),
                "2 threads": Contender(lambda step=step: step(2), cfg.smooth_reps,
                                       budget_s=10.0),
            }, warmup=2)
            torch.set_num_threads(THREADS_DEFAULT or torch.get_num_threads())
            t = cells["default"]
            res["smooth"][f"ours/{method}/{dtype}"] = asdict(t)
            res["smooth"][f"ours-2threads/{method}/{dtype}"] = asdict(cells["2 threads"])
            cpu_ms = f"{t.cpu_median * 1e3:.3g}" if t.cpu_median and THREADS_DEFAULT == 1 else "-"
            rows.append([f"ours ({method}), default: {THREADS_DEFAULT} thread",
                         str(dtype).replace("torch.", ""), fmt_s(t), f"{t.min * 1e3:.3g}", cpu_ms,
                         "-"])
            t2 = cells["2 threads"]
            rows.append([f"ours ({method}), threads=2", str(dtype).replace("torch.", ""),
                         fmt_s(t2), f"{t2.min * 1e3:.3g}", "-",
                         f"2 threads / default: {t2.median / t.median:.2f}"])
    jax, stljax = optional("jax"), optional("stljax.formula")
    if jax is not None and stljax is not None:
        jnp = jax.numpy
        formula = to_stljax(phi, ["x", "y"], stljax)
        sig = jnp.asarray(np.stack([xn, yn], axis=-1), dtype=jnp.float32)  # (B, T, 2)
        for method in ("softmax", "logsumexp"):
            def total(s: Any, method: str = method) -> Any:
                rob = jax.vmap(lambda one: formula.robustness(
                    one, approx_method=method, temperature=beta))(s)
                return rob.sum()
            f = jax.jit(jax.value_and_grad(total))
            t = measure(lambda: jax.block_until_ready(f(sig)), cfg.smooth_reps, warmup=2)
            res["smooth"][f"stljax/{method}/float32"] = asdict(t)
            ours = Timing(**res["smooth"][f"ours/{method}/torch.float32"])
            rows.append([f"stljax ({method}, jit)", "float32", fmt_s(t), f"{t.min * 1e3:.3g}",
                         "-", ratio(t, ours)])
        # Value check: stljax exact (approx_method="true") against ours, at t = 0.
        exact = jax.vmap(lambda one: formula.robustness(one))(sig)
        ours_exact = robustness(phi, {"x": xn.astype(np.float32).astype(float),
                                      "y": yn.astype(np.float32).astype(float)}, 0)
        res["smooth"]["stljax_exact_vs_ours"] = mismatch(np.asarray(exact, float), ours_exact, 1e-6)
    print("CPU ms: the calling thread's CPU time (time.thread_time), median of the same calls; "
          "with one torch thread that is all of the work, and load from other processes does "
          "not inflate it.\n")
    print(md_table(["implementation", "dtype", "fwd+bwd ms", "min ms", "CPU ms",
                    "stljax / ours (same method)"], rows))
    if "stljax_exact_vs_ours" in res["smooth"]:
        print(f"\nstljax exact robustness at t = 0 against ours (float32 inputs): "
              f"{res['smooth']['stljax_exact_vs_ours']}")
    print(f"(thread policy: stepstl.stl.smooth.THREADS_DEFAULT = {THREADS_DEFAULT}; stljax runs "
          "with jax's own threads)")


def crosscheck(rt: Rtamt | None, sr: Stlrom | None, res: dict) -> None:
    section("6. Value cross-checks (N = 1000), samples that disagree / samples compared")
    if rt is None and sr is None:
        note("no peer available: cross-checks skipped")
        return
    n = 1000
    rng = np.random.default_rng(SEED + 11)
    x, y = rng.standard_normal(n), rng.standard_normal(n)
    tr = {"x": x, "y": y}
    res["crosscheck"] = {}
    cases = dict(FORMULAS)
    # Until: point intervals, shifted windows, nested operands (the rewrite identity).
    for lo, hi in ((0, 0), (0, 1), (3, 3), (2, 7), (5, 15), (0, 30)):
        cases[f"U[{lo},{hi}]"] = f"(x > 0) U[{lo},{hi}] (y > 0.5)"
    cases["U nested"] = "(F[0,3](x > 0.5)) U[1,9] (G[0,2](y > -0.3))"
    cases["or-nest"] = "(x >= 0) | F[0,1](y >= 0)"
    rows = []
    for k, text in cases.items():
        phi = parse(text)
        h = int(horizon(phi))
        ours = robustness_signal(phi, tr)
        has_until = "U" in text
        cell: dict[str, Any] = {}
        if rt is not None:
            raw = rt.values(rt.offline_spec(to_rtamt(phi)).evaluate(rt.dataset(x, y)))
            cell["rtamt_raw"] = mismatch(ours, raw)
            if has_until:
                rw = rt.values(rt.offline_spec(to_rtamt(phi, until_rewrite=True)).evaluate(
                    rt.dataset(x, y)))
                cell["rtamt_rewritten"] = mismatch(ours, rw)
        point_until = any(isinstance(s, Until) and s.lo == s.hi for s in _nodes(phi))
        if sr is not None and not point_until and n - 1 - h > 0:
            d = sr.driver({"phi": to_stlrom(phi)}, x, y)
            m = sr.monitor(d, "phi")
            m.eval_rob(0.0, float(n - 1 - h))
            vals = sr.signal_values(m, n - h)  # windows that fit: t in [0, n-1-h]
            cell["stlrom"] = mismatch(ours[: n - h], vals)
        res["crosscheck"][k] = cell

        def cnt(c: dict | None) -> str:
            if c is None:
                return "-"
            s = f"{c['mismatches']}/{c['n']}"
            return s + (f" (max diff {c['max_abs_diff']:.3g})" if c["mismatches"] else "")

        rows.append([k, text, cnt(cell.get("rtamt_raw")), cnt(cell.get("rtamt_rewritten")),
                     cnt(cell.get("stlrom")) if "stlrom" in cell else
                     ("skipped (point until)" if point_until else "-")])
    print(md_table(["case", "ours", "rtamt as written", "rtamt a U (a & b)",
                    "stlrom (windows that fit)"], rows))
    # rtamt's online monitor against its own offline result (pastify bug on nested formulas).
    if rt is not None:
        orows = []
        for text in ("(x >= 0) | F[0,1](y >= 0)", "F[0,1](y >= 0)", FORMULAS["F3"]):
            phi = parse(text)
            h = int(horizon(phi))
            spec = rt.online_spec(to_rtamt(phi))
            on = np.array([spec.update(i, [("x", a), ("y", b)])
                           for i, (a, b) in enumerate(zip(x.tolist(), y.tolist()))][h:], float)
            off = rt.values(rt.offline_spec(to_rtamt(phi)).evaluate(rt.dataset(x, y)))
            mm = mismatch(on, off[: on.size])
            res["crosscheck"][f"rtamt online: {text}"] = mm
            ex = (f"first t={mm['first']}: online {mm['first_a']:.4f}, offline {mm['first_b']:.4f}"
                  if mm["mismatches"] else "")
            orows.append([text, f"{mm['mismatches']}/{mm['n']}", ex])
        print("\nrtamt online (output at step i is rho(i - H)) against rtamt offline, same trace:\n")
        print(md_table(["formula", "disagree", "example"], orows))
    # rtamt crashes offline on a 1-sample trace; ours returns the value.
    one = {"x": np.array([0.5]), "y": np.array([-0.5])}
    msg = "ours: " + ", ".join(f"{k}={robustness(parse(v), one, 0):.2f}"
                               for k, v in list(FORMULAS.items())[:3])
    if rt is not None:
        try:
            rt.offline_spec(to_rtamt(parse(FORMULAS["F1"]))).evaluate(rt.dataset(one["x"], one["y"]))
            msg += "; rtamt: ok"
        except Exception as exc:  # noqa: BLE001 -- report whatever rtamt raises
            msg += f"; rtamt on F1: {type(exc).__name__}: {str(exc)[:80]}"
    print(f"\n1-sample trace: {msg}")
    res["crosscheck"]["one_sample"] = msg


def _nodes(phi: Formula) -> list[Formula]:
    out, stack = [], [phi]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(n.children())
    return out


def summary(cfg: Config, res: dict) -> None:
    section("7. Targets")
    rows = []
    big = cfg.sizes[-1]
    off = res.get("offline", {})
    for k in FORMULAS:
        c = off.get(k, {}).get(big)
        if not c:
            continue
        ours = Timing(**c["ours"])
        sr_t = Timing(**c["stlrom"]) if "stlrom" in c else None
        rt_t = Timing(**c["rtamt"]) if "rtamt" in c else None
        ok_ms = ours.median * 1e3 < TARGET_OFFLINE_MS
        rows.append([f"offline {k} N={big:.0e} < {TARGET_OFFLINE_MS:g} ms",
                     f"{ours.median * 1e3:.1f} ms", "PASS" if ok_ms else "FAIL"])
        if sr_t:
            r = sr_t.median / ours.median
            rows.append([f"offline {k} >= {TARGET_VS_STLROM:g}x stlrom", f"{r:.1f}x",
                         "PASS" if r >= TARGET_VS_STLROM else "FAIL"])
        if rt_t:
            r = rt_t.median / ours.median
            rows.append([f"offline {k} >= {TARGET_VS_RTAMT:g}x rtamt"
                         + (" (rtamt extrap.)" if rt_t.extrapolated else ""), f"{r:,.0f}x",
                         "PASS" if r >= TARGET_VS_RTAMT else "FAIL"])
    # Shape checks (complexity, not latency) use the min of the repeats: on a shared machine a
    # burst of load on one cell would otherwise decide them.
    if "widths" in res:
        a = res["widths"][WIDTHS[0]]["ours"]["min"]
        b = res["widths"][WIDTHS[-1]]["ours"]["min"]
        rows.append([f"flat in width: G[0,{WIDTHS[-1]}] / G[0,{WIDTHS[0]}] <= 2 (mins)",
                     f"{b / a:.2f}", "PASS" if b / a <= 2 else "FAIL"])
    if len(cfg.sizes) >= 2 and off:
        prev = cfg.sizes[-2]
        worst = max(off[k][big]["ours"]["min"] / off[k][prev]["ours"]["min"] for k in off)
        lim = 1.3 * big / prev
        rows.append([f"linear in N: worst t({big:.0e})/t({prev:.0e}) <= {lim:g} (mins)",
                     f"{worst:.2f}", "PASS" if worst <= lim else "FAIL"])
    for k, c in res.get("online", {}).items():
        m = c["ours"]["median_us"]
        rows.append([f"online {k} median < {TARGET_ONLINE_US:g} us", f"{m:.2f} us",
                     "PASS" if m < TARGET_ONLINE_US else "FAIL"])
        if "rtamt" in c:
            r = c["rtamt"]["median_us"]
            rows.append([f"online {k} faster than rtamt", f"{r / m:.2f}x",
                         "PASS" if r > m else "FAIL"])
    # issue 17
    for k, c in res.get("t0", {}).items():
        tm = c["times"]
        if "stlrom" in tm:
            r = tm["stlrom"]["median"] / tm["ours"]["median"]
            rows.append([f"t=0 {k} >= {TARGET_T0_VS_STLROM:g}x stlrom loaded eval_rob",
                         f"{r:.2f}x", "PASS" if r >= TARGET_T0_VS_STLROM else "FAIL"])
            if tm["stlrom"].get("cpu_median") and tm["ours"].get("cpu_median"):
                r = tm["stlrom"]["cpu_median"] / tm["ours"]["cpu_median"]
                rows.append([f"  same, CPU time", f"{r:.2f}x",
                             "PASS" if r >= TARGET_T0_VS_STLROM else "FAIL"])
    for k, c in res.get("online", {}).items():
        for key, what in (("verdict", "first H+1 steps"), ("verdict_long", "1e4 steps")):
            if key in c:
                m = c[key]["median_us"]
                rows.append([f"Monitor {k} median <= {TARGET_MONITOR_US:g} us, {what}",
                             f"{m:.2f} us", "PASS" if m <= TARGET_MONITOR_US else "FAIL"])
    for k in ("F1", "F2"):
        c = off.get(k, {}).get(big)
        if c and "numpy" in c:
            r = c["ours"]["median"] / c["numpy"]["median"]
            rows.append([f"offline {k} N={big:.0e} within {TARGET_VS_NUMPY_PASS:g}x one np.minimum",
                         f"{r:.2f}x", "PASS" if r <= TARGET_VS_NUMPY_PASS else "FAIL"])
            if c["ours"].get("cpu_median") and c["numpy"].get("cpu_median"):
                r = c["ours"]["cpu_median"] / c["numpy"]["cpu_median"]
                rows.append(["  same, CPU time", f"{r:.2f}x",
                             "PASS" if r <= TARGET_VS_NUMPY_PASS else "FAIL"])
    sm = res.get("smooth", {})
    for key in ("ours/softmax/torch.float32", "ours/logsumexp/torch.float32",
                "ours/softmax/torch.float64", "ours/logsumexp/torch.float64"):
        if key in sm:
            v = sm[key]["median"] * 1e3
            rows.append([f"smooth F3 fwd+bwd {key[5:]} < {TARGET_SMOOTH_MS:g} ms", f"{v:.1f} ms",
                         "PASS" if v < TARGET_SMOOTH_MS else "FAIL"])
            if sm[key].get("cpu_median") and sm.get("torch_threads_default") == 1:
                v = sm[key]["cpu_median"] * 1e3
                rows.append(["  same, CPU time", f"{v:.1f} ms",
                             "PASS" if v < TARGET_SMOOTH_MS else "FAIL"])
    print(md_table(["target", "measured", "result"], rows))
    res["targets"] = rows


def machine() -> dict[str, Any]:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "affinity": len(os.sched_getaffinity(0)), "cpu": cpu,
            "python": platform.python_version(), "numpy": np.__version__,
            "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "loadavg_start": os.getloadavg()}


def refuse_existing(ap: argparse.ArgumentParser, force: bool, *paths: str | None) -> None:
    """Stop before a long run rather than overwrite a results file unasked."""
    from stepstl.errors import OutputExistsError, fresh_output

    for path in paths:
        if path:
            try:
                fresh_output(path, overwrite=force)
            except OutputExistsError as exc:
                ap.error(str(exc))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 1e5, fewer repeats (< 1 min)")
    ap.add_argument("--json", metavar="PATH", help="write the raw numbers to PATH")
    ap.add_argument("--only", default="offline,widths,t0,online,smooth,check",
                    help="comma-separated sections to run (default: all)")
    ap.add_argument("--force", action="store_true", help="overwrite --json PATH if it exists")
    args = ap.parse_args(argv)
    refuse_existing(ap, args.force, args.json)
    cfg = config(args.quick)
    only = set(args.only.split(","))
    res: dict[str, Any] = {"config": asdict(cfg), "machine": machine()}
    print("# STL speed benchmark (issues 2 and 17)\n")
    mach = res["machine"]
    print(f"{mach['date_utc']}; {mach['cpu']}; nproc {mach['nproc']}; python {mach['python']}; "
          f"numpy {mach['numpy']}; load average at start {mach['loadavg_start'][0]:.2f}")
    rt_mod, sr_mod = optional("rtamt"), optional("stlrom")
    rt = Rtamt(rt_mod) if rt_mod is not None else None
    sr = Stlrom(sr_mod) if sr_mod is not None else None
    res["versions"] = {d: version(d) for d in ("stepstl", "rtamt", "stlrom", "stljax", "jax",
                                                "torch")}
    print("versions: " + ", ".join(f"{k} {v}" for k, v in res["versions"].items()))
    print(f"mode: {'quick' if cfg.quick else 'full'}; sizes {[f'{n:.0e}' for n in cfg.sizes]}; "
          f"random traces x, y ~ N(0, 1), seed {SEED}")
    data = traces(cfg.sizes)
    t_start = time.perf_counter()
    if "offline" in only:
        bench_offline(cfg, data, rt, sr, res)
    if "widths" in only:
        bench_widths(cfg, data, sr, res)
    if "t0" in only:
        bench_t0(cfg, data, rt, sr, res)
    if "online" in only:
        bench_online(cfg, rt, sr, res)
    if "smooth" in only:
        bench_smooth(cfg, res)
    if "check" in only:
        crosscheck(rt, sr, res)
    summary(cfg, res)
    res["machine"]["loadavg_end"] = os.getloadavg()
    res["wall_s"] = time.perf_counter() - t_start
    print(f"\nwall time {res['wall_s']:.0f} s; load average at end "
          f"{res['machine']['loadavg_end'][0]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1, default=str)
        print(f"raw numbers written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
