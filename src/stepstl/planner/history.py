"""What System 2 reads from the recall history: a summary, not hundreds of raw records.

The loop hands a recall the last L history records (``RunConfig.history_length``), as
``HistoryRecord.to_dict()`` dicts. :func:`summarize` turns them into per-clause robustness over
time (sampled), the step at which each clause's robustness began its last fall, the least
margin of every signal channel and every whole-task invariant, and the events; the LLM prompt
shows :meth:`HistorySummary.text`, and the offline repair cites the facts it used.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: Samples of each clause's robustness the summary keeps (evenly spaced, the last included).
SAMPLES = 8


@dataclass(frozen=True)
class Least:
    """The least value of a series in the history and the step it was reached at."""

    value: float
    step: int


@dataclass(frozen=True)
class HistorySummary:
    """A recall history summarized; see the module docstring.

    Attributes:
        records: how many records the history holds.
        first_step, last_step: task steps of the oldest and newest records.
        first_time, last_time: the same in seconds.
        samples: the sampled records ``(step, subtask, {label: (rho_lo, rho_hi)})``.
        falling_since: ``{label: step}`` where the clause's ``rho_hi`` began its last
            uninterrupted fall up to the newest record (labels whose ``rho_hi`` falls at the end).
        least_signal: ``{channel: Least}`` of every signal channel's margin.
        least_invariant: ``{label: Least}`` of every whole-task invariant's margin.
        events: ``(step, kind, detail)`` of every event, oldest first.
    """

    records: int
    first_step: int
    last_step: int
    first_time: float
    last_time: float
    samples: tuple[tuple[int, int, Mapping[str, tuple[float, float]]], ...]
    falling_since: Mapping[str, int]
    least_signal: Mapping[str, Least]
    least_invariant: Mapping[str, Least]
    events: tuple[tuple[int, str, str], ...]

    def text(self) -> str:
        """The summary for a prompt: a few compact lines."""
        if self.records == 0:
            return "(no history records)"
        head = (f"{self.records} records, steps {self.first_step}..{self.last_step} "
                f"({self.first_time:.2f}..{self.last_time:.2f} s); robustness sampled at "
                f"{len(self.samples)} of them:")
        lines = [head]
        for step, sub, rob in self.samples:
            lines.append(json.dumps({"step": step, "subtask": sub,
                                     "robustness": {k: [_num(lo), _num(hi)]
                                                    for k, (lo, hi) in rob.items()}},
                                    separators=(",", ":")))
        if self.falling_since:
            lines.append("rho_hi falling since: " + ", ".join(
                f"{k} at step {s}" for k, s in sorted(self.falling_since.items())))
        if self.least_signal:
            lines.append("least signal margins: " + ", ".join(
                f"{k} {v.value:.4g} at step {v.step}"
                for k, v in sorted(self.least_signal.items(), key=lambda kv: kv[1].value)[:8]))
        if self.least_invariant:
            lines.append("least whole-task invariant margins: " + ", ".join(
                f"{k} {v.value:.4g} at step {v.step}"
                for k, v in sorted(self.least_invariant.items(),
                                   key=lambda kv: kv[1].value)[:5]))
        lines.append("events:" if self.events else "events: none")
        for step, kind, detail in self.events:
            lines.append(json.dumps({"step": step, "kind": kind, "detail": detail},
                                    separators=(",", ":")))
        return "\n".join(lines)


def summarize(history: Sequence[Mapping[str, Any]], samples: int = SAMPLES) -> HistorySummary:
    """Summarize ``HistoryRecord.to_dict()`` records (oldest first)."""
    recs = [r for r in history if isinstance(r, Mapping) and "step" in r]
    if not recs:
        return HistorySummary(0, 0, 0, 0.0, 0.0, (), {}, {}, {}, ())
    n = len(recs)
    picks = sorted({round(i * (n - 1) / max(samples - 1, 1)) for i in range(min(samples, n))})
    sampled = tuple((int(recs[i]["step"]), int(recs[i].get("subtask", 0)),
                     {k: (_float(v[0]), _float(v[1]))
                      for k, v in (recs[i].get("robustness") or {}).items()})
                    for i in picks)
    return HistorySummary(
        records=n, first_step=int(recs[0]["step"]), last_step=int(recs[-1]["step"]),
        first_time=float(recs[0].get("time", 0.0)), last_time=float(recs[-1].get("time", 0.0)),
        samples=sampled, falling_since=_falling(recs),
        least_signal=_least(recs, "signals"), least_invariant=_least(recs, "invariants"),
        events=tuple((int(e.get("step", r["step"])), str(e.get("kind", "")),
                      str(e.get("detail", "")))
                     for r in recs for e in (r.get("events") or ()) if isinstance(e, Mapping)))


def _falling(recs: list[Mapping[str, Any]]) -> dict[str, int]:
    """Per label, the step where ``rho_hi`` began falling, walking back from the newest record
    while each earlier value is at least the later one (and the fall is real)."""
    out: dict[str, int] = {}
    last = recs[-1].get("robustness") or {}
    for label in last:
        series = [(int(r["step"]), _float(r["robustness"][label][1])) for r in recs
                  if label in (r.get("robustness") or {})]
        series = [(s, v) for s, v in series if math.isfinite(v)]
        if len(series) < 2:
            continue
        i = len(series) - 1
        while i > 0 and series[i - 1][1] >= series[i][1]:
            i -= 1
        if series[i][1] > series[-1][1]:
            out[label] = series[i][0]
    return out


def _least(recs: list[Mapping[str, Any]], key: str) -> dict[str, Least]:
    out: dict[str, Least] = {}
    for r in recs:
        for k, v in (r.get(key) or {}).items():
            x = _float(v)
            if math.isfinite(x) and (k not in out or x < out[k].value):
                out[k] = Least(x, int(r["step"]))
    return out


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _num(x: float) -> float | str:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf" if x < 0 else "nan")
