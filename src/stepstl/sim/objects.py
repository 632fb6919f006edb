"""The catalog of tabletop object kinds: sizes, roles, colours and their MJCF.

Pure Python (no mujoco import): the scene builder turns each placed object into an MJCF
``<body>`` string, and the environment reads back the geometry of each kind for the
:class:`stepstl.world.Scene` it reports.

Every object body has its origin at the centre of its bounding box, so the live body position
is the object's pose in the ``Scene`` (for a cube: its centre; for a mug: the centre of the
cylinder, half its height above the table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stepstl.errors import ScenarioError, one_of

#: Named colours (RGBA) available to scenarios.
COLORS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.12, 0.12, 1.0),
    "green": (0.15, 0.70, 0.20, 1.0),
    "blue": (0.15, 0.30, 0.85, 1.0),
    "yellow": (0.95, 0.85, 0.15, 1.0),
    "pink": (0.95, 0.45, 0.70, 1.0),
    "orange": (0.95, 0.50, 0.10, 1.0),
    "purple": (0.55, 0.20, 0.75, 1.0),
    "white": (0.95, 0.95, 0.95, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
    "grey": (0.50, 0.50, 0.52, 1.0),
    "gray": (0.50, 0.50, 0.52, 1.0),
    "brown": (0.50, 0.32, 0.18, 1.0),
    "cyan": (0.15, 0.75, 0.80, 1.0),
}


@dataclass(frozen=True)
class KindInfo:
    """Static facts about one object kind.

    Attributes:
        default_size: kind-specific size parameters (see ``size_doc``).
        size_doc: what the size numbers mean, for error messages.
        default_role: role value used when the scenario does not give one.
        default_color: colour name used when the scenario does not give one.
        fixed: whether the body is welded to the world by default (no free joint).
        shape: the ``stepstl.world.Geometry`` shape reported for this kind.
    """

    default_size: tuple[float, ...]
    size_doc: str
    default_role: str
    default_color: str
    fixed: bool
    shape: str


KINDS: dict[str, KindInfo] = {
    "cube": KindInfo((0.02,), "(half_edge,)", "manipulated", "red", False, "box"),
    "mug": KindInfo((0.04, 0.045), "(radius, half_height)", "manipulated", "pink", False,
                    "cylinder"),
    "bowl": KindInfo((0.07, 0.025), "(radius, half_height)", "support", "white", False,
                     "cylinder"),
    "plate": KindInfo((0.09, 0.006), "(radius, half_height)", "support", "white", False,
                      "cylinder"),
    "tray": KindInfo((0.09, 0.065, 0.012), "(half_x, half_y, half_z)", "goal_region", "grey",
                     False, "box"),
    "chest": KindInfo((0.09, 0.07, 0.05), "(half_x, half_y, half_z)", "support", "brown", True,
                      "box"),
    "stove": KindInfo((0.05,), "(radius,)", "obstacle", "black", True, "disc"),
    "obstacle": KindInfo((0.025, 0.025, 0.1), "(half_x, half_y, half_z)", "obstacle", "grey",
                         True, "box"),
}

_WALL = 0.005  # wall thickness of mugs, bowls, trays and chests (m)


def kind_info(kind: str) -> KindInfo:
    """Look up a kind, raising :class:`ScenarioError` listing the valid kinds on a miss."""
    try:
        return KINDS[kind]
    except KeyError:
        raise ScenarioError(
            f"unknown object kind {kind!r}; expected one of {one_of(KINDS)}"
        ) from None


def check_size(kind: str, size: tuple[float, ...]) -> None:
    """Raise :class:`ScenarioError` unless ``size`` fits ``kind``."""
    info = kind_info(kind)
    if len(size) != len(info.default_size) or any(not (s > 0) for s in size):
        raise ScenarioError(
            f"object kind {kind!r} takes size {info.size_doc} with {len(info.default_size)} "
            f"positive numbers in metres, got {list(size)}; fix the 'size' entry or remove it "
            f"to use the default {list(info.default_size)}"
        )


def half_height(kind: str, size: tuple[float, ...]) -> float:
    """Half of the object's height (m); the body origin is this far above its resting plane."""
    if kind == "cube":
        return size[0]
    if kind in ("mug", "bowl", "plate"):
        return size[1]
    if kind == "stove":
        return 0.001
    return size[2]


def footprint_radius(kind: str, size: tuple[float, ...]) -> float:
    """Radius of the circle (table plane) that covers the object's footprint (m)."""
    if kind == "cube":
        return size[0] * math.sqrt(2.0)
    if kind in ("mug", "bowl", "plate", "stove"):
        return size[0] + (0.02 if kind == "mug" else 0.0)  # the mug's handle sticks out 2 cm
    return math.hypot(size[0], size[1])


def support_offset(kind: str, size: tuple[float, ...]) -> float:
    """Height of the surface an object put *on* this one rests on, relative to its origin (m)."""
    if kind in ("cube", "plate", "obstacle"):
        return half_height(kind, size)
    if kind in ("chest", "tray", "bowl", "mug"):
        return -half_height(kind, size) + _WALL
    if kind == "stove":
        return 0.001
    raise ScenarioError(f"nothing can be placed on an object of kind {kind!r}")


def geometry_size(kind: str, size: tuple[float, ...]) -> tuple[float, ...]:
    """The ``stepstl.world.Geometry`` size tuple for this object (see ``KindInfo.shape``)."""
    if kind == "cube":
        return (size[0], size[0], size[0])
    if kind == "stove":
        return (size[0],)
    return tuple(size)


def _f(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _ring_walls(name: str, radius: float, hh: float, n: int, rgba: str) -> list[str]:
    """Box walls approximating a thin cylindrical shell, centred on the body origin."""
    half_len = radius * math.tan(math.pi / n) + 0.001
    geoms = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        c, s = math.cos(a), math.sin(a)
        r = radius - _WALL / 2
        geoms.append(
            f'<geom name="{name}/wall{i}" type="box" pos="{_f((r * c, r * s, _WALL / 2))}" '
            f'size="{_f((_WALL / 2, half_len, hh - _WALL / 2))}" '
            f'euler="0 0 {a:.6g}" rgba="{rgba}"/>'
        )
    return geoms


def _box_walls(name: str, hx: float, hy: float, hz: float, rgba: str) -> list[str]:
    """Floor plus four walls of an open-topped box centred on the body origin."""
    t = _WALL / 2
    wall_hz = hz - t
    z = t
    return [
        (f'<geom name="{name}/floor" type="box" pos="0 0 {-hz + t:.6g}" size="{_f((hx, hy, t))}" '
         f'rgba="{rgba}"/>'),
        (f'<geom name="{name}/wall_px" type="box" pos="{_f((hx - t, 0, z))}" '
         f'size="{_f((t, hy, wall_hz))}" rgba="{rgba}"/>'),
        (f'<geom name="{name}/wall_nx" type="box" pos="{_f((-hx + t, 0, z))}" '
         f'size="{_f((t, hy, wall_hz))}" rgba="{rgba}"/>'),
        (f'<geom name="{name}/wall_py" type="box" pos="{_f((0, hy - t, z))}" '
         f'size="{_f((hx - 2 * t, t, wall_hz))}" rgba="{rgba}"/>'),
        (f'<geom name="{name}/wall_ny" type="box" pos="{_f((0, -hy + t, z))}" '
         f'size="{_f((hx - 2 * t, t, wall_hz))}" rgba="{rgba}"/>'),
    ]


def object_mjcf(
    name: str,
    kind: str,
    size: tuple[float, ...],
    color: str,
    position: tuple[float, float, float],
    yaw: float,
    fixed: bool,
) -> str:
    """MJCF ``<body>`` for one object.

    Args:
        name: body name (also the prefix of every geom name, ``name/part``).
        kind: a key of :data:`KINDS`.
        size: kind-specific size, already checked.
        color: a key of :data:`COLORS`.
        position: body origin (bounding-box centre) in the world frame (m).
        yaw: rotation about +z (rad).
        fixed: weld to the world instead of adding a free joint.

    Returns:
        The MJCF text of the body.
    """
    if color not in COLORS:
        raise ScenarioError(
            f"unknown colour {color!r} for {name!r}; expected one of {one_of(COLORS)}"
        )
    rgba = _f(COLORS[color])
    parts: list[str] = []
    if kind == "cube":
        h = size[0]
        parts.append(f'<geom name="{name}/box" type="box" size="{_f((h, h, h))}" rgba="{rgba}" '
                     f'mass="0.05"/>')
    elif kind == "mug":
        r, hh = size
        parts += _ring_walls(name, r, hh, 14, rgba)
        parts.append(f'<geom name="{name}/bottom" type="cylinder" pos="0 0 {-hh + _WALL / 2:.6g}" '
                     f'size="{_f((r, _WALL / 2))}" rgba="{rgba}"/>')
        # Handle on +x: two arms and a grip.
        for z in (hh * 0.55, -hh * 0.45):
            parts.append(f'<geom name="{name}/handle_arm{int(z > 0)}" type="box" '
                         f'pos="{_f((r + 0.01, 0, z))}" size="0.011 0.005 0.004" rgba="{rgba}"/>')
        parts.append(f'<geom name="{name}/handle" type="box" pos="{_f((r + 0.018, 0, 0.05 * hh))}" '
                     f'size="{_f((0.004, 0.005, hh * 0.55))}" rgba="{rgba}"/>')
    elif kind == "bowl":
        r, hh = size
        parts += _ring_walls(name, r, hh, 20, rgba)
        parts.append(f'<geom name="{name}/bottom" type="cylinder" pos="0 0 {-hh + _WALL / 2:.6g}" '
                     f'size="{_f((r * 0.8, _WALL / 2))}" rgba="{rgba}"/>')
    elif kind == "plate":
        r, hh = size
        parts.append(f'<geom name="{name}/disc" type="cylinder" size="{_f((r, hh))}" '
                     f'rgba="{rgba}"/>')
    elif kind in ("tray", "chest"):
        parts += _box_walls(name, size[0], size[1], size[2], rgba)
    elif kind == "stove":
        parts.append(f'<geom name="{name}/disc" type="cylinder" size="{_f((size[0], 0.001))}" '
                     f'rgba="{rgba}" contype="0" conaffinity="0"/>')
        parts.append(f'<geom name="{name}/ring" type="cylinder" pos="0 0 0.0002" '
                     f'size="{_f((size[0] * 0.6, 0.001))}" rgba="0.8 0.2 0.05 1" '
                     f'contype="0" conaffinity="0"/>')
    elif kind == "obstacle":
        parts.append(f'<geom name="{name}/box" type="box" size="{_f(size)}" rgba="{rgba}"/>')
    else:  # pragma: no cover - kind_info() rejects unknown kinds first
        raise ScenarioError(f"unknown object kind {kind!r}")
    # Masses come from the geoms at MuJoCo's default density (1000 kg/m^3); thin 5 mm walls
    # give a mug about 0.14 kg and a bowl about 0.2 kg.
    joint = "" if fixed else f'<freejoint name="{name}/free"/>'
    return (
        f'<body name="{name}" pos="{_f(position)}" euler="0 0 {yaw:.6g}" childclass="object">'
        f"{joint}{''.join(parts)}</body>"
    )
