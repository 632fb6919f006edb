"""Pass 4b: clauses become subtasks with constraints; conditions are evaluated on planned
poses; "or" alternatives are expanded in stated order."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import quantities as q
from stepstl.planner.lexicon import listing, resolve
from stepstl.planner.rules.arranging import Arranger
from stepstl.planner.rules.state import State, annotate, entity_words
from stepstl.planner.rules.tree import Choice, Clause, Cond, Condition, Item, Once
from stepstl.skills.catalog import CONSTRAINT_KINDS
from stepstl.world.scene import Role

#: Constraint kinds the formalizer emits that a catalog may not define yet, with the skills they
#: go on until it does (the catalog decides once it defines them).
PENDING_KINDS: dict[str, tuple[str, ...]] = {
    "max_height": ("pick", "place", "stack", "push"),
    "min_lift": ("pick", "place", "stack"),
    "distance_band": ("place", "push"),
    "region": ("place", "push"),
}
#: Longest task when the platform does not say (seconds); ``Platform.max_episode_s`` wins.
DEFAULT_EPISODE_S = 600.0
_TIME_FIELDS = {"time_window": ("start", "end"), "deadline": ("by",), "not_before": ("after",),
                "hold_for": ("duration",)}


class Builder(Arranger):
    """Pass 4: grounds the parse tree in the scene, one path per choice of alternatives."""

    def nearest_first(self, choice: Choice, st: State) -> Choice:
        """ "A or B, whichever is closer": the alternatives by the distance from the object (or
        the gripper) to their reference, nearest first (stated order on a tie)."""
        keyed = []
        for k, alt in enumerate(choice.alternatives):
            c = alt[0] if alt and isinstance(alt[0], Clause) else None
            dist = math.inf
            if c is not None and c.relation is not None:
                ctx = st.ctx.copy()
                here = (st.poses[self.one(c.objects[0], st, ctx)] if c.objects
                        else self.scene.platform.home)
                ref = st.poses[self.one(c.relation.refs[0], st, ctx)]
                dist = math.dist(here[:2], ref[:2])
            keyed.append((dist, k))
        keyed.sort()
        return Choice(choice.text, [choice.alternatives[k] for _, k in keyed],
                      [choice.labels[k] for _, k in keyed])

    def accepts(self, skill: str, kind: str) -> bool:
        """Whether ``skill`` takes a ``kind`` constraint (catalog, else :data:`PENDING_KINDS`)."""
        if kind in CONSTRAINT_KINDS:
            return kind in self.catalog.get(skill).constraints
        return skill in PENDING_KINDS.get(kind, ())

    def episode_s(self) -> float:
        return float(getattr(self.scene.platform, "max_episode_s", DEFAULT_EPISODE_S))

    def check_times(self, c: dict[str, Any]) -> None:
        """Refuse times the platform cannot run and windows that leave no time.

        Raises:
            PlannerError: a time beyond the episode length, an empty or reversed window, a
                zero deadline.
        """
        limit = self.episode_s()
        text = c.get("text", c["kind"])
        for name in _TIME_FIELDS.get(c["kind"], ()):
            value = float(c[name])
            if not math.isfinite(value) or value > limit:
                raise PlannerError(
                    f"'{text}' asks for {value:g} s, beyond the platform's episode length "
                    f"({limit:g} s, the longest task it runs); give a time up to {limit:g} s")
        if c["kind"] == "time_window" and float(c["end"]) <= float(c["start"]):
            raise PlannerError(
                f"the time window '{text}' is empty: it ends at {float(c['end']):g} s, "
                f"{'where' if c['end'] == c['start'] else 'before'} it starts "
                f"({float(c['start']):g} s); give an end later than the start")
        if c["kind"] == "deadline" and float(c["by"]) <= 0:
            raise PlannerError(
                f"the deadline '{text}' leaves no time (the window is empty); give a positive "
                "time")

    def check_every_branch(self, steps: list[Any]) -> None:
        """:meth:`check_times` and :meth:`check_wait` on every clause of the parse, including
        the branches planning will drop (the 'otherwise' of a condition that holds, the
        alternatives after the chosen one): an absurd time is refused wherever it was written,
        not only where it ends up in the spec."""
        todo = list(steps)
        while todo:
            node = todo.pop()
            if isinstance(node, Clause):
                if node.kind == "wait" and node.value is not None:
                    self.check_wait(node.value, node.text)
                for item in node.items:
                    if item.kind in _TIME_FIELDS and all(f in item.values
                                                         for f in _TIME_FIELDS[item.kind]):
                        self.check_times({"kind": item.kind, "text": item.text, **item.values})
                    self.check_sizes(item)
            elif isinstance(node, Choice):
                for alt in node.alternatives:
                    todo.extend(alt)
            elif isinstance(node, Once):
                todo.extend([node.achieve] if node.achieve is not None else [])
                todo.extend(node.then)
            elif isinstance(node, Cond):
                todo.extend(node.then)
                todo.extend(node.otherwise)

    def check_sizes(self, item: Item) -> None:
        """Refuse a length longer than the workspace diagonal or a speed no arm reaches in a
        constraint phrase (the validator's plausibility limits, applied here to the branches
        that never reach the spec)."""
        from stepstl.spec.validate import plausible_limit

        speed = item.kind == "speed_limit"
        limit, unit, _ = plausible_limit("speed" if speed else "length", self.scene.platform)
        what = ("faster than any tabletop arm moves" if speed
                else "longer than the workspace diagonal")
        times = _TIME_FIELDS.get(item.kind, ())
        for name, value in item.values.items():
            values = value if isinstance(value, (list, tuple)) else [value]
            for v in values:
                if name in times or not isinstance(v, (int, float)):
                    continue
                if not math.isfinite(v) or abs(v) > limit:
                    raise PlannerError(
                        f"'{item.text}' asks for {v:g} {unit}, {what} ({limit:.3g} {unit}); "
                        "check the number and its unit")

    def check_wait(self, seconds: float, text: str) -> None:
        limit = self.episode_s()
        if not math.isfinite(seconds) or seconds > limit:
            raise PlannerError(
                f"'{text}' waits {seconds:g} s, beyond the platform's episode length "
                f"({limit:g} s); wait at most {limit:g} s")
        if seconds <= 0:
            raise PlannerError(
                f"'{text}' waits for no time; give a positive duration (e.g. 'wait 1 second') "
                "or leave the wait out")

    def keepout_problem(self, st: State, globals_: list[dict[str, Any]]) -> str | None:
        """The first place / push / stack target inside a keep-out zone it must respect, or None.

        A zone is the compiler's keep-out radius (:func:`stepstl.compiler.compile.keepout_radius`:
        the avoided entity's footprint, the larger of the gripper's and the carried object's,
        and the distance asked, 0 without one): a target closer than that to the entity's centre
        can never be reached while the constraint holds.
        """
        from stepstl.compiler.compile import keepout_radius

        for idx, obj, (x, y) in st.targets:
            d = st.drafts[idx]
            for c in list(globals_) + list(d["constraints"]):
                if c["kind"] != "avoid":
                    continue
                names: list[str] = []
                for nm in c.get("applies_to", []):
                    if nm in self.scene.names:
                        names.append(nm)
                    else:
                        names += [e.name for e in self.scene.entities if e.role.value == nm]
                for nm in names:
                    if nm == obj:
                        continue
                    ent = self.scene.get(nm)
                    px, py = st.poses[nm][:2] if nm in st.poses else ent.position[:2]
                    zone, _, _ = keepout_radius(nm, float(c.get("margin") or 0.0), self.scene,
                                                obj)
                    gap = math.dist((x, y), (px, py))
                    if gap < zone:
                        return (f"the goal of '{d['description']}' lies inside the keep-out "
                                f"zone of {nm} ('{c.get('text', 'avoid')}'): it is "
                                f"{gap:.3f} m from {nm}'s centre, the zone reaches "
                                f"{zone:.3f} m; drop the avoidance or choose another goal [goal_in_keepout]")
        return None

    def realize(self, clause: Clause, st: State) -> None:
        before = len(st.drafts)
        k = clause.kind
        if k == "mention":
            st.ctx.note([n for ph in clause.objects
                         for n in resolve(ph, self.scene, self.vocab, st.ctx, plural_ok=True)])
            return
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
            for obj in self.ordered(clause, self.objects(clause.objects, st), st):
                self.put(st, clause, obj, ctx)
        elif k == "carry_over":
            obj = self.objects(clause.objects, st)[0]
            target = self.one(clause.chain[0], st)
            if st.held != obj:
                self.pick(st, obj)
            self.add(st, "hover", {"target": target}, f"hold {entity_words(obj)} above "
                     f"{entity_words(target)}")
            st.over = target
        elif k == "release":
            self.release(clause, st)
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
            st.over = target
        elif k == "move_to":
            rel = clause.relation
            if rel.kind == "shift":
                self.tool_move(st, rel)
                return self._finish(clause, st, before)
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
            self.check_wait(clause.value, clause.text)
            self.add(st, "wait", {"duration": clause.value}, f"wait {q.seconds_text(clause.value)}")
        elif k == "home":
            self.add(st, "go_home", {}, "return to the home position")
        elif k == "handover":
            self.hand_over(st, clause)
        elif k == "row":
            self.row(st, clause)
        elif k == "swap":
            self.swap(st, clause)
        self._finish(clause, st, before)

    def _finish(self, clause: Clause, st: State, before: int) -> None:
        """Attach the clause's constraints to its new subtasks; track the tool point."""
        for d in st.drafts[before:]:
            if d["skill"] == "go_home":
                st.tool = tuple(self.scene.platform.home)
            elif d["skill"] == "move_to" and "point" in d["params"]:
                st.tool = tuple(d["params"]["point"])
            elif d["skill"] != "wait":
                st.tool = None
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
        self.check_times(c)
        targets = [new[-1]] if item.goal_only else new
        ok = [d for d in targets if self.accepts(d["skill"], item.kind)]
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
        if item.kind in ("avoid", "safe_height", "distance_band") and item.phrases:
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
        """Every complete build of ``steps`` from ``st``, alternatives in stated order.

        The steps still to do are a stack of (list, index) frames, so a long sequence is walked
        in a loop (no recursion, no list slicing per step); only an "or" branches.
        """
        yield from self._expand(((steps, 0),), st)

    def _expand(self, frames: tuple[tuple[list[Any], int], ...], st: State) -> Iterator[State]:
        st = st.copy()
        stack = list(frames)
        while stack:
            seq, k = stack[-1]
            if k >= len(seq):
                stack.pop()
                continue
            head = seq[k]
            stack[-1] = (seq, k + 1)
            if isinstance(head, Clause):
                self.realize(head, st)
            elif isinstance(head, Once):
                truth, why = self.holds(head.condition, st)
                stack.append((head.then, 0))
                if not truth:
                    if head.achieve is None:
                        raise PlannerError(
                            f"'once {head.condition.text}' never becomes true with this plan "
                            f"({why}); say what to do to make it true, or use 'if'")
                    stack.append(([head.achieve], 0))
            elif isinstance(head, Choice):
                rejected: list[str] = []
                if head.nearest:
                    head = self.nearest_first(head, st)
                n = len(head.alternatives)
                for j, alt in enumerate(head.alternatives):
                    note = (f"'{head.labels[j]}' chosen, alternative {j + 1} of {n} in "
                            f"'{head.text}'")
                    if rejected:
                        note += "; rejected " + "; ".join(rejected)
                    yield from self._expand(tuple(stack) + ((annotate(alt, note), 0),), st)
                    rejected.append(f"'{head.labels[j]}' ({self.rejection})")
                return
            else:
                cond = head.condition
                truth, why = self.holds(cond, st)
                run = truth != cond.unless
                branch = head.then if run else head.otherwise
                word = "unless" if cond.unless else "if"
                fact = f"'{cond.text}' is {'true' if truth else 'false'} ({why})"
                if run:
                    note = f"done because {fact}"
                elif branch:
                    note = f"the 'otherwise' branch, because {fact}"
                else:
                    st.skipped.append(f"{fact}, so the clause under '{word}' is skipped")
                if branch:
                    stack.append((annotate(branch, note), 0))
        yield st


def _negate(item: Item, clause: Clause, instruction: str) -> Item:
    """'don't ... before 3 s' / 'don't ... until 3 s': a deadline phrase becomes an earliest time."""
    if item.kind == "deadline" and item.text.split()[0].lower() in ("before", "until", "by"):
        return Item("not_before", {"after": item.values["by"]}, (), item.text)
    return item



__all__ = ["Builder"]
