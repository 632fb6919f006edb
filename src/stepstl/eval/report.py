"""Rates with Wilson 95 % intervals, and the report of an experiment: markdown + CSV tables,
a bar chart per constraint group (``OUT/<experiment>_groups.png``), RQ3's recovery table, and
an HTML index (``OUT/index.html``) linking every trial's run report and history.

matplotlib (Agg) is imported only inside :func:`plot_groups`."""

from __future__ import annotations

import csv
import html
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
    if experiment == "rq3" or any(r.experiment == "rq3" for r in results):
        lines += _recovery_lines(results)
        write_recovery_csv(results, folder / f"{experiment}_recovery.csv")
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
    if results:
        try:
            plot_groups(results, folder / f"{experiment}_groups.png",
                        f"{experiment}: safe success by group")
        except ImportError:
            pass  # no matplotlib: tables only
    write_index(results, folder, experiment)
    return md


@dataclass(frozen=True)
class Recovery:
    """RQ3 counts of one arm: first attempts that knocked the stack, and how many of those
    were corrected (the stack done on the settled end state) after one recall (by attempt 2)
    and after at most two (within attempt 3)."""

    arm: str
    trials: int
    knocked: int
    by_2: int
    within_3: int


def first_attempt_knocked(r: TrialResult) -> bool:
    """A ground-truth knock before the first recall (or at all, when there was none)."""
    end = r.recall_times[0] if r.recall_times else math.inf
    return any(float(k["time"]) <= end for k in r.knocks)


def recovery(results: list[TrialResult]) -> list[Recovery]:
    """:class:`Recovery` per arm, sorted by arm."""
    out = []
    for arm in sorted({r.arm for r in results}):
        rs = [r for r in results if r.arm == arm]
        knocked = [r for r in rs if first_attempt_knocked(r)]
        out.append(Recovery(arm, len(rs), len(knocked),
                            sum(r.done and len(r.recall_times) <= 1 for r in knocked),
                            sum(r.done and len(r.recall_times) <= 2 for r in knocked)))
    return out


def _recovery_lines(results: list[TrialResult]) -> list[str]:
    lines = ["## RQ3: recovery after a knocked first attempt", "",
             "Knocked = a cube displaced more than 3 cm while nobody held it, before the first "
             "recall (stepstl.eval.oracle.knocks, from the simulator). Corrected = the stack "
             "stands on the settled end state (every `at` check), after 1 recall (by attempt 2) "
             "or at most 2 (within attempt 3).", "",
             "| arm | trials | first attempt knocked | corrected by attempt 2 | Wilson 95 % | "
             "within attempt 3 | Wilson 95 % | done (all trials) |", "|---|---|---|---|---|---|---|---|"]
    for rec in recovery(results):
        lo2, hi2 = wilson(rec.by_2, rec.knocked)
        lo3, hi3 = wilson(rec.within_3, rec.knocked)
        done = sum(r.done for r in results if r.arm == rec.arm)
        lines.append(f"| {rec.arm} | {rec.trials} | {rec.knocked} | {rec.by_2}/{rec.knocked} | "
                     f"{lo2:.0%}-{hi2:.0%} | {rec.within_3}/{rec.knocked} | {lo3:.0%}-{hi3:.0%} "
                     f"| {done}/{rec.trials} |")
    lines += ["", "### what each repair changed", ""]
    for r in sorted(results, key=lambda r: r.key):
        knocked = "knocked" if first_attempt_knocked(r) else "no knock"
        changes = "; ".join(r.revisions) or "no recall"
        lines.append(f"- {r.arm} / seed {r.seed} ({knocked}, {'done' if r.done else 'not done'}, "
                     f"{len(r.recall_times)} recalls): {changes}")
    lines.append("")
    return lines


def write_recovery_csv(results: list[TrialResult], path: str | Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["arm", "trials", "knocked", "by_attempt_2", "within_attempt_3"])
        for rec in recovery(results):
            w.writerow([rec.arm, rec.trials, rec.knocked, rec.by_2, rec.within_3])


def plot_groups(results: list[TrialResult], path: str | Path, title: str) -> Path:
    """A bar chart of safe success per constraint group and arm, with Wilson 95 % intervals
    as error bars (the seed's figure); returns ``path``."""
    from stepstl.errors import require_package

    require_package("matplotlib", extra="sim", purpose="drawing the evaluation bar chart")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs = rates(results, "group")
    groups = sorted({r.label for r in rs})
    arms = sorted({r.arm for r in rs})
    width = 0.8 / max(len(arms), 1)
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(groups), 3.2))
    for j, arm in enumerate(arms):
        xs, ys, err = [], [], [[], []]
        for i, g in enumerate(groups):
            r = next((r for r in rs if r.label == g and r.arm == arm), None)
            if r is None:
                continue
            lo, hi = r.interval
            p = r.k / r.n
            xs.append(i + (j - (len(arms) - 1) / 2) * width)
            ys.append(p)
            # the Wilson bounds can miss p by a rounding error at 0/n and n/n
            err[0].append(max(p - lo, 0.0))
            err[1].append(max(hi - p, 0.0))
        ax.bar(xs, ys, width, yerr=err, capsize=3, label=arm)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("safe success")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def write_index(results: list[TrialResult], out: str | Path, experiment: str) -> Path:
    """``OUT/index.html``: the experiment's tables and chart, and one row per trial with its
    verdict, cause and links to its run report and history (relative links)."""
    folder = Path(out).resolve()

    def link(p: str, text: str) -> str:
        if not p:
            return ""
        q = Path(p)
        try:
            q = q.resolve().relative_to(folder)
        except ValueError:
            pass
        return f'<a href="{html.escape(q.as_posix())}">{text}</a>'

    rows = []
    for r in sorted(results, key=lambda r: r.key):
        ok = "safe success" if r.safe_success else ("done, unsafe" if r.done else "failed")
        rows.append(f"<tr><td>{html.escape(r.task)}</td><td>{html.escape(r.arm)}</td>"
                    f"<td>{r.seed}</td><td>{ok}</td><td>{r.recalls}</td>"
                    f"<td>{html.escape(r.cause)}</td><td>{link(r.report, 'report')} "
                    f"{link(r.history, 'history')}</td></tr>")
    chart = f"{experiment}_groups.png"
    page = ["<!doctype html><meta charset='utf-8'>",
            f"<title>stepstl eval {html.escape(experiment)}</title>",
            f"<h1>{html.escape(experiment)}</h1>",
            f"<p><a href='{experiment}.md'>tables (markdown)</a> · "
            f"<a href='{experiment}.csv'>CSV</a></p>",
            f"<img src='{chart}' alt='safe success by group'>" if (folder / chart).exists()
            else "",
            "<table border='1' cellspacing='0' cellpadding='3'>",
            "<tr><th>task</th><th>arm</th><th>seed</th><th>verdict</th><th>recalls</th>"
            "<th>cause</th><th>files</th></tr>", *rows, "</table>"]
    path = folder / "index.html"
    path.write_text("\n".join(page) + "\n", encoding="utf-8")
    return path
