"""Pass 4b: clauses become subtasks with constraints; conditions are evaluated on planned
poses; "or" alternatives are expanded in stated order."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError
from stepstl.planner import quantities as q
from stepstl.planner.lexicon import listing, resolve
from stepstl.planner.rules.placing import Placer
from stepstl.planner.rules.state import State, annotate, entity_words
from stepstl.planner.rules.tree import Choice, Clause, Condition, Item
from stepstl.world.scene import Role


class Builder(Placer):
    """Pass 4: grounds the parse tree in the scene, one path per choice of alternatives."""

    def realize(self, clause: Clause, st: State) -> None:
        before = len(st.drafts)
        k = clause.kind
        if k == "pick":
            names = self.objects(clause.objects, st)
            if len(names) > 1:
                raise FormalizationError(
                    f"'{clause.text}' picks up {len(names)} objects at once; the gripper holds "
                    "one: say where each goes (e.g. 'put them in the tray')",
                    instruction=self.request.instruction, unmapped=(clause.text,))
            self.pick(st, names[0])
        elif k in ("place", "push"):
            ctx = st.ctx.copy()
            for obj in self.objects(clause.objects, st):
                self.put(st, clause, obj, ctx)
        elif k == "stack":
            self.stack_chain(st, clause)
        elif k == "sort":
            self.sort(st, clause)
        elif k == "hover":
            target = self.one(clause.objects[0], st)
            st.ctx.note([target])
            params: dict[str, Any] = {"target": target}
            words = "above"
            if clause.value is not None:
                params["height"] = clause.value
                words = f"{q.metres_text(clause.value)} above"
            self.add(st, "hover", params, f"hover {words} {entity_words(target)}")
        elif k == "move_to":
            rel = clause.relation
            if rel.kind in ("to", "on", "in"):
                target = self.one(rel.refs[0], st)
                self.add(st, "move_to", {"target": target}, f"move the gripper to {entity_words(target)}")
            else:
                off, target, words = self.offset(rel, st, None)
                self.inside(target, off, f"move the gripper {words}")
                self.add(st, "move_to", {"target": target, "offset": off},
                         f"move the gripper {words}")
            st.ctx.note([target])
        elif k == "wait":
            self.add(st, "wait", {"duration": clause.value}, f"wait {q.seconds_text(clause.value)}")
        elif k == "home":
            self.add(st, "go_home", {}, "return to the home position")
        new = st.drafts[before:]
        items = clause.items
        if clause.negated:
            items = [_negate(item, clause, self.request.instruction) for item in items]
            if not any(i.kind == "not_before" for i in items):
                raise FormalizationError(
                    f"cannot map the 'not' in '{clause.text}': a negated action is understood "
                    "only with a time ('don't put it down before 3 s'); use 'avoid' for places",
                    instruction=self.request.instruction, unmapped=(clause.text.split()[0],))
        if not new:
            raise FormalizationError(
                f"'{clause.text}' leaves nothing to do", instruction=self.request.instruction,
                unmapped=(clause.text,))
        for item in items:
            self.attach(item, new, st)
        if clause.notes:
            for d in new:
                d["description"] += " (" + "; ".join(clause.notes) + ")"

    def attach(self, item: Item, new: list[dict[str, Any]], st: State) -> None:
        c = self.constraint(item, st)
        targets = [new[-1]] if item.timing else new
        ok = [d for d in targets if item.kind in self.catalog.get(d["skill"]).constraints]
        if not ok:
            raise FormalizationError(
                f"'{item.text}' cannot apply to '{new[-1]['description']}': skill "
                f"{new[-1]['skill']!r} does not take a {item.kind} constraint",
                instruction=self.request.instruction, unmapped=(item.text,))
        for d in ok:
            clash = [x for x in d["constraints"] if x["kind"] == item.kind and item.kind in (
                "time_window", "deadline", "not_before", "hold_for")]
            if clash:
                raise FormalizationError(
                    f"'{clash[0]['text']}' and '{item.text}' both set the {item.kind} of "
                    f"'{d['description']}'; say it once",
                    instruction=self.request.instruction, unmapped=(item.text,))
            d["constraints"].append(dict(c))

    def constraint(self, item: Item, st: State) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": item.kind, **item.values, "text": item.text}
        if item.kind in ("avoid", "safe_height") and item.phrases:
            names: list[str] = []
            for ph in item.phrases:
                if ph.head == "obstacle" and ph.colors == () and ph.size is None:
                    if not self.scene.with_role(Role.OBSTACLE):
                        raise EntityReferenceError(
                            f"'{ph.text}': the scene has no obstacles; name what to avoid: "
                            f"{listing(self.scene.entities)}", phrase=ph.text)
                    names.append("obstacle")
                    continue
                for nm in resolve(ph, self.scene, self.vocab, st.ctx, plural_ok=True):
                    if nm not in names:
                        names.append(nm)
            out["applies_to"] = names
        return out

    # --- conditions -----------------------------------------------------------------------
    def holds(self, cond: Condition, st: State) -> tuple[bool, str]:
        """Evaluate ``cond`` on the planned poses (the scene as the earlier subtasks leave it).

        Tests (table plane = x, y; an object in the gripper rests on nothing):

        * ``A on/in B``: A's centre lies inside B's footprint circle and A's bottom is no lower
          than B's bottom minus 5 mm;
        * ``B empty``: no manipulated object is on/in B;
        * ``A left of / right of B``: A's x is below / above B's x by at least the distance
          given (0 without one); ``in front of`` / ``behind``: the same on y;
        * ``A within d of B``: the centres are at most d apart;
        * ``A near B``: the footprint circles are at most 5 cm apart.
        """
        a = self.one(cond.subject, st)
        st.ctx.note([a])
        if cond.kind == "empty":
            inside = [e.name for e in self.scene.entities if e.role is Role.MANIPULATED
                      and e.name != a and self._on(e.name, a, st)]
            ok = not inside
            why = f"{a} holds {', '.join(inside)}" if inside else f"nothing rests on/in {a}"
        else:
            b = self.one(cond.ref, st)
            if a == b:
                raise EntityReferenceError(
                    f"'{cond.text}' compares {a} with itself; name two different entities",
                    phrase=cond.ref.text, candidates=(a,))
            pa, pb = st.poses[a], st.poses[b]
            dist = math.dist(pa[:2], pb[:2])
            if cond.kind == "on":
                ok = self._on(a, b, st)
                why = (f"{a}'s centre is {dist:.3f} m from {b}'s (footprint radius "
                       f"{self.scene.get(b).geometry.radius:.3f} m)"
                       + (f"; {a} is in the gripper" if st.held == a else ""))
            elif cond.kind in ("left", "right", "front", "behind"):
                axis = 0 if cond.kind in ("left", "right") else 1
                sign = -1.0 if cond.kind in ("left", "front") else 1.0
                gap = sign * (pa[axis] - pb[axis])
                ok = gap >= (cond.distance or 0.0) and (cond.distance is not None or gap > 0)
                why = f"{a} is {gap:+.3f} m {cond.kind} of {b} along {'xy'[axis]}"
            elif cond.kind == "within":
                ok = dist <= cond.distance
                why = f"{a} is {dist:.3f} m from {b}"
            else:  # near
                gap = dist - self.scene.get(a).geometry.radius - self.scene.get(b).geometry.radius
                ok = gap <= 0.05
                why = f"{a} and {b} are {max(gap, 0.0):.3f} m apart"
        return (not ok if cond.negated else ok), why

    def _on(self, a: str, b: str, st: State) -> bool:
        if st.held == a:
            return False
        pa, pb = st.poses[a], st.poses[b]
        ea, eb = self.scene.get(a), self.scene.get(b)
        bottom_a = pa[2] - 0.5 * ea.geometry.height
        bottom_b = pb[2] - 0.5 * eb.geometry.height
        return math.dist(pa[:2], pb[:2]) <= eb.geometry.radius and bottom_a >= bottom_b - 0.005

    # --- paths ------------------------------------------------------------------------------
    def expand(self, steps: list[Any], st: State) -> Iterator[State]:
        """Every complete build of ``steps`` from ``st``, alternatives in stated order."""
        if not steps:
            yield st
            return
        head, rest = steps[0], steps[1:]
        if isinstance(head, Clause):
            st2 = st.copy()
            self.realize(head, st2)
            yield from self.expand(rest, st2)
        elif isinstance(head, Choice):
            rejected: list[str] = []
            n = len(head.alternatives)
            for k, alt in enumerate(head.alternatives):
                note = f"'{head.labels[k]}' chosen, alternative {k + 1} of {n} in '{head.text}'"
                if rejected:
                    note += "; rejected " + "; ".join(rejected)
                yield from self.expand(annotate(alt, note) + rest, st)
                rejected.append(f"'{head.labels[k]}' ({self.rejection})")
        else:
            st2 = st.copy()
            cond = head.condition
            truth, why = self.holds(cond, st2)
            run = truth != cond.unless
            branch = head.then if run else head.otherwise
            word = "unless" if cond.unless else "if"
            fact = f"'{cond.text}' is {'true' if truth else 'false'} ({why})"
            if run:
                note = f"done because {fact}"
            elif branch:
                note = f"the 'otherwise' branch, because {fact}"
            else:
                st2.skipped.append(f"{fact}, so the clause under '{word}' is skipped")
            steps_now = (annotate(branch, note) if branch else []) + rest
            yield from self.expand(steps_now, st2)

def _negate(item: Item, clause: Clause, instruction: str) -> Item:
    """'don't ... before 3 s' / 'don't ... until 3 s': a deadline phrase becomes an earliest time."""
    if item.kind == "deadline" and item.text.split()[0].lower() in ("before", "until", "by"):
        return Item("not_before", {"after": item.values["by"]}, (), item.text)
    return item



__all__ = ["Builder"]
