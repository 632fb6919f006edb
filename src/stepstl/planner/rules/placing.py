"""Pass 4a: entities, subtasks and placement targets (offsets, "next to", stacks, sorting)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import quantities as q
from stepstl.planner.base import PlanRequest
from stepstl.planner.lexicon import Context, Phrase, Vocabulary, listing, resolve
from stepstl.planner.rules.state import State, entity_words
from stepstl.planner.rules.tree import Clause, Relation
from stepstl.world.scene import Role

DEFAULT_GAP = 0.03  # m of free space between neighbours for "next to" / "left of" without a number


class Placer:
    """Grounds noun phrases and places objects (the first half of :class:`Builder`)."""

    def __init__(self, request: PlanRequest, vocab: Vocabulary) -> None:
        self.request = request
        self.scene = request.scene
        self.catalog = request.catalog
        self.vocab = vocab
        self.rejection = ""

    # --- entities -----------------------------------------------------------------------
    def one(self, ph: Phrase, st: State, ctx: Context | None = None,
            subject: str | None = None) -> str:
        if ph.rank is not None and ph.rank[0] == "subject":
            # "in whichever bowl is closer": the candidate nearest to what is being moved
            cands = resolve(Phrase(**{**ph.__dict__, "rank": None, "plural": True}), self.scene,
                            self.vocab, ctx or st.ctx, plural_ok=True)
            here = st.poses[subject] if subject else self.scene.platform.home
            cands = tuple(c for c in cands if c != subject)
            keyed = sorted((math.dist(st.poses[c][:2], here[:2]), k, c)
                           for k, c in enumerate(cands))
            if len(keyed) > 1 and abs(keyed[0][0] - keyed[1][0]) < 1e-9:
                raise EntityReferenceError(
                    f"'{ph.text}': {keyed[0][2]} and {keyed[1][2]} are equally close; name one",
                    phrase=ph.text, candidates=(keyed[0][2], keyed[1][2]))
            if keyed:
                return keyed[0][2]
        got = resolve(ph, self.scene, self.vocab, ctx or st.ctx)
        if len(got) != 1:
            raise EntityReferenceError(
                f"'{ph.text}' stands for {len(got)} entities ({', '.join(got)}) where one is "
                "needed; name one of them", phrase=ph.text, candidates=tuple(got))
        return got[0]

    def objects(self, phrases: Sequence[Phrase], st: State) -> list[str]:
        names: list[str] = []
        for ph in phrases:
            for nm in resolve(ph, self.scene, self.vocab, st.ctx, plural_ok=True):
                ent = self.scene.get(nm)
                if ent.role is not Role.MANIPULATED:
                    movable = self.scene.with_role(Role.MANIPULATED)
                    raise EntityReferenceError(
                        f"'{ph.text}' is {nm} ({ent.role.value}), which the robot does not move; "
                        f"objects it can move: {listing(movable)}",
                        phrase=ph.text, candidates=tuple(e.name for e in movable))
                names.append(nm)
        st.ctx.note(names)
        return names

    # --- subtasks -------------------------------------------------------------------------
    def add(self, st: State, skill: str, params: dict[str, Any], description: str) -> None:
        st.drafts.append({"skill": skill, "params": params, "constraints": [],
                          "description": description})

    def pick(self, st: State, obj: str) -> None:
        self.add(st, "pick", {"object": obj}, f"pick up {entity_words(obj)}")
        st.held = obj

    def rest(self, st: State, obj: str, xy: tuple[float, float], on: str | None) -> None:
        """Planned pose of ``obj`` after it is put down at ``xy`` (on ``on``, or the table)."""
        ent = self.scene.get(obj)
        base = self.scene.platform.table_height
        if on is not None:
            b = self.scene.get(on)
            base = st.poses[on][2] + 0.5 * b.geometry.height
        st.poses[obj] = (xy[0], xy[1], base + 0.5 * ent.geometry.height)
        if st.held == obj:
            st.held = None

    def side_gap(self, ref: str, obj: str | None) -> float:
        r_obj = self.scene.get(obj).geometry.radius if obj else self.scene.platform.ee_radius
        return self.scene.get(ref).geometry.radius + r_obj + DEFAULT_GAP

    def offset(self, rel: Relation, st: State, subject: str | None,
               ctx: Context | None = None) -> tuple[list[float], str, str]:
        """(offset, reference, words) for a left/right/front/behind/next/between relation.

        ``ctx``: the pronoun context from before the clause's own objects were named, so that
        "put the red cube in it" does not read "it" as the red cube.
        """
        ref = self.one(rel.refs[0], st, ctx, subject)
        if ref == subject:
            raise EntityReferenceError(
                f"'{rel.text}' places {subject} relative to itself; name another entity",
                phrase=rel.refs[0].text, candidates=(ref,))
        if rel.kind == "between":
            other = self.one(rel.refs[1], st, ctx)
            a, b = st.poses[ref], st.poses[other]
            off = [(b[0] - a[0]) / 2, (b[1] - a[1]) / 2, 0.0]
            return off, ref, f"between {entity_words(ref)} and {entity_words(other)}"
        if rel.kind == "offset":
            dx, dy = rel.offset
            return [dx, dy, 0.0], ref, f"{rel.text.split(' of ')[0]} of {entity_words(ref)}"
        d = rel.distance if rel.distance is not None else self.side_gap(ref, subject)
        if rel.kind == "next":
            return self._next_to(ref, subject, d, st)
        axis = {"left": (-d, 0.0), "right": (d, 0.0), "front": (0.0, -d), "behind": (0.0, d)}
        dx, dy = axis[rel.kind]
        words = {"left": "left of", "right": "right of", "front": "in front of",
                 "behind": "behind"}[rel.kind]
        return [dx, dy, 0.0], ref, f"{q.metres_text(d)} {words} {entity_words(ref)}"

    def _next_to(self, ref: str, subject: str | None, d: float,
                 st: State) -> tuple[list[float], str, str]:
        """'next to': the left or right side that keeps the target in the workspace, nearer
        to the object's current (planned) position; left first on a tie."""
        p = self.scene.platform
        r = st.poses[ref]
        here = st.poses[subject] if subject else p.home
        options = []
        for sign, word in ((-1.0, "left"), (1.0, "right")):
            x, y = r[0] + sign * d, r[1]
            inside = p.workspace_lo[0] <= x <= p.workspace_hi[0] and \
                p.workspace_lo[1] <= y <= p.workspace_hi[1]
            options.append((not inside, math.dist((x, y), here[:2]), sign, word))
        options.sort()
        bad, _, sign, word = options[0]
        if bad:
            raise PlannerError(
                f"there is no room next to {ref}: {q.metres_text(d)} to its left or right lies "
                "outside the workspace; say where instead (e.g. 'in front of')")
        words = (f"next to {entity_words(ref)} ({q.metres_text(d)} to its {word}, the side inside "
                 "the workspace nearer to it)")
        return [sign * d, 0.0, 0.0], ref, words

    def put(self, st: State, clause: Clause, obj: str, ctx: Context) -> None:
        rel = clause.relation
        push = clause.kind == "push"
        verb = "push" if push else "put"
        if not push and st.held != obj:
            self.pick(st, obj)
        if rel.kind in ("on", "in", "above", "to"):
            if rel.kind == "above" and rel.distance is not None:
                raise FormalizationError(
                    f"cannot map '{rel.text}': objects are put down on something, not at a height "
                    "above it; use 'on', or 'hover ... above' for the gripper",
                    instruction=self.request.instruction, unmapped=(rel.text,))
            ref = self.one(rel.refs[0], st, ctx, obj)
            if ref == obj:
                raise EntityReferenceError(
                    f"'{rel.text}' puts {obj} on itself; name another entity",
                    phrase=rel.refs[0].text, candidates=(ref,))
            role = self.scene.get(ref).role
            if role is Role.MANIPULATED and rel.kind == "to":
                off, ref, words = self._next_to(ref, obj, self.side_gap(ref, obj), st)
                self.goal(st, push, obj, ref, off, f"{verb} {entity_words(obj)} {words}")
                return
            if role is Role.MANIPULATED and rel.kind in ("on", "above") and not push:
                self.add(st, "stack", {"object": obj, "base": ref},
                         f"stack {entity_words(obj)} on {entity_words(ref)}")
                st.targets.append((len(st.drafts) - 1, obj, tuple(st.poses[ref][:2])))
                self.rest(st, obj, st.poses[ref][:2], ref)
                return
            prep = "in" if rel.kind == "in" or role is Role.GOAL_REGION else "on"
            self.goal(st, push, obj, ref, [0.0, 0.0, 0.0], f"{verb} {entity_words(obj)} {prep} "
                      f"{entity_words(ref)}", on=ref if role is not Role.OBSTACLE else None)
            return
        if rel.kind == "shift":
            self.shift(st, push, obj, rel, verb)
            return
        off, ref, words = self.offset(rel, st, obj, ctx)
        self.goal(st, push, obj, ref, off, f"{verb} {entity_words(obj)} {words}")

    def shift(self, st: State, push: bool, obj: str, rel: Relation, verb: str) -> None:
        """ "move the cube 5 cm to the right": a target relative to where the object is now,
        written as an offset from the nearest entity that stays put (a place needs a
        reference other than the object itself)."""
        if rel.lift:
            raise FormalizationError(
                f"cannot map '{rel.text}' for {entity_words(obj)}: an object is put down on "
                "something, not left in the air; to raise it on the way say 'lift it at least "
                "5 cm', to move only the gripper say 'move the gripper 5 cm up'",
                instruction=self.request.instruction, unmapped=(rel.text,))
        here = st.poses[obj]
        x, y = here[0] + rel.offset[0], here[1] + rel.offset[1]
        still = [e for e in self.scene.entities if e.name != obj and e.role is not
                 Role.MANIPULATED] or [e for e in self.scene.entities if e.name != obj]
        if not still:
            raise PlannerError(
                f"'{rel.text}' needs another entity in the scene to measure the move from")
        ref = min(still, key=lambda e: math.dist(st.poses[e.name][:2], (x, y))).name
        r = st.poses[ref]
        off = [x - r[0], y - r[1], 0.0]
        words = (f"{verb} {entity_words(obj)} {rel.text} from where it is, to ({x:.3f}, "
                 f"{y:.3f}) m ({q.metres_text(math.hypot(off[0], off[1]))} from "
                 f"{entity_words(ref)})")
        self.goal(st, push, obj, ref, off, words)

    def ordered(self, clause: Clause, names: list[str], st: State) -> list[str]:
        """The objects of a "one by one, largest first" clause in the order it asks for."""
        order = clause.order
        if order is None or order[0] == "stated" or len(names) < 2:
            return names
        if order[0] == "size":
            sign = -1.0 if order[1] == "large" else 1.0
            return sorted(names, key=lambda n: (sign * self.scene.get(n).geometry.radius,
                                                sign * self.scene.get(n).geometry.height))
        if order[0] == "axis":
            return sorted(names, key=lambda n: order[2] * st.poses[n][order[1]])
        pool = [self.scene.get(n) for n in names]
        first = resolve(order[1], self.scene, self.vocab, st.ctx, pool=pool)
        return [n for n in names if n in first] + [n for n in names if n not in first]

    def release(self, clause: Clause, st: State) -> None:
        """ "release it" / "drop it": the held object goes down on what the gripper is over."""
        names = self.objects(clause.objects, st) if clause.objects else (
            [st.held] if st.held else [])
        if not names or st.held != names[0]:
            raise FormalizationError(
                f"'{clause.text}': nothing is held to let go of; pick it up or say where to "
                "put it ('put it in the tray')", instruction=self.request.instruction,
                unmapped=(clause.text,))
        if st.over is None:
            raise FormalizationError(
                f"'{clause.text}' does not say where to put {entity_words(names[0])} down; "
                "hold it above something first or say where ('drop it in the tray')",
                instruction=self.request.instruction, unmapped=(clause.text,))
        obj, ref = names[0], st.over
        role = self.scene.get(ref).role
        if role is Role.MANIPULATED:
            self.add(st, "stack", {"object": obj, "base": ref},
                     f"stack {entity_words(obj)} on {entity_words(ref)}")
            st.targets.append((len(st.drafts) - 1, obj, tuple(st.poses[ref][:2])))
            self.rest(st, obj, st.poses[ref][:2], ref)
            return
        self.goal(st, False, obj, ref, [0.0, 0.0, 0.0],
                  f"put {entity_words(obj)} down on {entity_words(ref)}",
                  on=ref if role is not Role.OBSTACLE else None)

    def inside(self, ref: str, off: Sequence[float], words: str) -> None:
        """Raise when ``ref`` + ``off`` (table plane) leaves the workspace, as validation would."""
        p = self.scene.platform
        r = self.scene.get(ref).position
        x, y = r[0] + off[0], r[1] + off[1]
        if not (p.workspace_lo[0] <= x <= p.workspace_hi[0]
                and p.workspace_lo[1] <= y <= p.workspace_hi[1]):
            raise PlannerError(
                f"'{words}' is at ({x:.3f}, {y:.3f}) m, outside the workspace (x "
                f"{p.workspace_lo[0]:g}..{p.workspace_hi[0]:g}, y {p.workspace_lo[1]:g}.."
                f"{p.workspace_hi[1]:g} m); choose a smaller distance or another side")

    def goal(self, st: State, push: bool, obj: str, ref: str, off: list[float],
             description: str, on: str | None = None) -> None:
        self.inside(ref, off, description)
        params: dict[str, Any] = {"object": obj, "reference": ref}
        if any(off):
            params["offset"] = [float(x) for x in off]
        self.add(st, "push" if push else "place", params, description)
        r = st.poses[ref]
        st.targets.append((len(st.drafts) - 1, obj, (r[0] + off[0], r[1] + off[1])))
        self.rest(st, obj, (r[0] + off[0], r[1] + off[1]), on if not any(off) else None)

    def stack_chain(self, st: State, clause: Clause) -> None:
        pool = None
        if clause.pool is not None:
            pool = [self.scene.get(n) for n in
                    resolve(clause.pool, self.scene, self.vocab, st.ctx, plural_ok=True)]
        names = []
        for p in clause.chain:
            got = resolve(p, self.scene, self.vocab, st.ctx,
                          pool=pool if p.head is None and p.name is None and p.pronoun is None
                          else None)
            if len(got) != 1:
                raise EntityReferenceError(
                    f"'{p.text}' in '{clause.text}' stands for {len(got)} objects "
                    f"({', '.join(got)}); a stack names one object per level",
                    phrase=p.text, candidates=tuple(got))
            names.append(got[0])
        if len(set(names)) != len(names):
            raise EntityReferenceError(
                f"'{clause.text}' names one object twice ({', '.join(names)}); a tower needs "
                "different objects", phrase=clause.text, candidates=tuple(names))
        for k in range(len(names) - 2, -1, -1):
            obj, base = names[k], names[k + 1]
            ent = self.scene.get(obj)
            if ent.role is not Role.MANIPULATED:
                raise EntityReferenceError(
                    f"'{clause.text}': {obj} ({ent.role.value}) cannot be stacked on something",
                    phrase=clause.text, candidates=(obj,))
            if st.held != obj:
                self.pick(st, obj)
            self.add(st, "stack", {"object": obj, "base": base},
                     f"stack {entity_words(obj)} on {entity_words(base)}")
            st.targets.append((len(st.drafts) - 1, obj, tuple(st.poses[base][:2])))
            self.rest(st, obj, st.poses[base][:2], base)
        st.ctx.note(names[:1])

    def sort(self, st: State, clause: Clause) -> None:
        cats = self.vocab.nouns.get(clause.sort_objects or "", ())
        objs = [e for e in self.scene.entities if e.role is Role.MANIPULATED
                and (e.label.category in cats or clause.sort_objects in ("object", "thing",
                                                                         "item"))]
        if clause.sort_containers and clause.sort_containers in self.vocab.nouns:
            ccats = self.vocab.nouns[clause.sort_containers]
            containers = [e for e in self.scene.entities if e.label.category in ccats]
        else:
            containers = [e for e in self.scene.entities
                          if e.role in (Role.SUPPORT, Role.GOAL_REGION)]
        if not objs:
            raise EntityReferenceError(
                f"'{clause.text}': the scene has no {clause.sort_objects}s to sort",
                phrase=clause.text)
        missing, done = [], []
        for e in objs:
            same = [c for c in containers if c.label.color and e.label.color
                    and c.label.color == e.label.color]
            if len(same) > 1:
                raise EntityReferenceError(
                    f"'{clause.text}': {e.name} has several {e.label.color} containers: "
                    f"{listing(same)}; say which one", phrase=clause.text,
                    candidates=tuple(c.name for c in same))
            if not same:
                missing.append(e)
                continue
            c = same[0]
            if st.held != e.name:
                self.pick(st, e.name)
            prep = "on" if c.label.category == "plate" else "in"
            words = (f"put {entity_words(e.name)} {prep} {entity_words(c.name)} (same colour, "
                     f"{e.label.color})")
            self.inside(c.name, (0.0, 0.0), words)
            self.add(st, "place", {"object": e.name, "reference": c.name}, words)
            st.targets.append((len(st.drafts) - 1, e.name, tuple(st.poses[c.name][:2])))
            self.rest(st, e.name, st.poses[c.name][:2], c.name)
            done.append(e.name)
        if missing and not clause.sort_partial:
            kinds = ", ".join(f"{c.name} ({c.label.color})" for c in containers)
            raise EntityReferenceError(
                f"'{clause.text}': no container has the colour of "
                + ", ".join(f"{e.name} ({e.label.color})" for e in missing)
                + f"; the containers are: {kinds}; add 'that have one' to sort only the others",
                phrase=clause.text, candidates=tuple(e.name for e in missing))
        st.ctx.note(done)


__all__ = ["DEFAULT_GAP", "Placer"]
