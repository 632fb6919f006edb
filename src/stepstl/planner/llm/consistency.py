"""The optional LLM consistency check: does each compiled clause say what its words say?

The seed runs it after the deterministic compiler "to flag obvious logical issues in the
generated formulas, such as contradictory constraints or mismatches between the language
description and compiled task structure". :func:`llm_consistency_check` returns a
:data:`~stepstl.compiler.ConsistencyCheck` for ``check_consistency(..., extra_checks=[...])``.
It reports problems as issues; it never changes the plan.
"""

from __future__ import annotations

from typing import Any

from stepstl.compiler.consistency import ConsistencyCheck
from stepstl.compiler.plan import Plan
from stepstl.errors import LLMError, PlannerError
from stepstl.planner.llm.client import LLMConfig
from stepstl.planner.llm.planner import LLMPlanner
from stepstl.planner.llm.prompt import parse_json_reply, render, response_format
from stepstl.spec.issues import Issue, shown
from stepstl.world.scene import COORDINATES, Scene

CODE = "llm_consistency"

#: JSON Schema of the reviewer's reply.
REVIEW_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "issues": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "subtask": {"type": "integer", "minimum": 0},
                    "message": {"type": "string"},
                    "hint": {"type": "string"},
                },
                "required": ["subtask", "message"],
                "additionalProperties": False,
            },
        },
    },
    "required": ["issues"],
    "additionalProperties": False,
}


def llm_consistency_check(planner_or_config: LLMPlanner | LLMConfig | None = None,
                          **options: Any) -> ConsistencyCheck:
    """A consistency check that asks the model to compare each clause's words with its formula.

    Args:
        planner_or_config: an :class:`LLMPlanner` (its endpoint, cache and client are reused)
            or an :class:`LLMConfig` (a planner is built from it).
        **options: passed to :class:`LLMPlanner` when a config (or None) is given, e.g.
            ``cache=``, ``client=``, ``model=``.

    Returns:
        ``check(plan, scene) -> list[Issue]`` with code ``llm_consistency``; paths point at the
        flagged subtask (``$`` when the reply names no valid subtask).

    Raises:
        LLMError: (when the check runs) the endpoint failed, or no reply was valid JSON of the
            form ``{"issues": [...]}`` within ``max_rounds`` rounds.
    """
    if isinstance(planner_or_config, LLMPlanner):
        if options:
            raise LLMError("pass options to the LLMPlanner, not to llm_consistency_check, "
                           "when a planner is given")
        planner = planner_or_config
    else:
        planner = LLMPlanner(planner_or_config, **options)

    def check(plan: Plan, scene: Scene) -> list[Issue]:
        return review(planner, plan, scene)

    check.__name__ = "llm_consistency"
    check.__qualname__ = "llm_consistency"
    return check


def review_messages(plan: Plan, scene: Scene) -> list[dict[str, Any]]:
    """The reviewer's messages for ``plan``."""
    return [
        {"role": "system", "content": render("consistency_system", coordinates=COORDINATES)},
        {"role": "user", "content": render("consistency_user", instruction=plan.instruction,
                                           plan=plan.text() + "\n\nScene:\n" + scene.summary())},
    ]


def review(planner: LLMPlanner, plan: Plan, scene: Scene) -> list[Issue]:
    """Ask ``planner``'s model to review ``plan``; its findings as issues."""
    n = len(plan.subtasks)

    def check(reply: str) -> tuple[list[Issue] | None, list[Issue]]:
        value, problem = parse_json_reply(reply)
        if problem is not None:
            return None, [problem]
        items = value.get("issues") if isinstance(value, dict) else None
        if not isinstance(items, list):
            return None, [Issue("$", "schema", "the reply must be an object with an 'issues' list",
                                '{"issues": [{"subtask": 0, "message": "...", "hint": "..."}]}',
                                shown(value)[:200], "return {\"issues\": []} if nothing is wrong")]
        bad = [i for i, it in enumerate(items)
               if not isinstance(it, dict) or not isinstance(it.get("message"), str)]
        if bad:
            return None, [Issue(f"$.issues[{i}]", "schema", "each issue needs a 'message' string",
                                '{"subtask": <index>, "message": "...", "hint": "..."}',
                                shown(items[i])[:200], "give every issue a message")
                          for i in bad]
        found = []
        for it in items:
            sub = it.get("subtask")
            valid = isinstance(sub, int) and not isinstance(sub, bool) and 0 <= sub < n
            path = plan.subtasks[sub].source if valid else "$"
            where = (f"subtask {sub} ({plan.subtasks[sub].skill}): " if valid else "")
            found.append(Issue(
                path, CODE, where + it["message"].strip(),
                "clauses whose formulas say what their words say",
                plan.subtasks[sub].description if valid else shown(sub),
                str(it.get("hint") or "check the subtask's parameters and constraints against "
                    "the instruction"),
            ))
        return found, []

    try:
        found, _ = planner.converse(review_messages(plan, scene),
                                    response_format(planner.config.structured, REVIEW_SCHEMA,
                                                    name="consistency_review"),
                                    check, what="consistency review")
    except LLMError:
        raise
    except PlannerError as exc:  # no valid review in max_rounds rounds
        raise LLMError(f"the LLM consistency check failed: {exc}") from None
    return found
