"""The formalizer's parse tree (internal, built once per request): constraint items, relations,
clauses, conditions, choices and conditionals."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from stepstl.planner.lexicon import Phrase


@dataclass(frozen=True)
class Item:
    """A constraint phrase found in pass 2.

    Attributes:
        kind: constraint kind (``avoid``, ``time_window``, ...).
        values: its SI fields (``margin``, ``start``, ``by``, ...).
        phrases: what it applies to (avoid, safe_height), unresolved.
        text: the instruction words.
        forced_global: "while" / "throughout" / "at all times" made it global.
    """

    kind: str
    values: dict[str, float]
    phrases: tuple[Phrase, ...]
    text: str
    forced_global: bool = False

    @property
    def timing(self) -> bool:
        return self.kind in ("time_window", "deadline", "not_before", "hold_for")

    @property
    def goal_only(self) -> bool:
        """Timing and placement-target constraints go on the clause's goal subtask only."""
        return self.timing or self.kind in ("distance_band", "region")


@dataclass(frozen=True)
class Relation:
    """A spatial relation as written: ``kind`` is one of left, right, front, behind, on, in,
    above, next, between, to; ``distance`` in metres when a number was given."""

    kind: str
    refs: tuple[Phrase, ...]
    distance: float | None = None
    text: str = ""
    offset: tuple[float, float] | None = None  # kind "offset": "5 cm right and 3 cm behind"
    lift: float = 0.0  # kind "shift" of the gripper: "10 cm up" (+) / "down" (-), metres


@dataclass
class Clause:
    """One action as written (mutable while the parser attaches constraint markers).

    ``kind`` is one of pick, place, push, stack, hover, move_to, wait, home, sort; ``start`` and
    ``end`` are word indices of the parser's stream (constraint markers between them belong to
    the clause).
    """

    kind: str
    text: str
    start: int
    end: int = 0
    objects: tuple[Phrase, ...] = ()
    relation: Relation | None = None
    chain: tuple[Phrase, ...] = ()  # stack: top to bottom
    pool: Phrase | None = None  # "stack the cubes with red on green": where bare colours live
    value: float | None = None  # hover height, wait duration
    sort_objects: str | None = None
    sort_containers: str | None = None
    sort_partial: bool = False
    items: list[Item] = field(default_factory=list)
    notes: tuple[str, ...] = ()
    negated: bool = False  # "don't put ... before 3 s": the earliest time, not a deadline
    order: tuple[Any, ...] | None = None  # "one by one, largest first": ("size", "large"), ...


@dataclass(frozen=True)
class Condition:
    """A condition of "if" / "unless": ``subject`` is on / in / left of / within ... ``ref``."""

    text: str
    subject: Phrase
    kind: str  # on empty left right front behind within near
    ref: Phrase | None = None
    distance: float | None = None
    negated: bool = False  # "is not"
    unless: bool = False  # introduced by "unless": the clause runs when the text is false


@dataclass
class Choice:
    """Alternatives joined by "or", in stated order; ``labels`` are their words."""

    text: str
    alternatives: list[list[Any]]
    labels: list[str]
    nearest: bool = False  # "..., whichever is closer": nearest reference first


@dataclass
class Cond:
    """Steps guarded by a condition, with the steps of "otherwise"."""

    condition: Condition
    then: list[Any]
    otherwise: list[Any]


@dataclass
class Once:
    """ "Once <condition>, <steps>": the steps run after the condition holds; when the planned
    poses leave it false, ``achieve`` (the place the condition describes) comes first."""

    condition: Condition
    achieve: Clause | None
    then: list[Any]


__all__ = ["Choice", "Clause", "Cond", "Condition", "Item", "Once", "Relation"]
