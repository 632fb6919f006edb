"""TaskSpec -> Plan: deterministic compilation of skills and constraints into STL.

For each subtask:

1. The skill's goal (spatial atoms + gripper conditions) becomes one predicate per atom,
   ``channel >= 0``, conjoined; a ``goal_position`` constraint replaces the spatial atoms.
2. The goal window: the skill's default budget ``[0, D]`` (subtask-anchored; ``D`` stretched by
   ``max_speed / limit`` under a slower ``speed_limit``, :func:`default_budget`), or the
   intersection of the timing constraints (``time_window`` [a,b], ``deadline`` [0,by],
   ``not_before`` [after, after + D] unless an upper bound is given), anchored as they say.
   Seconds become steps with ``round(t / dt)``.
3. The goal clause is ``F[a,b](goal)``, ``F[a,b](G[0,h](goal))`` when it must hold ``h``
   (``hold_for``, or the skill's own hold), or ``F[0,s](G[0,d](goal))`` for maintaining
   skills (``s`` = ``SETTLE_S``, the time to come to rest).
4. A window that opens at ``a > 0`` (``time_window`` or ``not_before``) puts the completion
   event after it (docs/timing.md): ``G[0,a-1](holding.<object> >= 0)`` when the skill
   completes by letting go (place, stack: the object stays held until the window opens),
   else ``G[0,a-1](!goal)``. Guards (the skill's invariants) and the local and
   global ``avoid``, ``safe_height`` and ``speed_limit`` constraints become ``G[0,T](...)`` with
   ``T = b + h``, on the same clock as the goal window.

Every clause keeps its anchor and provenance (JSON path and words).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stepstl.compiler.plan import SUBTASK, Clause, Motion, Plan, PlanSubtask, Window
from stepstl.errors import SpecError
from stepstl.predicates import END_EFFECTOR, PredicateInstance, instance
from stepstl.skills.catalog import Atom, Catalog, SkillGoal
from stepstl.skills.placement import Placement, resolve_target
from stepstl.spec.geometry import surface_below
from stepstl.spec.issues import format_issues
from stepstl.spec.schema import TaskSpec
from stepstl.spec.validate import ResolvedConstraint, ResolvedSubtask, resolve
from stepstl.stl import TRUE, Always, And, Eventually, Formula, Not, signal
from stepstl.world.scene import Role, Scene


def compile_plan(
    spec: TaskSpec | Mapping[str, Any] | str, catalog: Catalog, scene: Scene,
    *, dt: float | None = None,
) -> Plan:
    """Compile a task spec into a :class:`Plan`.

    Args:
        spec: the task spec (model, dict or JSON text).
        catalog: the skill catalog.
        scene: the scene (entity roles and geometry; poses are re-read at run time).
        dt: sample period in seconds; defaults to ``scene.platform.dt``.

    Raises:
        SpecError: the spec does not validate; ``exc.issues`` lists every issue.
    """
    issues, resolved = resolve(spec, catalog, scene)
    if resolved is None:
        raise SpecError(
            "the task spec does not validate; fix these issues and compile again:\n"
            + format_issues(issues),
            tuple(issues),
        )
    step = scene.platform.dt if dt is None else dt
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
        raise SpecError(f"dt must be a positive number of seconds, got {dt!r}")
    subtasks = tuple(_compile_subtask(rs, scene, float(step)) for rs in resolved.subtasks)
    return Plan(resolved.instruction, float(step), subtasks)


class _Channels:
    """Names channels ``<predicate>.<entities>``; a second, different instance gets ``.v2``."""

    def __init__(self) -> None:
        self.items: dict[str, PredicateInstance] = {}

    def name(self, inst: PredicateInstance) -> str:
        stem = inst.stem()
        candidate, k = stem, 1
        while candidate in self.items and self.items[candidate] != inst:
            k += 1
            candidate = f"{stem}.v{k}"
        self.items[candidate] = inst
        return candidate


#: Time a maintaining skill (``wait``) has to come to rest before its goal must hold, s.
SETTLE_S = 0.5
#: Smallest tolerance of the spot a band or region chooses, m (a thin area's spot has less
#: room than the place skill's tolerance).
MIN_SPOT_TOLERANCE = 0.005


#: Most control steps one window may span (about 55 hours at dt = 0.02 s). Validation bounds
#: times by the platform's episode length long before this; the guard keeps a direct call
#: with a tiny ``dt`` from asking numpy for terabytes later.
MAX_WINDOW_STEPS = 10_000_000


def _steps(seconds: float, dt: float) -> int:
    steps = seconds / dt
    if not abs(steps) <= MAX_WINDOW_STEPS:  # also catches inf and nan
        raise SpecError(
            f"a time of {seconds:g} s is {steps:g} control steps at dt {dt:g} s, more than the "
            f"{MAX_WINDOW_STEPS} steps one window may span; use a shorter time or a coarser dt"
        )
    return int(round(steps))


def _conj(parts: list[Formula]) -> Formula:
    return parts[0] if len(parts) == 1 else And(tuple(parts))


def _compile_subtask(rs: ResolvedSubtask, scene: Scene, dt: float) -> PlanSubtask:
    skill = rs.skill
    params = dict(rs.params)
    goal: SkillGoal = skill.goal(params, scene)
    by_kind: dict[str, list[ResolvedConstraint]] = {}
    for c in rs.constraints:
        by_kind.setdefault(c.kind, []).append(c)

    placement = resolve_target(skill, params, rs.constraints, scene)
    if placement is not None and placement.chosen:
        # the band or region chose the spot: the skill's guards follow that spot (beside the
        # reference, or over its rim), and its spatial goal is the area itself
        goal = skill.goal({**params, "offset": placement.offset}, scene)
    spatial = list(goal.spatial)
    if placement is not None and placement.chosen:
        # the area is the goal; the spot chosen inside it steers the MPC there (within a
        # tolerance no larger than the spot's room, so that reaching it keeps the object inside
        # the area) instead of to the area's nearest edge
        spatial = [Atom(instance("in_region", subject=goal.subject, region=placement.inside),
                        f"{goal.subject} in {placement.inside}")] if placement.inside else []
        tol = max(MIN_SPOT_TOLERANCE, min(params["tolerance"], placement.room))
        spatial.append(Atom(
            instance("at_offset", subject=goal.subject, reference=placement.reference,
                     offset=placement.offset, tolerance=round(tol, 4), planar=True),
            f"{goal.subject} within {tol:.3f} m of the spot chosen inside the area"))
    spatial += _area_atoms(rs, goal.subject)
    override = by_kind.get("goal_position", [None])[0]
    if override is not None:
        point = override.values["point"]
        spatial = [Atom(
            instance("goal_position", target=point, tolerance=override.values["tolerance"],
                     subject=goal.subject),
            override.text or f"{goal.subject.replace('_', ' ')} at "
            f"({', '.join(f'{x:g}' for x in point)}) m",
        )] + _area_atoms(rs, goal.subject)
    conditions = list(goal.conditions)
    lift = by_kind.get("min_lift", [None])[0]
    if lift is not None and skill.name == "pick":
        conditions.append(_lift_atom(lift, params["object"], scene))
    atoms = spatial + conditions
    channels = _Channels()
    goal_phi = _conj([signal(channels.name(a.instance)) >= 0 for a in atoms])

    window = _window(rs, by_kind, dt, scene.platform.max_speed)
    lo, hi, h = window.lo, window.hi, window.hold
    end = hi + h
    anchor = window.anchor
    clauses: list[Clause] = []
    goal_words = rs.description
    timing = [c for c in rs.constraints if c.kind in ("time_window", "deadline", "not_before",
                                                        "hold_for")]
    if timing:
        goal_words += " (" + "; ".join(_timing_words(c) for c in timing) + ")"
    timing_source = timing[0].path if len(timing) == 1 else rs.path
    if skill.maintain:
        # come to rest first (the previous subtask may hand over mid-motion), then hold
        goal_formula: Formula = Eventually(Always(goal_phi, 0, hi), 0, _steps(SETTLE_S, dt))
    elif window.empty:
        goal_formula = Not(TRUE)
    else:
        inner = Always(goal_phi, 0, h) if h else goal_phi
        goal_formula = Eventually(inner, lo, hi)
    what = " and ".join(a.words for a in atoms)
    clock = f"s from {anchor} start"
    if skill.maintain:
        reading = f"within {SETTLE_S:g} {clock}, then for {window.hi_s:g} s: {what}"
    elif window.empty:
        reading = f"impossible: empty window {window.lo_s:g}..{window.hi_s:g} {clock}"
    else:
        held = f", then for {h * dt:g} s" if h else ""
        reading = f"at some time in {window.lo_s:g}..{window.hi_s:g} {clock}{held}: {what}"
    if placement is not None and placement.chosen and placement.point is not None:
        reading += (f" (no offset given: the arm steers {goal.subject} to "
                    f"({placement.point[0]:.3f}, {placement.point[1]:.3f}), the admissible spot "
                    f"nearest {placement.reference}'s centre)")
    clauses.append(Clause("goal", goal_formula, anchor, timing_source if timing else rs.path,
                          goal_words, "skill", reading))
    early = [c for c in rs.constraints if c.kind in ("time_window", "not_before")]
    if early and lo > 0 and not window.empty:
        # the window's opening is a not-before on the completion event (docs/timing.md): a
        # release (place, stack) waits for it with the object held; a reach does not arrive
        c = max(early, key=lambda c: c.values.get("after", c.values.get("start", 0.0)))
        event = _release_event(goal, channels)
        if event is not None:
            held, obj = event
            phi, reading = held, f"{obj} still held, not released, before {window.lo_s:g} {clock}"
        else:
            phi, reading = Not(goal_phi), f"never before {window.lo_s:g} {clock}: {what}"
        words = c.text or (f"not before {c.values['after']:g} s" if c.kind == "not_before"
                           else f"between {c.values['start']:g} and {c.values['end']:g} s")
        clauses.append(Clause("not_before", Always(phi, 0, lo - 1), anchor, c.path, words,
                              c.scope, reading))
    span = max(end, 0)
    if lift is not None and skill.name != "pick" and not window.empty:
        atom = _lift_atom(lift, params["object"], scene)
        clauses.append(Clause("min_lift", Eventually(signal(channels.name(atom.instance)) >= 0, 0, hi),
                              anchor, lift.path, lift.text or atom.words, lift.scope,
                              f"at some time in 0..{window.hi_s:g} {clock}: {atom.words}"))
    for a in goal.guards:
        clauses.append(Clause("guard", Always(signal(channels.name(a.instance)) >= 0, 0, span),
                              anchor, rs.path, a.words, "skill",
                              f"throughout 0..{span * dt:g} {clock}: {a.words}"))
    own = set(skill.entity_params(params))
    for c in rs.constraints:
        phi = _constraint_formula(c, channels, scene, own)
        if phi is not None:
            said = (_keepout_words(c, scene, goal.subject, params) if c.kind == "avoid"
                    else _constraint_words(c, scene, own))
            clauses.append(Clause(c.kind, Always(phi, 0, span), anchor, c.path,
                                  c.text or _constraint_words(c, scene, own), c.scope,
                                  f"throughout 0..{span * dt:g} {clock}: {said}"))
    return PlanSubtask(
        index=rs.index, skill=skill.name, description=rs.description, executor=rs.executor,
        params=params, window=window, clauses=tuple(clauses), channels=channels.items,
        motion=_motion(rs, goal, override, scene, placement), source=rs.path, dt=dt,
    )


def _release_event(goal: SkillGoal, channels: _Channels) -> tuple[Formula, str] | None:
    """``(holding.<object> >= 0, object)`` when the skill's completion event is letting go of
    the object (its goal has a ``released`` condition), else None."""
    for a in goal.conditions:
        if a.instance.predicate == "released":
            obj = a.instance.kwargs["object"]
            return signal(channels.name(instance("holding", object=obj))) >= 0, obj
    return None


def _window(rs: ResolvedSubtask, by_kind: dict[str, list[ResolvedConstraint]], dt: float,
            max_speed: float) -> Window:
    skill = rs.skill
    hold_c = by_kind.get("hold_for")
    hold_s = hold_c[0].values["duration"] if hold_c else skill.hold
    if skill.maintain:
        d = rs.params["duration"]
        return Window(0, _steps(d, dt), SUBTASK, 0.0, d, 0)
    los: list[float] = []
    his: list[float] = []
    anchor = SUBTASK
    for kind in ("time_window", "deadline", "not_before"):
        for c in by_kind.get(kind, []):
            anchor = c.anchor or anchor
            if kind == "time_window":
                los.append(c.values["start"])
                his.append(c.values["end"])
            elif kind == "deadline":
                his.append(c.values["by"])
            else:
                los.append(c.values["after"])
    lo_s = max(los) if los else 0.0
    hi_s = min(his) if his else lo_s + default_budget(skill.duration, by_kind, max_speed)
    return Window(_steps(lo_s, dt), _steps(hi_s, dt), anchor, lo_s, hi_s, _steps(hold_s, dt))


def default_budget(duration: float, by_kind: dict[str, list[ResolvedConstraint]],
                   max_speed: float) -> float:
    """The goal window's length when no timing constraint bounds it: the skill's default
    ``duration`` (a budget at the platform's ``max_speed``), stretched by ``max_speed / limit``
    under a ``speed_limit`` below it, so that a slower motion the user asked for is not given the
    budget of a fast one (issue 13: "at no more than 5 cm/s" alone was reported
    ``window_too_early`` against the 6 s default)."""
    limits = [c.values["max_speed"] for c in by_kind.get("speed_limit", [])]
    slowest = min(limits, default=max_speed)
    return duration * max(1.0, max_speed / slowest) if slowest > 0 else duration


def _safe_entities(c: ResolvedConstraint, scene: Scene, own: set[str]) -> tuple[str, ...]:
    """Entities a safe_height constraint keeps clear of.

    Listed entities are kept as listed -- a placement reference the arm must pass beside (the
    mug to put a cube 8 cm left of) is exactly what the constraint is for; the predicate skips
    the held object itself. Without a list, every support and manipulated entity except the
    subtask's own objects (the thing moved, the reference it goes on or next to).
    """
    if c.entities:
        return tuple(c.entities)
    own = own | scene.beneath(own)
    pool = (e.name for e in scene.entities if e.role in (Role.SUPPORT, Role.MANIPULATED))
    return tuple(n for n in pool if n not in own)


def _constraint_formula(c: ResolvedConstraint, channels: _Channels, scene: Scene,
                        own: set[str]) -> Formula | None:
    if c.kind == "avoid":
        return _conj([
            signal(channels.name(instance("avoid", obstacle=e, margin=c.values["margin"]))) >= 0
            for e in c.entities
        ])
    if c.kind == "safe_height":
        ents = _safe_entities(c, scene, own)
        if not ents:
            return None
        inst = instance("safe_end_effector", entities=ents, clearance=c.values["clearance"])
        return signal(channels.name(inst)) >= 0
    if c.kind == "speed_limit":
        return signal(channels.name(instance("speed_below", limit=c.values["max_speed"]))) >= 0
    if c.kind == "max_height":
        return signal(channels.name(instance("below_height", height=c.values["height"]))) >= 0
    return None  # timing, goal_position, min_lift, distance_band, region shape the goal instead


def _timing_words(c: ResolvedConstraint) -> str:
    if c.text:
        return c.text
    v = c.values
    clock = "task" if c.anchor == "task" else "subtask"
    return {
        "time_window": lambda: f"between {v['start']:g} and {v['end']:g} s from {clock} start",
        "deadline": lambda: f"by {v['by']:g} s from {clock} start",
        "not_before": lambda: f"not before {v['after']:g} s from {clock} start",
        "hold_for": lambda: f"held for {v['duration']:g} s",
    }[c.kind]()


def _constraint_words(c: ResolvedConstraint, scene: Scene, own: set[str]) -> str:
    v = c.values
    if c.kind == "avoid":
        return f"avoid {', '.join(c.entities)} by {v['margin']:g} m"
    if c.kind == "safe_height":
        return f"keep {v['clearance']:g} m above {', '.join(_safe_entities(c, scene, own))}"
    if c.kind == "max_height":
        return f"gripper and carried object at most {v['height']:g} m above the table"
    return f"speed at most {v['max_speed']:g} m/s"


def keepout_radius(obstacle: str, margin: float, scene: Scene,
                   carried: str | None = None) -> tuple[float, float, str]:
    """The keep-out radius an ``avoid`` puts around an entity's centre, for the tool point.

    The user's distance (``margin``) is the gap kept between the footprints; the radius adds
    only what the geometry requires: the entity's footprint radius and the larger of the
    gripper's and the carried object's (the ``avoid`` predicate keeps both bodies out).

    Returns:
        ``(radius, body_radius, body)``: metres, and which body sets ``body_radius``.
    """
    body, name = scene.platform.ee_radius, "the gripper"
    if carried is not None and carried in scene and scene.get(carried).geometry.radius > body:
        body, name = scene.get(carried).geometry.radius, carried
    return scene.get(obstacle).geometry.radius + body + margin, body, name


def _keepout_words(c: ResolvedConstraint, scene: Scene, subject: str,
                   params: Mapping[str, Any]) -> str:
    carried = params.get("object") if subject != END_EFFECTOR else None
    parts = []
    for e in c.entities:
        radius, body, name = keepout_radius(e, c.values["margin"], scene, carried)
        parts.append(f"at least {radius:.3f} m from {e}'s centre = its radius "
                     f"{scene.get(e).geometry.radius:.3f} + {name}'s footprint {body:.3f} + "
                     f"the distance asked {c.values['margin']:g} m")
    return ("the tool point " + "; ".join(parts) + " (the footprints are what the geometry "
            "adds; the MPC plans with its own small safety margin on top, which is not "
            "checked)")


def _area_atoms(rs: ResolvedSubtask, subject: str) -> list[Atom]:
    """The goal atoms of a subtask's distance_band and region constraints."""
    out = []
    for c in rs.constraints:
        v = c.values
        if c.kind == "distance_band":
            for e in c.entities:
                bounds = " and ".join(
                    w for w in ((f"at least {v['min']:g} m" if v["min"] is not None else ""),
                                (f"at most {v['max']:g} m" if v["max"] is not None else "")) if w)
                out.append(Atom(instance("distance_band", subject=subject, entity=e,
                                         lo=v["min"], hi=v["max"]),
                                f"{subject} {bounds} from {e}'s centre"))
        elif c.kind == "region":
            (x_lo, x_hi), (y_lo, y_hi) = v["x"], v["y"]
            out.append(Atom(instance("in_box", subject=subject, x_lo=x_lo, x_hi=x_hi,
                                     y_lo=y_lo, y_hi=y_hi),
                            f"{subject} in x {_span(x_lo, x_hi)}, y {_span(y_lo, y_hi)}"))
    return out


def _span(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}] m"


def _lift_atom(c: ResolvedConstraint, obj: str, scene: Scene) -> Atom:
    surface = surface_below(obj, scene)
    return Atom(instance("raised", object=obj, height=c.values["height"], surface=surface),
                f"{obj} raised {c.values['height']:g} m above the surface at {surface:g} m")


def _motion(rs: ResolvedSubtask, goal: SkillGoal, override: ResolvedConstraint | None,
            scene: Scene, placement: Placement | None = None) -> Motion | None:
    if placement is not None and placement.chosen and placement.point is not None:
        moves = None if goal.subject == END_EFFECTOR else goal.subject
        return Motion(placement.reference, placement.offset, placement.point, True, moves,
                      _radius(moves, scene))
    target = rs.skill.target(rs.params, scene)
    if override is not None:
        point = tuple(override.values["point"])
        moves = None if goal.subject == END_EFFECTOR else goal.subject
        planar = target.planar if target is not None else False
        return Motion(None, (0.0, 0.0, 0.0), point, planar, moves, _radius(moves, scene))
    if target is None:
        return None
    return Motion(target.reference, tuple(target.offset), tuple(target.point), target.planar,
                  target.moves, _radius(target.moves, scene))


def _radius(moves: str | None, scene: Scene) -> float:
    return scene.platform.ee_radius if moves is None else scene.get(moves).geometry.radius
