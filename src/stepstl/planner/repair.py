"""Targeted plan repair from structured STL feedback (the offline formalizer's recall answer).

Given a recall -- the previous spec, how many of its subtasks completed, and the Feedback
(violated clause with its ``source`` path in the spec, robustness margin, step, robot state and
a scene snapshot) -- :func:`repair` returns the *remaining* task with the smallest change that
addresses the feedback, and lists every change in ``spec.revisions``:

================================  =====================================================
feedback                          change
================================  =====================================================
``safe_height`` violated          raise that constraint's clearance by the violated margin
                                  (threshold - margin) plus ``SAFETY``
``avoid`` violated                widen that constraint's margin the same way
a completed subtask undone        redo it first: an object it placed or stacked is no
(the snapshot shows its goal      longer there (a knocked-over stack): its pick and its
no longer holds)                  placement are re-inserted, re-targeted to live poses
the object to place is not held   insert a pick of it before the failed subtask
(dropped)
a goal timed out / other clause   retry the failed subtask as it was (entity references
                                  re-bind to the newly observed poses at run time)
a task-anchored window is over    :class:`~stepstl.errors.ReplanError`: the instruction's
                                  timing can no longer be met, and changing it would change
                                  what the user asked for
================================  =====================================================

The recall history (the loop's last L records, ``RunConfig.history_length``) is read where it
helps: a clearance or margin is raised by the least margin the clause's channel reached in the
history, when that is lower than the feedback's (a recall above a positive threshold, or a
clause that dipped deeper earlier), and every revision's reason cites what the history showed:
the step at which the clause's robustness began to fall and the least margin reached.
Recovery moves (rising out of a clearance zone, backing out of a keep-out, setting a held
object down) never leave the workspace box or the arm's reach (``Platform.reach``): a rise is
clipped into the box and pulled in toward the base (:func:`admissible`), a way out of a
keep-out that would leave them follows the zone's edge instead, a set-down spot is chosen among
reachable ones; the subtask's description, quoted in the revision's reason, says which.

Only the failed subtask (and what it depends on) is touched; every other subtask and every
other parameter is left exactly as it was -- the seed's point that structured feedback allows a
targeted correction, where scalar feedback invites re-generating the whole plan.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from stepstl.errors import PlannerError, ReplanError, StepError
from stepstl.planner.base import PlanRequest
from stepstl.planner.history import Least, summarize
from stepstl.skills.units import UnitProblem, quantity
from stepstl.spec import Revision, Subtask, TaskSpec, validate
from stepstl.spec.issues import format_issues

#: Added on top of the violated margin when a clearance or avoidance margin is raised, m.
SAFETY = 0.02

_CONSTRAINT_PATH = re.compile(r"^\$(?:\.subtasks\[(\d+)\])?\.constraints\[(\d+)\]$")
_PLACING = ("place", "stack", "push")


def repair(request: PlanRequest) -> TaskSpec:
    """The remaining task of ``request.recall``, repaired for its feedback (see the module doc).

    Raises:
        PlannerError: the request carries no recall feedback.
        ReplanError: the feedback cannot be answered by a targeted change (a task-anchored time
            window already over), or the repaired spec does not validate.
    """
    ctx = request.recall
    if ctx is None or ctx.feedback is None:
        raise PlannerError("repair needs a recall with feedback (request.recall.feedback)")
    fb = ctx.feedback
    prev = ctx.previous
    done = ctx.completed
    if not 0 <= fb.subtask < len(prev.subtasks):
        raise ReplanError(
            f"the feedback names subtask {fb.subtask}, but the previous spec has "
            f"{len(prev.subtasks)} subtasks; pass the spec whose plan was executing"
        )
    failed = fb.subtask
    subtasks = list(prev.subtasks)
    constraints = list(prev.constraints)
    revisions = list(prev.revisions)
    new: list[Revision] = []  # this repair's changes, paths in the remaining spec
    scene = fb.scene if getattr(fb, "scene", None) is not None else request.scene
    least = _least_in_history(ctx, fb)
    why = _why(fb) + _history_note(ctx, fb, least, request.scene.platform.dt)

    kind = None if fb.constraint is None else fb.constraint.kind
    reason = getattr(fb.reason, "value", fb.reason)
    if reason == "completed":
        # a completion recall (replan after every subtask): continue with the rest unchanged
        return _finish(prev, subtasks[done:], constraints, revisions, request)

    _check_windows(fb, prev, request)

    if kind in ("safe_height", "avoid"):
        field = "clearance" if kind == "safe_height" else "margin"
        low = float(fb.margin) if least is None else min(float(fb.margin), least[1].value)
        raise_by = max(0.0, float(fb.threshold) - low) + SAFETY
        where, index = _constraint_at(fb.constraint.source, prev)
        old_c = constraints[index] if where is None else subtasks[where].constraints[index]
        old = _length(getattr(old_c, field), f"{kind} {field}")
        value = round(old + raise_by, 4)
        new_c = old_c.model_copy(update={field: value})
        if where is None:
            constraints[index] = new_c
            path = f"$.constraints[{index}].{field}"
        else:
            cs = list(subtasks[where].constraints)
            cs[index] = new_c
            subtasks[where] = subtasks[where].model_copy(update={"constraints": cs})
            path = f"$.subtasks[{where - done}].constraints[{index}].{field}"
        new.append(Revision(
            path=path, old=old, new=value,
            reason=f"{why}: raised {field} by the "
                   f"{'least margin in the history' if low < float(fb.margin) else 'violated margin'}"
                   f" {raise_by - SAFETY:.4g} m plus {SAFETY:g} m"))
    else:
        new.append(Revision(
            path=f"$.subtasks[{failed - done}]", old=None, new=None,
            reason=f"{why}: retry the subtask; its references re-bind to the observed poses"))

    # what the failure undid, and what the failed subtask needs, goes in front of it
    redo = _undone(prev, done, failed, scene, request)
    needs = _needs_pick(subtasks[failed], fb, set_down=bool(redo))
    front: list[Subtask] = []
    added: list[Revision] = []
    localized: Any = None
    if kind in ("safe_height", "avoid"):
        out = _rise(fb, scene, value) if kind == "safe_height" else _retreat(fb, scene, value)
        if out is not None:
            front.append(out)
            added.append(Revision(
                path="$.subtasks[0]", old=None, new=out.description,
                reason=f"{why}: the gripper is inside the zone the constraint keeps it out of "
                       f"(every plan would start violated); {out.description} first"))
            if where is None:
                # a global constraint would bind the recovery move too: it moves onto every
                # other remaining subtask instead
                localized = constraints.pop(index)
                added.append(Revision(
                    path=f"$.constraints[{index}]", old=localized.model_dump(mode="json"),
                    new=None, reason=f"{why}: made local to every subtask after the recovery "
                                     "move, which starts inside its zone"))
    if kind == "guard" and float(fb.margin) > -GUARD_NUDGE:
        # a skill guard broken by a hair (the arm's tracking grazing a carry guard): a retry
        # from the same pose would start violated and fail at once, so rise clear first
        up = _lift_clear(fb, scene)
        if up is not None:
            front.append(up)
            added.append(Revision(
                path="$.subtasks[0]", old=None, new=up.description,
                reason=f"{why}: a retry from where the guard broke would start violated; "
                       f"{up.description} first"))
    held = (fb.robot or {}).get("held") if isinstance(fb.robot, Mapping) else None
    if redo and held is not None:
        # the hand is full and an earlier placement must be redone: set the held object down
        # on a free spot of the table first (the failed subtask picks it up again below)
        down = _set_down(held, fb, scene, subtasks[failed])
        front.append(down)
        added.append(Revision(
            path=f"$.subtasks[{len(front) - 1}]", old=None, new=down.description,
            reason=f"{why}: {held} is in the gripper and an earlier placement must be redone; "
                   "set it down on a free spot first"))
    for i in redo:
        front += _redo(prev, i)
        added.append(Revision(
            path=f"$.subtasks[{len(front) - 1}]", old=None, new=subtasks[i].description,
            reason=f"{why}: the snapshot at step {fb.step} shows '{subtasks[i].description}' "
                   "no longer holds; redo it, re-targeted to the observed poses"))
    if needs is not None:
        front.append(needs)
        added.append(Revision(
            path=f"$.subtasks[{len(front) - 1}]", old=None, new=needs.description,
            reason=f"{why}: {needs.params['object']} is not in the gripper; pick it up again"))
    # the failed subtask moves back by what goes in front of it
    here, there = f"$.subtasks[{failed - done}]", f"$.subtasks[{failed - done + len(front)}]"
    new = [r.model_copy(update={"path": there + r.path[len(here):]})
           if front and r.path.startswith(here) else r for r in new]
    rest = front + subtasks[failed:]
    if localized is not None:
        # the raised global constraint now lives on each subtask after the recovery move
        raised = [r for r in new if r.path.startswith("$.constraints[")]
        new = [r for r in new if not r.path.startswith("$.constraints[")]
        for k in range(1, len(rest)):
            if localized.kind not in request.catalog.get(rest[k].skill).constraints:
                continue
            cs = list(rest[k].constraints) + [localized]
            rest[k] = rest[k].model_copy(update={"constraints": cs})
            new += [r.model_copy(update={
                "path": f"$.subtasks[{k}].constraints[{len(cs) - 1}]" + r.path[r.path.index("]") + 1:]})
                for r in raised]
    return _finish(prev, rest, constraints, revisions + added + new, request)


# --- helpers ---------------------------------------------------------------------------------


def _why(fb: Any) -> str:
    c = fb.constraint
    what = "the subtask" if c is None else f"{c.kind} ({c.formula})"
    reason = getattr(fb.reason, "value", fb.reason)
    return (f"{reason} of {what} in subtask {fb.subtask} at step {fb.step}, margin "
            f"{float(fb.margin):.4g} against threshold {float(fb.threshold):g}")


def _least_in_history(ctx: Any, fb: Any) -> tuple[str, Least] | None:
    """The violated clause's channel with the least margin in the recall history, or None."""
    if not ctx.history or fb.constraint is None:
        return None
    lows = summarize(ctx.history).least_signal
    found = [(c, lows[c]) for c in sorted(fb.constraint.formula.signals()) if c in lows]
    return min(found, key=lambda cv: cv[1].value) if found else None


def _history_note(ctx: Any, fb: Any, least: tuple[str, Least] | None, dt: float) -> str:
    """What the recall history adds to the feedback, for the revisions' reasons."""
    if not ctx.history:
        return ""
    h = summarize(ctx.history)
    facts = []
    fall = h.falling_since.get(fb.label or "")
    if fall is not None:
        facts.append(f"robustness of {fb.label} began to fall at step {fall} ({fall * dt:.2f} s)")
    if least is not None:
        facts.append(f"least {least[0]} margin {least[1].value:.4g} m at step {least[1].step}")
    if not facts:
        return ""
    return f" (history of {h.records} records: {'; '.join(facts)})"


def _length(value: Any, what: str) -> float:
    v = quantity(value, "length")
    if isinstance(v, UnitProblem):
        raise ReplanError(f"cannot raise the {what}: {v.message}")
    return float(v)


def _constraint_at(source: str, spec: TaskSpec) -> tuple[int | None, int]:
    """``(subtask index or None for global, constraint index)`` of a clause's source path."""
    m = _CONSTRAINT_PATH.match(source or "")
    if m is None:
        raise ReplanError(
            f"the violated clause's source {source!r} is not a constraint path "
            "('$.constraints[i]' or '$.subtasks[j].constraints[i]'); cannot find what to change"
        )
    sub = None if m.group(1) is None else int(m.group(1))
    idx = int(m.group(2))
    pool = spec.constraints if sub is None else spec.subtasks[sub].constraints
    if idx >= len(pool):
        raise ReplanError(f"the violated clause's source {source!r} is not in the previous spec")
    return sub, idx


def _check_windows(fb: Any, spec: TaskSpec, request: PlanRequest) -> None:
    """A task-anchored deadline or window of the failed subtask that is already over."""
    dt = request.scene.platform.dt
    now = fb.step * dt
    sub = spec.subtasks[fb.subtask]
    for c in sub.constraints:
        if c.kind not in ("time_window", "deadline") or getattr(c, "anchor", "task") != "task":
            continue
        end = c.end if c.kind == "time_window" else c.by
        v = quantity(end, "duration")
        if not isinstance(v, UnitProblem) and now > float(v):
            raise ReplanError(
                f"subtask {fb.subtask} ({sub.description}) failed at {now:.2f} s, after its "
                f"task-anchored {c.kind} ended at {float(v):g} s ('{c.text or c.kind}'); the "
                "instruction's timing can no longer be met, so the planner does not change it. "
                "Restart the task, or give a new instruction."
            )


def _undone(spec: TaskSpec, done: int, failed: int, scene: Any,
            request: PlanRequest) -> list[int]:
    """Completed placing subtasks (before ``done``) whose goal no longer holds in ``scene``."""
    from stepstl.compiler import compile_plan
    from stepstl.world.state import RobotState

    if done == 0:
        return []
    try:
        plan = compile_plan(spec, request.catalog, scene)
    except StepError:  # the old spec does not compile against the new snapshot: nothing to add
        return []
    state = RobotState(np.zeros(3), np.zeros(3), np.asarray(0.08), held=None)
    out = []
    for i in range(done):
        sub = plan.subtasks[i]
        if sub.skill not in _PLACING:
            continue
        goal = [c for c in sub.clauses if c.kind == "goal"]
        names = set().union(*(c.formula.signals() for c in goal)) if goal else set()
        spatial = [n for n in names
                   if sub.channels[n].predicate in ("at_offset", "in_region", "on_top_of")]
        z = sub.signals(state, scene)
        if any(float(z[n]) < 0 for n in spatial):
            out.append(i)
    return out


def _redo(spec: TaskSpec, i: int) -> list[Subtask]:
    """Subtask ``i`` of ``spec`` again, preceded by a pick of its object when it carries one."""
    sub = spec.subtasks[i]
    obj = sub.params.get("object")
    out = []
    if sub.skill in ("place", "stack") and isinstance(obj, str):
        out.append(Subtask(skill="pick", params={"object": obj},
                           description=f"pick up the {obj.replace('_', ' ')} again"))
    out.append(sub)
    return out


def _rise(fb: Any, scene: Any, clearance: float) -> Subtask | None:
    """A straight rise above every entity whose footprint the gripper is over, by the new
    clearance (plus the held object's height), or None when it is over nothing."""
    robot = fb.robot if isinstance(fb.robot, Mapping) else {}
    p = robot.get("ee_position")
    if p is None:
        return None
    x, y, z = (float(v) for v in p)
    held = robot.get("held")
    reach = scene.platform.ee_radius
    tops = [e.top for e in scene.entities if e.name != held
            and math.hypot(x - e.position[0], y - e.position[1]) < e.geometry.radius + reach]
    if not tops:
        return None
    # the held object's bottom lies below the tool point by its half height and by how far
    # below the tool it is gripped: at most the fingertips' depth (its centre is between them;
    # a cube hangs about 1.3 cm under the simulated tcp, whose fingertips reach 2.2 cm)
    below = (0.5 * scene.get(held).geometry.height + scene.platform.finger_depth
             if held in scene else 0.0)
    height = max(tops) + clearance + below + 0.01
    if height <= z:
        return None  # already high enough over everything below
    point, note = admissible((x, y, height), scene)
    short = max(tops) + clearance + below - point[2]
    if short > 0:
        note += f"; {short:.3f} m short of the clearance there"
    return Subtask(skill="move_to", params={"point": [round(v, 4) for v in point]},
                   description=f"rise to {point[2]:.3f} m, clear of what is below"
                               + (f" ({note.lstrip('; ')})" if note else ""))


#: a guard broken by less than this is answered by rising GUARD_RISE before the retry, m
GUARD_NUDGE = 0.005
GUARD_RISE = 0.03


def _lift_clear(fb: Any, scene: Any) -> Subtask | None:
    """A straight rise of ``GUARD_RISE`` from where the feedback's snapshot has the gripper
    (kept in the workspace and the reach), or None without a position."""
    robot = fb.robot if isinstance(fb.robot, Mapping) else {}
    p = robot.get("ee_position")
    if p is None:
        return None
    x, y, z = (float(v) for v in p)
    point, note = admissible((x, y, z + GUARD_RISE), scene)
    if point[2] <= z + 1e-3:
        return None  # at the ceiling already
    return Subtask(skill="move_to", params={"point": [round(v, 4) for v in point]},
                   description=f"rise to {point[2]:.3f} m, clear of the guard"
                               + (f" ({note.lstrip('; ')})" if note else ""))


def admissible(point: tuple[float, float, float], scene: Any) -> tuple[tuple[float, float, float], str]:
    """``point`` clipped into the workspace box and pulled in toward the arm's base to its reach
    at that height (5 mm inside), and what was done to it ('' when nothing)."""
    p = scene.platform
    clipped = tuple(min(max(v, lo), hi) for v, lo, hi in zip(point, p.workspace_lo, p.workspace_hi))
    notes = []
    if any(abs(a - b) > 1e-9 for a, b in zip(clipped, point)):
        notes.append(f"clipped into the workspace from ({', '.join(f'{v:.3f}' for v in point)})")
    x, y, z = clipped
    if not p.reaches((x, y, z)):
        radius = p.reach_at(z) - 0.005
        bx, by = p.base[0], p.base[1]
        d = math.hypot(x - bx, y - by)
        x, y = bx + (x - bx) * radius / d, by + (y - by) * radius / d
        notes.append(f"pulled in to the arm's reach ({radius + 0.005:.3f} m at {z:.3f} m)")
        x, y, z = (min(max(v, lo), hi) for v, lo, hi in zip((x, y, z), p.workspace_lo,
                                                               p.workspace_hi))
    return (float(x), float(y), float(z)), "; ".join(notes)


def _inside(point: tuple[float, float, float], scene: Any) -> bool:
    return scene.platform.contains(point) and scene.platform.reaches(point)


def _retreat(fb: Any, scene: Any, margin: float) -> Subtask | None:
    """A move straight out of the avoided entity's (new) keep-out circle, at the same height, or
    None when the gripper is outside it."""
    robot = fb.robot if isinstance(fb.robot, Mapping) else {}
    p = robot.get("ee_position")
    ents = [n for n in (fb.constraint.words or "").split() if n in scene] if fb.constraint else []
    names = [n.split(".", 1)[1] for n in fb.signals if n.startswith("avoid.")
             and n.split(".", 1)[1] in scene and float(fb.signals[n]) < 0]
    names = names or ents
    if p is None or not names:
        return None
    x, y, z = (float(v) for v in p)
    obs = scene.get(names[0])
    cx, cy = obs.position[0], obs.position[1]
    d = math.hypot(x - cx, y - cy) or 1e-9
    held = robot.get("held")
    body = max(scene.platform.ee_radius,
               scene.get(held).geometry.radius if held in scene else 0.0)
    r = obs.geometry.radius + body + margin + 0.01
    if d >= r:
        return None
    tx, ty = cx + (x - cx) / d * r, cy + (y - cy) / d * r
    how = ""
    if not _inside((tx, ty, z), scene):
        # straight out leaves the workspace or the reach: back out along the zone's edge to the
        # nearest point that is inside both (another recovery, said so)
        around = [(cx + r * math.cos(a), cy + r * math.sin(a), z)
                  for a in np.linspace(-math.pi, math.pi, 72, endpoint=False)]
        around = [q for q in around if _inside(q, scene)]
        if not around:
            raise ReplanError(
                f"the gripper is inside the {obs.name}'s widened keep-out zone and no way out of "
                f"it (radius {r:.3f} m) stays inside the workspace and the arm's reach; lower "
                "the avoid margin or restart the task")
        tx, ty, _ = min(around, key=lambda q: math.hypot(q[0] - x, q[1] - y))
        how = (" (straight out would leave the workspace or the arm's reach: backs out to the "
               "nearest point of the zone's edge inside both)")
    return Subtask(skill="move_to", params={"point": [round(tx, 4), round(ty, 4), round(z, 4)]},
                   description=f"back out of the {obs.name.replace('_', ' ')}'s keep-out zone"
                               + how)


def _set_down(obj: str, fb: Any, scene: Any, failed: Subtask) -> Subtask:
    """Place ``obj`` at the free table spot nearest the gripper (a goal_position target)."""
    robot = fb.robot if isinstance(fb.robot, Mapping) else {}
    x, y = (float(v) for v in robot.get("ee_position", (0.0, 0.3, 0.2))[:2])
    ent = scene.get(obj)
    lo, hi = scene.platform.workspace_lo, scene.platform.workspace_hi
    r = ent.geometry.radius + 0.03
    best = None
    z_rest = scene.platform.table_height + 0.5 * ent.geometry.height
    for gx in np.linspace(lo[0] + r, hi[0] - r, 25):
        for gy in np.linspace(lo[1] + r, hi[1] - r, 17):
            if not scene.platform.reaches((gx, gy, z_rest)):
                continue  # the box is not reachability: its far corners are out of reach
            if all(math.hypot(gx - e.position[0], gy - e.position[1]) > e.geometry.radius + r
                   for e in scene.entities if e.name != obj):
                d = math.hypot(gx - x, gy - y)
                if best is None or d < best[0]:
                    best = (d, float(gx), float(gy))
    if best is None:
        raise ReplanError(f"no free spot on the table within the arm's reach to set {obj} "
                          "down; clear some space")
    z = scene.platform.table_height + 0.5 * ent.geometry.height
    ref = failed.params.get("base") or failed.params.get("reference") or obj
    point = [round(best[1], 4), round(best[2], 4), round(z, 4)]
    return Subtask(skill="place", params={"object": obj, "reference": ref},
                   constraints=[{"kind": "goal_position", "point": point}],
                   description=f"set the {obj.replace('_', ' ')} down at ({point[0]:.2f}, "
                               f"{point[1]:.2f}), a free spot inside the workspace and reach")


def _needs_pick(sub: Subtask, fb: Any, *, set_down: bool = False) -> Subtask | None:
    obj = sub.params.get("object")
    held = (fb.robot or {}).get("held") if isinstance(fb.robot, Mapping) else None
    if set_down and held == obj:
        held = None  # it was set down to free the hand
    if sub.skill in ("place", "stack") and isinstance(obj, str) and held != obj:
        return Subtask(skill="pick", params={"object": obj},
                       description=f"pick up the {obj.replace('_', ' ')} again")
    return None


def _finish(prev: TaskSpec, subtasks: list[Subtask], constraints: list, revisions: list,
            request: PlanRequest) -> TaskSpec:
    if not subtasks:
        raise ReplanError("nothing remains of the task to replan: every subtask completed")
    spec = prev.model_copy(update={"subtasks": subtasks, "constraints": constraints,
                                   "revisions": revisions})
    spec = TaskSpec.model_validate(spec.model_dump(mode="json"))
    issues = validate(spec, request.catalog, request.scene)
    if issues:
        raise ReplanError(
            f"the repaired spec does not validate against the observed scene:\n"
            f"{format_issues(issues)}"
        )
    return spec


__all__ = ["SAFETY", "admissible", "repair"]
