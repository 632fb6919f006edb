"""Scenarios as data: which objects, where, how randomized, from which seed.

A scenario is a YAML file (the shipped ones live in ``stepstl/sim/scenarios/``)::

    name: stack3
    description: three cubes to stack
    seed: 0
    workspace: {lo: [-0.3, 0.15, 0.0], hi: [0.3, 0.55, 0.35]}
    objects:
      - {name: red_cube, kind: cube, color: red, position: [0.1, 0.3], yaw: 0.0,
         randomize: {x: 0.03, y: 0.03, yaw: 3.14}}
      - {name: green_cube, kind: cube, color: green, rests_on: red_cube}   # pre-stacked

``position`` is ``[x, y]`` on the table (the object rests on the table), or, with ``rests_on``, an
``[x, y]`` offset from the supporting object's centre. Randomization draws uniformly in
``+-x``, ``+-y``, ``+-yaw`` around the nominal pose; footprints of objects resting on the table
are kept apart by ``min_separation``. Pure Python: no mujoco.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from stepstl.errors import ScenarioError, one_of
from stepstl.sim import objects as obj
from stepstl.world import RESERVED_NAMES

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # the entity-name rule of stepstl.world
_ROLES = ("manipulated", "support", "goal_region", "obstacle")


@dataclass(frozen=True)
class Randomization:
    """Half-widths of the uniform pose noise around an object's nominal pose.

    Attributes:
        x: metres, along +x.
        y: metres, along +y.
        yaw: radians, about +z.
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a scenario (see the module docstring for the YAML form).

    Attributes:
        name: unique name; also the MuJoCo body name and the ``Scene`` entity name.
        kind: a key of :data:`stepstl.sim.objects.KINDS`.
        color: a key of :data:`stepstl.sim.objects.COLORS`.
        position: nominal ``(x, y)`` in the world frame, or offset from ``rests_on``'s centre (m).
        yaw: nominal yaw (rad).
        size: kind-specific size (see ``KindInfo.size_doc``).
        role: ``manipulated`` / ``support`` / ``goal_region`` / ``obstacle``.
        fixed: welded to the world (no free joint).
        rests_on: name of the object this one rests on (stacks, a cube in a chest), or ``None``.
        randomize: pose noise.
    """

    name: str
    kind: str
    color: str
    position: tuple[float, float]
    yaw: float
    size: tuple[float, ...]
    role: str
    fixed: bool
    rests_on: str | None
    randomize: Randomization


@dataclass(frozen=True)
class ScenarioConfig:
    """A whole scenario.

    Attributes:
        name: scenario name.
        description: one line for people.
        seed: default seed for :meth:`sample` when the caller gives none.
        objects: the objects, in order (a ``rests_on`` target must come before its passengers).
        workspace_lo: lower corner of the end-effector workspace ``(x, y, z)`` (m).
        workspace_hi: upper corner of the end-effector workspace ``(x, y, z)`` (m).
        min_separation: gap kept between table-resting footprints when sampling (m).
    """

    name: str
    description: str = ""
    seed: int = 0
    objects: tuple[ObjectSpec, ...] = ()
    workspace_lo: tuple[float, float, float] = (-0.30, 0.15, 0.0)
    workspace_hi: tuple[float, float, float] = (0.30, 0.55, 0.30)
    min_separation: float = 0.015

    def spec(self, name: str) -> ObjectSpec:
        """Return the object called ``name`` or raise :class:`ScenarioError` listing names."""
        for o in self.objects:
            if o.name == name:
                return o
        raise ScenarioError(
            f"scenario {self.name!r} has no object {name!r}; objects: "
            f"{one_of(o.name for o in self.objects)}"
        )

    def sample(
        self, seed: int | None = None
    ) -> dict[str, tuple[tuple[float, float, float], float]]:
        """Draw every object's pose.

        Args:
            seed: seed of the draw; ``None`` uses ``self.seed``. The same seed gives the same
                poses.

        Returns:
            ``{name: ((x, y, z), yaw)}`` with ``z`` the body origin (bounding-box centre).

        Raises:
            ScenarioError: no collision-free placement found within 200 tries for an object.
        """
        rng = np.random.default_rng(self.seed if seed is None else seed)
        poses: dict[str, tuple[tuple[float, float, float], float]] = {}
        placed: list[tuple[float, float, float]] = []  # (x, y, radius) of table-resting objects
        for o in self.objects:
            hh = obj.half_height(o.kind, o.size)
            for _ in range(200):
                dx, dy, dyaw = (rng.uniform(-w, w) if w > 0 else 0.0
                                for w in (o.randomize.x, o.randomize.y, o.randomize.yaw))
                if o.rests_on is None:
                    x, y = o.position[0] + dx, o.position[1] + dy
                    z = hh
                    yaw = o.yaw + dyaw
                    r = obj.footprint_radius(o.kind, o.size)
                    if all(math.hypot(x - px, y - py) >= r + pr + self.min_separation
                           for px, py, pr in placed):
                        placed.append((x, y, r))
                        break
                else:
                    base = self.spec(o.rests_on)
                    (bx, by, bz), byaw = poses[o.rests_on]
                    ox, oy = o.position[0] + dx, o.position[1] + dy
                    c, s = math.cos(byaw), math.sin(byaw)
                    x, y = bx + c * ox - s * oy, by + s * ox + c * oy
                    z = bz + obj.support_offset(base.kind, base.size) + hh
                    yaw = byaw + o.yaw + dyaw
                    break
            else:
                raise ScenarioError(
                    f"could not place {o.name!r} in scenario {self.name!r} without overlapping "
                    f"other objects after 200 draws; reduce its randomize ranges, move it, or "
                    f"lower min_separation ({self.min_separation})"
                )
            poses[o.name] = ((float(x), float(y), float(z)), float(yaw))
        return poses


def _reject_unknown(data: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = set(data) - allowed
    if extra:
        raise ScenarioError(
            f"unknown key(s) {sorted(extra)} in {where}; allowed keys: {one_of(allowed)}"
        )


def _floats(value: Any, n: int | tuple[int, ...], where: str) -> tuple[float, ...]:
    counts = (n,) if isinstance(n, int) else n
    if not isinstance(value, (list, tuple)) or len(value) not in counts:
        raise ScenarioError(f"{where} must be a list of {' or '.join(map(str, counts))} numbers, "
                            f"got {value!r}")
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where} must hold numbers, got {value!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise ScenarioError(f"{where} must hold finite numbers, got {value!r}")
    return out


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _parse_object(raw: Any, index: int, names: set[str]) -> ObjectSpec:
    where = f"objects[{index}]"
    if not isinstance(raw, dict):
        raise ScenarioError(
            f"{where} must be a mapping with at least 'name' and 'kind', got {raw!r}"
        )
    allowed = {f.name for f in fields(ObjectSpec)}
    _reject_unknown(raw, allowed, where)
    for key in ("name", "kind"):
        if key not in raw:
            raise ScenarioError(f"{where} is missing the required key {key!r}")
    name = raw["name"]
    if not isinstance(name, str) or not _NAME.match(name) or name in RESERVED_NAMES:
        raise ScenarioError(
            f"{where}.name must be lowercase letters, digits and '_' starting with a letter and "
            f"not a reserved word ({one_of(RESERVED_NAMES)}), got {name!r}; e.g. 'red_cube'"
        )
    if name in names:
        raise ScenarioError(f"{where}.name {name!r} is used twice; object names must be unique")
    kind = raw["kind"]
    info = obj.kind_info(kind)
    size = _floats(raw["size"], (1, 2, 3, 4), f"{where}.size") if "size" in raw \
        else info.default_size
    obj.check_size(kind, size)
    color = raw.get("color", info.default_color)
    if color not in obj.COLORS:
        raise ScenarioError(f"{where}.color {color!r} is not a known colour; expected one of "
                            f"{one_of(obj.COLORS)}")
    role = raw.get("role", info.default_role)
    if role not in _ROLES:
        raise ScenarioError(
            f"{where}.role {role!r} is not a role; expected one of {one_of(_ROLES)}"
        )
    on = raw.get("rests_on")
    if on is not None and on not in names:
        raise ScenarioError(f"{where}.rests_on names {on!r}, which is not an object listed "
                            f"before it; "
                            f"earlier objects: {one_of(names)}")
    fixed = raw.get("fixed", info.fixed)
    if not isinstance(fixed, bool):
        raise ScenarioError(f"{where}.fixed must be true or false, got {fixed!r}")
    position = _floats(raw.get("position", [0.0, 0.0]), 2, f"{where}.position")
    rnd_raw = raw.get("randomize", {}) or {}
    if not isinstance(rnd_raw, dict):
        raise ScenarioError(f"{where}.randomize must be a mapping with x, y, yaw, got {rnd_raw!r}")
    _reject_unknown(rnd_raw, {"x", "y", "yaw"}, f"{where}.randomize")
    rnd = Randomization(**{k: _number(v, f"{where}.randomize.{k}") for k, v in rnd_raw.items()})
    if min(rnd.x, rnd.y, rnd.yaw) < 0:
        raise ScenarioError(f"{where}.randomize ranges must be >= 0, got {rnd_raw!r}")
    return ObjectSpec(
        name=name, kind=kind, color=color, position=(position[0], position[1]),
        yaw=_number(raw.get("yaw", 0.0), f"{where}.yaw"), size=size, role=role, fixed=fixed,
        rests_on=on, randomize=rnd,
    )


def scenario_from_dict(data: Any, *, source: str = "<dict>") -> ScenarioConfig:
    """Build a :class:`ScenarioConfig` from parsed YAML, rejecting unknown keys.

    Args:
        data: the mapping read from YAML.
        source: where it came from, for messages.

    Raises:
        ScenarioError: with the offending key path and what was expected.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario {source} must be a YAML mapping, got {type(data).__name__}")
    allowed = {"name", "description", "seed", "objects", "workspace", "min_separation"}
    _reject_unknown(data, allowed, f"scenario {source}")
    if "name" not in data or not isinstance(data["name"], str):
        raise ScenarioError(f"scenario {source} needs a string 'name'")
    raw_objects = data.get("objects", [])
    if not isinstance(raw_objects, list):
        raise ScenarioError(f"scenario {source}: 'objects' must be a list, got {raw_objects!r}")
    specs: list[ObjectSpec] = []
    names: set[str] = set()
    for i, raw in enumerate(raw_objects):
        spec = _parse_object(raw, i, names)
        specs.append(spec)
        names.add(spec.name)
    kwargs: dict[str, Any] = {}
    if "workspace" in data:
        ws = data["workspace"]
        if not isinstance(ws, dict):
            raise ScenarioError(f"scenario {source}: 'workspace' must be a mapping {{lo, hi}}")
        _reject_unknown(ws, {"lo", "hi"}, f"scenario {source} workspace")
        lo = _floats(ws.get("lo", ScenarioConfig.workspace_lo), 3, "workspace.lo")
        hi = _floats(ws.get("hi", ScenarioConfig.workspace_hi), 3, "workspace.hi")
        if not all(a < b for a, b in zip(lo, hi)):
            raise ScenarioError(f"workspace.lo {list(lo)} must be below workspace.hi {list(hi)} "
                                f"on every axis")
        kwargs["workspace_lo"], kwargs["workspace_hi"] = lo, hi
    if "min_separation" in data:
        kwargs["min_separation"] = _number(data["min_separation"], "min_separation")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ScenarioError(f"scenario {source}: 'seed' must be an integer, got {seed!r}")
    return ScenarioConfig(name=data["name"], description=str(data.get("description", "")),
                          seed=seed, objects=tuple(specs), **kwargs)


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with stepstl."""
    root = resources.files("stepstl.sim") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_scenario(source: str | Path) -> ScenarioConfig:
    """Load a scenario from a YAML path or a built-in name (see :func:`builtin_scenarios`).

    Raises:
        ScenarioError: the file does not exist and no built-in has that name, the YAML does
            not parse, or the content is invalid.
    """
    path = Path(source)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {str(path)!r} does not exist; give a YAML path or "
                                f"one of the built-in scenarios: {one_of(builtin_scenarios())}")
        text, where = path.read_text(), str(path)
    else:
        name = str(source)
        if name not in builtin_scenarios():
            raise ScenarioError(f"unknown scenario {name!r}; give a YAML path or one of the "
                                f"built-in scenarios: {one_of(builtin_scenarios())}")
        text = (resources.files("stepstl.sim") / "scenarios" / f"{name}.yaml").read_text()
        where = f"builtin:{name}"
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"scenario {where} is not valid YAML: {exc}") from None
    return scenario_from_dict(data, source=where)


__all__ = ["ObjectSpec", "Randomization", "ScenarioConfig", "builtin_scenarios",
           "load_scenario", "scenario_from_dict"]
