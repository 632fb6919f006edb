"""A vision-language model as the labeler, behind the OpenAI-compatible chat client.

:class:`VLMLabeler` crops each mask's bounding box (with a margin) out of the RGB image, dims
the pixels outside the mask so the model knows which object is meant, and asks for one JSON
object ``{"category": ..., "color": ...}`` with the category and colour drawn from fixed word
lists (the categories the planner knows, the palette of :func:`color_name`) or
``{"category": "none"}`` for something that is not an object (a shadow, a piece of the arm).
Name and role follow from those words (:meth:`MaskLabel.from_label`); pose and size come from
the points, as with every labeler.

The model is reached through a :class:`stepstl.planner.llm.ChatClient`, e.g.
``OpenAIChatClient(LLMConfig(model="gpt-4o"))`` or a local vLLM/Ollama server; one request
per mask.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.perception.camera import RGBDFrame
from stepstl.perception.interfaces import REFERENCE_COLORS, InstanceMask, MaskLabel
from stepstl.perception.labels import CATEGORY_ROLES
from stepstl.planner.llm.client import ChatClient
from stepstl.planner.llm.prompt import image_data_url, parse_json_reply, response_format
from stepstl.world import Label

log = logging.getLogger(__name__)

NONE = "none"

PROMPT = (
    "The image is a crop of a robot's camera view of a tabletop. One object is shown at full "
    "brightness; everything else is dimmed. Say what the bright object is.\n"
    "Reply with one JSON object: {{\"category\": <one of {categories}>, \"color\": <one of "
    "{colors}>}}, or {{\"category\": \"none\"}} if the bright region is not an object on the "
    "table (a shadow, the table, part of the robot)."
)


def label_schema(categories: Sequence[str], colors: Sequence[str]) -> dict[str, Any]:
    """JSON Schema of the labeler's reply."""
    return {"type": "object", "properties": {
        "category": {"type": "string", "enum": [*categories, NONE]},
        "color": {"type": "string", "enum": list(colors)},
    }, "required": ["category"], "additionalProperties": False}


def highlighted_crop(frame: RGBDFrame, mask: np.ndarray, margin: int = 8,
                     dim: float = 0.35) -> np.ndarray:
    """The mask's bounding box plus ``margin`` pixels, outside-mask pixels scaled by ``dim``.

    Returns:
        uint8 image, shape (h, w, 3).
    """
    m = np.asarray(mask, bool)
    rows, cols = np.nonzero(m)
    if rows.size == 0:
        raise PerceptionError("cannot crop an empty mask")
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, m.shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, m.shape[1])
    crop = frame.rgb[r0:r1, c0:c1].astype(float)
    inside = m[r0:r1, c0:c1, None]
    return np.where(inside, crop, crop * dim).round().astype(np.uint8)


class VLMLabeler:
    """:class:`~stepstl.perception.Labeler` that asks a vision-language model per mask.

    Args:
        client: the chat endpoint.
        categories: allowed category words (default: those :mod:`stepstl.perception.labels`
            knows).
        colors: allowed colour words (default: the palette of :func:`color_name`).
        structured: ``json_schema``, ``json_object`` or ``none`` (as ``LLMConfig.structured``).
        margin: pixels of context around the mask's bounding box.
        detail: the image part's ``detail`` (``auto``, ``low``, ``high``) or None.
    """

    def __init__(self, client: ChatClient, *, categories: Sequence[str] = tuple(CATEGORY_ROLES),
                 colors: Sequence[str] = tuple(REFERENCE_COLORS), structured: str = "json_schema",
                 margin: int = 8, detail: str | None = "low") -> None:
        if not callable(getattr(client, "complete", None)):
            raise PerceptionError(f"VLMLabeler needs a ChatClient (complete(messages, "
                                  f"response_format=...)), got {type(client).__name__}")
        self.client = client
        self.categories = tuple(categories)
        self.colors = tuple(colors)
        self.structured = structured
        self.margin = int(margin)
        self.detail = detail

    def messages(self, frame: RGBDFrame, instance: InstanceMask) -> list[dict[str, Any]]:
        """The request for one mask: the prompt and the highlighted crop."""
        text = PROMPT.format(categories=json.dumps(list(self.categories)),
                             colors=json.dumps(list(self.colors)))
        image: dict[str, Any] = {"url": image_data_url(
            highlighted_crop(frame, instance.mask, self.margin))}
        if self.detail is not None:
            image["detail"] = self.detail
        return [{"role": "user", "content": [{"type": "text", "text": text},
                                             {"type": "image_url", "image_url": image}]}]

    def label(self, frame: RGBDFrame, instance: InstanceMask) -> MaskLabel | None:
        """What the model says the mask shows; None for "none".

        Raises:
            PerceptionError: the reply is not JSON with an allowed category and colour.
            LLMError: the endpoint failed.
        """
        fmt = response_format(self.structured, label_schema(self.categories, self.colors),
                              name="object_label")
        reply = self.client.complete(self.messages(frame, instance), response_format=fmt)
        value, problem = parse_json_reply(reply)
        if problem is not None or not isinstance(value, dict):
            raise PerceptionError(f"the VLM labeler's reply for instance {instance.instance_id} "
                                  f"is not a JSON object: {reply[:200]!r}")
        category = value.get("category")
        if category == NONE:
            return None
        color = value.get("color")
        if category not in self.categories or color not in self.colors:
            raise PerceptionError(
                f"the VLM labeler answered category {category!r}, colour {color!r} for "
                f"instance {instance.instance_id}; expected a category in "
                f"{list(self.categories)} and a colour in {list(self.colors)}")
        return MaskLabel.from_label(Label(category, color))
