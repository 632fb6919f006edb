"""The compiled plan: per subtask, an STL formula over named signal channels.

Data model (what System 1 consumes):

- :class:`Plan` -- the instruction, the sample period ``dt`` and the ordered subtasks.
- :class:`PlanSubtask` -- skill, executor, description, the goal :class:`Window`, the
  :class:`Clause` list (goal first, then guards and constraints, each with its time anchor and
  provenance) and ``channels``: signal name -> :class:`~stepstl.predicates.PredicateInstance`.
  ``formula`` is the conjunction of the clauses; ``signals(state, scene)`` evaluates every channel
  (numpy for the monitor, torch for MPC) into the trace sample the formula reads.
- Time anchors: a clause anchored at ``"task"`` has its windows measured from the task start;
  ``formula_at(start_step)`` returns the formula with those windows shifted to the subtask's own
  time axis (the runtime calls it when the subtask becomes active at ``start_step``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from stepstl.predicates import PredicateInstance, evaluate_channels
from stepstl.stl import TRUE, Always, And, Eventually, Formula, Not, horizon
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

TASK = "task"
SUBTASK = "subtask"


@dataclass(frozen=True)
class Window:
    """The goal's time window.

    Attributes:
        lo, hi: bounds in steps (``lo > hi`` marks an empty window, see check_consistency).
        anchor: ``"task"`` (from task start) or ``"subtask"`` (from subtask start).
        lo_s, hi_s: the same bounds in seconds.
        hold: steps the goal must keep holding once reached (0: none).
    """

    lo: int
    hi: int
    anchor: str
    lo_s: float
    hi_s: float
    hold: int = 0

    @property
    def empty(self) -> bool:
        return self.lo > self.hi


@dataclass(frozen=True)
class Clause:
    """One conjunct of a subtask formula, with where it came from.

    Attributes:
        kind: ``"goal"``, ``"not_before"``, ``"guard"`` (the skill's own invariant) or the
            constraint kind (``avoid``, ``safe_height``, ``speed_limit``).
        formula: the sub-formula (outermost node temporal, or ``!true`` for an empty window).
        anchor: ``"task"`` or ``"subtask"``: which clock its outer window is on.
        source: JSON path in the task spec that produced it.
        words: the instruction words or description it stands for.
        scope: ``"skill"``, ``"local"`` or ``"global"``.
        reading: the clause in plain words, generated from the formula's parts (so a reader, or
            an LLM reviewer, can compare it with ``words``).
    """

    kind: str
    formula: Formula
    anchor: str
    source: str
    words: str
    scope: str
    reading: str = ""


@dataclass(frozen=True)
class Motion:
    """Where the subtask sends the end effector (for consistency checks and executors).

    Attributes:
        reference: entity whose live pose anchors the target (None: absolute ``point``).
        offset: target minus the reference position, metres.
        point: the target at compile time, metres.
        planar: only x, y matter (an object set down).
        moves: entity the subtask relocates, or None.
        body_radius: footprint radius of what arrives there (gripper or carried object), m.
    """

    reference: str | None
    offset: tuple[float, float, float]
    point: tuple[float, float, float]
    planar: bool
    moves: str | None
    body_radius: float


@dataclass(frozen=True)
class PlanSubtask:
    """A compiled subtask; see the module docstring for how to use it."""

    index: int
    skill: str
    description: str
    executor: str
    params: Mapping[str, Any]
    window: Window
    clauses: tuple[Clause, ...]
    channels: Mapping[str, PredicateInstance]
    motion: Motion | None
    source: str
    dt: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "channels", MappingProxyType(dict(self.channels)))

    @property
    def formula(self) -> Formula:
        """The subtask formula: the conjunction of its clauses (task-anchored windows unshifted)."""
        return _conj([c.formula for c in self.clauses])

    @property
    def horizon(self) -> int:
        """Steps the formula reads after the subtask's time origin."""
        return int(horizon(self.formula))

    def formula_at(self, start_step: int) -> Formula:
        """The formula on the subtask's own clock, for a subtask that starts at ``start_step``.

        Task-anchored clauses have their outer window ``[a, b]`` shifted to
        ``[max(a - s, 0), b - s]``; a window already over becomes ``!true`` for ``F`` (the goal can
        no longer be met in time) and ``true`` for ``G`` (nothing left to guard).
        """
        if start_step < 0:
            raise ValueError(f"start_step must be >= 0, got {start_step}")
        return _conj([
            _shift(c.formula, start_step) if c.anchor == TASK else c.formula for c in self.clauses
        ])

    def signals(self, state: RobotState, scene: Scene) -> dict[str, Any]:
        """The trace sample ``{channel: margin}`` the formula reads.

        Args:
            state: robot state; numpy arrays for one sample (margins of shape ``()``) or torch
                tensors of predicted traces (``(B, T, 3)`` positions -> margins ``(B, T)``).
            scene: live scene (references re-bind to its poses).
        """
        return evaluate_channels(self.channels, state, scene)

    def explain(self) -> str:
        """The formula, clause by clause, next to the words that produced each clause."""
        head = (f"subtask {self.index}: {self.skill} [{self.executor}] -- {self.description}\n"
                f"  window: [{self.window.lo},{self.window.hi}] steps = "
                f"[{self.window.lo_s:g},{self.window.hi_s:g}] s from {self.window.anchor} start"
                + (f", hold {self.window.hold} steps" if self.window.hold else ""))
        lines = [head, f"  formula: {self.formula}"]
        for c in self.clauses:
            lines.append(f"  - {c.formula}")
            lines.append(f"      {c.kind} ({c.scope}, {c.anchor}-anchored, {c.source}): {c.words}")
            if c.reading:
                lines.append(f"      reads: {c.reading}")
        lines.append("  channels:")
        lines += [f"    {name} = {inst}" for name, inst in self.channels.items()]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (formulas as canonical text, intervals in steps)."""
        return {
            "index": self.index,
            "skill": self.skill,
            "description": self.description,
            "executor": self.executor,
            "source": self.source,
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()},
            "formula": str(self.formula),
            "horizon": self.horizon,
            "window": {
                "lo": self.window.lo, "hi": self.window.hi, "anchor": self.window.anchor,
                "lo_s": self.window.lo_s, "hi_s": self.window.hi_s, "hold": self.window.hold,
            },
            "clauses": [
                {"kind": c.kind, "formula": str(c.formula), "anchor": c.anchor,
                 "source": c.source, "words": c.words, "scope": c.scope, "reading": c.reading}
                for c in self.clauses
            ],
            "channels": {name: inst.to_dict() for name, inst in self.channels.items()},
            "motion": None if self.motion is None else {
                "reference": self.motion.reference, "offset": list(self.motion.offset),
                "point": list(self.motion.point), "planar": self.motion.planar,
                "moves": self.motion.moves, "body_radius": self.motion.body_radius,
            },
        }


@dataclass(frozen=True)
class Plan:
    """A compiled task: ordered subtasks over the predicate library, intervals in steps."""

    instruction: str
    dt: float
    subtasks: tuple[PlanSubtask, ...] = field(default_factory=tuple)

    def text(self) -> str:
        """Human-readable plan: every subtask's formula with provenance."""
        return "\n".join(
            [f"instruction: {self.instruction}", f"dt: {self.dt:g} s"]
            + [s.explain() for s in self.subtasks]
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "instruction": self.instruction,
            "dt": self.dt,
            "subtasks": [s.to_dict() for s in self.subtasks],
        }


def _conj(parts: list[Formula]) -> Formula:
    if not parts:
        return TRUE
    return parts[0] if len(parts) == 1 else And(tuple(parts))


def _shift(phi: Formula, s: int) -> Formula:
    if isinstance(phi, Eventually):
        if phi.hi - s < 0:
            return Not(TRUE)
        return Eventually(phi.arg, max(phi.lo - s, 0), phi.hi - s)
    if isinstance(phi, Always):
        if phi.hi - s < 0:
            return TRUE
        return Always(phi.arg, max(phi.lo - s, 0), phi.hi - s)
    return phi
