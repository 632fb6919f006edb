"""The plan's timing taken as a whole: the windows, deadlines, earliest times, holds and waits of
all subtasks must be satisfiable one after the other, and the whole plan must fit the episode.

Subtasks run in order, so a subtask cannot complete before the one before it has ended. Walking
the subtasks with the earliest time each can end (motions counted as instantaneous, a lower
bound; a ``wait`` lasts its duration; a ``hold_for`` keeps the goal for its duration after the
completion; a window or ``not_before`` cannot complete before it opens) gives, for each deadline
or window end, the earliest time its subtask can complete. When that is later than the end, no
execution can meet the plan, and it is refused. Only task-anchored times are checked (the
formalizer writes every time with ``anchor: "task"``).
"""

from __future__ import annotations

from typing import Any

from stepstl.errors import PlannerError


def earliest_end(drafts: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """``(earliest completion, earliest end)`` of each subtask, in seconds from the start."""
    out: list[tuple[float, float]] = []
    t = 0.0
    for d in drafts:
        done = t
        hold = 0.0
        for c in d["constraints"]:
            if c.get("anchor", "task") != "task":
                continue
            if c["kind"] == "time_window":
                done = max(done, float(c["start"]))
            elif c["kind"] == "not_before":
                done = max(done, float(c["after"]))
            elif c["kind"] == "hold_for":
                hold = max(hold, float(c["duration"]))
        end = done + hold
        if d["skill"] == "wait":
            end = done + float(d["params"]["duration"])
        out.append((done, end))
        t = end
    return out


def check_timeline(drafts: list[dict[str, Any]], episode_s: float) -> None:
    """Refuse a plan whose times cannot all be met in order, or that outlasts the episode.

    Raises:
        PlannerError: a deadline or window that ends before its subtask can complete (the
            message names the earlier subtasks that make it so), or a plan whose waits and holds
            alone are longer than the platform's episode length.
    """
    times = earliest_end(drafts)
    for k, (d, (done, _)) in enumerate(zip(drafts, times)):
        for c in d["constraints"]:
            if c.get("anchor", "task") != "task":
                continue
            end = {"time_window": c.get("end"), "deadline": c.get("by")}.get(c["kind"])
            if end is None or float(end) >= done:
                continue
            before = [x["description"] for x in drafts[:k]
                      if x["skill"] == "wait" or any(
                          y["kind"] in ("time_window", "not_before", "hold_for")
                          for y in x["constraints"])]
            why = ("; ".join(before) if before else "its own earliest time")
            raise PlannerError(
                f"the time window of '{d['description']}' ('{c.get('text', c['kind'])}') ends at "
                f"{float(end):g} s, but the subtask cannot complete before {done:g} s (because "
                f"of: {why}); the plan's times cannot all be met in order: give a later time or "
                "reorder the steps")
    total = times[-1][1] if times else 0.0
    if total > episode_s:
        raise PlannerError(
            f"the plan's waits, holds and earliest times add up to {total:g} s, beyond the "
            f"platform's episode length ({episode_s:g} s, the longest task it runs); shorten "
            "them")


__all__ = ["check_timeline", "earliest_end"]
