"""Rates with Wilson 95 % intervals, and the markdown + CSV report of an experiment."""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from stepstl.eval.trial import TrialResult

Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of a rate of ``k`` successes in ``n`` trials
    (``(0, 1)`` when ``n == 0``)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Rate:
    """Safe successes ``k`` of ``n`` trials in one row of a table."""

    label: str
    arm: str
    k: int
    n: int

    @property
    def interval(self) -> tuple[float, float]:
        return wilson(self.k, self.n)


def rates(results: list[TrialResult], by: str) -> list[Rate]:
    """Safe-success rates grouped by ``by`` (``"group"`` or ``"task"``) and arm, sorted."""
    count: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    for r in results:
        c = count[(getattr(r, by), r.arm)]
        c[0] += int(r.safe_success)
        c[1] += 1
    return [Rate(label, arm, k, n) for (label, arm), (k, n) in sorted(count.items())]


def _row(r: Rate) -> list[str]:
    lo, hi = r.interval
    return [r.label, r.arm, f"{r.k}/{r.n}", f"{r.k / r.n:.0%}", f"{lo:.0%}-{hi:.0%}"]


def write_report(results: list[TrialResult], out: str | Path, experiment: str) -> Path:
    """Write ``OUT/<experiment>.md`` and ``OUT/<experiment>.csv``; return the markdown path.

    The markdown has a table by constraint group, one by task (safe success k/N, rate, Wilson
    95 % interval) and one line per failed trial with its cause and history file.
    """
    folder = Path(out)
    head = ["", "arm", "safe success", "rate", "Wilson 95 %"]
    lines = [f"# {experiment}: safe success", "",
             f"{len(results)} trials. Safe success = the task is done (every goal check holds "
             "on the settled end state) and every ground-truth check held for the whole "
             "episode, judged on the simulator's state by stepstl.eval.oracle.", ""]
    for by in ("group", "task"):
        lines += [f"## by {by}", "", "| " + " | ".join([by, *head[1:]]) + " |",
                  "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(_row(r)) + " |" for r in rates(results, by)]
        lines.append("")
    failures = [r for r in results if not r.safe_success]
    lines += ["## failures", ""]
    if not failures:
        lines.append("none")
    for r in sorted(failures, key=lambda r: r.key):
        hist = f" ([history]({Path(r.history).relative_to(folder.resolve())}))" if (
            r.history and Path(r.history).is_relative_to(folder.resolve())) else (
            f" (history {r.history})" if r.history else "")
        lines.append(f"- {r.task} / {r.arm} / seed {r.seed}: {r.cause or r.status.value}{hist}")
    md = folder / f"{experiment}.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with open(folder / f"{experiment}.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["by", "label", "arm", "k", "n", "rate", "wilson_lo", "wilson_hi"])
        for by in ("group", "task"):
            for r in rates(results, by):
                lo, hi = r.interval
                w.writerow([by, r.label, r.arm, r.k, r.n, f"{r.k / r.n:.4f}", f"{lo:.4f}",
                            f"{hi:.4f}"])
    return md
