"""From a label's words to what the planner needs: an entity name, a role and a shape class.

A labeler (the simulator's label channel, a VLM, the colour-and-shape heuristic) says only
*what* a mask shows - a category and a colour, :class:`stepstl.world.Label`. Everything else the
scene needs is derived here from those words alone, never from the simulator's model:

- the **name** follows the scenes' naming convention: categories that come in several colours
  in one scene (:data:`COLOR_NAMED`: cubes, mugs, bowls) are ``<colour>_<category>``
  (``red_cube``, ``pink_mug``, ``white_bowl``); the others are the bare category (``plate``,
  ``tray``, ``stove``, ``chest``, ``obstacle``);
- the **role** is the category's usual use (:data:`CATEGORY_ROLES`);
- the **shape class** (:data:`CATEGORY_SHAPES`) tells the estimator whether to fit a cube (a
  box with equal edges: the word says so), a box, a cylinder or a flat disc to the
  back-projected points; the sizes come from the points.

Categories outside these tables are named by the same rule (a colour prefix when the label has
a colour) and get the role ``obstacle`` and a cylinder fit, the safe defaults for something the
planner does not know how to use.
"""

from __future__ import annotations

import re

from stepstl.errors import PerceptionError
from stepstl.world import Label, Role

#: Categories whose entity names carry the colour (``red_cube``).
COLOR_NAMED: frozenset[str] = frozenset({"cube", "mug", "bowl"})

#: The role of each known category.
CATEGORY_ROLES: dict[str, Role] = {
    "cube": Role.MANIPULATED, "mug": Role.MANIPULATED, "bowl": Role.SUPPORT,
    "plate": Role.SUPPORT, "chest": Role.SUPPORT, "tray": Role.GOAL_REGION,
    "stove": Role.OBSTACLE, "obstacle": Role.OBSTACLE,
}

#: The geometry class fitted to each known category's points.
CATEGORY_SHAPES: dict[str, str] = {
    "cube": "cube", "tray": "box", "chest": "box", "obstacle": "box",
    "mug": "cylinder", "bowl": "cylinder", "plate": "cylinder", "stove": "disc",
}

_WORD = re.compile(r"[^a-z0-9]+")


def _word(text: str) -> str:
    return _WORD.sub("_", text.strip().lower()).strip("_")


def entity_name(label: Label) -> str:
    """The scene name for ``label``: ``red_cube`` for ``Label("cube", "red")``, ``plate`` for
    ``Label("plate", "white")`` (see the module docstring).

    Raises:
        PerceptionError: the category has no letters or digits.
    """
    category = _word(label.category)
    if not category:
        raise PerceptionError(f"label category {label.category!r} has no letters or digits; "
                              "a labeler must name what it sees, e.g. 'cube'")
    known = category in CATEGORY_ROLES
    if label.color and (category in COLOR_NAMED or not known):
        return f"{_word(label.color)}_{category}"
    return category


def category_role(label: Label) -> Role:
    """The role of ``label``'s category (``obstacle`` for an unknown category)."""
    return CATEGORY_ROLES.get(_word(label.category), Role.OBSTACLE)


def category_shape(label: Label) -> str:
    """The geometry class for ``label``: ``cube``, ``box``, ``cylinder`` or ``disc``."""
    return CATEGORY_SHAPES.get(_word(label.category), "cylinder")
