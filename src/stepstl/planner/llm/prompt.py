"""The planner's prompt, assembled from the template files in ``prompts/`` (package data).

The system (developer) message holds the coordinate convention, the flattened skill catalog
(``catalog.describe()``), the ruleset and a worked example; the user message holds the
instruction, the scene (entity names, roles, poses: ``scene.summary()``), the camera image as an
``image_url`` part and, after a recall, the recall context. Templates use ``string.Template``
placeholders (``$name``), so JSON braces in them need no escaping.
"""

from __future__ import annotations

import base64
import io
import json
import re
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import resources
from string import Template
from typing import Any

from stepstl.errors import LLMError, require_package
from stepstl.skills import Catalog
from stepstl.spec import Issue, format_issues, task_spec_json_schema
from stepstl.world.scene import COORDINATES, ROLES, Scene

_EXAMPLE = {
    "instruction": "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug, "
                   "avoiding the stove.",
    "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick up the red cube"},
        {"skill": "place",
         "params": {"object": "red_cube", "reference": "pink_mug", "offset": ["-8 cm", 0, 0]},
         "constraints": [{"kind": "time_window", "start": 5, "end": 8,
                          "text": "within 5 to 8 seconds"}],
         "description": "put the red cube 8 cm left of the pink mug"},
    ],
    "constraints": [{"kind": "avoid", "applies_to": ["stove"], "text": "avoiding the stove"}],
}


@cache
def template(name: str) -> Template:
    """The prompt template ``prompts/<name>.md``."""
    try:
        text = resources.files("stepstl.planner.llm").joinpath(f"prompts/{name}.md").read_text(
            encoding="utf-8"
        )
    except FileNotFoundError:
        raise LLMError(
            f"prompt template prompts/{name}.md is missing from the stepstl package; reinstall "
            "stepstl (the templates ship as package data)"
        ) from None
    return Template(text)


def render(name: str, **values: Any) -> str:
    """Fill template ``name``; every placeholder must be given."""
    try:
        return template(name).substitute(**values).strip() + "\n"
    except KeyError as exc:
        raise LLMError(f"prompt template {name}.md needs a value for ${exc.args[0]}") from None


def applies_to_values(scene: Scene) -> list[str]:
    """What ``applies_to`` may name: the typed roles, then the scene's entity names."""
    return list(ROLES) + [n for n in scene.names if n not in ROLES]


def spec_schema(catalog: Catalog, scene: Scene) -> dict[str, Any]:
    """The task-spec JSON Schema restricted to this catalog's skills and this scene."""
    return task_spec_json_schema(skills=list(catalog.names), applies_to=applies_to_values(scene))


def response_format(structured: str, schema: Mapping[str, Any], name: str = "task_spec"
                    ) -> dict[str, Any] | None:
    """The ``response_format`` request field for a structured-output mode."""
    if structured == "json_schema":
        return {"type": "json_schema",
                "json_schema": {"name": name, "schema": dict(schema), "strict": False}}
    if structured == "json_object":
        return {"type": "json_object"}
    return None


def system_prompt(catalog: Catalog, scene: Scene, *, structured: str) -> str:
    """The developer message: convention, catalog, ruleset, example (and the schema when the
    server does not enforce it)."""
    schema_section = ""
    if structured != "json_schema":
        schema_section = "\n" + render(
            "schema", schema=json.dumps(spec_schema(catalog, scene), separators=(",", ":"))
        )
    return render(
        "system", coordinates=COORDINATES, catalog=catalog.describe(), roles=", ".join(ROLES),
        schema_section=schema_section, example=json.dumps(_EXAMPLE, indent=1),
    )


def user_prompt(instruction: str, scene: Scene, *, has_image: bool) -> str:
    """The user payload's text: instruction verbatim and the scene."""
    note = ("\nThe attached image shows the scene from the robot's camera; the entity list above "
            "is authoritative for names and positions.\n" if has_image else "")
    return render("user", instruction=instruction, scene=scene.summary(), image_note=note)


# --- recall ---------------------------------------------------------------------------------


def feedback_text(feedback: Any) -> str:
    """Structured feedback as JSON (the bulky scene replaced by its summary), else its text."""
    if feedback is None:
        return "(none: the previous answer is asked again because it failed validation)"
    to_dict = getattr(feedback, "to_dict", None)
    if callable(to_dict):
        data = dict(to_dict())
        scene = getattr(feedback, "scene", None)
        data.pop("scene", None)
        parts = []
        text = getattr(feedback, "text", None)
        if callable(text):
            parts.append(text())
        parts.append(json.dumps(data, indent=1, default=str))
        if isinstance(scene, Scene):
            parts.append("Scene at that step:\n" + scene.summary())
        return "\n\n".join(parts)
    text = getattr(feedback, "text", None)
    return text() if callable(text) else str(feedback)


def history_text(history: Sequence[Mapping[str, Any]]) -> str:
    """The recall history (the loop's last L records) summarized: per-clause robustness over
    time, sampled; where it began to fall; the least margins; the events
    (:func:`stepstl.planner.history.summarize`)."""
    from stepstl.planner.history import summarize

    return summarize(history).text()


def recall_prompt(recall: Any) -> str:
    """The recall section of the user message (``recall`` is a ``RecallContext``)."""
    if recall.completed < len(recall.previous.subtasks):
        remaining = recall.remaining().to_json()
    else:
        remaining = "(none: every subtask of the previous specification completed)"
    formulas = "\n".join(f"{i}: {f}" for i, f in enumerate(recall.formulas)) or "(none given)"
    text = render(
        "recall", completed=recall.completed, attempt=recall.attempt,
        remaining=remaining, formulas=formulas,
        feedback=feedback_text(recall.feedback), history=history_text(recall.history),
    )
    if recall.issues:
        text += "\nThe previous answer also had these issues:\n" + format_issues(recall.issues) + "\n"
    return text


def repair_prompt(issues: Sequence[Issue], *, round: int, max_rounds: int) -> str:
    """The user message that sends a failing reply's issues back."""
    return render("repair", issues=format_issues(issues), round=round, max_rounds=max_rounds)


# --- images ---------------------------------------------------------------------------------


def image_data_url(image: Any) -> str:
    """A ``data:`` URL for PNG/JPEG bytes or an ``(H, W, 3)`` uint8 array (encoded as PNG)."""
    if isinstance(image, (bytes, bytearray, memoryview)):
        raw = bytes(image)
        if raw.startswith(b"\x89PNG\r\n\x1a\n"):
            mime = "image/png"
        elif raw.startswith(b"\xff\xd8\xff"):
            mime = "image/jpeg"
        else:
            raise LLMError(
                "the scene image bytes are neither PNG nor JPEG (checked the file signature); "
                "pass PNG/JPEG bytes or an (H, W, 3) uint8 array"
            )
    else:
        import numpy as np

        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise LLMError(
                f"the scene image must be an (H, W, 3) uint8 array, got shape {arr.shape} "
                f"dtype {arr.dtype}; convert with (img * 255).astype(np.uint8) or pass PNG bytes"
            )
        pil = require_package("PIL.Image", extra="llm", purpose="encoding the scene image as PNG")
        buf = io.BytesIO()
        pil.fromarray(np.ascontiguousarray(arr)).save(buf, format="PNG")
        raw, mime = buf.getvalue(), "image/png"
    return f"data:{mime};base64," + base64.b64encode(raw).decode("ascii")


def user_content(text: str, image_url: str | None, detail: str | None) -> str | list[dict[str, Any]]:
    """The user message content: plain text, or a text part and an ``image_url`` part."""
    if image_url is None:
        return text
    image: dict[str, Any] = {"url": image_url}
    if detail is not None:
        image["detail"] = detail
    return [{"type": "text", "text": text}, {"type": "image_url", "image_url": image}]


# --- replies --------------------------------------------------------------------------------

_FENCE = re.compile(r"^\s*```[A-Za-z0-9_-]*\s*\n?(.*?)\n?\s*```\s*$", re.DOTALL)


def strip_fences(text: str) -> str:
    """The reply without surrounding Markdown code fences (```json ... ```)."""
    m = _FENCE.match(text)
    if m:
        return m.group(1).strip()
    # A fenced block inside prose: take the first one.
    inner = re.search(r"```[A-Za-z0-9_-]*\s*\n(.*?)\n\s*```", text, re.DOTALL)
    return inner.group(1).strip() if inner else text.strip()


def parse_json_reply(text: str) -> tuple[Any, Issue | None]:
    """``(value, None)`` for a JSON reply, or ``(None, issue)`` saying why it is not JSON.

    Nesting deeper than :data:`stepstl.textio.MAX_DEPTH`, integers of hundreds of digits and
    numbers beyond the float range are issues too (sent back to the model), never crashes.
    """
    from stepstl.textio import loads_json

    if not isinstance(text, str):
        return None, Issue("$", "invalid_json", f"the reply's content is a {type(text).__name__}, "
                           "not text", "one JSON object as text", type(text).__name__,
                           "return the task specification as one JSON object")
    body = strip_fences(text)
    if not body:
        return None, Issue("$", "invalid_json", "the reply is empty", "one JSON object",
                           "(empty)", "return the task specification as one JSON object")
    try:
        return json.loads(body), None
    except json.JSONDecodeError as exc:
        excerpt = body[max(0, exc.pos - 40): exc.pos + 40]
        return None, Issue(
            "$", "invalid_json",
            f"the reply is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}",
            "one JSON object", json.dumps(excerpt),
            "return only the JSON object, without prose, comments or trailing commas",
        )
    except (RecursionError, ValueError):
        pass  # too deep or a huge integer: the careful reader below says which
    try:
        return loads_json(body, "the reply", _Unusable), None
    except _Unusable as exc:
        return None, Issue("$", "invalid_json", str(exc), "one flat JSON object with realistic "
                           "numbers", body[:80], "return the task specification as one JSON "
                           "object, a few levels deep, with numbers such as 0.08 or 5")


class _Unusable(ValueError):
    pass
