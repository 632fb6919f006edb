"""Static checks of a task spec against a skill catalog and a scene.

:func:`validate` reports every issue at once (JSON shape, skills, parameters and their units,
entities and roles, constraint support, time windows, workspace bounds). :func:`resolve` does the
same work and also returns the spec with every quantity converted to SI units and every default
filled in, which is what the compiler consumes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from stepstl.errors import one_of
from stepstl.skills.catalog import CONSTRAINT_KINDS, Catalog, SkillDef
from stepstl.skills.units import UnitProblem, quantity, vector
from stepstl.spec import geometry
from stepstl.spec.issues import Issue, shown
from stepstl.spec.schema import Subtask, TaskSpec
from stepstl.textio import check_depth, loads_json, printable
from stepstl.world.scene import MAX_SPEED_M_S, ROLES, Platform, Role, Scene

class _Unreadable(Exception):
    """JSON text that cannot become a spec (reported as an issue, never raised out)."""


_UNIQUE_KINDS = ("time_window", "deadline", "not_before", "hold_for", "goal_position",
                 "max_height", "min_lift", "region")
_TIMING_KINDS = ("time_window", "deadline", "not_before")
_APPLIES_TO_KINDS = ("avoid", "safe_height", "distance_band")


@dataclass(frozen=True)
class ResolvedConstraint:
    """A constraint with SI values and ``applies_to`` expanded to entity names.

    Attributes:
        kind: constraint kind.
        values: field -> SI value (floats, or a 3-tuple for ``point``).
        entities: entity names from ``applies_to`` (roles expanded in scene order).
        anchor: ``"task"`` or ``"subtask"`` for timing constraints, else None.
        text: the instruction words it came from ('' if none given).
        path: JSON path in the spec.
        scope: ``"local"`` or ``"global"``.
    """

    kind: str
    values: Mapping[str, Any]
    entities: tuple[str, ...]
    anchor: str | None
    text: str
    path: str
    scope: str


@dataclass(frozen=True)
class ResolvedSubtask:
    """A subtask with SI parameters (defaults filled) and its effective constraints."""

    index: int
    skill: SkillDef
    params: Mapping[str, Any]
    constraints: tuple[ResolvedConstraint, ...]
    description: str
    executor: str
    path: str


@dataclass(frozen=True)
class ResolvedSpec:
    """A validated spec, ready to compile."""

    instruction: str
    subtasks: tuple[ResolvedSubtask, ...]
    spec: TaskSpec = field(repr=False)


def validate(spec: TaskSpec | Mapping[str, Any] | str, catalog: Catalog, scene: Scene) -> list[Issue]:
    """Every issue of ``spec`` against ``catalog`` and ``scene`` (empty list: valid).

    Args:
        spec: a :class:`TaskSpec`, its JSON-like dict, or JSON text.
        catalog: the skill catalog.
        scene: the scene the spec must be grounded in.
    """
    return resolve(spec, catalog, scene)[0]


def resolve(
    spec: TaskSpec | Mapping[str, Any] | str, catalog: Catalog, scene: Scene
) -> tuple[list[Issue], ResolvedSpec | None]:
    """Validate and resolve; the resolved spec is None unless there are no issues."""
    checker = _Checker(catalog, scene)
    parsed, raw = checker.shape(spec)
    if raw is None:
        return checker.issues, None
    globals_ = checker.global_constraints(raw)
    subtasks: list[ResolvedSubtask] = []
    raw_subtasks = raw.get("subtasks") if isinstance(raw, Mapping) else None
    if isinstance(raw_subtasks, list):
        for i, item in enumerate(raw_subtasks):
            try:
                sub = Subtask.model_validate(item)
            except ValidationError:
                continue  # already reported by the whole-spec shape check
            res = checker.subtask(i, sub, globals_)
            if res is not None:
                subtasks.append(res)
        checker.globals_supported(globals_, subtasks, len(raw_subtasks))
    if checker.issues or parsed is None:
        return checker.issues, None
    return [], ResolvedSpec(parsed.instruction, tuple(subtasks), parsed)


# --------------------------------------------------------------------------------------------


def _path(loc: tuple[Any, ...]) -> str:
    out = "$"
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


_UNION_MEMBERS = {"int", "float", "str"}


def _clean_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """Drop pydantic's union-member and discriminator-tag entries from an error location."""
    out: list[Any] = []
    for i, part in enumerate(loc):
        if isinstance(part, str) and (part in _UNION_MEMBERS or part.startswith("list[")):
            continue
        if (
            isinstance(part, str) and part in CONSTRAINT_KINDS and i >= 2
            and isinstance(loc[i - 1], int) and loc[i - 2] == "constraints"
        ):
            continue
        out.append(part)
    return tuple(out)


_EXPECTED_BY_FIELD = {
    "params": "an entity name, a quantity (number in SI units or a string such as \"8 cm\"), "
              "or a list of 3 quantities",
    "applies_to": "a list of entity names or roles, e.g. [\"obstacle\"]",
    "point": "a list of 3 lengths [x, y, z] in metres",
}


class _Checker:
    def __init__(self, catalog: Catalog, scene: Scene) -> None:
        self.catalog = catalog
        self.scene = scene
        self.issues: list[Issue] = []

    def add(self, path: str, code: str, message: str, expected: str, received: Any, hint: str,
            *, raw: bool = False) -> None:
        self.issues.append(
            Issue(path, code, message, expected, received if raw else shown(received), hint)
        )

    # --- JSON shape ---------------------------------------------------------------------------
    def shape(self, spec: Any) -> tuple[TaskSpec | None, Any]:
        if isinstance(spec, TaskSpec):
            return spec, spec.model_dump(mode="json")
        if isinstance(spec, (str, bytes)):
            try:
                spec = loads_json(spec, "the task spec", _Unreadable)
            except _Unreadable as exc:
                self.add("$", "invalid_json", str(exc), "a JSON object",
                         printable(str(spec, "utf-8", "replace") if isinstance(spec, bytes)
                                   else spec)[:80],
                         "return only the JSON object, without prose or code fences", raw=True)
                return None, None
        else:
            try:
                check_depth(spec, "the task spec", _Unreadable)
            except _Unreadable as exc:
                self.add("$", "schema", str(exc), "a JSON object a few levels deep",
                         type(spec).__name__, "return one flat JSON object", raw=True)
                return None, None
        if not isinstance(spec, Mapping):
            self.add("$", "schema", "the task spec must be a JSON object",
                     "an object with keys instruction, subtasks, constraints",
                     type(spec).__name__, "return one JSON object", raw=True)
            return None, None
        try:
            return TaskSpec.model_validate(spec), spec
        except ValidationError as exc:
            self._shape_issues(exc)
            return None, spec

    def _shape_issues(self, exc: ValidationError) -> None:
        grouped: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
        for err in exc.errors():
            grouped.setdefault(_clean_loc(tuple(err["loc"])), []).append(err)
        for loc, errs in grouped.items():
            path = _path(loc)
            err = errs[0]
            kind = err["type"]
            name = loc[-1] if loc else "$"
            if kind == "extra_forbidden":
                self.add(path, "schema", f"unknown key {name!r}",
                         "only the keys defined by the schema", err["input"],
                         f"remove {name!r}; check the spelling against the schema")
            elif kind == "missing":
                self.add(path, "schema", f"required key {name!r} is missing",
                         f"a value for {name!r}", "(missing)",
                         f"add {name!r}", raw=True)
            elif kind in ("union_tag_invalid", "union_tag_not_found"):
                self.add(path, "schema", "unknown constraint kind" if kind == "union_tag_invalid"
                         else "constraint has no 'kind'",
                         "kind one of " + one_of(CONSTRAINT_KINDS), err["input"],
                         "use one of the listed constraint kinds, or drop the constraint")
            else:
                field_name = next((p for p in reversed(loc) if p in _EXPECTED_BY_FIELD), None)
                if len(loc) >= 2 and loc[-2] == "params":
                    field_name = "params"
                expected = _EXPECTED_BY_FIELD.get(
                    field_name, "; or ".join(dict.fromkeys(e["msg"].removeprefix("Input should be ")
                                                           for e in errs))
                )
                self.add(path, "schema", f"wrong JSON type for {name!r}", expected,
                         err["input"], "fix the value to match the schema")

    # --- values -------------------------------------------------------------------------------
    def _quantity(self, path: str, value: Any, dimension: str, *, nonneg: bool = True) -> float | None:
        q = quantity(value, dimension)
        if isinstance(q, UnitProblem):
            self.add(path, "bad_value", q.message, q.expected, value, q.hint)
            return None
        if not self._plausible(path, value, q, dimension):
            return None
        if nonneg and q < 0:
            if dimension == "duration":
                self.add(path, "negative_time", "times are measured forward from the start and "
                         "cannot be negative", "a duration >= 0 s", value,
                         "use a time >= 0; 0 is the start of the task (or subtask)")
            else:
                self.add(path, "bad_value", f"a {dimension} here must not be negative",
                         f"a {dimension} >= 0", value, "use a non-negative value")
            return None
        return q

    def _plausible(self, path: str, value: Any, q: float, dimension: str) -> bool:
        """False (and an issue) for a quantity the platform cannot mean: a time past the
        episode length, a length longer than the workspace diagonal, a speed no arm reaches."""
        limit, unit, why = plausible_limit(dimension, self.scene.platform)
        if abs(q) <= limit:
            return True
        self.add(path, "implausible_value", f"{q:.6g} {unit} is beyond {why} ({limit:.3g} {unit})",
                 f"a {dimension} of at most {limit:.3g} {unit}", value,
                 "check the unit and the number; times are seconds from the task (or subtask) "
                 "start, lengths metres")
        return False

    def _vector(self, path: str, value: Any, *, point: bool) -> tuple[float, float, float] | None:
        v = vector(value)
        if isinstance(v, UnitProblem):
            self.add(path, "bad_value", v.message, v.expected, value, v.hint)
            return None
        if not point and not all(self._plausible(path, value, x, "length") for x in v):
            return None
        if point and not self.scene.platform.contains(v):
            self._outside(path, v, value)
            return None
        return v

    def _outside(self, path: str, point: tuple[float, ...], received: Any, planar: bool = False) -> None:
        p = self.scene.platform
        axes = 2 if planar else 3
        box = ", ".join(
            f"{a} {lo:g}..{hi:g}" for a, lo, hi in zip("xyz"[:axes], p.workspace_lo, p.workspace_hi)
        )
        self.add(path, "outside_workspace",
                 f"the target {_fmt(point[:axes])} is outside the workspace", f"a point with {box} (m)",
                 received, "choose a target inside the workspace; coordinates are metres, +x "
                 "right of the robot, +y away from it, +z up")

    def _range(self, path: str, value: Any) -> tuple[float | None, float | None] | None:
        """``[lo, hi]`` coordinates (m, either may be null); None after reporting a problem."""
        out: list[float | None] = []
        for k, item in enumerate(value):
            if item is None:
                out.append(None)
                continue
            got = self._quantity(f"{path}[{k}]", item, "length", nonneg=False)
            if got is None:
                return None
            out.append(got)
        return out[0], out[1]

    def _entity(self, path: str, value: Any, roles: tuple[Role, ...] = ()) -> str | None:
        if not isinstance(value, str):
            self.add(path, "bad_parameter", "expected an entity name", "an entity name from the "
                     "scene: " + one_of(self.scene.names), value, "write the entity's name as a string")
            return None
        if value not in self.scene:
            self.add(path, "unknown_entity", f"there is no entity named {value!r} in the scene",
                     "one of " + one_of(self.scene.names), value,
                     "use an entity name exactly as the scene lists it")
            return None
        ent = self.scene.get(value)
        if roles and ent.role not in roles:
            self.add(path, "wrong_role", f"entity {value!r} has role {ent.role.value!r}",
                     "an entity with role " + " or ".join(repr(r.value) for r in roles)
                     + ": " + one_of(e.name for r in roles for e in self.scene.with_role(r)),
                     value, "pick an entity of the right role")
            return None
        return value

    # --- subtasks -----------------------------------------------------------------------------
    def subtask(self, i: int, sub: Subtask, globals_: list[ResolvedConstraint]) -> ResolvedSubtask | None:
        base = f"$.subtasks[{i}]"
        before = len(self.issues)
        if sub.skill not in self.catalog:
            self.add(f"{base}.skill", "unknown_skill", f"there is no skill named {sub.skill!r}",
                     "one of " + one_of(self.catalog.names), sub.skill,
                     "use a catalog skill; split the step into several subtasks if no single "
                     "skill does it")
            return None
        skill = self.catalog.get(sub.skill)
        params = self._params(base, skill, sub.params)
        local = [self._constraint(f"{base}.constraints[{j}]", c, "local")
                 for j, c in enumerate(sub.constraints)]
        for j, c in enumerate(sub.constraints):
            if c.kind not in skill.constraints:
                self.add(f"{base}.constraints[{j}].kind", "unsupported_constraint",
                         f"skill {skill.name!r} does not support constraint {c.kind!r}",
                         "one of " + one_of(skill.constraints), c.kind,
                         "attach the constraint to a subtask whose skill supports it, or drop it")
        clean = [c for c in local if c is not None and c.kind in skill.constraints]
        effective = clean + [g for g in globals_ if g.kind in skill.constraints]
        self._combination(base, effective)
        if params is not None:
            self._targets(base, skill, params, effective)
        if len(self.issues) > before or params is None:
            return None
        return ResolvedSubtask(
            i, skill, params, tuple(effective), sub.description,
            sub.executor or skill.executor, base,
        )

    def _params(self, base: str, skill: SkillDef, given: Mapping[str, Any]) -> dict[str, Any] | None:
        ok = True
        names = [p.name for p in skill.params]
        for key in given:
            if key not in names:
                ok = False
                self.add(f"{base}.params.{key}", "unknown_parameter",
                         f"skill {skill.name!r} has no parameter {key!r}",
                         "parameters " + one_of(names) if names else "no parameters",
                         given[key], f"remove {key!r} or rename it to one of the skill's parameters")
        in_group = {n for g in skill.one_of for n in g}
        for group in skill.one_of:
            present = [n for n in group if n in given]
            if len(present) != 1:
                ok = False
                self.add(f"{base}.params", "parameter_choice",
                         f"skill {skill.name!r} needs exactly one of {', '.join(group)}",
                         "exactly one of " + one_of(group), {n: given[n] for n in present},
                         "give " + " or ".join(group) + ", not both and not neither")
        out: dict[str, Any] = {}
        for p in skill.params:
            path = f"{base}.params.{p.name}"
            if p.name not in given:
                if p.required and p.name not in in_group:
                    ok = False
                    self.add(path, "missing_parameter",
                             f"skill {skill.name!r} needs parameter {p.name!r} ({p.doc})",
                             f"{p.type}: {_TYPE_TEXT[p.type]}", "(missing)",
                             f"add \"{p.name}\" to params", raw=True)
                elif p.default is not None:
                    out[p.name] = p.default
                continue
            value = given[p.name]
            if p.type == "entity":
                got = self._entity(path, value, p.roles)
            elif p.type in ("point", "offset"):
                got = self._vector(path, value, point=p.type == "point")
            else:
                got = self._quantity(path, value, p.type)
                if got is not None and p.type == "duration" and got <= 0:
                    self.add(path, "bad_value", "a duration here must be positive",
                             "a duration > 0", value, "give a positive duration")
                    got = None
            if got is None:
                ok = False
            else:
                out[p.name] = got
        if not ok:
            return None
        self._distinct(base, skill, out)
        return out

    def _distinct(self, base: str, skill: SkillDef, params: Mapping[str, Any]) -> None:
        ents = [(p.name, params[p.name]) for p in skill.params
                if p.type == "entity" and p.name in params]
        for a in range(len(ents)):
            for b in range(a + 1, len(ents)):
                if ents[a][1] == ents[b][1]:
                    self.add(f"{base}.params.{ents[b][0]}", "same_entity",
                             f"{ents[a][0]!r} and {ents[b][0]!r} are both {ents[a][1]!r}",
                             f"an entity other than {ents[a][1]!r}", ents[b][1],
                             "an object cannot be placed relative to itself; name the other "
                             "entity")

    def _targets(self, base: str, skill: SkillDef, params: Mapping[str, Any],
                 constraints: list[ResolvedConstraint]) -> None:
        before = len(self.issues)
        self._box_targets(base, skill, params, constraints)
        if len(self.issues) == before:
            self.issues += geometry.subtask_issues(base, skill, params, constraints, self.scene)

    def _box_targets(self, base: str, skill: SkillDef, params: Mapping[str, Any],
                     constraints: list[ResolvedConstraint]) -> None:
        if any(c.kind == "goal_position" for c in constraints):
            return  # the override replaces the target; its point was checked already
        target = skill.target(params, self.scene)
        if target is None:
            return
        p = self.scene.platform
        inside = (
            all(lo <= x <= hi for x, lo, hi in zip(target.point[:2], p.workspace_lo, p.workspace_hi))
            if target.planar else p.contains(target.point)
        )
        if not inside:
            self._outside(f"{base}.params", target.point, dict(params), planar=target.planar)

    # --- constraints --------------------------------------------------------------------------
    def global_constraints(self, raw: Any) -> list[ResolvedConstraint]:
        from pydantic import TypeAdapter

        from stepstl.spec.schema import Constraint

        out = []
        items = raw.get("constraints", []) if isinstance(raw, Mapping) else []
        if not isinstance(items, list):
            return out
        adapter = TypeAdapter(Constraint)
        for j, item in enumerate(items):
            try:
                c = adapter.validate_python(item)
            except ValidationError:
                continue
            rc = self._constraint(f"$.constraints[{j}]", c, "global")
            if rc is not None:
                out.append(rc)
        return out

    def globals_supported(self, globals_: list[ResolvedConstraint], subtasks: list[ResolvedSubtask],
                          n: int) -> None:
        for g in globals_:
            supported = any(g.kind in s.skill.constraints for s in subtasks)
            if not supported and subtasks and len(subtasks) == n:
                self.add(f"{g.path}.kind", "unsupported_constraint",
                         f"no subtask's skill supports the global constraint {g.kind!r}",
                         "a kind supported by at least one subtask's skill", g.kind,
                         "make it a local constraint of a suitable subtask, or drop it")

    def _constraint(self, path: str, c: Any, scope: str) -> ResolvedConstraint | None:
        before = len(self.issues)
        kind = CONSTRAINT_KINDS[c.kind]
        values: dict[str, Any] = {}
        for name, typ, _req, _doc in kind.fields:
            value = getattr(c, name)
            if typ == "point":
                got = self._vector(f"{path}.{name}", value, point=True)
            elif typ == "range":
                got = self._range(f"{path}.{name}", value)
            elif value is None:  # an open bound (distance_band min / max)
                values[name] = None
                continue
            else:
                got = self._quantity(f"{path}.{name}", value, typ)
            if got is not None:
                values[name] = got
        if c.kind == "time_window" and {"start", "end"} <= set(values):
            if values["start"] >= values["end"]:
                self.add(f"{path}.end", "unordered_window",
                         f"time window ends at {values['end']:g} s, not after its start "
                         f"{values['start']:g} s", f"end > start = {values['start']:g} s",
                         c.end, "write the earlier time as start and the later as end")
            elif _steps_apart(values["start"], values["end"], self.scene.platform.dt) == 0:
                self.add(f"{path}.end", "window_below_resolution",
                         f"time window {values['start']:g}..{values['end']:g} s is shorter than "
                         f"the control period dt = {self.scene.platform.dt:g} s: both ends fall "
                         "on the same step", f"a window at least {self.scene.platform.dt:g} s long",
                         c.end, "widen the window to at least one control period")
        if c.kind == "speed_limit" and values.get("max_speed") == 0:
            self.add(f"{path}.max_speed", "bad_value", "a speed limit of 0 forbids all motion",
                     "a speed > 0", c.max_speed, "use a positive speed, or the wait skill")
        entities = self._applies_to(path, c)
        if len(self.issues) == before:
            for issue in geometry.constraint_issues(path, c, values, entities, self.scene):
                self.issues.append(issue)
        if len(self.issues) > before:
            return None
        return ResolvedConstraint(
            c.kind, values, entities, getattr(c, "anchor", None), c.text, path, scope
        )

    def _applies_to(self, path: str, c: Any) -> tuple[str, ...]:
        if c.kind not in _APPLIES_TO_KINDS:
            if c.applies_to:
                self.add(f"{path}.applies_to", "bad_applies_to",
                         f"constraint {c.kind!r} does not take applies_to",
                         "an empty list (applies_to is used by avoid, safe_height and "
                         "distance_band)",
                         c.applies_to, "remove applies_to from this constraint")
            return ()
        if c.kind == "avoid" and not c.applies_to:
            self.add(f"{path}.applies_to", "missing_applies_to",
                     "an avoid constraint must say what to avoid",
                     "a non-empty list of roles or entity names, e.g. [\"obstacle\"] or "
                     "[\"stove\"]", c.applies_to, "list the entities or roles to keep away from")
            return ()
        out: list[str] = []
        for k, item in enumerate(c.applies_to):
            if item in ROLES:
                out.extend(e.name for e in self.scene.with_role(item) if e.name not in out)
            elif item in self.scene:
                if item not in out:
                    out.append(item)
            else:
                self.add(f"{path}.applies_to[{k}]", "bad_applies_to",
                         f"{item!r} is neither a role nor an entity in the scene",
                         "a role (" + ", ".join(ROLES) + ") or an entity name: "
                         + one_of(self.scene.names), item,
                         "use a typed role or an entity name exactly as listed")
        if c.kind == "avoid" and not out and not any(
            i.path.startswith(f"{path}.applies_to") for i in self.issues
        ):
            self.add(f"{path}.applies_to", "bad_applies_to",
                     "no entity in the scene has the roles listed", "roles that some entity has: "
                     + one_of(e.role.value for e in self.scene.entities), c.applies_to,
                     "name the entities to avoid")
        return tuple(out)

    def _combination(self, base: str, constraints: list[ResolvedConstraint]) -> None:
        seen: dict[str, ResolvedConstraint] = {}
        for c in constraints:
            if c.kind in _UNIQUE_KINDS and c.kind in seen and seen[c.kind].scope == c.scope:
                self.add(f"{c.path}", "duplicate_constraint",
                         f"a second {c.kind!r} constraint in the same subtask",
                         f"at most one {c.kind!r} per subtask", c.kind,
                         f"merge the two {c.kind!r} constraints into one")
            seen.setdefault(c.kind, c)
        anchors = {c.anchor for c in constraints if c.kind in _TIMING_KINDS}
        if len(anchors) > 1:
            timing = [c for c in constraints if c.kind in _TIMING_KINDS]
            self.add(f"{timing[-1].path}.anchor", "mixed_anchor",
                     "timing constraints of one subtask mix task and subtask anchors",
                     "the same anchor for every timing constraint of a subtask",
                     [c.anchor for c in timing],
                     "measure all of this subtask's times from the task start, or all from the "
                     "subtask start")


_TYPE_TEXT = {
    "entity": "an entity name from the scene",
    "point": "[x, y, z] in metres",
    "offset": "[dx, dy, dz] in metres",
    "length": "a number in m or a string such as \"8 cm\"",
    "duration": "a number in s or a string such as \"5 s\"",
    "speed": "a number in m/s or a string such as \"10 cm/s\"",
}


def _steps_apart(a: float, b: float, dt: float) -> int:
    return round(b / dt) - round(a / dt)


def _fmt(point: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in point) + ") m"


def plausible_limit(dimension: str, platform: Platform) -> tuple[float, str, str]:
    """The largest magnitude a quantity of ``dimension`` (``"duration"``, ``"speed"``, or a
    length) can mean on ``platform``: ``(limit, unit, why)``. A time past the episode length,
    a speed no arm reaches, a length longer than the workspace diagonal are implausible."""
    if dimension == "duration":
        return platform.max_episode_s, "s", "the platform's episode length"
    if dimension == "speed":
        return MAX_SPEED_M_S, "m/s", "faster than any tabletop arm"
    return (math.dist(platform.workspace_lo, platform.workspace_hi), "m",
            "the workspace diagonal: no distance on this table is longer")


__all__ = ["ResolvedConstraint", "ResolvedSpec", "ResolvedSubtask", "plausible_limit", "resolve",
           "validate"]
