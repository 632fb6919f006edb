"""The typed tabletop scene: entities with roles, geometry and live poses, and the platform.

Coordinate convention (every stepstl module relies on it): metres; +x to the right of the
robot, +y away from the robot, +z up; the robot base sits at the origin on the table top.
An entity's ``pose.position`` is the centre of its bounding volume, so a 5 cm cube resting on a
table at height 0 has ``z = 0.025`` and its top at ``z = 0.05``. ``yaw`` is the rotation about
+z in radians.

Geometry is reduced to what the predicates need: a circular footprint in the table plane (the
circular signed-distance approximation, ``sd(p) = |p_xy - c_xy| - radius``) and a height.
"""

from __future__ import annotations

import json
import math
import re
import reprlib
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from stepstl.errors import SceneError, UnknownEntityError, one_of
from stepstl.textio import loads_json, loads_yaml, read_text

#: The coordinate convention, as one sentence for prompts and file headers.
COORDINATES = (
    "metres; +x right of the robot, +y away from the robot, +z up; robot base at the origin on "
    "the table top; positions are the centres of the objects' bounding volumes"
)

#: Names an entity may not take: STL keywords and the end effector's own name.
RESERVED_NAMES = frozenset(
    {"true", "false", "inf", "and", "or", "not", "implies", "until", "always", "eventually",
     "end_effector", "held"}
)
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


class Role(str, Enum):
    """What an entity is for in a task."""

    MANIPULATED = "manipulated"
    SUPPORT = "support"
    GOAL_REGION = "goal_region"
    OBSTACLE = "obstacle"

    def __str__(self) -> str:
        return self.value


ROLES = tuple(r.value for r in Role)

#: Shapes and the meaning of ``Geometry.size`` for each.
SHAPES = {
    "box": ("half-extents (hx, hy, hz)", 3),
    "cylinder": ("(radius, half_height)", 2),
    "disc": ("(radius,)", 1),
}


#: Plausibility limits of a tabletop scene (what the platform can mean, not style): beyond
#: them a value is a typo or a unit slip (100 m for 100 mm, dt in ms written as s), and
#: accepting it would plan and report "clean" for a scene no robot has. Messages quote them.
MAX_COORDINATE_M = 10.0     #: |x|, |y|, |z| of any position or workspace corner
MAX_DT_S = 0.5              #: control period; coarser than this every window collapses to 0-1 steps
MAX_SPEED_M_S = 10.0        #: end-effector speed limit
MAX_TOOL_M = 1.0            #: gripper footprint radius, opening, finger depth
MAX_EPISODE_S = 3600.0      #: largest ``Platform.max_episode_s``


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where} must be a number, got {type(value).__name__} {_short(value)}")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        raise SceneError(f"{where} must be a finite number, got {_short(value)}")
    return out


def _short(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 5000-digit number stays readable)."""
    try:
        # reprlib bounds the work too: a YAML alias bomb shown with repr() would never end
        text = _REPR.repr(value)
    except ValueError:  # an int beyond Python's str() digit limit
        return f"<an integer of more than {sys.get_int_max_str_digits()} digits>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxlong = 3, 6, 6, 60, 60


def _bounded(value: float, where: str, hi: float, unit: str, why: str) -> float:
    if abs(value) > hi:
        raise SceneError(f"{where} is {value:g} {unit}, beyond the plausible limit {hi:g} {unit} "
                         f"({why}); check the unit (metres and seconds)")
    return value


def _vector(value: object, n: int, where: str) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != n:  # type: ignore[arg-type]
        raise SceneError(
            f"{where} must be a list of {n} numbers, got {_short(value)}; write e.g. "
            f"{[0.0] * n}"
        )
    return tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))  # type: ignore[union-attr]


@dataclass(frozen=True)
class Label:
    """Words a person would use for an entity: ``Label("cube", "red", "small")``."""

    category: str
    color: str | None = None
    size: str | None = None

    def __post_init__(self) -> None:
        for attr in ("category", "color", "size"):
            value = getattr(self, attr)
            if attr != "category" and value is None:
                continue
            if not isinstance(value, str) or not value.strip():
                raise SceneError(f"label {attr} must be a non-empty string, got {_short(value)}")

    def __str__(self) -> str:
        return " ".join(w for w in (self.size, self.color, self.category) if w)


@dataclass(frozen=True)
class Geometry:
    """Shape and extents, metres.

    Args:
        shape: ``"box"``, ``"cylinder"`` or ``"disc"``.
        size: box: half-extents ``(hx, hy, hz)``; cylinder: ``(radius, half_height)``;
            disc (a flat region on the table): ``(radius,)``.
    """

    shape: str
    size: tuple[float, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.shape, str) or self.shape not in SHAPES:
            raise SceneError(
                f"geometry shape must be one of {one_of(SHAPES)}, got {_short(self.shape)}"
            )
        meaning, n = SHAPES[self.shape]
        size = _vector(self.size, n, f"{self.shape} size {meaning}")
        if any(s <= 0 for s in size):
            raise SceneError(f"{self.shape} size {meaning} must be positive, got {list(size)}")
        object.__setattr__(self, "size", size)

    @property
    def radius(self) -> float:
        """Radius of the circular footprint in the table plane (circumscribed for a box)."""
        if self.shape == "box":
            return math.hypot(self.size[0], self.size[1])
        return self.size[0]

    @property
    def inner_radius(self) -> float:
        """Radius of the largest footprint circle inside the shape (inscribed for a box)."""
        if self.shape == "box":
            return min(self.size[0], self.size[1])
        return self.size[0]

    @property
    def height(self) -> float:
        """Full height along +z (0 for a disc)."""
        if self.shape == "box":
            return 2.0 * self.size[2]
        if self.shape == "cylinder":
            return 2.0 * self.size[1]
        return 0.0


@dataclass(frozen=True)
class Pose:
    """Position of the bounding-volume centre (metres) and yaw about +z (radians)."""

    position: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vector(self.position, 3, "pose position"))
        object.__setattr__(self, "yaw", _number(self.yaw, "pose yaw"))


@dataclass(frozen=True)
class Entity:
    """One thing in the scene.

    Args:
        name: canonical name, lowercase ``[a-z][a-z0-9_]*`` (it becomes part of STL signal
            names, e.g. ``avoid.stove``).
        label: category, colour and size words.
        role: typed role.
        geometry: shape and extents.
        pose: live pose.
    """

    name: str
    label: Label
    role: Role
    geometry: Geometry
    pose: Pose

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise SceneError(
                f"entity name must be lowercase letters, digits and '_' starting with a letter, "
                f"got {_short(self.name)}; e.g. 'red_cube'"
            )
        if self.name in RESERVED_NAMES:
            raise SceneError(
                f"entity name {self.name!r} is reserved; choose another name "
                f"(reserved: {one_of(RESERVED_NAMES)})"
            )
        try:
            object.__setattr__(self, "role", Role(self.role))
        except ValueError:
            raise SceneError(
                f"entity {self.name!r}: role must be one of {one_of(ROLES)}, got {_short(self.role)}"
            ) from None
        for attr, cls in (("label", Label), ("geometry", Geometry), ("pose", Pose)):
            if not isinstance(getattr(self, attr), cls):
                raise SceneError(
                    f"entity {self.name!r}: {attr} must be a {cls.__name__}, "
                    f"got {type(getattr(self, attr)).__name__}"
                )

    @property
    def position(self) -> tuple[float, float, float]:
        return self.pose.position

    @property
    def top(self) -> float:
        """Height of the entity's top face, metres."""
        return self.pose.position[2] + 0.5 * self.geometry.height

    @property
    def bottom(self) -> float:
        """Height of the entity's bottom face, metres."""
        return self.pose.position[2] - 0.5 * self.geometry.height


def _reach_table(value: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
        raise SceneError(f"platform reach must be a list of [z, radius] pairs, got {value!r}")
    out = []
    for i, item in enumerate(value):
        z, r = _vector(item, 2, f"platform reach[{i}]")
        if r <= 0:
            raise SceneError(f"platform reach[{i}] radius must be positive, got {r}")
        if out and z <= out[-1][0]:
            raise SceneError(f"platform reach heights must increase; reach[{i}] has z {z} after "
                             f"{out[-1][0]}")
        out.append((z, r))
    return tuple(out)


@dataclass(frozen=True)
class Platform:
    """Robot platform metadata.

    Args:
        workspace_lo: lower corner of the reachable box, metres ``(x, y, z)``.
        workspace_hi: upper corner, metres.
        table_height: z of the table top, metres.
        dt: control period, seconds.
        home: end-effector home position, metres (``go_home`` target, start of every episode).
        max_speed: largest end-effector speed, m/s (minimum-time estimates).
        ee_radius: radius of the gripper's footprint in the table plane, metres.
        gripper_max_width: gripper opening when fully open, metres.
        finger_depth: how far the fingertips reach below the tool point, metres (what must
            clear a rim the gripper passes over, when it is lower than a held object's bottom).
        max_episode_s: longest task the platform runs, seconds: every time in a task spec
            (windows, deadlines, holds) must lie within it (at most ``MAX_EPISODE_S``).
        base: the arm's base, metres (the centre its reach is measured from).
        palm: ``(half length along the jaw axis, half width, height of its bottom above the
            tool point)`` of the gripper's palm, metres, or None (unknown): executors turn its
            long side away from tall neighbours when setting something down.
        reach: ``((z, radius), ...)`` with z increasing: how far from the base, in the table
            plane, the tool point can be placed with the tool pointing down, at height z above
            the world origin (linear in between, the nearest end beyond), metres; None: no
            limit beyond the workspace box. The box is not reachability: its far corners may
            lie beyond the radius.
    """

    workspace_lo: tuple[float, float, float]
    workspace_hi: tuple[float, float, float]
    table_height: float
    dt: float
    home: tuple[float, float, float] = (0.0, 0.35, 0.30)
    max_speed: float = 0.25
    ee_radius: float = 0.02
    gripper_max_width: float = 0.08
    finger_depth: float = 0.0
    max_episode_s: float = 600.0
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reach: tuple[tuple[float, float], ...] | None = None
    palm: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        lo = _vector(self.workspace_lo, 3, "platform workspace_lo")
        hi = _vector(self.workspace_hi, 3, "platform workspace_hi")
        if any(a >= b for a, b in zip(lo, hi)):
            raise SceneError(
                f"platform workspace_lo {list(lo)} must be below workspace_hi {list(hi)} on "
                "every axis"
            )
        object.__setattr__(self, "workspace_lo", lo)
        object.__setattr__(self, "workspace_hi", hi)
        object.__setattr__(self, "table_height", _number(self.table_height, "table_height"))
        object.__setattr__(self, "home", _vector(self.home, 3, "platform home"))
        for attr in ("dt", "max_speed", "ee_radius", "gripper_max_width", "max_episode_s"):
            value = _number(getattr(self, attr), f"platform {attr}")
            if value <= 0:
                raise SceneError(f"platform {attr} must be positive, got {value}")
            object.__setattr__(self, attr, value)
        depth = _number(self.finger_depth, "platform finger_depth")
        if depth < 0:
            raise SceneError(f"platform finger_depth must be >= 0, got {depth}")
        object.__setattr__(self, "finger_depth", depth)
        for name, corner in (("workspace_lo", lo), ("workspace_hi", hi)):
            for axis, x in zip("xyz", corner):
                _bounded(x, f"platform {name} {axis}", MAX_COORDINATE_M, "m",
                         "a tabletop arm reaches about a metre")
        _bounded(self.table_height, "platform table_height", MAX_COORDINATE_M, "m",
                 "the table is near the robot base")
        _bounded(self.dt, "platform dt", MAX_DT_S, "s",
                 "a coarser control period collapses every time window to a step or two")
        _bounded(self.max_episode_s, "platform max_episode_s", MAX_EPISODE_S, "s",
                 "longer than an unattended tabletop episode")
        _bounded(self.max_speed, "platform max_speed", MAX_SPEED_M_S, "m/s",
                 "faster than any tabletop arm moves")
        if self.palm is not None:
            palm = _vector(self.palm, 3, "platform palm")
            if min(palm) < 0:
                raise SceneError(f"platform palm sizes must be >= 0, got {list(palm)}")
            for x in palm:
                _bounded(x, "platform palm", MAX_TOOL_M, "m", "a gripper is centimetres across")
            object.__setattr__(self, "palm", palm)
        for attr in ("ee_radius", "gripper_max_width", "finger_depth"):
            _bounded(getattr(self, attr), f"platform {attr}", MAX_TOOL_M, "m",
                     "a gripper is centimetres across")
        object.__setattr__(self, "base", _vector(self.base, 3, "platform base"))
        if self.reach is not None:
            object.__setattr__(self, "reach", _reach_table(self.reach))
        if not self.contains(self.home):
            raise SceneError(
                f"platform home {list(self.home)} lies outside the workspace "
                f"{list(lo)}..{list(hi)}"
            )

    @property
    def span(self) -> float:
        """Largest side of the workspace box, metres (the size limit of one object)."""
        return max(b - a for a, b in zip(self.workspace_lo, self.workspace_hi))
    def reach_at(self, z: float) -> float | None:
        """The reach radius at height ``z`` (m), or None without a reach table."""
        if self.reach is None:
            return None
        zs = [p[0] for p in self.reach]
        rs = [p[1] for p in self.reach]
        if z <= zs[0]:
            return rs[0]
        for (z0, r0), (z1, r1) in zip(self.reach, self.reach[1:]):
            if z <= z1:
                return r0 + (r1 - r0) * (z - z0) / (z1 - z0)
        return rs[-1]

    def reaches(self, point: tuple[float, ...], tol: float = 0.0) -> bool:
        """True when the tool point can be at ``point`` (x, y[, z]; z defaults to the table
        top): within the reach radius at that height around the base in the table plane
        (widened by ``tol``); always True without a reach table."""
        radius = self.reach_at(point[2] if len(point) > 2 else self.table_height)
        if radius is None:
            return True
        return math.hypot(point[0] - self.base[0], point[1] - self.base[1]) <= radius + tol

    def reaches_xy(self, xy: Any, z: float) -> Any:
        """:meth:`reaches` for many points at one height: ``xy`` of shape ``(N, 2)`` -> ``(N,)``
        booleans."""
        import numpy as np

        xy = np.atleast_2d(np.asarray(xy, float))
        radius = self.reach_at(z)
        if radius is None:
            return np.ones(len(xy), bool)
        return np.hypot(xy[:, 0] - self.base[0], xy[:, 1] - self.base[1]) <= radius

    def contains(self, point: tuple[float, ...], tol: float = 0.0) -> bool:
        """True when ``point`` (x, y, z) lies in the workspace box (widened by ``tol``)."""
        return all(
            a - tol <= p <= b + tol
            for p, a, b in zip(point, self.workspace_lo, self.workspace_hi)
        )


@dataclass(frozen=True)
class Scene:
    """Entities and the platform. Immutable: :meth:`with_poses` returns a new scene."""

    entities: tuple[Entity, ...]
    platform: Platform
    _index: Mapping[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        entities = tuple(self.entities)
        index: dict[str, int] = {}
        for i, ent in enumerate(entities):
            if not isinstance(ent, Entity):
                raise SceneError(f"scene entities[{i}] must be an Entity, got {type(ent).__name__}")
            if ent.name in index:
                raise SceneError(
                    f"entity name {ent.name!r} appears twice; every entity needs a unique name"
                )
            index[ent.name] = i
        if not isinstance(self.platform, Platform):
            raise SceneError(f"scene platform must be a Platform, got {type(self.platform).__name__}")
        for ent in entities:
            _plausible(ent, self.platform)
        object.__setattr__(self, "entities", entities)
        object.__setattr__(self, "_index", index)

    # --- lookup ----------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entities)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def get(self, name: str) -> Entity:
        """The entity called ``name``.

        Raises:
            UnknownEntityError: no such entity; the message lists the valid names.
        """
        try:
            return self.entities[self._index[name]]
        except (KeyError, TypeError):
            raise UnknownEntityError(
                f"no entity named {name!r} in the scene; valid names: {one_of(self._index)}"
            ) from None

    def with_role(self, role: Role | str) -> tuple[Entity, ...]:
        """Entities with the given role, in scene order."""
        role = Role(role)
        return tuple(e for e in self.entities if e.role is role)

    def with_poses(self, poses: Mapping[str, Pose]) -> Scene:
        """A new scene with some entities moved.

        Raises:
            UnknownEntityError: a name is not in the scene.
            SceneError: a value is not a :class:`Pose`.
        """
        for name, pose in poses.items():
            self.get(name)
            if not isinstance(pose, Pose):
                raise SceneError(
                    f"with_poses: pose for {name!r} must be a Pose, got {type(pose).__name__}"
                )
        ents = tuple(
            replace(e, pose=poses[e.name]) if e.name in poses else e for e in self.entities
        )
        return Scene(ents, self.platform)

    def beneath(self, names) -> set[str]:
        """Entities the named ones rest on, transitively (a stack's lower cubes, the plate under
        a mug): an entity counts as resting on another when its centre is over the other's
        footprint and its bottom within 1 cm of the other's top."""
        names = set(names)
        out: set[str] = set()
        todo = [self.get(n) for n in names if n in self]
        while todo:
            top = todo.pop()
            for e in self.entities:
                if e.name in out or e.name in names:
                    continue
                d = math.hypot(top.position[0] - e.position[0], top.position[1] - e.position[1])
                if d < e.geometry.radius and abs(top.bottom - e.top) < 0.01:
                    out.add(e.name)
                    todo.append(e)
        return out

    # --- text ------------------------------------------------------------------------------
    def summary(self) -> str:
        """Compact text for a prompt: one line per entity, positions rounded to mm."""
        p = self.platform
        lines = [
            f"coordinates: {COORDINATES}",
            f"workspace: x {p.workspace_lo[0]:.3f}..{p.workspace_hi[0]:.3f}, "
            f"y {p.workspace_lo[1]:.3f}..{p.workspace_hi[1]:.3f}, "
            f"z {p.workspace_lo[2]:.3f}..{p.workspace_hi[2]:.3f}; table at z={p.table_height:.3f}; "
            f"dt={p.dt:g} s; home {_fmt(p.home)}",
            "entities (name | role | label | position xyz m | footprint radius m | height m):",
        ]
        for e in self.entities:
            lines.append(
                f"- {e.name} | {e.role.value} | {e.label} | {_fmt(e.position)} | "
                f"r={e.geometry.radius:.3f} | h={e.geometry.height:.3f}"
            )
        return "\n".join(lines)

    # --- serialization ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, floats, strings) that :meth:`from_dict` reads back."""
        p = self.platform
        return {
            "platform": {
                "workspace_lo": list(p.workspace_lo),
                "workspace_hi": list(p.workspace_hi),
                "table_height": p.table_height,
                "dt": p.dt,
                "home": list(p.home),
                "max_speed": p.max_speed,
                "ee_radius": p.ee_radius,
                "gripper_max_width": p.gripper_max_width,
                "finger_depth": p.finger_depth,
                "max_episode_s": p.max_episode_s,
                "base": list(p.base),
                "reach": None if p.reach is None else [list(r) for r in p.reach],
                "palm": None if p.palm is None else list(p.palm),
            },
            "entities": [
                {
                    "name": e.name,
                    "label": {
                        k: v
                        for k, v in (
                            ("category", e.label.category),
                            ("color", e.label.color),
                            ("size", e.label.size),
                        )
                        if v is not None
                    },
                    "role": e.role.value,
                    "geometry": {"shape": e.geometry.shape, "size": list(e.geometry.size)},
                    "pose": {"position": list(e.pose.position), "yaw": e.pose.yaw},
                }
                for e in self.entities
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scene:
        """Build a scene from plain data; unknown or missing keys raise :class:`SceneError`."""
        top = _keys(data, "scene", required=("platform", "entities"), optional=())
        plat = _keys(
            top["platform"], "platform",
            required=("workspace_lo", "workspace_hi", "table_height", "dt"),
            optional=("home", "max_speed", "ee_radius", "gripper_max_width", "finger_depth",
                      "max_episode_s", "base", "reach", "palm"),
        )
        platform = Platform(**plat)
        raw = top["entities"]
        if not isinstance(raw, list):
            raise SceneError(f"scene 'entities' must be a list, got {type(raw).__name__}")
        entities = []
        for i, item in enumerate(raw):
            where = f"entities[{i}]"
            ent = _keys(item, where, required=("name", "label", "role", "geometry", "pose"),
                        optional=())
            try:
                label = Label(**_keys(ent["label"], f"{where}.label", required=("category",),
                                      optional=("color", "size")))
                geometry = Geometry(**_keys(ent["geometry"], f"{where}.geometry",
                                            required=("shape", "size"), optional=()))
                pose = Pose(**_keys(ent["pose"], f"{where}.pose", required=("position",),
                                    optional=("yaw",)))
                entities.append(Entity(ent["name"], label, ent["role"], geometry, pose))
            except SceneError as exc:
                if str(exc).startswith(where):
                    raise
                raise SceneError(f"{where} ({_short(ent.get('name'))}): {exc}") from None
        return cls(tuple(entities), platform)

    @classmethod
    def load(cls, path: str | Path) -> Scene:
        """Read a scene from ``.yaml``/``.yml`` or ``.json``."""
        path = Path(path)
        what = f"scene file {str(path)!r}"
        text = read_text(path, what, SceneError)
        data = (loads_json if path.suffix == ".json" else loads_yaml)(text, what, SceneError)
        try:
            return cls.from_dict(data)
        except SceneError as exc:
            raise SceneError(f"{what}: {exc}") from None

    def save(self, path: str | Path) -> None:
        """Write the scene as YAML (``.yaml``/``.yml``) or JSON (``.json``)."""
        path = Path(path)
        if path.suffix == ".json":
            text = json.dumps(self.to_dict(), indent=2) + "\n"
        elif path.suffix in (".yaml", ".yml"):
            text = f"# stepstl scene; {COORDINATES}\n" + yaml.safe_dump(
                self.to_dict(), sort_keys=False, default_flow_style=None
            )
        else:
            raise SceneError(
                f"scene file must end in .yaml, .yml or .json, got {str(path)!r}"
            )
        path.write_text(text, encoding="utf-8")


def _plausible(ent: Entity, platform: Platform) -> None:
    """Raise :class:`SceneError` for an entity no tabletop holds: bigger than the workspace,
    or placed more than a workspace span away from it (a unit slip, not a layout)."""
    g = ent.geometry
    extent = max(2.0 * g.radius, g.height)
    span = platform.span
    if extent > span:
        raise SceneError(
            f"entity {ent.name!r} is {extent:.3g} m across ({g.shape} size {list(g.size)}), "
            f"larger than the whole workspace ({span:.3g} m); sizes are half-extents in metres "
            "(a 4 cm cube is [0.02, 0.02, 0.02])"
        )
    lo = [a - span for a in platform.workspace_lo]
    hi = [b + span for b in platform.workspace_hi]
    lo[2] = platform.table_height - span
    if not all(a <= p <= b for p, a, b in zip(ent.position, lo, hi)):
        raise SceneError(
            f"entity {ent.name!r} at {_fmt(ent.position)} m is more than {span:.3g} m (one "
            f"workspace span) outside the workspace {_fmt(platform.workspace_lo)}.."
            f"{_fmt(platform.workspace_hi)}; positions are metres"
        )


def _fmt(v: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def _keys(
    data: object, where: str, *, required: tuple[str, ...], optional: tuple[str, ...]
) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise SceneError(f"{where} must be a mapping with keys {one_of(required + optional)}, "
                         f"got {type(data).__name__}")
    unknown = [k for k in data if k not in required and k not in optional]
    if unknown:
        raise SceneError(
            f"{where} has unknown key(s) {one_of(map(str, unknown))}; valid keys: "
            f"{one_of(required + optional)}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise SceneError(f"{where} is missing required key(s) {one_of(missing)}")
    return dict(data)
