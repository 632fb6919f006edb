"""One build path of the grounding pass: the subtasks so far and the planned world after them."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

from stepstl.planner.lexicon import Context
from stepstl.planner.rules.tree import Choice, Clause, Cond, Once


@dataclass
class State:
    """One build path: the subtasks so far and what the world looks like after them."""

    drafts: list[dict[str, Any]]
    held: str | None
    poses: dict[str, tuple[float, float, float]]
    ctx: Context
    skipped: list[str] = field(default_factory=list)
    #: (draft index, object, planned table-plane target) of every place / push / stack
    targets: list[tuple[int, str, tuple[float, float]]] = field(default_factory=list)
    over: str | None = None  # what the gripper last hovered over ("then release it")
    #: where the tool point is after the subtasks so far, when the plan fixes it (at the start,
    #: after go_home or a move to a point); None after a motion that ends anywhere else
    tool: tuple[float, float, float] | None = None

    def copy(self) -> State:
        return State(copy.deepcopy(self.drafts), self.held, dict(self.poses), self.ctx.copy(),
                      list(self.skipped), list(self.targets), self.over, self.tool)


def entity_words(entity: str) -> str:
    return "the " + entity.replace("_", " ")


def annotate(steps: list[Any], note: str) -> list[Any]:
    out: list[Any] = []
    for s in steps:
        if isinstance(s, Clause):
            c = copy.copy(s)
            c.notes = s.notes + (note,)
            out.append(c)
        elif isinstance(s, Choice):
            out.append(Choice(s.text, [annotate(a, note) for a in s.alternatives], s.labels,
                              s.nearest))
        elif isinstance(s, Once):
            out.append(Once(s.condition, s.achieve, annotate(s.then, note)))
        else:
            out.append(Cond(s.condition, annotate(s.then, note), annotate(s.otherwise, note)))
    return out


__all__ = ["State", "annotate", "entity_words"]
