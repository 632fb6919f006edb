"""Geometric checks of a task spec: where its targets are, and whether they can be reached.

Called by :mod:`stepstl.spec.validate` for every constraint (its own parameters) and every
subtask (its target against the scene). Conventions (docs/semantics.md):

- offsets and ``distance_band`` distances are measured **centre to centre** in the table plane;
  a nonzero offset from a reference means *beside* it, so the placed object's footprint must
  clear the reference's (and every other object's) footprint (:func:`overlap_issues`, run by
  the consistency check on the scene as the earlier subtasks leave it);
- ``max_height`` is measured from the table top to the tool point and to the carried object's
  top; ``min_lift`` from the surface the object rested on to its bottom;
- a target must lie inside the workspace box *and* within the arm's reach
  (:meth:`stepstl.world.Platform.reaches`; the box's far corners are not reachable).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from stepstl.predicates.library import grasp_point
from stepstl.skills.placement import area, choose_point, resolve_target
from stepstl.spec.issues import Issue, shown
from stepstl.world.scene import Role, Scene

#: Gap the pick skill lifts an object's bottom to above the table (the lifted predicate's
#: default height), m.
PICK_LIFT = 0.02
_INTO = (Role.SUPPORT, Role.GOAL_REGION)


def _xy(p: Sequence[float]) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f})"


# --- one constraint's own parameters ------------------------------------------------------------


def constraint_issues(path: str, c: Any, values: Mapping[str, Any], entities: Sequence[str],
                      scene: Scene) -> list[Issue]:
    """Issues of a ``max_height``, ``min_lift``, ``distance_band`` or ``region`` constraint on its
    own (values in SI units; other kinds: none)."""
    out: list[Issue] = []
    if c.kind in ("max_height", "min_lift") and values.get("height") == 0:
        what = "never leaves the table" if c.kind == "max_height" else "asks for no lift"
        out.append(Issue(f"{path}.height", "bad_value", f"a {c.kind} of 0 {what}",
                         "a height > 0", shown(c.height), "give a positive height"))
    elif c.kind == "distance_band":
        lo, hi = values.get("min"), values.get("max")
        if lo is None and hi is None:
            out.append(Issue(path, "empty_constraint", "a distance_band needs min, max or both",
                             "min and/or max lengths", shown({"min": None, "max": None}),
                             "give the smallest and/or the largest distance"))
        elif lo is not None and hi is not None and lo > hi:
            out.append(Issue(f"{path}.max", "empty_band",
                             f"the band asks for at least {lo:g} m and at most {hi:g} m: no "
                             "distance is both", f"max >= min = {lo:g} m", shown(c.max),
                             "swap min and max, or widen the band"))
        if len(entities) != 1 and c.applies_to:
            out.append(Issue(f"{path}.applies_to", "bad_applies_to",
                             f"a distance_band is measured from one entity; applies_to names "
                             f"{len(entities)}: {', '.join(entities)}",
                             "exactly one entity name", shown(c.applies_to),
                             "write one distance_band per entity"))
        elif not c.applies_to:
            out.append(Issue(f"{path}.applies_to", "missing_applies_to",
                             "a distance_band must say what the distance is measured from",
                             "one entity name, e.g. [\"pink_mug\"]", shown(c.applies_to),
                             "name the entity"))
    elif c.kind == "region":
        out += _region_issues(path, c, values, scene)
    return out


def _region_issues(path: str, c: Any, values: Mapping[str, Any], scene: Scene) -> list[Issue]:
    out: list[Issue] = []
    p = scene.platform
    x, y = values.get("x"), values.get("y")
    if x is None or y is None:
        return out  # a bound did not parse; reported already
    if all(b is None for b in (*x, *y)):
        return [Issue(path, "empty_constraint", "a region needs at least one bound",
                      "x and/or y as [lo, hi] with at least one number", shown({"x": c.x, "y": c.y}),
                      "give the bounds of the box, null only for an open side")]
    for name, (lo, hi), a in (("x", x, 0), ("y", y, 1)):
        if lo is not None and hi is not None and lo >= hi:
            out.append(Issue(f"{path}.{name}", "empty_region",
                             f"the region's {name} range [{lo:g}, {hi:g}] m is empty",
                             f"lo < hi on {name}", shown(getattr(c, name)),
                             "write the smaller coordinate first"))
            continue
        wlo, whi = p.workspace_lo[a], p.workspace_hi[a]
        if (lo is not None and lo > whi) or (hi is not None and hi < wlo):
            out.append(Issue(f"{path}.{name}", "region_outside_workspace",
                             f"the region's {name} range {_span(lo, hi)} lies outside the "
                             f"workspace ({name} {wlo:g}..{whi:g} m)",
                             f"a range that overlaps {wlo:g}..{whi:g} m", shown(getattr(c, name)),
                             "coordinates are metres in the table frame: +x right of the robot, "
                             "+y away from it; check the signs and the unit"))
    return out


def _span(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}] m"


# --- one subtask's target -------------------------------------------------------------------------


def subtask_issues(base: str, skill: Any, params: Mapping[str, Any], constraints: Sequence[Any],
                   scene: Scene) -> list[Issue]:
    """Issues of a subtask's target: placement area, footprints, reach, heights."""
    out: list[Issue] = []
    a = area(constraints)
    body = _body_radius(skill, params, scene)
    out += _band_geometry(base, skill, params, constraints, scene, body)
    if out:
        return out
    placement = resolve_target(skill, dict(params), constraints, scene)
    if placement is None:
        return _heights(base, skill, params, constraints, scene, None)
    if placement.point is None:
        return [Issue(f"{base}.constraints", "no_room",
                      f"no spot satisfies {a.describe()} inside the workspace and the arm's reach "
                      f"with the {params['object']} clear of the other objects",
                      "a band or region with room for the object", a.describe(),
                      "widen the band or the region, or move it nearer the robot")]
    if a and not placement.chosen:
        room = float(a.margin(np.asarray(placement.point[:2]), scene)[0])
        if room < -1e-9:
            inside = choose_point(a, scene, placement.point, placement.point[2], body,
                                  _exempt(skill, params, scene))
            fix = ("no spot inside it is free and reachable" if inside is None
                   else f"the nearest admissible point is {_xy(inside)}"
                   + (f", an offset of ({inside[0] - scene.get(placement.reference).position[0]:.3f}, "
                      f"{inside[1] - scene.get(placement.reference).position[1]:.3f}) m from "
                      f"{placement.reference}" if placement.reference else ""))
            out.append(Issue(f"{base}.params", "target_outside_area",
                             f"the target {_xy(placement.point)} is {-room:.3f} m outside "
                             f"{a.describe()}", f"a target with {a.describe()}",
                             shown(dict(params)), f"{fix}; or drop the offset and let the "
                             "band or region choose the spot"))
    out += _reach(base, skill, placement.point, scene, float(params.get("tolerance", 0.0)))
    out += _heights(base, skill, params, constraints, scene, placement)
    return out


def _body_radius(skill: Any, params: Mapping[str, Any], scene: Scene) -> float:
    obj = params.get("object")
    if skill.name in ("place", "push", "stack") and obj in scene:
        return scene.get(obj).geometry.radius
    return scene.platform.ee_radius


def _exempt(skill: Any, params: Mapping[str, Any], scene: Scene) -> tuple[str, ...]:
    names = {params[k] for k in ("object",) if k in params}
    return tuple(names | scene.beneath(names))


def _band_geometry(base: str, skill: Any, params: Mapping[str, Any], constraints: Sequence[Any],
                   scene: Scene, body: float) -> list[Issue]:
    """A band whose largest distance would put the subject onto an entity it cannot go onto."""
    out = []
    for c in constraints:
        if c.kind != "distance_band" or c.values.get("max") is None or len(c.entities) != 1:
            continue
        ent = scene.get(c.entities[0])
        if ent.role in _INTO and skill.name in ("place", "push"):
            continue  # ending on or in a support or goal region is a placement onto it
        if ent.name == params.get("object"):
            out.append(Issue(f"{c.path}.applies_to", "same_entity",
                             f"the distance_band is measured from {ent.name}, the object being "
                             "moved", "another entity", shown(list(c.entities)),
                             "measure the distance from the reference or another object"))
            continue
        touch = ent.geometry.inner_radius + (
            scene.get(params["object"]).geometry.inner_radius
            if skill.name in ("place", "push") else body)
        if c.values["max"] < touch:
            what = "the gripper" if body == scene.platform.ee_radius else params.get("object")
            out.append(Issue(
                f"{c.path}.max", "band_overlaps_entity",
                f"at most {c.values['max']:g} m from {ent.name}'s centre puts {what} onto "
                f"{ent.name}: their footprints touch at {touch:.3f} m centre to centre",
                f"max >= {touch:.3f} m (distances are centre to centre)",
                shown(c.values["max"]),
                f"the smallest feasible max is {touch:.3f} m; if the distance "
                f"was meant as the gap between their edges, max is {c.values['max'] + touch:.3f} m "
                "centre to centre"))
    return out


def overlap_issues(base: str, params: Mapping[str, Any], scene: Scene) -> list[Issue]:
    """A ``place``/``push`` target (reference + nonzero offset, ``params`` in SI units) whose
    footprint certainly overlaps the reference's or another object's: closer, centre to centre,
    than the sum of their inscribed radii (a box's turn decides anything between that and the
    circumscribed radii, so that is left alone). The consistency check calls it with the scene
    as the earlier subtasks leave it."""
    obj, ref = scene.get(params["object"]), scene.get(params["reference"])
    if obj.name == ref.name:
        return []
    off = params["offset"]
    d_ref = math.hypot(off[0], off[1])
    if d_ref < 1e-12:
        return []  # onto or into the reference (stack-like); not a 'beside' placement
    target = (ref.position[0] + off[0], ref.position[1] + off[1])
    r = obj.geometry.inner_radius
    out = []
    touch = ref.geometry.inner_radius + r
    if d_ref < touch - 1e-9:
        clear = ref.geometry.radius + obj.geometry.radius
        out.append(Issue(
            f"{base}.params.offset", "target_overlaps_reference",
            f"{obj.name} set {d_ref:.3f} m from {ref.name}'s centre overlaps {ref.name}: offsets "
            "are centre to centre, a nonzero offset means beside the reference, and their "
            f"footprints (half-widths {r:.3f} and {ref.geometry.inner_radius:.3f} m) need "
            f"{touch:.3f} m", f"a centre-to-centre offset of at least {touch:.3f} m",
            shown([round(v, 4) for v in off]),
            f"the smallest feasible distance is {touch:.3f} m ({clear:.3f} m clears them at any "
            f"turn); if {d_ref:g} m was meant as the gap between their edges, the offset is "
            f"{d_ref + touch:.3f} m centre to centre; to put it on or in {ref.name}, use a zero "
            "offset (with a region or distance_band to say where on it)"))
    skip = {obj.name, ref.name} | scene.beneath({obj.name})
    for e in scene.entities:
        if e.name in skip:
            continue
        d = math.hypot(target[0] - e.position[0], target[1] - e.position[1])
        need = e.geometry.inner_radius + r
        if d >= need - 1e-9:
            continue
        if e.role in _INTO and d + obj.geometry.radius <= e.geometry.inner_radius:
            continue  # it lands wholly on a support or in a goal region: fine
        out.append(Issue(
            f"{base}.params.offset", "target_overlaps",
            f"the target {_xy(target)} puts {obj.name} {d:.3f} m from {e.name}'s centre, "
            f"overlapping {e.name} (their half-widths need {need:.3f} m)",
            f"a target at least {need:.3f} m from {e.name}'s centre",
            shown([round(v, 4) for v in off]),
            f"choose another offset or reference; {e.name} is in the way"))
    return out


def _reach(base: str, skill: Any, point: Sequence[float] | None, scene: Scene,
           tolerance: float) -> list[Issue]:
    """A target beyond the arm's reach by more than the goal's tolerance (a goal that close
    still holds at the nearest reachable point)."""
    p = scene.platform
    if point is None or p.reach is None or p.reaches(point, tol=tolerance + 1e-9):
        return []
    r = math.hypot(point[0] - p.base[0], point[1] - p.base[1])
    reach = p.reach_at(point[2])
    return [Issue(
        f"{base}.params", "out_of_reach",
        f"subtask target {_xy(point)} is {r:.3f} m from the arm's base {_xy(p.base)}, beyond "
        f"its reach of {reach:.3f} m at height {point[2]:.3f} m (the workspace box's far "
        "corners are out of reach)",
        f"a target within {reach:.3f} m of the base in the table plane (plus the goal's "
        f"tolerance, {tolerance:g} m)", _xy(point),
        "choose a target nearer the robot")]


def surface_below(name: str, scene: Scene) -> float:
    """Height of the surface an entity rests on: the highest top beneath it, or the table."""
    ent = scene.get(name)
    tops = [scene.get(n).top for n in scene.beneath({name}) if scene.get(n).top <= ent.bottom + 0.01]
    return max([scene.platform.table_height] + tops)


def _lift(constraints: Sequence[Any]) -> float | None:
    return next((c.values["height"] for c in constraints if c.kind == "min_lift"), None)


def _ceiling(constraints: Sequence[Any]) -> Any:
    return next((c for c in constraints if c.kind == "max_height"), None)


def needed_height(skill: Any, params: Mapping[str, Any], constraints: Sequence[Any],
                  scene: Scene, placement: Any) -> tuple[float, str]:
    """How high above the table the gripper or the carried object must come in this subtask
    (m), and why; 0 when nothing forces a height."""
    table = scene.platform.table_height
    obj = params.get("object")
    if skill.name == "pick":
        e = scene.get(obj)
        lift = max(PICK_LIFT, _lift(constraints) or 0.0)
        top = surface_below(obj, scene) + lift + e.geometry.height
        grasp = grasp_point(obj, scene)[2]
        if grasp > top:
            return grasp - table, f"the grasp point of {obj}"
        return top - table, f"{obj}'s top once lifted {lift:g} m"
    if skill.name == "stack":
        b = scene.get(params["base"])
        return b.top + scene.get(obj).geometry.height - table, f"{obj}'s top on {b.name}"
    if skill.name == "place" and placement is not None and placement.point is not None:
        e = scene.get(obj)
        surface = table
        for s in scene.entities:
            if s.role in _INTO and s.name != obj and math.hypot(
                    placement.point[0] - s.position[0],
                    placement.point[1] - s.position[1]) < s.geometry.inner_radius:
                surface = max(surface, s.top)
        lift = _lift(constraints)
        low = surface + e.geometry.height - table
        if lift is not None:
            high = surface_below(obj, scene) + lift + e.geometry.height - table
            if high > low:
                return high, f"{obj}'s top once raised {lift:g} m"
        return low, f"{obj}'s top where it is set down"
    if skill.name in ("move_to", "hover", "go_home") and placement is not None \
            and placement.point is not None:
        return placement.point[2] - table, "the target of the tool point"
    return 0.0, ""


def _heights(base: str, skill: Any, params: Mapping[str, Any], constraints: Sequence[Any],
             scene: Scene, placement: Any) -> list[Issue]:
    out: list[Issue] = []
    lift = _lift(constraints)
    obj = params.get("object")
    if lift is not None and obj in scene:
        e = scene.get(obj)
        tcp = surface_below(obj, scene) + lift + 0.5 * e.geometry.height
        if tcp > scene.platform.workspace_hi[2] + 1e-9:
            c = next(c for c in constraints if c.kind == "min_lift")
            out.append(Issue(
                f"{c.path}.height", "lift_out_of_workspace",
                f"raising {obj} {lift:g} m puts the tool point at {tcp:.3f} m, above the "
                f"workspace (z up to {scene.platform.workspace_hi[2]:g} m)",
                f"a lift of at most {scene.platform.workspace_hi[2] - tcp + lift:.3f} m",
                shown(c.height), "ask for a smaller lift"))
    ceiling = _ceiling(constraints)
    if ceiling is None:
        return out
    need, why = needed_height(skill, params, constraints, scene, placement)
    h = ceiling.values["height"]
    if need > h + 1e-9:
        plain = [c for c in constraints if c.kind != "min_lift"]
        by_lift = lift is not None and needed_height(skill, params, plain, scene, placement)[0] <= h
        code = "lift_above_ceiling" if by_lift else "max_height_too_low"
        out.append(Issue(
            f"{ceiling.path}.height", code,
            f"subtask {skill.name} must bring {why} to {need:.3f} m above the table, higher than "
            f"the max_height of {h:g} m", f"a max_height of at least {need:.3f} m",
            shown(ceiling.values["height"]),
            "raise the height limit" + (" or ask for a smaller lift" if lift is not None else "")
            + ", or attach the limit only to the subtasks it is about"))
    return out


__all__ = ["PICK_LIFT", "constraint_issues", "needed_height", "overlap_issues", "subtask_issues",
           "surface_below"]
