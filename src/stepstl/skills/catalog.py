"""The skill catalog: typed parameters, supported constraints, default executor, STL template.

Each skill turns its bound parameters into a *goal* over the predicate library: spatial atoms
(where something must end up; a ``goal_position`` constraint replaces them), conditions (gripper
state) and guards (what must hold throughout). The compiler wraps the goal in the subtask's time
window: ``F[a,b](goal)`` for reaching skills, ``F[a,b](G[0,h](goal))`` when the goal must be held
for ``h`` seconds, ``F[0,0.5 s](G[0,d](goal))`` for maintaining skills (``wait``: come to
rest, then hold).
"""

from __future__ import annotations

import math

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from stepstl.errors import RegistryError, one_of
from stepstl.predicates import END_EFFECTOR, PredicateInstance, instance
from stepstl.world.scene import ROLES, Role, Scene

#: Parameter types of skills and how their values are written in a task spec.
PARAM_TYPES = {
    "entity": "an entity name from the scene",
    "point": "an absolute position [x, y, z] in metres",
    "offset": "an offset [dx, dy, dz] in metres (-x left, +x right, +y away, +z up)",
    "length": "a length: number in m, or a string such as \"8 cm\"",
    "duration": "a duration: number in s, or a string such as \"5 s\"",
    "speed": "a speed: number in m/s, or a string such as \"10 cm/s\"",
    "range": "[lo, hi]: two lengths (m, or strings such as \"5 cm\"), null for an open side",
}


@dataclass(frozen=True)
class SkillParam:
    """One typed skill parameter.

    Args:
        name: parameter name in ``Subtask.params``.
        type: one of :data:`PARAM_TYPES`.
        doc: meaning and unit.
        required: whether it must be given (see also ``SkillDef.one_of``).
        default: SI value used when not given.
        roles: for ``entity`` parameters, the roles allowed (empty: any role).
    """

    name: str
    type: str
    doc: str
    required: bool = True
    default: Any = None
    roles: tuple[Role, ...] = ()


@dataclass(frozen=True)
class ConstraintKind:
    """A kind of constraint a subtask (or the whole task) may carry.

    Args:
        name: the ``kind`` value in a task spec.
        fields: ``(field, type, required, doc)`` for its value fields.
        doc: what it means and how it compiles.
        timing: True for constraints that set the goal's time window.
    """

    name: str
    fields: tuple[tuple[str, str, bool, str], ...]
    doc: str
    timing: bool = False


CONSTRAINT_KINDS: dict[str, ConstraintKind] = {
    k.name: k
    for k in (
        ConstraintKind(
            "avoid",
            (("margin", "length", False, ("the user's distance (\"keep 12 cm from the stove\"): "
                                           "the gap between the entity's footprint and the "
                                           "gripper's or carried object's footprint, default 0 "
                                           "(no contact)")),),
            "keep the end effector and the held object out of the footprint circles of the "
            "entities in applies_to (entity names or roles, e.g. [\"obstacle\"]) for the whole "
            "subtask: G[0,T](avoid.<entity> >= 0); the keep-out radius around the entity's "
            "centre is its radius + the gripper's (or carried object's) radius + margin",
        ),
        ConstraintKind(
            "time_window",
            (("start", "duration", True, "earliest completion, s"),
             ("end", "duration", True, "latest completion, s")),
            "the goal is reached between start and end seconds (\"within 5 to 8 s\"): "
            "F[start,end](goal); measured from task start unless anchor is \"subtask\"",
            timing=True,
        ),
        ConstraintKind(
            "deadline",
            (("by", "duration", True, "latest completion, s"),),
            "the goal is reached no later than `by` seconds: F[0,by](goal); task-anchored "
            "unless anchor is \"subtask\"",
            timing=True,
        ),
        ConstraintKind(
            "not_before",
            (("after", "duration", True, "earliest completion, s"),),
            "the goal is not reached before `after` seconds (\"no sooner than 4 s\"): "
            "G[0,after)(!goal) & F[after,..](goal); task-anchored unless anchor is \"subtask\"",
            timing=True,
        ),
        ConstraintKind(
            "hold_for",
            (("duration", "duration", True, "how long the goal must keep holding, s"),),
            "once reached, the goal keeps holding for `duration` seconds: F[a,b](G[0,d](goal))",
        ),
        ConstraintKind(
            "safe_height",
            (("clearance", "length", False, "height above tops to keep, default 0.05 m"),),
            "the gripper (and held object) stays beside or at least `clearance` above the "
            "supports and objects it passes (applies_to narrows them; the subtask's own "
            "objects are exempt): G[0,T](safe_end_effector >= 0)",
        ),
        ConstraintKind(
            "speed_limit",
            (("max_speed", "speed", True, "largest end-effector speed, m/s"),),
            "the end effector never moves faster than max_speed: G[0,T](speed_below >= 0)",
        ),
        ConstraintKind(
            "max_height",
            (("height", "length", True, "largest height above the table, m"),),
            "the gripper (its tool point) and the carried object (its top) are never higher "
            "than `height` above the table during the subtask (\"never lift it higher than 15 "
            "cm\"): G[0,T](below_height >= 0)",
        ),
        ConstraintKind(
            "min_lift",
            (("height", "length", True,
              "smallest lift of the object's bottom above the surface it rested on, m"),),
            "the carried object is raised at least `height` above its support at some time "
            "(\"raise it at least 8 cm\"; pick, place, stack): for pick part of the goal, "
            "F[0,T](holding & lifted & raised); when carrying, F[0,T](raised.<object> >= 0)",
        ),
        ConstraintKind(
            "distance_band",
            (("min", "length", False, "smallest centre-to-centre distance, m (null: none)"),
             ("max", "length", False, "largest centre-to-centre distance, m (null: none)")),
            "the placed object (or the end effector for move_to) ends at least `min` and at "
            "most `max` from the centre of the one entity in applies_to, measured centre to "
            "centre in the table plane (\"no closer than 10 cm to the mug\"): part of the goal, "
            "F[a,b](... & distance_band.<subject>.<entity> >= 0); one constraint per entity",
        ),
        ConstraintKind(
            "region",
            (("x", "range", False, "[lo, hi] in m (null for an open side)"),
             ("y", "range", False, "[lo, hi] in m (null for an open side)")),
            "the placed object's centre (or the end effector for move_to) ends inside the box "
            "x in [lo, hi], y in [lo, hi] of table coordinates: part of the goal, "
            "F[a,b](... & in_box.<subject> >= 0)",
        ),
        ConstraintKind(
            "goal_position",
            (("point", "point", True, "target position [x, y, z], m"),
             ("tolerance", "length", False, "allowed distance, default 0.01 m")),
            "replaces the skill's spatial goal with a free point target for the skill's "
            "subject (the end effector, or the object being placed or pushed)",
        ),
    )
}

ALL_CONSTRAINTS = tuple(CONSTRAINT_KINDS)


@dataclass(frozen=True)
class Atom:
    """One predicate instance of a skill goal, with the words it stands for."""

    instance: PredicateInstance
    words: str


@dataclass(frozen=True)
class SkillGoal:
    """What a skill must achieve, over predicate instances.

    Attributes:
        subject: what the spatial goal moves (``"end_effector"`` or an entity name).
        spatial: where the subject must end up; a ``goal_position`` constraint replaces these.
        conditions: gripper conditions that must hold together with the spatial atoms.
        guards: what must hold throughout the subtask (``G``).
    """

    subject: str
    spatial: tuple[Atom, ...] = ()
    conditions: tuple[Atom, ...] = ()
    guards: tuple[Atom, ...] = ()


@dataclass(frozen=True)
class Target:
    """Where a skill sends the end effector (metres), and what it moves there.

    Attributes:
        point: the end-effector goal position (for placed objects: the object centre).
        planar: only x and y are meaningful (object placements land on whatever is below).
        moves: the entity relocated by the skill, or None.
        reference: the entity whose live pose anchors ``point`` (None: an absolute point).
        offset: ``point - position(reference)`` (static geometry only), metres.
    """

    point: tuple[float, float, float]
    planar: bool
    moves: str | None = None
    reference: str | None = None
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


GoalFn = Callable[[Mapping[str, Any], Scene], SkillGoal]
TargetFn = Callable[[Mapping[str, Any], Scene], "Target | None"]


@dataclass(frozen=True)
class SkillDef:
    """A skill in the catalog.

    Args:
        name: skill name used in ``Subtask.skill``.
        doc: what it does.
        params: typed parameters.
        constraints: constraint kinds it supports.
        executor: default executor, ``"mpc"`` or ``"policy"``.
        duration: default time budget in seconds (the window when no timing is given).
        template: the STL template, as text for prompts.
        goal: ``goal(params, scene) -> SkillGoal`` with params in SI units.
        target: ``target(params, scene) -> Target | None``.
        hold: default seconds the goal must keep holding once reached.
        maintain: True when the goal must hold over the whole window (``G``) instead of being
            reached (``F``).
        one_of: groups of parameters of which exactly one must be given.
    """

    name: str
    doc: str
    params: tuple[SkillParam, ...]
    constraints: tuple[str, ...]
    executor: str
    duration: float
    template: str
    goal: GoalFn = field(repr=False, compare=False)
    target: TargetFn = field(repr=False, compare=False)
    hold: float = 0.0
    maintain: bool = False
    one_of: tuple[tuple[str, ...], ...] = ()

    def param(self, name: str) -> SkillParam | None:
        return next((p for p in self.params if p.name == name), None)

    def entity_params(self, params: Mapping[str, Any]) -> tuple[str, ...]:
        """The entity names bound to this skill's entity parameters."""
        return tuple(
            params[p.name] for p in self.params if p.type == "entity" and p.name in params
        )

    def describe(self) -> str:
        """Flattened text for a prompt."""
        lines = [f"skill {self.name}: {self.doc}"]
        for p in self.params:
            extra = []
            if p.roles:
                extra.append("role " + " or ".join(r.value for r in p.roles))
            if not p.required:
                extra.append("optional" if p.default is None else f"default {p.default!r}")
            tail = f" ({'; '.join(extra)})" if extra else ""
            lines.append(f"  param {p.name}: {p.type} -- {p.doc}{tail}")
        for group in self.one_of:
            lines.append(f"  give exactly one of: {', '.join(group)}")
        lines.append(f"  constraints: {', '.join(self.constraints)}")
        budget = ("window: the duration parameter" if self.maintain
                  else f"default duration: {self.duration:g} s")
        lines.append(f"  default executor: {self.executor}; {budget}"
                     + (f"; holds the goal {self.hold:g} s" if self.hold else ""))
        lines.append(f"  STL: {self.template}")
        return "\n".join(lines)


class Catalog:
    """A set of skills, looked up by name."""

    def __init__(self, skills: tuple[SkillDef, ...]) -> None:
        self._skills = {s.name: s for s in skills}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._skills)

    def __contains__(self, name: object) -> bool:
        return name in self._skills

    def __iter__(self):
        return iter(self._skills.values())

    def get(self, name: str) -> SkillDef:
        """The skill ``name``.

        Raises:
            RegistryError: unknown skill; the message lists the catalog's skills.
        """
        try:
            return self._skills[name]
        except (KeyError, TypeError):
            raise RegistryError(
                f"no skill named {name!r}; available skills: {one_of(self._skills)}"
            ) from None

    def describe(self) -> str:
        """The catalog flattened for a prompt: skills, parameter types, constraint kinds."""
        parts = [
            "Parameter values: bare numbers are SI units (m, s, m/s); strings may carry units "
            "(\"8 cm\", \"5 s\", \"10 cm/s\"). Coordinates: +x right of the robot, +y away "
            "from it, +z up.",
            "Parameter types: " + "; ".join(f"{k}: {v}" for k, v in PARAM_TYPES.items()),
            "",
        ]
        parts += [s.describe() for s in self]
        parts.append("")
        parts.append(
            "Constraints: {\"kind\": ..., <fields>, \"applies_to\": [entity names or roles], "
            "\"anchor\": \"task\" | \"subtask\", \"text\": the instruction words}. Roles: "
            + ", ".join(ROLES) + "."
        )
        for k in CONSTRAINT_KINDS.values():
            fields = ", ".join(
                f"{f} ({t}{'' if req else ', optional'})" for f, t, req, _ in k.fields
            )
            parts.append(f"constraint {k.name}: {fields} -- {k.doc}")
        return "\n".join(parts)


# --------------------------------------------------------------------------------------------
# The default skills


def _v(vec: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in vec) + ") m"


def _ee_target(params: Mapping[str, Any], scene: Scene) -> Target:
    if params.get("point") is not None:
        return Target(tuple(params["point"]), planar=False)
    ref = scene.get(params["target"]).position
    off = tuple(params.get("offset", (0.0, 0.0, 0.0)))
    return Target(tuple(r + o for r, o in zip(ref, off)), planar=False,
                  reference=params["target"], offset=off)


def _move_to_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    tol = params["tolerance"]
    if params.get("point") is not None:
        atom = Atom(instance("goal_position", target=params["point"], tolerance=tol),
                    f"end effector at {_v(params['point'])}")
    else:
        atom = Atom(
            instance("at_offset", subject=END_EFFECTOR, reference=params["target"],
                     offset=params["offset"], tolerance=tol, planar=False),
            f"end effector at {params['target']} + {_v(params['offset'])}",
        )
    return SkillGoal(END_EFFECTOR, spatial=(atom,))


#: Least lift of a picked object's bottom above the table, m (the ``lifted`` default).
LIFT = 0.02


def _lift(obj: str, scene: Scene) -> float:
    """How high pick lifts ``obj``'s bottom: ``LIFT``, or enough that the carry guard of the
    transport that follows (``carry_clear`` with ``CARRY_CLEARANCE``, whose zone edge is
    chamfered) already holds where the object was picked -- next to a bowl, a 2 cm lift
    leaves it inside the chamfer, and the place would start violated."""
    from stepstl.predicates.library import CHAMFER, CHAMFER_DEPTH

    ent = scene.get(obj)
    skip = {obj} | scene.beneath({obj})
    need = LIFT
    for e in scene.entities:
        if e.role not in (Role.SUPPORT, Role.MANIPULATED) or e.name in skip:
            continue
        beside = (math.hypot(ent.position[0] - e.position[0], ent.position[1] - e.position[1])
                  - e.geometry.radius - ent.geometry.radius)
        over = e.top + CARRY_CLEARANCE - scene.platform.table_height
        if beside <= 0:
            continue  # overlapping footprints: a stack's neighbour, not a transport start
        # carry_clear >= 0 there: beside + max(CHAMFER * (lift - over), -CHAMFER_DEPTH) >= 0
        # (+12 mm: 5 mm to spare and the 4 mm the MPC adds to its predicted guards, doubled)
        if beside - CHAMFER_DEPTH < CHAMFER * 0.012:
            need = max(need, over - beside / CHAMFER + 0.012)
    return round(need, 4)


def _pick_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    obj = params["object"]
    lift = _lift(obj, scene)
    return SkillGoal(obj, conditions=(
        Atom(instance("holding", object=obj), f"holding {obj}"),
        Atom(instance("lifted", object=obj, height=lift), f"{obj} lifted")))


def _pick_target(params: Mapping[str, Any], scene: Scene) -> Target:
    return Target(scene.get(params["object"]).position, planar=False, reference=params["object"])


def _placement(params: Mapping[str, Any], scene: Scene, ref_key: str) -> Atom:
    obj, ref, off = params["object"], params[ref_key], params["offset"]
    if scene.get(ref).role is Role.GOAL_REGION and not any(off):
        return Atom(instance("in_region", subject=obj, region=ref), f"{obj} in {ref}")
    return Atom(
        instance("at_offset", subject=obj, reference=ref, offset=off,
                 tolerance=params["tolerance"], planar=True),
        f"{obj} at {ref} + {_v(off)}",
    )


#: Clearance the place skill keeps between the carried object and a reference it is set beside.
BESIDE_MARGIN = 0.005


#: Height the carried object keeps above other objects it passes over, m.
CARRY_CLEARANCE = 0.01
#: How far below a stack base's top the carried object's lowest point may come, m: the
#: resting contact, within the on_top_of z tolerance, so that the release is reachable.
STACK_CONTACT = 0.005


def _carry_guard(scene: Scene, own: set[str]) -> tuple[Atom, ...]:
    """The transport guard of place and stack: the carried object passes beside or above every
    manipulated or support entity except the subtask's own and what they rest on."""
    skip = own | scene.beneath(own)
    others = [e.name for e in scene.entities
              if e.role in (Role.SUPPORT, Role.MANIPULATED) and e.name not in skip]
    if not others:
        return ()
    return (Atom(instance("carry_clear", entities=tuple(others), clearance=CARRY_CLEARANCE),
                 "the carried object passes beside or above the other objects"),)


#: Categories of receptacles: hollow, with a floor WALL above their bottom and walls around it.
RECEPTACLES = ("bowl", "mug", "tray", "chest")
#: Floor and wall thickness assumed for a receptacle, m (the simulator's are 5 mm or more).
WALL = 0.005


def _support(params: Mapping[str, Any], scene: Scene) -> tuple[str | None, float, float | None]:
    """What a placement sets the object down on: ``(support, rest, opening)``.

    ``support`` is the reference when the target lies over its footprint and it is a support or
    goal region with a height (None: the table); ``rest`` is the resting surface's height above
    the support's bottom (a solid support's top, a receptacle's floor); ``opening`` is the
    radius inside a receptacle's walls when the object fits through it (None otherwise: it is
    set on the rim level, as on a solid support).
    """
    obj, ref, off = params["object"], params["reference"], params["offset"]
    target = scene.get(ref)
    if not (target.role in (Role.SUPPORT, Role.GOAL_REGION) and target.geometry.height > 0
            and math.hypot(off[0], off[1]) < target.geometry.radius):
        return None, 0.0, None
    opening = round(target.geometry.inner_radius - WALL, 6)
    hollow = target.label.category in RECEPTACLES or target.role is Role.GOAL_REGION
    if hollow and opening - scene.get(obj).geometry.radius > WALL:
        # a box receptacle (tray, chest) has a floor plate, a round one (bowl) a thin bottom
        return ref, (2 * WALL if target.geometry.shape == "box" else WALL), opening
    return ref, target.geometry.height, None


def _place_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    obj, ref, off = params["object"], params["reference"], params["offset"]
    guards = _carry_guard(scene, {obj, ref})
    support, rest, opening = _support(params, scene)
    if opening is not None:
        # into a receptacle: over the rim, then down through the opening onto the floor
        guards += (Atom(instance("enter_from_above", entity=ref, opening=opening),
                        f"the carried object enters {ref} from above"),)
    elif support is not None:
        # set down onto it: come in over its rim, not through its side
        guards += (Atom(instance("carry_clear", entities=(ref,), clearance=0.0),
                        f"the carried object comes in over the rim of {ref}"),)
    # Set beside the reference (the target's footprint clear of it): the object must not be
    # carried into the reference on the way, which would push it and drag the target along.
    gap = math.hypot(off[0], off[1]) - scene.get(ref).geometry.radius - scene.get(obj).geometry.radius
    if gap > 0:
        margin = min(BESIDE_MARGIN, 0.5 * gap)
        guards += (Atom(instance("clear_of", subject=obj, entity=ref, margin=margin),
                        f"{obj} clear of {ref}"),)
    down = Atom(instance("set_down", object=obj, support=support, rest=rest),
                f"{obj} set down on {support or 'the table'}")
    spatial = _placement(params, scene, "reference")
    if opening is not None and spatial.instance.predicate == "in_region":
        # in a goal region with walls: far enough inside that the object fits down through the
        # opening (enter_from_above's inside term, with the MPC's 4 mm guard margin); at the
        # region's edge the plan would hover over the rim
        need = round(scene.get(ref).geometry.inner_radius - opening
                     + scene.get(obj).geometry.radius + 0.004, 4)
        spatial = Atom(instance("in_region", subject=obj, region=ref, margin=need),
                       spatial.words)
    return SkillGoal(
        obj,
        spatial=(spatial,),
        conditions=(down, Atom(instance("released", object=obj), f"{obj} released")),
        guards=guards,
    )


def _placed_target(ref_key: str) -> TargetFn:
    def target(params: Mapping[str, Any], scene: Scene) -> Target:
        ref = scene.get(params[ref_key]).position
        off = tuple(params["offset"])
        return Target(tuple(r + o for r, o in zip(ref, off)), planar=True, moves=params["object"],
                      reference=params[ref_key], offset=off)

    return target


def _stack_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    obj, base = params["object"], params["base"]
    return SkillGoal(
        obj,
        spatial=(Atom(instance("on_top_of", subject=obj, reference=base), f"{obj} on top of {base}"),),
        conditions=(Atom(instance("released", object=obj), f"{obj} released"),),
        # the carried object comes down onto the base from above, not through its side; it may
        # settle onto the top face (the resting contact: STACK_CONTACT below it)
        guards=_carry_guard(scene, {obj, base}) + (
            Atom(instance("carry_clear", entities=(base,), clearance=0.0, overlap=STACK_CONTACT),
                 f"the carried object comes down onto {base} from above"),),
    )


def _stack_target(params: Mapping[str, Any], scene: Scene) -> Target:
    base = scene.get(params["base"])
    obj = scene.get(params["object"])
    off = (0.0, 0.0, 0.5 * (base.geometry.height + obj.geometry.height))
    point = tuple(b + o for b, o in zip(base.position, off))
    return Target(point, planar=False, moves=obj.name, reference=base.name, offset=off)


def _push_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    obj = params["object"]
    free = Atom(instance("released", object=obj), f"{obj} not grasped")
    return SkillGoal(obj, spatial=(_placement(params, scene, "reference"),), guards=(free,))


def _hover_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    target = scene.get(params["target"])
    off = (0.0, 0.0, params["height"] + 0.5 * target.geometry.height)
    return SkillGoal(END_EFFECTOR, spatial=(Atom(
        instance("at_offset", subject=END_EFFECTOR, reference=target.name, offset=off,
                 tolerance=params["tolerance"], planar=False),
        f"end effector {params['height']:g} m above {target.name}",
    ),))


def _hover_target(params: Mapping[str, Any], scene: Scene) -> Target:
    target = scene.get(params["target"])
    off = (0.0, 0.0, 0.5 * target.geometry.height + params["height"])
    return Target(tuple(p + o for p, o in zip(target.position, off)), planar=False,
                  reference=target.name, offset=off)


def _wait_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    return SkillGoal(END_EFFECTOR, conditions=(Atom(instance("hold_still"), "end effector still"),))


def _home_goal(params: Mapping[str, Any], scene: Scene) -> SkillGoal:
    home = scene.platform.home
    return SkillGoal(END_EFFECTOR, spatial=(Atom(
        instance("goal_position", target=home, tolerance=params["tolerance"]),
        f"end effector at home {_v(home)}",
    ),))


_OBJ = (Role.MANIPULATED,)
_ZERO = (0.0, 0.0, 0.0)
_TOL = SkillParam("tolerance", "length", "allowed distance from the goal, m", False, 0.02)
#: A placement's tolerance: the release waits until the object is within half of it
#: (MpcExecutorConfig.release_margin), so it lands about 5 mm from the target at most.
_PLACE_TOL = SkillParam("tolerance", "length", "allowed distance of the object's centre from "
                        "the target, m (tight by default: \"8 cm left of\" means 8 cm)",
                        False, 0.01)
_NO_GOAL_OVERRIDE = tuple(k for k in ALL_CONSTRAINTS if k != "goal_position")
#: Constraints on where a placed object (or the end effector) ends up, and on lifting one.
_WHERE = ("distance_band", "region")
_LIFT = ("min_lift",)


def _without(kinds: tuple[str, ...], *drop: str) -> tuple[str, ...]:
    return tuple(k for k in kinds if k not in drop)


DEFAULT_SKILLS: tuple[SkillDef, ...] = (
    SkillDef(
        "move_to",
        "move the end effector to an entity (plus an offset) or to a point",
        (
            SkillParam("target", "entity", "entity to move to", False),
            SkillParam("point", "point", "absolute position to move to, m", False),
            SkillParam("offset", "offset", "offset from the target entity's centre, m", False,
                       _ZERO),
            SkillParam("tolerance", "length", "allowed distance from the goal, m", False, 0.01),
        ),
        _without(ALL_CONSTRAINTS, *_LIFT), "mpc", 5.0,
        "F[0,T](at_offset.end_effector.<target> >= 0)  or  F[0,T](goal_position.end_effector >= 0)",
        _move_to_goal, _ee_target, one_of=(("target", "point"),),
    ),
    SkillDef(
        "pick",
        "grasp an object and lift it",
        (SkillParam("object", "entity", "object to grasp", roles=_OBJ),),
        _without(_NO_GOAL_OVERRIDE, *_WHERE), "policy", 6.0,
        "F[0,T](holding.<object> >= 0)",
        _pick_goal, _pick_target,
    ),
    SkillDef(
        "place",
        "put the held object down at a reference entity plus a metric offset (inside a "
        "goal_region when the offset is zero), and let go",
        (
            SkillParam("object", "entity", "the held object", roles=_OBJ),
            SkillParam("reference", "entity", "entity the placement is relative to"),
            SkillParam("offset", "offset", "where, relative to the reference centre, m "
                       "(\"8 cm left of\" is [-0.08, 0, 0])", False, _ZERO),
            _PLACE_TOL,
        ),
        ALL_CONSTRAINTS, "mpc", 6.0,
        "F[0,T]((at_offset.<object>.<reference> >= 0) & (set_down.<object> >= 0) & "
        "(released.<object> >= 0)); in_region.<object>.<reference> for a goal_region with zero "
        "offset; set_down.<object>.<reference> when it is set on or into the reference",
        _place_goal, _placed_target("reference"),
    ),
    SkillDef(
        "stack",
        "put the held object on top of a base object and let go",
        (
            SkillParam("object", "entity", "the held object", roles=_OBJ),
            SkillParam("base", "entity", "object to stack on", roles=(Role.MANIPULATED, Role.SUPPORT)),
        ),
        _without(_NO_GOAL_OVERRIDE, *_WHERE), "mpc", 6.0,
        "F[0,T]((on_top_of.<object>.<base> >= 0) & (released.<object> >= 0))",
        _stack_goal, _stack_target,
    ),
    SkillDef(
        "push",
        "push an object (without grasping it) to a reference entity plus an offset",
        (
            SkillParam("object", "entity", "object to push", roles=_OBJ),
            SkillParam("reference", "entity", "entity the destination is relative to"),
            SkillParam("offset", "offset", "destination relative to the reference centre, m",
                       False, _ZERO),
            _TOL,
        ),
        _without(ALL_CONSTRAINTS, "safe_height", *_LIFT), "policy", 8.0,
        "F[0,T](at_offset.<object>.<reference> >= 0) & G[0,T](released.<object> >= 0)",
        _push_goal, _placed_target("reference"),
    ),
    SkillDef(
        "hover",
        "hold the end effector a given height above an entity's top",
        (
            SkillParam("target", "entity", "entity to hover over"),
            SkillParam("height", "length", "height above the entity's top, m", False, 0.1),
            _TOL,
        ),
        _without(ALL_CONSTRAINTS, *_LIFT, *_WHERE), "mpc", 5.0,
        "F[0,T](G[0,H](at_offset.end_effector.<target> >= 0)), H = 1 s unless hold_for",
        _hover_goal, _hover_target, hold=1.0,
    ),
    SkillDef(
        "wait",
        "keep the end effector still for a duration",
        (SkillParam("duration", "duration", "how long to wait, s"),),
        ("avoid", "safe_height", "max_height"), "mpc", 0.0,
        "F[0,0.5 s](G[0,D](hold_still >= 0))",
        _wait_goal, lambda params, scene: None, maintain=True,
    ),
    SkillDef(
        "go_home",
        "return the end effector to the platform's home position",
        (_TOL,),
        _without(_NO_GOAL_OVERRIDE, *_LIFT, *_WHERE), "mpc", 5.0,
        "F[0,T](goal_position.end_effector >= 0) with the home position",
        _home_goal, lambda params, scene: Target(scene.platform.home, planar=False),
    ),
)

DEFAULT_CATALOG = Catalog(DEFAULT_SKILLS)


def default_catalog() -> Catalog:
    """The built-in catalog (move_to, pick, place, stack, push, hover, wait, go_home)."""
    return DEFAULT_CATALOG


__all__ = [
    "ALL_CONSTRAINTS", "Atom", "CONSTRAINT_KINDS", "Catalog", "ConstraintKind",
    "DEFAULT_CATALOG", "DEFAULT_SKILLS", "PARAM_TYPES", "SkillDef", "SkillGoal", "SkillParam",
    "Target", "default_catalog",
]
