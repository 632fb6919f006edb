"""Where a placed object may end up: distance bands, regions, footprints and the arm's reach.

A *placement area* is what the ``distance_band`` and ``region`` constraints of a subtask ask of
the final position of its subject (the placed object's centre, or the end effector for
``move_to``), in the table plane:

- a band ``lo <= |p - c_e|_xy <= hi`` per entity ``e``, measured centre to centre;
- a box ``x_lo <= x <= x_hi``, ``y_lo <= y <= y_hi`` (``None``: an open side).

:func:`choose_point` picks the concrete target inside an area that the executors steer to and
the consistency checks time: the point of a 5 mm grid over the workspace that satisfies every
band and the box with the most room up to :data:`INSET`, lies within the arm's reach, keeps the
placed body's footprint clear of the other entities' footprints, and is nearest to the nominal
target (the reference's centre plus the offset).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from stepstl.world.scene import Scene

#: Grid spacing of the search for a point inside a placement area, m.
GRID = 0.005
#: How far inside a band's or a box's edges a chosen target prefers to be, m: the place
#: skill's default tolerance, so that reaching the chosen spot within it keeps the object
#: inside the area (a thinner area still gets a point, on its middle line).
INSET = 0.02
#: Gap kept between the placed body's footprint and other entities' footprints, m.
FOOTPRINT_GAP = 0.005


@dataclass(frozen=True)
class Band:
    """``lo <= |p - c(entity)|_xy <= hi`` (centre to centre; ``None``: no bound), metres."""

    entity: str
    lo: float | None
    hi: float | None


@dataclass(frozen=True)
class Box:
    """``x_lo <= x <= x_hi`` and ``y_lo <= y <= y_hi`` in table coordinates (``None``: open)."""

    x_lo: float | None = None
    x_hi: float | None = None
    y_lo: float | None = None
    y_hi: float | None = None

    def bounds(self) -> tuple[tuple[int, float | None, float], ...]:
        """``(axis, bound, sign)`` for the bounds given: the margin is ``sign * (p - bound)``."""
        return tuple((a, b, s) for a, b, s in ((0, self.x_lo, 1.0), (0, self.x_hi, -1.0),
                                               (1, self.y_lo, 1.0), (1, self.y_hi, -1.0))
                     if b is not None)


@dataclass(frozen=True)
class Area:
    """The bands and boxes one subtask's final position must satisfy (all of them)."""

    bands: tuple[Band, ...] = ()
    boxes: tuple[Box, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.bands or self.boxes)

    def margin(self, xy: np.ndarray, scene: Scene) -> np.ndarray:
        """How far inside every band and box the points ``xy`` are, m; shape ``(N, 2) -> (N,)``
        (``+inf`` for an empty area)."""
        xy = np.atleast_2d(np.asarray(xy, float))
        out = np.full(len(xy), np.inf)
        for b in self.bands:
            c = np.asarray(scene.get(b.entity).position[:2])
            d = np.linalg.norm(xy - c, axis=1)
            if b.lo is not None:
                out = np.minimum(out, d - b.lo)
            if b.hi is not None:
                out = np.minimum(out, b.hi - d)
        for box in self.boxes:
            for axis, bound, sign in box.bounds():
                out = np.minimum(out, sign * (xy[:, axis] - bound))
        return out

    def describe(self) -> str:
        parts = []
        for b in self.bands:
            lo = "" if b.lo is None else f"at least {b.lo:g} m"
            hi = "" if b.hi is None else f"at most {b.hi:g} m"
            parts.append(f"{' and '.join(p for p in (lo, hi) if p)} from {b.entity}'s centre")
        for box in self.boxes:
            parts.append("x in " + _range(box.x_lo, box.x_hi) + ", y in " + _range(box.y_lo, box.y_hi))
        return "; ".join(parts)


def _range(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}] m"


def area(constraints: Iterable[object]) -> Area:
    """The placement area of resolved constraints (``distance_band`` and ``region`` kinds, with
    SI ``values`` and ``entities``, as :class:`stepstl.spec.ResolvedConstraint` has them)."""
    bands: list[Band] = []
    boxes: list[Box] = []
    for c in constraints:
        kind = getattr(c, "kind", None)
        v = getattr(c, "values", {})
        if kind == "distance_band":
            bands += [Band(e, v.get("min"), v.get("max")) for e in getattr(c, "entities", ())]
        elif kind == "region":
            x = v.get("x") or (None, None)
            y = v.get("y") or (None, None)
            boxes.append(Box(x[0], x[1], y[0], y[1]))
    return Area(tuple(bands), tuple(boxes))


def clear_of_footprints(xy: np.ndarray, scene: Scene, body_radius: float,
                        exclude: Sequence[str]) -> np.ndarray:
    """Whether a body of footprint ``body_radius`` at each of ``xy`` keeps
    :data:`FOOTPRINT_GAP` from every entity's footprint except those in ``exclude``;
    shape ``(N, 2) -> (N,)`` booleans."""
    xy = np.atleast_2d(np.asarray(xy, float))
    ok = np.ones(len(xy), bool)
    for e in scene.entities:
        if e.name in exclude:
            continue
        d = np.linalg.norm(xy - np.asarray(e.position[:2]), axis=1)
        ok &= d >= e.geometry.radius + body_radius + FOOTPRINT_GAP
    return ok


def choose_point(a: Area, scene: Scene, nominal: Sequence[float], z: float, body_radius: float,
                 exclude: Sequence[str] = (), inside: str | None = None) -> tuple[float, float] | None:
    """A target ``(x, y)`` inside area ``a`` (see the module docstring), or None when none is.

    Args:
        a: the placement area.
        scene: the scene (entity footprints, workspace, reach).
        nominal: the target the skill's parameters name, ``(x, y, ...)``; the nearest admissible
            point to it wins.
        z: the height the end effector works at there (for the reach check), m.
        body_radius: footprint radius of what is placed (or of the gripper), m.
        exclude: entities whose footprints the body may overlap (the placed object itself,
            what it is set onto).
        inside: an entity (a support or goal region) whose footprint must contain the point.
    """
    p = scene.platform
    xs = np.arange(p.workspace_lo[0], p.workspace_hi[0] + 1e-9, GRID)
    ys = np.arange(p.workspace_lo[1], p.workspace_hi[1] + 1e-9, GRID)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    room = a.margin(xy, scene)
    ok = (room >= 0) & clear_of_footprints(xy, scene, body_radius, exclude)
    ok &= p.reaches_xy(xy, z)
    if inside is not None:
        ent = scene.get(inside)
        ok &= np.linalg.norm(xy - np.asarray(ent.position[:2]), axis=1) <= ent.geometry.inner_radius
    if not ok.any():
        return None
    room = np.minimum(room, INSET)
    best_room = room[ok].max()
    ok &= room >= best_room - 1e-9
    d = np.linalg.norm(xy - np.asarray(nominal[:2], float), axis=1)
    d[~ok] = math.inf
    i = int(np.argmin(d))
    return float(round(xy[i, 0], 4)), float(round(xy[i, 1], 4))




# --- the target a subtask steers to ------------------------------------------------------------


@dataclass(frozen=True)
class Placement:
    """A subtask's target once its placement area is taken into account.

    Attributes:
        point: the target of the skill's subject (the placed object's centre, or the tool
            point), metres; None when the area leaves no admissible point.
        offset: ``point - position(reference)`` (zero without a reference), metres.
        reference: the entity the target is relative to, or None.
        chosen: True when the area chose the point (a placement with no offset of its own: the
            band or region says where, the reference only anchors the search).
        inside: the support or goal region the chosen point lies on or in, or None.
        area: the subtask's placement area (empty without band or region constraints).
        room: how far inside every band and box the chosen point is, m (0 unless chosen).
    """

    point: tuple[float, float, float] | None
    offset: tuple[float, float, float]
    reference: str | None
    chosen: bool
    inside: str | None
    area: Area
    room: float = 0.0


#: Skills whose target a placement area may choose (a placed or pushed object with no offset).
CHOOSING = ("place", "push")


def resolve_target(skill: object, params: dict, constraints: Sequence[object],
                   scene: Scene) -> Placement | None:
    """The target of a subtask (``skill.target``) and, for a placement without an offset of its
    own that carries a band or a region, the point :func:`choose_point` picks inside them.

    Args:
        skill: the :class:`~stepstl.skills.catalog.SkillDef`.
        params: its parameters in SI units, defaults filled.
        constraints: its resolved constraints (``goal_position`` replaces the target).
        scene: the scene.

    Returns:
        None for a skill without a target (``wait``).
    """
    from stepstl.world.scene import Role

    a = area(constraints)
    override = next((c for c in constraints if getattr(c, "kind", None) == "goal_position"), None)
    if override is not None:
        point = tuple(override.values["point"])
        return Placement(point, (0.0, 0.0, 0.0), None, False, None, a)
    target = skill.target(params, scene)
    if target is None:
        return None
    if not a or skill.name not in CHOOSING or any(abs(v) > 1e-12 for v in params["offset"][:2]):
        return Placement(tuple(target.point), tuple(target.offset), target.reference, False,
                         None, a)
    ref = scene.get(params["reference"])
    obj = scene.get(params["object"])
    inside = ref.name if ref.role in (Role.SUPPORT, Role.GOAL_REGION) else None
    exclude = {obj.name} | scene.beneath({obj.name})
    if inside is not None:
        exclude |= {inside} | scene.beneath({inside})
    xy = choose_point(a, scene, target.point, target.point[2], obj.geometry.radius,
                      tuple(exclude), inside)
    if xy is None:
        return Placement(None, (0.0, 0.0, 0.0), ref.name, True, inside, a)
    offset = (round(xy[0] - ref.position[0], 4), round(xy[1] - ref.position[1], 4), 0.0)
    room = float(a.margin(np.asarray(xy), scene)[0])
    return Placement((xy[0], xy[1], ref.position[2]), offset, ref.name, True, inside, a, room)


__all__ = ["CHOOSING", "FOOTPRINT_GAP", "GRID", "INSET", "Area", "Band", "Box", "Placement", "area",
           "choose_point", "clear_of_footprints", "resolve_target"]
