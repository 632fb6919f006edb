"""Start-state checks: a plan whose first motion would start inside a keep-out zone.

The robot starts where it is (the home pose after a reset). When that pose is already inside a
zone an invariant of the first subtask keeps it out of (an ``avoid`` circle inflated by the
margin and the palm, a ``safe_height`` clearance, a ``max_height`` ceiling below the home
height), every plan starts violated and the monitor
would report it at the first step. :func:`start_violations` finds those clauses before
execution; :func:`leave_start_zones` returns the spec with a first move out of the zones
(straight out of an avoided circle at the current height, straight up over a safe-height
zone, or straight down under a ceiling, kept inside the workspace) and the violated task-wide constraints made local to every
subtask after that move, with their values unchanged (the user's distances stay the
user's). Each change is recorded in ``spec.revisions``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stepstl.compiler.plan import Plan
from stepstl.spec import Revision, Subtask, TaskSpec
from stepstl.stl.ast import Always, Predicate
from stepstl.stl.robustness import robustness
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

#: Kinds of invariant clauses checked at the start state.
CHECKED = ("avoid", "safe_height", "max_height")
#: How far beyond a zone's edge the move out of it ends, m.
BEYOND = 0.01


@dataclass(frozen=True)
class StartViolation:
    """An invariant of the first subtask that the start state already breaks.

    Attributes:
        kind: the clause kind (``avoid``, ``safe_height`` or ``max_height``).
        source: the clause's JSON path in the spec (``$.constraints[j]`` for task-wide ones).
        channel: the predicate channel it reads.
        margin: the channel's value at the start state (negative), m.
        words: the instruction words of the constraint.
    """

    kind: str
    source: str
    channel: str
    margin: float
    words: str

    def text(self) -> str:
        return (f"the start pose is inside the zone of {self.kind} ({self.words!r}, "
                f"{self.channel}) by {-self.margin:.4f} m: the first motion would start "
                f"violated; the plan leaves the zone first")


def start_violations(plan: Plan, scene: Scene, state: RobotState) -> list[StartViolation]:
    """The ``avoid`` / ``safe_height`` / ``max_height`` clauses of the first subtask negative at
    ``state``."""
    if not plan.subtasks:
        return []
    sub = plan.subtasks[0]
    z = sub.signals(state, scene)
    out = []
    for clause in sub.clauses:
        phi = clause.formula
        if clause.kind not in CHECKED or not isinstance(phi, Always) or phi.lo != 0:
            continue
        names = sorted(phi.arg.signals()) if isinstance(phi.arg, Predicate) else []
        if len(names) != 1:
            continue
        name = names[0]
        value = float(robustness(phi.arg, {name: np.array([float(z[name])])}))
        if value < 0:
            out.append(StartViolation(clause.kind, clause.source, name, value, clause.words))
    return out


def _exit_point(v: StartViolation, plan: Plan, scene: Scene,
                state: RobotState) -> tuple[float, float, float]:
    """Where the move out of ``v``'s zone ends, inside the workspace."""
    inst = plan.subtasks[0].channels[v.channel]
    x, y, z = (float(c) for c in np.asarray(state.ee_position, float).reshape(3))
    lo, hi = scene.platform.workspace_lo, scene.platform.workspace_hi
    if inst.predicate == "avoid":
        obs = scene.get(inst.kwargs["obstacle"])
        body = scene.platform.ee_radius
        if state.held is not None:
            body = max(body, scene.get(state.held).geometry.radius)
        r = obs.geometry.radius + body + float(inst.kwargs["margin"]) + BEYOND
        cx, cy = obs.position[0], obs.position[1]
        d = math.hypot(x - cx, y - cy)
        # straight out, or (out of the workspace that way) along the workspace edge
        cands = []
        for k in range(36):
            a = math.atan2(y - cy, x - cx) + (k // 2) * (1 if k % 2 else -1) * math.pi / 18
            px, py = cx + r * math.cos(a), cy + r * math.sin(a)
            if lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1]:
                cands.append((math.hypot(px - x, py - y), px, py))
        if d >= r or not cands:
            return x, y, z
        _, px, py = min(cands)
        return round(px, 4), round(py, 4), round(z, 4)
    if inst.predicate == "below_height":
        # max_height: straight down under the ceiling (the carried object's top under it too)
        top = 0.5 * scene.get(state.held).geometry.height if state.held is not None else 0.0
        down = scene.platform.table_height + float(inst.kwargs["height"]) - top - BEYOND
        return round(x, 4), round(y, 4), round(max(min(z, down), lo[2]), 4)
    # safe_height: straight up, over everything listed below the gripper
    clearance = float(inst.kwargs["clearance"])
    tops = [scene.get(n).top for n in inst.kwargs["entities"]
            if math.hypot(x - scene.get(n).position[0], y - scene.get(n).position[1])
            < scene.get(n).geometry.radius + scene.platform.ee_radius]
    up = max(tops, default=z) + clearance + BEYOND
    return round(x, 4), round(y, 4), round(min(max(z, up), hi[2]), 4)


def leave_start_zones(spec: TaskSpec, plan: Plan, scene: Scene, state: RobotState,
                      catalog: Any) -> tuple[TaskSpec, list[StartViolation]]:
    """``spec`` with a first move out of every zone the start state is in (see the module
    docstring), and the violations found; ``spec`` unchanged when there are none."""
    found = start_violations(plan, scene, state)
    if not found:
        return spec, []
    point = np.asarray(state.ee_position, float).reshape(3)
    for v in found:  # in turn: each exit starts where the previous one ended
        moved = RobotState(point, np.zeros(3), state.gripper_width, held=state.held,
                           held_offset=state.held_offset)
        point = np.asarray(_exit_point(v, plan, scene, moved), float)
    escape = Subtask(skill="move_to", params={"point": [float(c) for c in point]},
                     description="leave the keep-out zone the start pose is in")
    revisions = list(spec.revisions)
    revisions.append(Revision(path="$.subtasks[0]", old=None, new=escape.model_dump(mode="json"),
                              reason="; ".join(v.text() for v in found)))
    subtasks = [s.model_copy(deep=True) for s in spec.subtasks]
    globals_ = list(spec.constraints)
    moved_paths = {v.source for v in found if v.source.startswith("$.constraints[")}
    keep = []
    for j, c in enumerate(globals_):
        if f"$.constraints[{j}]" not in moved_paths:
            keep.append(c)
            continue
        for i, s in enumerate(subtasks):
            if c.kind in catalog.get(s.skill).constraints:
                s.constraints.append(c.model_copy(deep=True))
        revisions.append(Revision(
            path=f"$.constraints[{j}]", old=c.model_dump(mode="json"), new=None,
            reason="made local to every subtask after the move out of its zone, which starts "
                   "inside it (values unchanged)"))
    out = spec.model_copy(update={"subtasks": [escape, *subtasks], "constraints": keep,
                                  "revisions": revisions})
    return out, found


__all__ = ["StartViolation", "leave_start_zones", "start_violations"]
