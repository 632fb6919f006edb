"""Pass 4a, continued: gripper moves from where the tool is, hand-overs, rows and swaps.

Conventions (docs/semantics.md, "What the offline formalizer reads"):

* a bare gripper move ("move the gripper 10 cm down", "lower the gripper by 5 cm") is a
  ``move_to`` to a ``point``: the tool point where the plan leaves it (home at the start, after
  ``go_home`` or after another move to a point) plus the offset; elsewhere the tool's position is
  not fixed by the plan, and the move is refused;
* "hand over X" / "hand me X" / "give me X": pick X, then ``move_to`` the hand-over pose with X
  held (the robot does not let go: the person takes it): the middle of the workspace in x, three
  quarters of the way out in y (towards a person across the table), 20 cm above the table (or
  the workspace's top, if lower);
* "arrange X in a row": the objects left to right by where they are; the leftmost stays, each
  next one is placed to the right of the one before at the "next to" distance (both radii plus
  3 cm, centre to centre);
* "swap A and B": A goes to a free spot first (:func:`free_spot`), B to where A was, then A to
  where B was; each target is written as an offset from the entity that does not move nearest
  to it.
"""

from __future__ import annotations

import math
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import quantities as q
from stepstl.planner.rules.placing import DEFAULT_GAP, Placer
from stepstl.planner.rules.state import State, entity_words
from stepstl.planner.rules.tree import Clause, Relation
from stepstl.world.scene import Role

HANDOVER_HEIGHT = 0.20  # m above the table
FREE_STEP = 0.01  # m, the grid a swap's free spot is searched on
FREE_MARGIN = 0.02  # m between the parked object's footprint and any other


class Arranger(Placer):
    """Moves that are not one object to one place."""

    def handover_point(self) -> tuple[float, float, float]:
        p = self.scene.platform
        lo, hi = p.workspace_lo, p.workspace_hi
        z = min(p.table_height + HANDOVER_HEIGHT, hi[2])
        return (round(0.5 * (lo[0] + hi[0]), 6), round(lo[1] + 0.75 * (hi[1] - lo[1]), 6),
                round(z, 6))

    def _in_workspace(self, pt: tuple[float, ...], words: str) -> None:
        p = self.scene.platform
        for k, axis in enumerate("xyz"[:len(pt)]):
            if not p.workspace_lo[k] <= pt[k] <= p.workspace_hi[k]:
                raise PlannerError(
                    f"'{words}' goes to ({', '.join(f'{v:.3f}' for v in pt)}) m, outside the "
                    f"workspace ({axis} {p.workspace_lo[k]:g}..{p.workspace_hi[k]:g} m); choose "
                    "a smaller distance or another direction")

    def tool_move(self, st: State, rel: Relation) -> None:
        """ "move the gripper 10 cm down": a move_to a point from where the tool is."""
        if st.tool is None:
            last = st.drafts[-1]["description"] if st.drafts else "the start"
            raise FormalizationError(
                f"cannot map '{rel.text}' for the gripper here: after '{last}' the plan does not "
                "fix where the gripper is; measure from an entity ('move the gripper 10 cm left "
                "of the mug') or go home first", instruction=self.request.instruction,
                unmapped=(rel.text,))
        dx, dy = rel.offset or (0.0, 0.0)
        pt = tuple(round(v, 6) for v in (st.tool[0] + dx, st.tool[1] + dy, st.tool[2] + rel.lift))
        first = rel.text.split()[0].lower() if rel.text.split() else ""
        words = rel.text if first in ("lower", "raise", "lift", "drop") else (
            f"move the gripper {rel.text}")
        self._in_workspace(pt, words)
        self.add(st, "move_to", {"point": [float(v) for v in pt]},
                 f"{words} from where it is, to ({pt[0]:.3f}, {pt[1]:.3f}, {pt[2]:.3f}) m")

    def hand_over(self, st: State, clause: Clause) -> None:
        names = self.objects(clause.objects, st)
        if len(names) != 1:
            raise EntityReferenceError(
                f"'{clause.text}' hands over {len(names)} objects; the gripper holds one at a "
                "time: hand them over one by one", phrase=clause.text, candidates=tuple(names))
        obj = names[0]
        if st.held != obj:
            self.pick(st, obj)
        pt = self.handover_point()
        self.add(st, "move_to", {"point": [float(v) for v in pt]},
                 f"hand over {entity_words(obj)}: hold it at the hand-over pose ({pt[0]:.3f}, "
                 f"{pt[1]:.3f}, {pt[2]:.3f}) m for the person to take")
        st.poses[obj] = pt

    def _place_at(self, st: State, obj: str, ref: str, off: tuple[float, float],
                  words: str) -> None:
        r = st.poses[ref]
        x, y = r[0] + off[0], r[1] + off[1]
        self._in_workspace((x, y), words)
        if st.held != obj:
            self.pick(st, obj)
        self.add(st, "place", {"object": obj, "reference": ref,
                               "offset": [float(off[0]), float(off[1]), 0.0]}, words)
        st.targets.append((len(st.drafts) - 1, obj, (x, y)))
        self.rest(st, obj, (x, y), None)

    def row(self, st: State, clause: Clause) -> None:
        """ "arrange the cubes in a row": left to right from the leftmost, which stays."""
        names = self.objects(clause.objects, st)
        if len(names) < 2:
            raise EntityReferenceError(
                f"'{clause.text}' needs at least two objects for a row; it names "
                f"{', '.join(names) or 'none'}", phrase=clause.text, candidates=tuple(names))
        names = sorted(names, key=lambda n: (st.poses[n][0], st.poses[n][1]))
        for prev, obj in zip(names, names[1:]):
            d = (self.scene.get(prev).geometry.radius + self.scene.get(obj).geometry.radius
                 + DEFAULT_GAP)
            self._place_at(st, obj, prev, (d, 0.0),
                           f"put {entity_words(obj)} {q.metres_text(d)} right of "
                           f"{entity_words(prev)} (a row, left to right from "
                           f"{entity_words(names[0])}, which stays)")
        st.ctx.note(names)

    def _still_offset(self, st: State, obj: str, xy: tuple[float, float],
                      moving: tuple[str, ...]) -> tuple[str, tuple[float, float]]:
        still = [e.name for e in self.scene.entities
                 if e.name not in moving and e.role is not Role.MANIPULATED]
        still = still or [e.name for e in self.scene.entities if e.name not in moving]
        if not still:
            raise PlannerError(f"there is no entity to measure {obj}'s target from")
        ref = min(still, key=lambda n: math.dist(st.poses[n][:2], xy))
        r = st.poses[ref]
        return ref, (xy[0] - r[0], xy[1] - r[1])

    def free_spot(self, st: State, obj: str, avoid: list[tuple[float, float]],
                  ) -> tuple[float, float]:
        """A spot on a 1 cm grid in the workspace and the arm's reach where ``obj``'s footprint
        keeps 2 cm from every other entity's (as planned) and from the ``avoid`` spots, the one
        nearest to ``obj``; ties go to the lower grid index."""
        p = self.scene.platform
        r_obj = self.scene.get(obj).geometry.radius
        others = [(st.poses[e.name][:2], e.geometry.radius) for e in self.scene.entities
                  if e.name != obj]
        others += [(xy, r_obj) for xy in avoid]
        here = st.poses[obj][:2]
        best: tuple[float, float, float] | None = None
        nx = int(round((p.workspace_hi[0] - p.workspace_lo[0]) / FREE_STEP))
        ny = int(round((p.workspace_hi[1] - p.workspace_lo[1]) / FREE_STEP))
        for i in range(nx + 1):
            x = p.workspace_lo[0] + i * FREE_STEP
            if not p.workspace_lo[0] + r_obj <= x <= p.workspace_hi[0] - r_obj:
                continue
            for j in range(ny + 1):
                y = p.workspace_lo[1] + j * FREE_STEP
                if not p.workspace_lo[1] + r_obj <= y <= p.workspace_hi[1] - r_obj:
                    continue
                if any(math.dist((x, y), c) < rc + r_obj + FREE_MARGIN for c, rc in others):
                    continue
                if not p.reaches((x, y, p.table_height + self.scene.get(obj).geometry.height)):
                    continue
                d = math.dist((x, y), here)
                if best is None or d < best[0] - 1e-12:
                    best = (d, x, y)
        if best is None:
            raise PlannerError(
                f"there is no free spot in the workspace to set {obj} down while swapping; "
                "clear some room, or say where to put it first")
        return best[1], best[2]

    def swap(self, st: State, clause: Clause) -> None:
        names: list[str] = []
        for ph in clause.objects:
            names += self.objects([ph], st)
        if len(names) != 2 or names[0] == names[1]:
            raise EntityReferenceError(
                f"'{clause.text}' swaps two objects; it names {len(names)} "
                f"({', '.join(names) or 'none'})", phrase=clause.text, candidates=tuple(names))
        a, b = names
        pa, pb = tuple(st.poses[a][:2]), tuple(st.poses[b][:2])
        spot = self.free_spot(st, a, [pa, pb])
        pair = (a, b)
        ref, off = self._still_offset(st, a, spot, pair)
        self._place_at(st, a, ref, off, f"put {entity_words(a)} aside at ({spot[0]:.3f}, "
                       f"{spot[1]:.3f}) m, a free spot, to swap it with {entity_words(b)}")
        ref, off = self._still_offset(st, b, pa, pair)
        self._place_at(st, b, ref, off, f"put {entity_words(b)} where {entity_words(a)} was "
                       f"({pa[0]:.3f}, {pa[1]:.3f}) m")
        ref, off = self._still_offset(st, a, pb, pair)
        self._place_at(st, a, ref, off, f"put {entity_words(a)} where {entity_words(b)} was "
                       f"({pb[0]:.3f}, {pb[1]:.3f}) m")
        st.ctx.note(names)


__all__ = ["HANDOVER_HEIGHT", "Arranger"]
