"""The predicate library: named margins mu_j(z; theta), positive when the predicate holds.

Every predicate is written once over :mod:`stepstl.predicates._xp` and evaluates on numpy arrays
(monitoring one sample, state shape ``()``) or torch tensors (MPC over predicted traces, state
shape ``(B, T)``); it returns margins of the state's leading shape. Distances are in metres,
speeds in m/s. Entities are looked up in the scene at every call, so references re-bind to their
live poses. Geometry uses the circular signed-distance approximation of :mod:`stepstl.world`:
``sd(p, e) = |p_xy - c_xy| - radius(e)``.

A *subject* is ``"end_effector"`` or an entity name. The held object's centre is the
end-effector point (see :mod:`stepstl.world.state`), so a held subject moves with the gripper.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from stepstl.errors import PredicateError, RegistryError, UnknownEntityError, one_of
from stepstl.predicates._xp import Ops, namespace
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

END_EFFECTOR = "end_effector"

#: Parameter kinds and what a value of each looks like.
PARAM_KINDS = {
    "entity": "an entity name from the scene",
    "subject": "'end_effector' or an entity name",
    "entities": "a list of entity names",
    "vector3": "[x, y, z] in metres (an offset)",
    "point": "[x, y, z] in metres (a position)",
    "length": "a length in metres",
    "coordinate": "a coordinate in metres (any sign)",
    "speed": "a speed in m/s",
    "axes": "a non-empty subset of 'xyz', e.g. 'xy'",
    "bool": "true or false",
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a predicate.

    Args:
        name: parameter name.
        kind: one of :data:`PARAM_KINDS`.
        doc: meaning, with units.
        default: value used when the parameter is not bound; ``None`` means required (or,
            for ``length`` kinds documented so, a platform-derived default).
    """

    name: str
    kind: str
    doc: str
    default: Any = None
    required: bool = False


@dataclass(frozen=True)
class PredicateDef:
    """A registered predicate.

    Attributes:
        name: registry name (also the first part of its signal-channel names).
        doc: what the margin measures.
        params: parameters in order; entity-valued ones name the channel.
        reads: the parts of z_t it reads (``ee_position``, ``ee_velocity``, ``gripper_width``,
            ``held``, ``poses``).
        fn: ``fn(ops, state, scene, **params) -> margin`` of shape ``state.shape``.
    """

    name: str
    doc: str
    params: tuple[ParamSpec, ...]
    reads: tuple[str, ...]
    fn: Callable[..., Any]

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise RegistryError(
            f"predicate {self.name!r} has no parameter {name!r}; parameters: "
            f"{one_of(p.name for p in self.params)}"
        )

    def describe(self) -> str:
        """One paragraph for a prompt or docs."""
        args = ", ".join(
            f"{p.name}: {p.kind}" + ("" if p.required else f" = {p.default!r}") for p in self.params
        )
        lines = [f"{self.name}({args}) -- {self.doc} Reads: {', '.join(self.reads)}."]
        lines += [f"    {p.name}: {p.doc}" for p in self.params]
        return "\n".join(lines)


REGISTRY: dict[str, PredicateDef] = {}


def get_predicate(name: str) -> PredicateDef:
    """The registered predicate ``name``.

    Raises:
        RegistryError: unknown name; the message lists the registered ones.
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise RegistryError(
            f"no predicate named {name!r}; registered predicates: {one_of(REGISTRY)}"
        ) from None


def _register(name: str, doc: str, params: tuple[ParamSpec, ...], reads: tuple[str, ...]):
    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        REGISTRY[name] = PredicateDef(name, doc, params, reads, fn)
        return fn

    return wrap


# --------------------------------------------------------------------------------------------
# Instances


def _check_value(pred: str, spec: ParamSpec, value: Any) -> Any:
    where = f"predicate {pred!r} parameter {spec.name!r}"
    if spec.kind in ("entity", "subject"):
        if not isinstance(value, str) or not value:
            raise PredicateError(f"{where} must be {PARAM_KINDS[spec.kind]}, got {value!r}")
        if spec.kind == "entity" and value == END_EFFECTOR:
            raise PredicateError(f"{where} must be an entity, not the end effector")
        return value
    if spec.kind == "entities":
        if isinstance(value, str) or not isinstance(value, (list, tuple)) or not value:
            raise PredicateError(f"{where} must be a non-empty list of entity names, got {value!r}")
        if not all(isinstance(v, str) and v for v in value):
            raise PredicateError(f"{where} must hold entity names, got {value!r}")
        return tuple(value)
    if spec.kind in ("vector3", "point"):
        if isinstance(value, str) or not isinstance(value, (list, tuple)) or len(value) != 3:
            raise PredicateError(f"{where} must be {PARAM_KINDS[spec.kind]}, got {value!r}")
        return tuple(_real(v, where) for v in value)
    if spec.kind == "coordinate":
        return _real(value, where)
    if spec.kind in ("length", "speed"):
        out = _real(value, where)
        if out < 0:
            raise PredicateError(f"{where} must be >= 0 ({PARAM_KINDS[spec.kind]}), got {out}")
        return out
    if spec.kind == "axes":
        if not isinstance(value, str) or not value or set(value) - set("xyz") or len(set(value)) != len(value):
            raise PredicateError(f"{where} must be {PARAM_KINDS['axes']}, got {value!r}")
        return "".join(a for a in "xyz" if a in value)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise PredicateError(f"{where} must be true or false, got {value!r}")
        return value
    raise PredicateError(f"{where} has unknown kind {spec.kind!r}")  # pragma: no cover


def _real(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PredicateError(f"{where} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PredicateInstance:
    """A predicate with every parameter bound: one signal channel of a compiled plan.

    Build with :func:`instance`. ``params`` holds every parameter (defaults filled in) in the
    predicate's declaration order, so equal instances compare and hash equal.
    """

    predicate: str
    params: tuple[tuple[str, Any], ...]

    @property
    def definition(self) -> PredicateDef:
        return get_predicate(self.predicate)

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.params)

    def entities(self) -> tuple[str, ...]:
        """Entity names the instance reads (the end effector excluded)."""
        out: list[str] = []
        for spec, (_, value) in zip(self.definition.params, self.params):
            if spec.kind in ("entity", "subject") and value not in (END_EFFECTOR, None):
                out.append(value)
            elif spec.kind == "entities":
                out.extend(value)
        return tuple(out)

    def stem(self) -> str:
        """Readable channel name: predicate name and the entity-valued parameters, dotted."""
        parts = [self.predicate]
        for spec, (_, value) in zip(self.definition.params, self.params):
            if spec.kind in ("entity", "subject") and value is not None:
                parts.append(value)
        return ".".join(parts)

    def evaluate(self, state: RobotState, scene: Scene) -> Any:
        """The margin, positive when the predicate holds.

        Args:
            state: robot state; arrays numpy or torch, leading shape ``S`` (``()`` or
                ``(B, T)``).
            scene: the scene with live poses (entities are looked up by name every call).

        Returns:
            Margins of shape ``S`` (numpy array or torch tensor, as the state).

        Raises:
            UnknownEntityError: a bound entity is not in the scene.
        """
        for name in self.entities():
            scene.get(name)
        ops = namespace(state.ee_position)
        margin = self.definition.fn(ops, state, scene, **self.kwargs)
        return margin + ops.zeros_like(state.gripper_width)

    def to_dict(self) -> dict[str, Any]:
        return {
            "predicate": self.predicate,
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params},
        }

    def __str__(self) -> str:
        args = ", ".join(
            f"{k}={list(v) if isinstance(v, tuple) else v!r}" for k, v in self.params
        )
        return f"{self.predicate}({args})"


def instance(predicate: str, **params: Any) -> PredicateInstance:
    """Bind ``params`` to ``predicate`` (defaults fill the rest).

    Raises:
        RegistryError: unknown predicate.
        PredicateError: unknown, missing or malformed parameter.
    """
    pdef = get_predicate(predicate)
    names = [p.name for p in pdef.params]
    unknown = [k for k in params if k not in names]
    if unknown:
        raise PredicateError(
            f"predicate {predicate!r} has no parameter(s) {one_of(unknown)}; parameters: "
            f"{one_of(names)}"
        )
    bound: list[tuple[str, Any]] = []
    for spec in pdef.params:
        if spec.name in params and params[spec.name] is not None:
            bound.append((spec.name, _check_value(predicate, spec, params[spec.name])))
        elif spec.required:
            raise PredicateError(
                f"predicate {predicate!r} needs parameter {spec.name!r} ({spec.doc})"
            )
        else:
            bound.append((spec.name, spec.default))
    return PredicateInstance(predicate, tuple(bound))


# --------------------------------------------------------------------------------------------
# Geometry helpers (shapes: positions (..., 3) or (3,), results (...))


def _position(ops: Ops, subject: str, state: RobotState, scene: Scene) -> Any:
    """Centre of ``subject``: the end effector, the held object (at the end effector) or the
    entity's live pose."""
    if subject == END_EFFECTOR:
        return state.ee_position
    if subject == state.held:
        if any(state.held_offset):
            return state.ee_position + ops.const(state.held_offset, state.ee_position)
        return state.ee_position
    return ops.const(scene.get(subject).position, state.ee_position)


def _half_height(subject: str, scene: Scene) -> float:
    return 0.0 if subject == END_EFFECTOR else 0.5 * scene.get(subject).geometry.height


def _footprint(subject: str, scene: Scene) -> float:
    if subject == END_EFFECTOR:
        return scene.platform.ee_radius
    return scene.get(subject).geometry.radius


def _dist_xy(ops: Ops, a: Any, b: Any) -> Any:
    d = a - b
    return ops.norm(d[..., :2])


def _outside(ops: Ops, p: Any, ent: Any, body_radius: float) -> Any:
    """How far a body of footprint ``body_radius`` at ``p`` is outside ``ent``'s footprint
    circle in the table plane (negative: overlapping), m."""
    return _dist_xy(ops, p, ops.const(ent.position, p)) - ops.const(
        ent.geometry.radius + body_radius, p)


def _bodies(state: RobotState) -> tuple[str, ...]:
    """What moves with the gripper: the end effector, and the held object if any."""
    return (END_EFFECTOR,) if state.held is None else (END_EFFECTOR, state.held)


_SUBJECT = ParamSpec("subject", "subject", "what must be at the target: 'end_effector' or an "
                     "entity (a held entity moves with the gripper)", END_EFFECTOR)


# --------------------------------------------------------------------------------------------
# The predicates


@_register(
    "goal_position",
    "Flexible point target: tolerance - |p_subject - target| over the chosen axes (m).",
    (
        ParamSpec("target", "point", "target position [x, y, z], m", required=True),
        ParamSpec("tolerance", "length", "allowed distance from the target, m", 0.01),
        _SUBJECT,
        ParamSpec("axes", "axes", "axes that count, e.g. 'xy' to ignore height", "xyz"),
    ),
    ("ee_position", "held", "poses"),
)
def _goal_position(ops, state, scene, *, target, tolerance, subject, axes):
    p = _position(ops, subject, state, scene)
    d = p - ops.const(target, state.ee_position)
    idx = ["xyz".index(a) for a in axes]
    sel = d[..., idx] if len(idx) < 3 else d
    return ops.const(tolerance, state.ee_position) - ops.norm(sel)


@_register(
    "at_offset",
    "Subject at a reference entity's live position plus a metric offset: tolerance - "
    "|p_subject - (p_reference + offset)| (m), in the table plane when planar.",
    (
        _SUBJECT,
        ParamSpec("reference", "entity", "entity whose live pose anchors the target",
                  required=True),
        ParamSpec("offset", "vector3", "offset from the reference centre [dx, dy, dz], m; "
                  "-x is left of the robot, +y is farther away", (0.0, 0.0, 0.0)),
        ParamSpec("tolerance", "length", "allowed distance from the target, m", 0.02),
        ParamSpec("planar", "bool", "measure in the table plane only (xy)", True),
    ),
    ("ee_position", "held", "poses"),
)
def _at_offset(ops, state, scene, *, subject, reference, offset, tolerance, planar):
    like = state.ee_position
    target = ops.const(scene.get(reference).position, like) + ops.const(offset, like)
    d = _position(ops, subject, state, scene) - target
    dist = ops.norm(d[..., :2]) if planar else ops.norm(d)
    return ops.const(tolerance, like) - dist


@_register(
    "in_region",
    "Subject's centre inside a region's footprint: inner_radius(region) - margin - "
    "|p_subject - c_region|_xy (m).",
    (
        _SUBJECT,
        ParamSpec("region", "entity", "the region (usually a goal_region entity)", required=True),
        ParamSpec("margin", "length", "how far inside the edge the centre must be, m", 0.0),
    ),
    ("ee_position", "held", "poses"),
)
def _in_region(ops, state, scene, *, subject, region, margin):
    like = state.ee_position
    reg = scene.get(region)
    c = ops.const(reg.position, like)
    return ops.const(reg.geometry.inner_radius - margin, like) - _dist_xy(
        ops, _position(ops, subject, state, scene), c
    )


@_register(
    "avoid",
    "Keep the end effector and the held object out of an obstacle's circle: min over those "
    "bodies of |p_body - c|_xy - r_obstacle - r_body - margin (m).",
    (
        ParamSpec("obstacle", "entity", "the entity to keep away from", required=True),
        ParamSpec("margin", "length", "the gap kept between the footprints (the user's "
                  "distance; 0: no contact), m", 0.0),
    ),
    ("ee_position", "held", "poses"),
)
def _avoid(ops, state, scene, *, obstacle, margin):
    obs = scene.get(obstacle)
    out = None
    for body in _bodies(state):
        sd = _outside(ops, _position(ops, body, state, scene), obs,
                      _footprint(body, scene) + margin)
        out = sd if out is None else ops.minimum(out, sd)
    return out


@_register(
    "clear_of",
    "A subject (an object, carried or not) stays out of another entity's footprint: "
    "|p_subject - c|_xy - r_entity - r_subject - margin (m). The place skill guards the "
    "reference it sets an object beside with it, so the carried object is not pushed into it.",
    (
        _SUBJECT,
        ParamSpec("entity", "entity", "the entity to stay clear of", required=True),
        ParamSpec("margin", "length", "extra clearance beyond touching, m", 0.0),
    ),
    ("ee_position", "held", "poses"),
)
def _clear_of(ops, state, scene, *, subject, entity, margin):
    return _outside(ops, _position(ops, subject, state, scene), scene.get(entity),
                    _footprint(subject, scene) + margin)


#: Gap the carried object keeps above the table during a transport, m (small: a placement on
#: the table sets the object down to within ``set_down``'s height of it).
TABLE_CLEARANCE = 0.003
#: Slope of carry_clear's zone edge: beside an entity counts only beyond this fraction of the
#: height still missing to be over it.
CHAMFER = 0.5
#: ... and the chamfer reaches at most this far out from the footprint, m: beside a tall
#: entity (a 9 cm mug) an unbounded chamfer kept a carried object 4.5 cm away at table level,
#: so a placement set down beside it could never be reached.
CHAMFER_DEPTH = 0.015


@_register(
    "carry_clear",
    "The held object passes beside or above other objects: min over entities of "
    "max(over, beside + max(0.5 min(over, 0), -1.5 cm)) with beside = |p_held - c|_xy - r(entity) - r(held) "
    "and over = bottom(held) - top(entity) - clearance (a zone with a chamfered edge) "
    "with circumscribed footprint radii (a turned cube's corners, the fingers beside it), and "
    "its bottom stays 5 mm above the table (m); the bottom "
    "is the object's or the fingertips' (Platform.finger_depth), whichever is lower; "
    "+clearance while nothing is held. (The 5 mm is TABLE_CLEARANCE, 3 mm.) The place and stack "
    "skills guard their transport with it, so the carried object is not swept through others.",
    (
        ParamSpec("entities", "entities", "entities to pass beside or above", required=True),
        ParamSpec("clearance", "length", "height to keep above their tops when over them, m",
                  0.01),
        ParamSpec("overlap", "length", "how far below their tops the lowest point may come "
                  "when over them (a resting contact, for a stack's base), m", 0.0),
    ),
    ("ee_position", "held", "poses"),
)
def _carry_clear(ops, state, scene, *, entities, clearance, overlap):
    like = state.ee_position
    free = ops.const(clearance, like) + ops.zeros_like(state.gripper_width)
    if state.held is None:
        return free
    held = scene.get(state.held)
    p = _position(ops, held.name, state, scene)
    low = _lowest(ops, state, scene, p)
    # off the table too (lower than what pick lifts to, so a transport never starts violated)
    out = low - ops.const(scene.platform.table_height + TABLE_CLEARANCE, like[..., 2])
    for name in entities:
        if name == state.held:
            continue
        ent = scene.get(name)
        beside = _outside(ops, p, ent, held.geometry.radius)
        over = low - ops.const(ent.top + clearance - overlap, like[..., 2])
        # beside it by more than half the height still missing, or over it: a chamfered zone,
        # so that near the edge rising counts too (a plain max(beside, over) gives a planner no
        # reason to rise until it is already blocked at the edge)
        chamfer = ops.maximum(CHAMFER * ops.minimum(over, ops.zeros_like(over)),
                              ops.const(-CHAMFER_DEPTH, like[..., 2]))
        m = ops.maximum(over, beside + chamfer)
        out = ops.minimum(out, m)
    return out


@_register(
    "enter_from_above",
    "The held object enters a receptacle (bowl, tray, mug) through its opening, not its wall: "
    "max(over, beside, inside) with over = bottom(held) - top(entity), beside = |p_held - c|_xy "
    "- r(entity) - r(held) and inside = opening - r(held) - |p_held - c|_xy (m): above the rim, "
    "beside the receptacle, or with its whole footprint inside the opening, where it may come "
    "down to the floor; +opening while nothing is held. The place skill guards a placement into "
    "a receptacle with it, so the object is set down on the floor instead of dropped from the rim.",
    (
        ParamSpec("entity", "entity", "the receptacle", required=True),
        ParamSpec("opening", "length", "radius of the opening inside the walls, m", required=True),
    ),
    ("ee_position", "held", "poses"),
)
def _enter_from_above(ops, state, scene, *, entity, opening):
    like = state.ee_position
    if state.held is None:
        return ops.const(opening, like) + ops.zeros_like(state.gripper_width)
    held = scene.get(state.held)
    ent = scene.get(entity)
    p = _position(ops, held.name, state, scene)
    bottom = p[..., 2] - ops.const(0.5 * held.geometry.height, like[..., 2])
    over = bottom - ops.const(ent.top, like[..., 2])
    beside = _outside(ops, p, ent, held.geometry.radius)
    inside = ops.const(opening - held.geometry.radius, like[..., 2]) - _dist_xy(
        ops, p, ops.const(ent.position, p))
    return ops.maximum(ops.maximum(over, beside), inside)


def set_down_level(scene: Scene, support: str | None, rest: float) -> float:
    """Height of the surface an object is set down on: the table (``support`` None), or
    ``rest`` above the bottom of ``support`` (a plate's top, a receptacle's floor), m."""
    if support is None:
        return float(scene.platform.table_height)
    sup = scene.get(support)
    return float(sup.position[2] - 0.5 * sup.geometry.height + rest)


@_register(
    "set_down",
    "The object is down on its support, not held in the air above it: height - |bottom(object) "
    "- level| (m) while held, resting - |bottom - level| once let go of, where level is the "
    "table top, or with a support entity its bottom plus rest (a bowl's floor, a plate's top): "
    "positive while it is lowered to within height of the support, and, after the release, "
    "only once it has landed there. "
    "The place skill's goal has it, so the gripper opens close to the support instead of "
    "dropping the object from the carry height.",
    (
        ParamSpec("object", "entity", "the object to set down", required=True),
        ParamSpec("support", "entity", "what it is set on; unbound: the table", None),
        ParamSpec("rest", "length", "with a support: height of the resting surface above the "
                  "support's bottom, m", 0.0),
        ParamSpec("height", "length", "largest gap (or overlap) between the held object's "
                  "bottom and the resting surface, m", 0.015),
        ParamSpec("resting", "length", "the same once it is let go of: it has landed, m "
                  "(7 mm: a camera's estimate of an object inside a tray or bowl is off by a "
                  "few millimetres, and a floor plate's height is known to about as much)",
                  0.007),
    ),
    ("ee_position", "held", "poses"),
)
def _set_down(ops, state, scene, *, object, support, rest, height, resting):  # noqa: A002
    like = state.ee_position
    level = set_down_level(scene, support, rest)
    p = _position(ops, object, state, scene)
    bottom = p[..., 2] - ops.const(0.5 * scene.get(object).geometry.height, like[..., 2])
    allowed = height if state.held == object else resting
    return ops.const(allowed, like[..., 2]) - ops.abs(bottom - ops.const(level, like[..., 2]))


@_register(
    "holding",
    "The object is in the gripper: +tolerance when held; otherwise -(tolerance + |p_ee - "
    "grasp point|) (the object's centre, raised so the fingertips clear the table), which "
    "pulls the end effector toward the object (m).",
    (
        ParamSpec("object", "entity", "the object to hold", required=True),
        ParamSpec("tolerance", "length", "margin reported while held, m", 0.01),
    ),
    ("ee_position", "held", "poses"),
)
def _holding(ops, state, scene, *, object, tolerance):  # noqa: A002 - the parameter's name
    like = state.ee_position
    if state.held == object:
        return ops.const(tolerance, like) + ops.zeros_like(state.gripper_width)
    d = ops.norm(like - ops.const(grasp_point(object, scene), like))
    return -(d + ops.const(tolerance, like))


def grasp_point(name: str, scene: Scene) -> tuple[float, float, float]:
    """Where the tool point grips an object: its centre, raised where needed so that the
    fingertips (``Platform.finger_depth`` below the tool point) stay 5 mm above the table."""
    x, y, z = scene.get(name).position
    lowest = scene.platform.table_height + scene.platform.finger_depth + 0.005
    return (x, y, max(z, lowest) if scene.platform.finger_depth > 0 else z)


@_register(
    "lifted",
    "The held object is off the table: bottom - table - height while it is held, the bottom "
    "being the object's or the fingertips' (Platform.finger_depth), whichever is lower; "
    "-(height + |p_ee - p_object|) while it is not held (m). The pick skill ends with it, so that "
    "the object is carried, not dragged.",
    (
        ParamSpec("object", "entity", "the object to lift", required=True),
        ParamSpec("height", "length", "gap between its bottom and the table, m", 0.02),
    ),
    ("ee_position", "held", "poses"),
)
def _lifted(ops, state, scene, *, object, height):  # noqa: A002 - the parameter's name
    like = state.ee_position
    if state.held != object:
        # like holding's: pull the end effector onto the object, so that a conjunction with
        # holding is not capped by a constant before the grasp
        d = ops.norm(like - ops.const(grasp_point(object, scene), like))
        return -(d + ops.const(height, like))
    low = _lowest(ops, state, scene)
    return low - ops.const(scene.platform.table_height + height, like)


def _lowest(ops: Ops, state: RobotState, scene: Scene, held_at: Any = None) -> Any:
    """Height of the lowest point carried: the held object's bottom or the fingertips
    (``held_at``: the held object's position, when the caller has it already)."""
    like = state.ee_position
    held = scene.get(state.held)
    if held_at is None:
        held_at = _position(ops, held.name, state, scene)
    bottom = held_at[..., 2] - ops.const(0.5 * held.geometry.height, like[..., 2])
    tips = like[..., 2] - ops.const(scene.platform.finger_depth, like[..., 2])
    return ops.minimum(bottom, tips)


@_register(
    "released",
    "The object is not in the gripper: the negation of holding(object, tolerance) (m).",
    (
        ParamSpec("object", "entity", "the object to let go of", required=True),
        ParamSpec("tolerance", "length", "margin magnitude while held, m", 0.01),
    ),
    ("ee_position", "held", "poses"),
)
def _released(ops, state, scene, *, object, tolerance):  # noqa: A002
    return -_holding(ops, state, scene, object=object, tolerance=tolerance)


@_register(
    "above",
    "Subject above a reference: min(inner_radius(ref) - |p_s - c_ref|_xy, "
    "bottom(s) - top(ref) - clearance) (m).",
    (
        _SUBJECT,
        ParamSpec("reference", "entity", "the entity below", required=True),
        ParamSpec("clearance", "length", "gap between the subject's bottom and the reference "
                  "top, m", 0.0),
    ),
    ("ee_position", "held", "poses"),
)
def _above(ops, state, scene, *, subject, reference, clearance):
    like = state.ee_position
    ref = scene.get(reference)
    p = _position(ops, subject, state, scene)
    c = ops.const(ref.position, like)
    lateral = ops.const(ref.geometry.inner_radius, like) - _dist_xy(ops, p, c)
    vertical = (p[..., 2] - ops.const(_half_height(subject, scene), like)) - (
        c[..., 2] + ops.const(0.5 * ref.geometry.height + clearance, like)
    )
    return ops.minimum(lateral, vertical)


@_register(
    "on_top_of",
    "Subject resting on a reference (stacking): min(xy_tolerance - |p_s - c_ref|_xy, "
    "z_tolerance - |bottom(s) - top(ref)|) (m).",
    (
        _SUBJECT,
        ParamSpec("reference", "entity", "the entity underneath", required=True),
        ParamSpec("xy_tolerance", "length", "allowed lateral misalignment, m", 0.015),
        ParamSpec("z_tolerance", "length", "allowed gap or overlap in height, m", 0.01),
    ),
    ("ee_position", "held", "poses"),
)
def _on_top_of(ops, state, scene, *, subject, reference, xy_tolerance, z_tolerance):
    like = state.ee_position
    ref = scene.get(reference)
    p = _position(ops, subject, state, scene)
    c = ops.const(ref.position, like)
    lateral = ops.const(xy_tolerance, like) - _dist_xy(ops, p, c)
    gap = (p[..., 2] - ops.const(_half_height(subject, scene), like)) - (
        c[..., 2] + ops.const(0.5 * ref.geometry.height, like)
    )
    return ops.minimum(lateral, ops.const(z_tolerance, like) - ops.abs(gap))


@_register(
    "safe_end_effector",
    "Clearance over nearby supports and stacks: for each listed entity, the gripper (and the "
    "held object) is either beside its footprint or above its top by the clearance; the margin "
    "is min over entities and bodies of max(|p - c|_xy - r_e - r_body, bottom(body) - top(e) - "
    "clearance) (m).",
    (
        ParamSpec("entities", "entities", "entities to keep clear of", required=True),
        ParamSpec("clearance", "length", "height to keep above their tops, m", 0.05),
    ),
    ("ee_position", "held", "poses"),
)
def _safe_end_effector(ops, state, scene, *, entities, clearance):
    like = state.ee_position
    out = None
    for name in entities:
        if name == state.held:
            continue
        ent = scene.get(name)
        c = ops.const(ent.position, like)
        for body in _bodies(state):
            p = _position(ops, body, state, scene)
            beside = _dist_xy(ops, p, c) - ops.const(
                ent.geometry.radius + _footprint(body, scene), like
            )
            over = p[..., 2] - ops.const(_half_height(body, scene) + ent.top + clearance, like)
            m = ops.maximum(beside, over)
            out = m if out is None else ops.minimum(out, m)
    if out is None:  # only the held object was listed: nothing to keep clear of
        return ops.const(clearance, like) + ops.zeros_like(state.gripper_width)
    return out


@_register(
    "below_height",
    "The gripper and the carried object stay low: table + height - max(z_ee, top(held)) (m); "
    "the gripper's height is its tool point's, the carried object's its top face's. The "
    "max_height constraint guards a subtask with it: G[0,T](below_height >= 0).",
    (ParamSpec("height", "length", "largest height above the table top, m", required=True),),
    ("ee_position", "held"),
)
def _below_height(ops, state, scene, *, height):
    like = state.ee_position
    ceiling = ops.const(scene.platform.table_height + height, like[..., 2])
    out = ceiling - like[..., 2]
    if state.held is not None:
        top = _position(ops, state.held, state, scene)[..., 2] + ops.const(
            _half_height(state.held, scene), like[..., 2])
        out = ops.minimum(out, ceiling - top)
    return out


@_register(
    "raised",
    "The object is held with its bottom at least height above the surface it rested on: "
    "bottom(object) - surface - height while held; -(height + |p_ee - grasp point|) while "
    "not held, which pulls the end effector toward it (m). The min_lift constraint asks for "
    "it at some time: F[a,b](raised >= 0).",
    (
        ParamSpec("object", "entity", "the object to raise", required=True),
        ParamSpec("height", "length", "smallest gap between its bottom and the surface, m",
                  required=True),
        ParamSpec("surface", "coordinate", "z of the surface it rested on when the plan was "
                  "compiled (its bottom then), m", required=True),
    ),
    ("ee_position", "held", "poses"),
)
def _raised(ops, state, scene, *, object, height, surface):
    like = state.ee_position
    if state.held != object:
        d = ops.norm(like - ops.const(grasp_point(object, scene), like))
        return -(d + ops.const(height, like))
    bottom = _position(ops, object, state, scene)[..., 2] - ops.const(
        _half_height(object, scene), like[..., 2])
    return bottom - ops.const(surface + height, like[..., 2])


@_register(
    "distance_band",
    "The subject's centre is between lo and hi from an entity's centre, centre to centre in "
    "the table plane: min(d - lo, hi - d) with d = |p_subject - c_entity|_xy; an open side "
    "(None) drops its term (m).",
    (
        _SUBJECT,
        ParamSpec("entity", "entity", "the entity the distance is measured from", required=True),
        ParamSpec("lo", "length", "smallest distance, m (None: no lower bound)"),
        ParamSpec("hi", "length", "largest distance, m (None: no upper bound)"),
    ),
    ("ee_position", "held", "poses"),
)
def _distance_band(ops, state, scene, *, subject, entity, lo, hi):
    like = state.ee_position
    d = _dist_xy(ops, _position(ops, subject, state, scene),
                 ops.const(scene.get(entity).position, like))
    parts = []
    if lo is not None:
        parts.append(d - ops.const(lo, like[..., 0]))
    if hi is not None:
        parts.append(ops.const(hi, like[..., 0]) - d)
    if not parts:
        raise PredicateError("distance_band needs lo or hi (or both); both are None")
    return parts[0] if len(parts) == 1 else ops.minimum(parts[0], parts[1])


@_register(
    "in_box",
    "The subject's centre is inside an axis-aligned box of table coordinates: the minimum of "
    "x - x_lo, x_hi - x, y - y_lo, y_hi - y over the bounds given (None: open) (m).",
    (
        _SUBJECT,
        ParamSpec("x_lo", "coordinate", "smallest x, m (None: open)"),
        ParamSpec("x_hi", "coordinate", "largest x, m (None: open)"),
        ParamSpec("y_lo", "coordinate", "smallest y, m (None: open)"),
        ParamSpec("y_hi", "coordinate", "largest y, m (None: open)"),
    ),
    ("ee_position", "held", "poses"),
)
def _in_box(ops, state, scene, *, subject, x_lo, x_hi, y_lo, y_hi):
    p = _position(ops, subject, state, scene)
    like = p[..., 0]
    parts = []
    for axis, bound, sign in ((0, x_lo, 1.0), (0, x_hi, -1.0), (1, y_lo, 1.0), (1, y_hi, -1.0)):
        if bound is not None:
            parts.append(sign * (p[..., axis] - ops.const(bound, like)))
    if not parts:
        raise PredicateError("in_box needs at least one bound; all four are None")
    out = parts[0]
    for part in parts[1:]:
        out = ops.minimum(out, part)
    return out


@_register(
    "gripper_open",
    "Gripper opened at least min_width: width - min_width (m).",
    (ParamSpec("min_width", "length", "smallest opening that counts as open, m", 0.07),),
    ("gripper_width",),
)
def _gripper_open(ops, state, scene, *, min_width):
    return state.gripper_width - ops.const(min_width, state.gripper_width)


@_register(
    "speed_below",
    "End-effector speed under a limit: limit - |v_ee| (m/s).",
    (ParamSpec("limit", "speed", "largest allowed speed, m/s", required=True),),
    ("ee_velocity",),
)
def _speed_below(ops, state, scene, *, limit):
    return ops.const(limit, state.ee_velocity) - ops.norm(state.ee_velocity)


@_register(
    "hold_still",
    "End effector (nearly) at rest: tolerance - |v_ee| (m/s).",
    (ParamSpec("tolerance", "speed", "speed that still counts as still, m/s", 0.01),),
    ("ee_velocity",),
)
def _hold_still(ops, state, scene, *, tolerance):
    return ops.const(tolerance, state.ee_velocity) - ops.norm(state.ee_velocity)


def evaluate_channels(
    channels: Mapping[str, PredicateInstance], state: RobotState, scene: Scene
) -> dict[str, Any]:
    """Evaluate every channel: ``{name: margin}`` with margins of shape ``state.shape``.

    Raises:
        UnknownEntityError: a channel refers to an entity missing from ``scene``.
    """
    out: dict[str, Any] = {}
    for name, inst in channels.items():
        try:
            out[name] = inst.evaluate(state, scene)
        except UnknownEntityError as exc:
            raise UnknownEntityError(f"channel {name!r}: {exc}") from None
    return out


def describe_predicates() -> str:
    """Every registered predicate, flattened for a prompt."""
    return "\n".join(REGISTRY[name].describe() for name in sorted(REGISTRY))
