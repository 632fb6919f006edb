"""Deterministic consistency checks of a compiled plan (the optional LLM check plugs in here).

Checks, each with a stable issue code:

- ``empty_window``: a goal window with no time in it (e.g. ``not_before`` 10 s with a 5 s
  ``deadline``).
- ``window_too_early``: a goal window that closes before the subtask can finish, given the
  earliest finish of the subtasks before it (straight-line distance / speed, with the platform's
  maximum speed or the subtask's speed limit; ``wait`` takes its duration).
- ``goal_in_keepout``: a goal whose target lies inside a region the same subtask must avoid
  (the keep-out radius: the entity's footprint + the gripper's or carried object's + the
  distance asked).
- ``target_overlaps_reference`` / ``target_overlaps``: a placement beside a reference (offsets
  are centre to centre) whose footprint overlaps the reference or another object.
- ``starts_above_ceiling``: a ``max_height`` the gripper already exceeds when its subtask
  starts.
- ``contradiction``: two clauses on the same signal that cannot both hold, e.g.
  ``G[a,b](x >= 0.3)`` with ``F[c,d](x <= 0.1)`` where ``[c,d]`` lies inside ``[a,b]``
  (``released.o`` is read as ``-holding.o``).
- ``stale_reference``: an absolute target at the spot an earlier subtask moved an object away
  from; ``reference_held``: a subtask anchored on an object that is in the gripper;
  ``not_held`` / ``hand_full``: placing what is not held, picking with the hand full.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from stepstl.compiler.compile import keepout_radius
from stepstl.compiler.plan import TASK, Motion, Plan, PlanSubtask
from stepstl.spec.geometry import overlap_issues
from stepstl.spec.issues import Issue, shown
from stepstl.stl import Always, And, Eventually, Formula, Predicate
from stepstl.world.scene import Scene

#: A consistency check: ``check(plan, scene) -> issues``. An LLM-backed check implements this.
ConsistencyCheck = Callable[[Plan, Scene], Sequence[Issue]]

_PLACING = ("place", "stack", "push")
_GRASPING = ("place", "stack")


def check_consistency(
    plan: Plan, scene: Scene, extra_checks: Sequence[ConsistencyCheck] = ()
) -> list[Issue]:
    """Every deterministic consistency issue of ``plan``, then those of ``extra_checks``.

    Args:
        plan: the compiled plan.
        scene: the scene at plan time.
        extra_checks: further checks (e.g. an LLM reviewer) run after the built-in ones.
    """
    issues: list[Issue] = []
    for sub in plan.subtasks:
        if sub.window.empty:
            issues.append(Issue(
                f"{sub.source}.constraints", "empty_window",
                f"subtask {sub.index} ({sub.skill}) has an empty time window "
                f"[{sub.window.lo_s:g}, {sub.window.hi_s:g}] s",
                "timing constraints whose windows overlap", f"[{sub.window.lo_s:g}, "
                f"{sub.window.hi_s:g}] s", "loosen the deadline or the earliest time so that "
                "start <= end",
            ))
        issues += _contradictions(sub)
        issues += _keepout(sub, scene)
    issues += _timing(plan, scene)
    issues += _ceilings(plan, scene)
    issues += _footprints(plan, scene)
    issues += _references(plan, scene)
    for check in extra_checks:
        issues += list(check(plan, scene))
    return issues


# --- timing ---------------------------------------------------------------------------------


def _speed(sub: PlanSubtask, scene: Scene) -> float:
    speed = scene.platform.max_speed
    for inst in sub.channels.values():
        if inst.predicate == "speed_below":
            speed = min(speed, inst.kwargs["limit"])
    return speed


def _timing(plan: Plan, scene: Scene) -> list[Issue]:
    issues: list[Issue] = []
    positions = {e.name: e.position for e in scene.entities}
    ee = scene.platform.home
    t = 0.0
    for sub in plan.subtasks:
        if sub.skill == "wait":
            need = float(sub.params["duration"])
            travel = "waits"
        elif sub.motion is None:
            need, travel = 0.0, "no motion"
        else:
            target = _target(sub.motion, positions)
            dist = math.dist(ee, target)
            speed = _speed(sub, scene)
            need = dist / speed
            travel = f"{dist:.3f} m at {speed:g} m/s"
            ee = target
            if sub.motion.moves is not None:
                positions[sub.motion.moves] = target
        w = sub.window
        if sub.skill != "wait" and not w.empty:
            if w.anchor == TASK:
                earliest = t + need
                if w.hi_s + 1e-9 < earliest:
                    issues.append(Issue(
                        f"{sub.source}.constraints", "window_too_early",
                        f"subtask {sub.index} ({sub.skill}) must finish by {w.hi_s:g} s after the "
                        f"task start, but cannot finish before {earliest:.2f} s (earlier subtasks "
                        f"take at least {t:.2f} s, then {travel})",
                        f"a window ending at or after {earliest:.2f} s", f"ends at {w.hi_s:g} s",
                        "give this subtask a later deadline, or the earlier ones less to do",
                    ))
                t = max(earliest, w.lo_s)
            else:
                if w.hi_s + 1e-9 < need:
                    issues.append(Issue(
                        f"{sub.source}.constraints", "window_too_early",
                        f"subtask {sub.index} ({sub.skill}) must finish {w.hi_s:g} s after it "
                        f"starts, but needs at least {need:.2f} s ({travel})",
                        f"a window ending at or after {need:.2f} s", f"ends at {w.hi_s:g} s",
                        "allow more time, or a higher speed limit",
                    ))
                t = t + max(need, w.lo_s)
        else:
            t += need
    return issues


def _target(m: Motion, positions: dict[str, tuple[float, float, float]]) -> tuple[float, float, float]:
    if m.reference is None:
        return m.point
    ref = positions[m.reference]
    return (ref[0] + m.offset[0], ref[1] + m.offset[1], ref[2] + m.offset[2])


# --- footprints -----------------------------------------------------------------------------


def _footprints(plan: Plan, scene: Scene) -> list[Issue]:
    """A placement beside a reference whose target overlaps the reference's or another object's
    footprint (offsets are centre to centre), on the scene as the earlier subtasks leave it."""
    issues: list[Issue] = []
    live = scene
    for sub in plan.subtasks:
        m = sub.motion
        offset = sub.params.get("offset", (0.0, 0.0, 0.0))
        if (sub.skill in ("place", "push") and m is not None and m.reference is not None
                and math.hypot(offset[0], offset[1]) > 1e-12
                and tuple(m.offset[:2]) == tuple(offset[:2])):
            issues += overlap_issues(sub.source, sub.params, live)
        if m is not None and m.moves is not None and m.moves in live:
            old = live.get(m.moves).pose
            z = m.point[2] if not m.planar else old.position[2]
            live = live.with_poses({m.moves: replace(old, position=(m.point[0], m.point[1], z))})
    return issues


# --- height limits --------------------------------------------------------------------------


def _ceilings(plan: Plan, scene: Scene) -> list[Issue]:
    """A max_height that the gripper already exceeds when its subtask starts (at home, or at the
    previous subtask's target): the G clause would be violated at its first sample."""
    issues: list[Issue] = []
    table = scene.platform.table_height
    z = scene.platform.home[2]
    held: str | None = None
    for sub in plan.subtasks:
        for name, inst in sub.channels.items():
            if inst.predicate != "below_height":
                continue
            top = z + (0.5 * scene.get(held).geometry.height if held in scene else 0.0)
            limit = table + inst.kwargs["height"]
            if top > limit + 1e-9:
                where = "at home" if sub.index == 0 else f"where subtask {sub.index - 1} ends"
                issues.append(Issue(
                    f"{sub.source}.constraints", "starts_above_ceiling",
                    f"subtask {sub.index} ({sub.skill}) starts with the "
                    + (f"carried {held}'s top" if held else "gripper")
                    + f" {top - table:.3f} m above the table ({where}), above its max_height of "
                    f"{inst.kwargs['height']:g} m ({name})",
                    f"a max_height of at least {top - table:.3f} m, or a start below "
                    f"{inst.kwargs['height']:g} m", f"{top - table:.3f} m",
                    "attach the height limit to the subtasks it is about (e.g. the carry, not "
                    "the approach from home), or add a move down before it"))
        m = sub.motion
        if m is not None:
            if m.planar and m.moves is not None:
                z = table + 0.5 * scene.get(m.moves).geometry.height
            else:
                z = m.point[2]
        if sub.skill == "pick":
            held = sub.params["object"]
        elif sub.skill in _GRASPING:
            held = None
    return issues


# --- keep-out -------------------------------------------------------------------------------


def _keepout(sub: PlanSubtask, scene: Scene) -> list[Issue]:
    if sub.motion is None:
        return []
    issues = []
    target = sub.motion.point
    for name, inst in sub.channels.items():
        if inst.predicate != "avoid":
            continue
        obs = scene.get(inst.kwargs["obstacle"])
        margin = inst.kwargs["margin"]
        need, body, who = keepout_radius(obs.name, margin, scene, sub.motion.moves)
        d = math.dist(target[:2], obs.position[:2])
        if d < need - 1e-9:
            issues.append(Issue(
                f"{sub.source}.params", "goal_in_keepout",
                f"subtask {sub.index} ({sub.skill}) targets ({target[0]:.3f}, {target[1]:.3f}), "
                f"{d:.3f} m from {obs.name}'s centre, inside the region it must avoid ({name}): "
                f"the keep-out radius is {need:.3f} m = {obs.name}'s radius "
                f"{obs.geometry.radius:.3f} + {who}'s footprint {body:.3f} + the distance asked "
                f"{margin:g} m",
                f"a target at least {need:.3f} m from {obs.name}'s centre in the table plane",
                f"{d:.3f} m", f"move the target away from {obs.name}"
                + (f", or ask for at most {max(d - need + margin, 0.0):.3f} m of distance"
                   if d - need + margin > 0 else ""),
            ))
    return issues


# --- contradictions -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Bound:
    op: str  # "G" or "F"
    lo: int
    hi: float
    anchor: str
    key: str  # signal (released.x is read as holding.x with the sign flipped)
    lower: bool  # True: key >= value; False: key <= value
    value: float
    source: str
    text: str


def _bounds(sub: PlanSubtask) -> list[_Bound]:
    out = []
    for clause in sub.clauses:
        phi = clause.formula
        if not isinstance(phi, (Always, Eventually)):
            continue
        op = "G" if isinstance(phi, Always) else "F"
        body: Formula = phi.arg
        preds = body.args if isinstance(body, And) else (body,)
        for p in preds:
            if not isinstance(p, Predicate) or len(p.terms) != 1:
                continue
            name, coef = p.terms[0]
            value = p.threshold / coef
            lower = (p.sign * coef) > 0
            inst = sub.channels.get(name)
            key = name
            if inst is not None and inst.predicate == "released":
                twin = [n for n, i in sub.channels.items() if i.predicate == "holding"
                        and i.kwargs["object"] == inst.kwargs["object"]]
                if twin:
                    key, value, lower = twin[0], -value, not lower
            out.append(_Bound(op, phi.lo, phi.hi, clause.anchor, key, lower, value,
                              clause.source, str(phi)))
    return out


def _contradictions(sub: PlanSubtask) -> list[Issue]:
    issues = []
    bounds = _bounds(sub)
    for i, a in enumerate(bounds):
        for b in bounds[i + 1:]:
            if a.key != b.key or a.anchor != b.anchor or a.lower == b.lower:
                continue
            if a.op == "F" and b.op == "F":
                continue
            lo_b, hi_b = (a, b) if a.lower else (b, a)  # lo_b: key >= v1, hi_b: key <= v2
            if not hi_b.value < lo_b.value:
                continue
            g, other = (a, b) if a.op == "G" else (b, a)
            if other.op == "G":
                clash = max(a.lo, b.lo) <= min(a.hi, b.hi)
            else:
                clash = g.lo <= other.lo and other.hi <= g.hi
            if clash:
                issues.append(Issue(
                    b.source, "contradiction",
                    f"subtask {sub.index}: {a.text} and {b.text} cannot both hold: {a.key} "
                    f"must be >= {lo_b.value:g} and <= {hi_b.value:g} in the same time",
                    f"bounds on {a.key} that leave room (upper >= lower) or windows that do not "
                    f"overlap", shown([a.text, b.text]),
                    "drop or relax one of the two constraints",
                ))
    return issues


# --- references to moved objects -------------------------------------------------------------


def _references(plan: Plan, scene: Scene) -> list[Issue]:
    issues: list[Issue] = []
    origin: dict[str, tuple[float, float, float]] = {}
    moved_by: dict[str, int] = {}
    held: str | None = None
    for sub in plan.subtasks:
        m = sub.motion
        if sub.skill == "pick":
            obj = sub.params["object"]
            if held is not None and held != obj:
                issues.append(Issue(
                    f"{sub.source}.skill", "hand_full",
                    f"subtask {sub.index} picks {obj!r} while {held!r} is still held",
                    f"a place or stack of {held!r} before this pick", "pick",
                    f"add a subtask that puts {held!r} down first",
                ))
            held = obj
        elif sub.skill in _GRASPING:
            obj = sub.params["object"]
            if held != obj:
                issues.append(Issue(
                    f"{sub.source}.params.object", "not_held",
                    f"subtask {sub.index} {sub.skill}s {obj!r}, which no earlier subtask picked up"
                    + (f" ({held!r} is held)" if held else ""),
                    f"a pick of {obj!r} before this subtask", shown(obj),
                    f"insert a pick subtask for {obj!r} before it",
                ))
            held = None
        if m is not None and m.reference is not None and m.reference == held and sub.skill != "pick":
            issues.append(Issue(
                f"{sub.source}.params", "reference_held",
                f"subtask {sub.index} ({sub.skill}) is anchored on {m.reference!r}, which is in "
                "the gripper at that point", "a reference that rests in the scene",
                shown(m.reference), f"put {m.reference!r} down first, or anchor on another entity",
            ))
        if m is not None and m.reference is None:
            for name, was in origin.items():
                if math.dist(m.point[:2], was[:2]) < 0.02:
                    issues.append(Issue(
                        f"{sub.source}", "stale_reference",
                        f"subtask {sub.index} ({sub.skill}) targets ({m.point[0]:.3f}, "
                        f"{m.point[1]:.3f}), where {name!r} was before subtask {moved_by[name]} "
                        "moved it", f"a target that follows {name!r}'s live pose",
                        shown(list(m.point)),
                        f"refer to {name!r} by name (e.g. move_to target {name!r}) instead of "
                        "its old coordinates",
                    ))
        if m is not None and m.moves is not None and m.moves not in origin:
            origin[m.moves] = scene.get(m.moves).position
            moved_by[m.moves] = sub.index
    return issues
