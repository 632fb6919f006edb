"""The planner: the four passes put together, scoping of constraint markers, and the choice
among "or" alternatives by consistency."""

from __future__ import annotations

import difflib
import logging
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner.base import PlanRequest
from stepstl.planner.lexicon import Context, Vocabulary, listing
from stepstl.planner.rules.grounding import Builder
from stepstl.planner.rules.phrases import Extractor
from stepstl.planner.rules.sequence import Parser
from stepstl.planner.rules.state import State
from stepstl.planner.rules.timeline import check_timeline
from stepstl.planner.rules.tokens import drop_fillers, merge_compounds, tokenize
from stepstl.planner.rules.tree import Choice, Cond, Item, Once
from stepstl.planner.rules.words import KNOWN_VERBS, STRUCTURE
from stepstl.skills.catalog import CONSTRAINT_KINDS
from stepstl.spec import validate
from stepstl.spec.schema import TaskSpec

log = logging.getLogger(__name__)

#: What the formalizer understands, for error messages.
UNDERSTOOD = (
    "verbs: put, place, move, bring, set, drop, lay, carry, take, get, leave, stand, lower, "
    "shift, transfer, relocate, deposit, pick up, grab, grasp, lift, stack, push, slide, hover, "
    "keep/hold X above Y then release it, wait, go home, go to, move the gripper to, move the "
    "gripper N cm up/down/left/forward, hand me / hand over X, swap A and B, arrange X in a row, "
    "sort, build a tower, hold it there; subject first: 'the cube should end up in the tray', 'I'd like "
    "the cube moved to the tray'; relations: left of, right of, in front of, behind, closer to "
    "you than, further away than, to the robot's left of, on the far/near side of, the mug's "
    "far side, N cm left and M cm behind, above, on, onto, in, into, next to, beside, between "
    "... and ...; references: names (pink_mug), colours, sizes, 'the three cubes', 'all cubes "
    "but the blue one', 'the cube closest to the plate', 'the leftmost cube'; constraints: "
    "avoid, stay away from, keep clear of, don't touch, with a N cm margin, keeping N cm above, "
    "with N cm clearance, slowly, at most N cm/s, never higher than N cm, lift it at least N cm, "
    "no closer than N cm to X, no farther than N cm from X, with x between A and B m, within A "
    "to B s, at t=N, within / by / before N s, no sooner than / not before / after N s, for N s; logic: "
    "and, then, or, whichever is closer, one by one (largest first), once ..., before doing "
    "..., if ... otherwise / else ..., unless"
)


class RuleBasedPlanner:
    """The offline formalizer (see the module docstring): deterministic, no network.

    Args:
        name: the planner's name (``make_planner("rules")``).
        max_alternatives: most complete plans tried when "or" offers alternatives.
    """

    def __init__(self, name: str = "rules", *, max_alternatives: int = 64) -> None:
        self.name = name
        self.max_alternatives = max_alternatives

    def plan(self, request: PlanRequest) -> TaskSpec:
        """Formalize ``request.instruction`` (or repair after a recall with feedback).

        Raises:
            FormalizationError: words that map to nothing (quoted in the message and listed in
                ``unmapped``).
            EntityReferenceError: a reference that matches no entity, or several.
            PlannerError: conditions leave nothing to do, no alternative is consistent, or the
                spec fails validation (a bug).
        """
        if request.recall is not None and request.recall.feedback is not None:
            from stepstl.planner.repair import repair

            return repair(request)
        return formalize(request, max_alternatives=self.max_alternatives)


def formalize(request: PlanRequest, *, max_alternatives: int = 64) -> TaskSpec:
    """The task spec of ``request.instruction`` in ``request.scene`` (see :class:`RuleBasedPlanner`)."""
    spec = _formalize(request, max_alternatives, draft_only=False)
    if not isinstance(spec, TaskSpec):  # pragma: no cover - _formalize returns a spec here
        raise PlannerError("the rule-based planner returned no spec (a bug)")
    return spec


def draft(request: PlanRequest, *, max_alternatives: int = 64) -> dict[str, Any]:
    """The parse result of ``request.instruction``: the spec as JSON, before validation.

    Every grounding check runs (entities, workspace, keep-outs, time limits); only the catalog's
    validation is left out when the spec uses a constraint kind the catalog does not define
    (see :data:`~stepstl.planner.rules.grounding.PENDING_KINDS`). Otherwise it is
    ``formalize(request).model_dump(mode="json")``.
    """
    got = _formalize(request, max_alternatives, draft_only=True)
    return got.model_dump(mode="json") if isinstance(got, TaskSpec) else got


#: Verbs of robot-learning datasets for fixtures this platform has no skill for ("open the
#: drawer", "turn on the lamp"): when their object is not in the scene either, the refusal is
#: for the missing entity (the reason a user can act on first), not for the verb.
_FIXTURE_VERBS = ("turn on", "turn off", "switch on", "switch off", "open", "close", "shut",
                  "pull", "press", "wipe", "flip")


#: The robot's own parts: "open the gripper" names no missing entity (the verb is unmapped).
_ROBOT_PARTS = frozenset({"gripper", "grippers", "claw", "claws", "fingers", "jaws", "jaw",
                          "hand", "effector", "tool"})


def _missing_fixture(unmapped: list[tuple[str, str]], vocab: Vocabulary, scene_list: str,
                     text: str) -> None:
    """Raise :class:`EntityReferenceError` when an unmapped span is "<fixture verb> the <noun>"
    and no entity of the scene is called that noun (see :data:`_FIXTURE_VERBS`)."""
    heads: set[str] = set()
    for noun in vocab.nouns:
        heads |= {noun, noun + "s", noun + "es"}
    for span, _why in unmapped:
        words = span.lower().split()
        verb = next((v for v in _FIXTURE_VERBS if words[:len(v.split())] == v.split()), None)
        if verb is None:
            continue
        rest = words[len(verb.split()):]
        if rest[:1] in (["the"], ["a"], ["an"]):
            rest = rest[1:]
        if len(rest) == 1 and rest[0].isalpha() and rest[0] not in heads \
                and rest[0] not in STRUCTURE and rest[0] not in _ROBOT_PARTS:
            raise EntityReferenceError(
                f"'{rest[0]}' in '{span}' names nothing in the scene (no entity is called a "
                f"'{rest[0]}'); the scene has: {scene_list}", phrase=rest[0])


def _formalize(request: PlanRequest, max_alternatives: int, *,
               draft_only: bool) -> TaskSpec | dict[str, Any]:
    text = request.instruction
    scene = request.scene
    vocab = Vocabulary.of(scene)
    toks = merge_compounds(drop_fillers(tokenize(text)), vocab.compounds)
    ex = Extractor(toks, text, vocab)
    ex.run()
    parser = Parser(text, toks, ex.used, ex.items, vocab, listing(scene.entities))
    steps = parser.sequence()
    if parser.unmapped:
        _missing_fixture(parser.unmapped, vocab, listing(scene.entities), text)
        raise FormalizationError(
            "could not map " + ", ".join(f"'{u}'" + (f" ({why})" if why else _nearest(u))
                                         for u, why in parser.unmapped)
            + f" in {text!r}. I understand {UNDERSTOOD}",
            instruction=text, unmapped=tuple(u for u, _ in parser.unmapped))
    if not parser.clauses:
        raise FormalizationError(
            f"no action found in {text!r}; I understand {UNDERSTOOD}", instruction=text,
            unmapped=(text,))
    globals_ = _scope(parser)
    builder = Builder(request, vocab)
    start = State([], None, {e.name: e.position for e in scene.entities}, Context(),
                  tool=tuple(scene.platform.home))
    gl = [builder.constraint(item, start.copy()) for item in globals_]
    for c in gl:
        builder.check_times(c)
    builder.check_every_branch(steps)
    has_choice = _has_choice(steps)
    tried: list[str] = []
    for n, st in enumerate(builder.expand(steps, start)):
        if n >= max_alternatives:
            break
        if not st.drafts:
            raise PlannerError(
                f"nothing to do for {text!r}: " + "; ".join(st.skipped)
                + ". Change the instruction or the scene")
        for item in globals_:
            if not any(builder.accepts(d["skill"], item.kind) for d in st.drafts):
                raise FormalizationError(
                    f"'{item.text}' cannot apply to any step of {text!r}: no skill used there "
                    f"({', '.join(sorted({d['skill'] for d in st.drafts}))}) takes a {item.kind} "
                    "constraint", instruction=text, unmapped=(item.text,))
        check_timeline(st.drafts, builder.episode_s())
        keepout = builder.keepout_problem(st, gl)
        if keepout is not None:
            if not has_choice:
                raise PlannerError(f"{text!r} cannot be planned: {keepout}")
            builder.rejection = keepout
            tried.append(keepout)
            continue
        body = _spec_dict(text, st, gl)
        pending = sorted(_kinds(body) - set(CONSTRAINT_KINDS))
        if pending:
            if draft_only:
                return body
            raise FormalizationError(
                f"{text!r} needs the constraint kind(s) {', '.join(pending)}, which this "
                "catalog does not define; say it without them (or update stepstl)",
                instruction=text, unmapped=tuple(
                    c["text"] for c in _all_constraints(body) if c["kind"] in pending))
        spec = TaskSpec.model_validate(body)
        issues = validate(spec, request.catalog, scene)
        if issues:
            raise PlannerError(
                f"{text!r} cannot be planned in this scene:\n"
                + "\n".join(str(i) for i in issues))
        if not has_choice:
            return spec
        problem = _consistency(spec, request)
        if problem is None:
            log.debug("alternative %d of %r is consistent", n + 1, text)
            return spec
        log.debug("alternative %d of %r rejected: %s", n + 1, text, problem)
        builder.rejection = problem
        tried.append(problem)
    raise PlannerError(
        f"no alternative of {text!r} gives a consistent plan: " + "; ".join(tried)
        + ". Relax the constraints or offer another alternative")


#: Words a suggestion may offer for an unmapped one (verbs and the relation/constraint words).
_SUGGEST = sorted(set(KNOWN_VERBS) | {
    "avoid", "slowly", "within", "between", "behind", "left", "right", "front", "above",
    "onto", "into", "next", "beside", "hover", "home", "wait", "stack", "sort", "tower",
    "clearance", "margin", "before", "after", "once", "whichever", "except"})


def _nearest(words: str) -> str:
    """ " (did you mean 'place'?)" for a misspelt word, else ""."""
    first = words.split()[0].lower() if words.split() else ""
    got = difflib.get_close_matches(first, _SUGGEST, n=1, cutoff=0.75)
    return f" (did you mean '{got[0]}'?)" if got and got[0] != first else ""


def _all_constraints(body: dict[str, Any]) -> list[dict[str, Any]]:
    out = list(body["constraints"])
    for sub in body["subtasks"]:
        out += sub["constraints"]
    return out


def _kinds(body: dict[str, Any]) -> set[str]:
    return {c["kind"] for c in _all_constraints(body)}


def _consistency(spec: TaskSpec, request: PlanRequest) -> str | None:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import SpecError

    try:
        plan = compile_plan(spec, request.catalog, request.scene)
    except SpecError as exc:
        return str(exc).splitlines()[0]
    issues = check_consistency(plan, request.scene)
    if not issues:
        return None
    return f"{issues[0].code}: {issues[0].message}"



def _has_choice(steps: list[Any]) -> bool:
    for s in steps:
        if isinstance(s, Choice):
            return True
        if isinstance(s, Cond) and (_has_choice(s.then) or _has_choice(s.otherwise)):
            return True
        if isinstance(s, Once) and _has_choice(s.then):
            return True
    return False


def _spec_dict(text: str, st: State, globals_: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "instruction": text,
        "subtasks": [dict(d) for d in st.drafts],
        "constraints": [dict(g) for g in globals_],
    }


#: Words after which a constraint phrase that directly precedes a clause opens that clause.
_BETWEEN = frozenset({"then", ",", "and", "next", "finally", "afterwards", "lastly", ";",
                      "subsequently", "after that", "that"})


def _scope(parser: Parser) -> list[Item]:
    """Attach each constraint marker to a clause or to the spec (module docstring, Scope)."""
    clauses = sorted(parser.clauses, key=lambda c: (c.start, c.end))
    globals_: list[Item] = []
    single = len({(c.start, c.end) for c in clauses}) == 1
    first_start = min(c.start for c in clauses)
    last_end = max(c.end for c in clauses)
    for j, item in parser.markers:
        owners = [c for c in clauses if c.start < j <= c.end]
        leading = not owners and j <= first_start
        trailing = not owners and j > last_end
        if not item.goal_only and (item.forced_global or single or leading or trailing):
            globals_.append(item)
            continue
        k = j + 1 if j < len(parser.w) and parser.w[j] == "," else j
        nxt = [c for c in clauses if c.start == k]
        first = item.text.split()[0].lower() if item.text.split() else ""
        if nxt and ((not owners and not leading and j > 0 and parser.w[j - 1] in _BETWEEN)
                    or (owners and all(c.end == j for c in owners) and first in ("and", "then"))):
            # "..., then within 8 s put the blue cube ...", "... and slowly put ...": the
            # phrase opens the next clause
            owners = nxt
        elif not owners:
            if leading:
                goal = [c for c in clauses if c.kind != "pick"] or clauses
                span = (goal[0].start, goal[0].end)
            else:
                span = max(((c.start, c.end) for c in clauses if c.end < j), default=(
                    clauses[0].start, clauses[0].end), key=lambda s: s[1])
            owners = [c for c in clauses if (c.start, c.end) == span]
        else:
            inner = max(c.start for c in owners)
            owners = [c for c in owners if c.start == inner]
        for c in owners:
            c.items.append(item)
    return globals_


__all__ = ["UNDERSTOOD", "RuleBasedPlanner", "draft", "formalize"]
