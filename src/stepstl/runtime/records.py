"""Typed records of a run: events, recall feedback, history records (all frozen, JSON-ready).

Robustness intervals are ``(rho_lo, rho_hi)`` pairs of floats; in JSON an infinite bound is
written as the string ``"inf"`` or ``"-inf"`` (strict JSON has no infinity), and
:func:`from_json_number` reads it back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import Any

from stepstl.compiler.plan import Clause
from stepstl.world.scene import Scene


class EventKind(str, Enum):
    """What happened at a step."""

    START = "start"            # a subtask became active
    COMPLETION = "completion"  # the subtask's completion condition holds
    VIOLATION = "violation"    # a clause's robustness fell below the recall threshold
    TIMEOUT = "timeout"        # the subtask ran out of steps before completing
    SWITCH = "switch"          # the executor was switched (fallback taken or handed back)
    FALLBACK = "fallback"      # the executor a subtask names is not available; another runs it
    RECALL = "recall"          # System 2 was recalled with Feedback
    REPLAN = "replan"          # a recall handler returned a new plan; the loop continues on it
    SETTLED = "settled"        # the plan is done and every object is at rest: goals judged
    INTERRUPTED = "interrupted"  # the run was asked to stop (Ctrl-C / SIGTERM)


class Reason(str, Enum):
    """Why System 2 is recalled."""

    VIOLATION = "violation"  # a constraint's robustness fell below the threshold
    TIMEOUT = "timeout"      # the subtask (or the settle phase) ran out of time
    COMPLETED = "completed"  # the subtask completed and the user asked to replan after each


def json_number(x: float) -> float | str:
    """``x`` for JSON: finite floats as they are, infinities as ``"inf"`` / ``"-inf"``."""
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if math.isnan(x):
        return "nan"
    return x


def from_json_number(x: float | str) -> float:
    """Inverse of :func:`json_number`."""
    return float(x)


@dataclass(frozen=True)
class Event:
    """One event of a run.

    Attributes:
        kind: see :class:`EventKind`.
        step: task step (control steps since the episode started) at which it happened.
        subtask: index of the active subtask in the plan being executed.
        detail: one line in words.
        data: extra plain data (clause label, executors switched, margins, ...).
    """

    kind: EventKind
    step: int
    subtask: int
    detail: str = ""
    data: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", MappingProxyType(dict(self.data)))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "step": self.step, "subtask": self.subtask,
                "detail": self.detail, "data": _plain(self.data)}


@dataclass(frozen=True)
class Feedback:
    """Structured feedback for System 2 (what the recall handler receives).

    Attributes:
        reason: see :class:`Reason`.
        subtask: index of the subtask in the plan being executed.
        description: the subtask's description.
        constraint: the clause that fell below the threshold (for a timeout: the least robust
            clause not yet satisfied; None when the subtask completed).
        label: the clause's label in history records (``"<index>.<kind>"``).
        rho_lo, rho_hi: the clause's robust satisfaction interval at ``step`` (m).
        margin: exact robustness of the clause on the samples recorded so far, as if the trace
            ended at ``step`` (finite-trace convention). For a violation it equals ``rho_hi``
            (below the threshold); for a timeout it is how close the unmet goal came (for
            ``F(mu >= 0)``: the best ``mu`` seen).
        threshold: the recall threshold in force.
        step: task step of the sample that decided it.
        local_step: the same step counted from the subtask's start.
        signals: the signal sample ``{channel: margin}`` at that step.
        robot: the robot state at that step (``ee_position``, ``ee_velocity``,
            ``gripper_width``, ``held``).
        scene: the live scene snapshot at that step.
    """

    reason: Reason
    subtask: int
    description: str
    constraint: Clause | None
    label: str | None
    rho_lo: float
    rho_hi: float
    margin: float
    threshold: float
    step: int
    local_step: int
    signals: Mapping[str, float]
    robot: Mapping[str, Any]
    scene: Scene

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", MappingProxyType(dict(self.signals)))
        object.__setattr__(self, "robot", MappingProxyType(dict(self.robot)))

    def text(self) -> str:
        """One paragraph for a prompt."""
        if self.constraint is None:
            return (f"subtask {self.subtask} ({self.description}) {self.reason.value} at step "
                    f"{self.step}")
        return (f"subtask {self.subtask} ({self.description}): {self.reason.value} of "
                f"{self.constraint.kind} constraint {self.constraint.formula} "
                f"('{self.constraint.words}') at step {self.step} (subtask step "
                f"{self.local_step}); robustness in [{self.rho_lo:.4g}, {self.rho_hi:.4g}], "
                f"margin {self.margin:.4g} against threshold {self.threshold:g}")

    def to_dict(self) -> dict[str, Any]:
        c = self.constraint
        return {
            "reason": self.reason.value, "subtask": self.subtask,
            "description": self.description,
            "constraint": None if c is None else {
                "kind": c.kind, "formula": str(c.formula), "anchor": c.anchor,
                "source": c.source, "words": c.words, "scope": c.scope},
            "label": self.label, "rho_lo": json_number(self.rho_lo),
            "rho_hi": json_number(self.rho_hi), "margin": json_number(self.margin),
            "threshold": self.threshold, "step": self.step, "local_step": self.local_step,
            "signals": {k: json_number(v) for k, v in self.signals.items()},
            "robot": _plain(self.robot), "scene": self.scene.to_dict(),
        }


@dataclass(frozen=True)
class HistoryRecord:
    """One step of the history log.

    Attributes:
        step: task step; ``time`` = ``step * dt`` seconds.
        time: seconds since the episode started.
        subtask: index of the active subtask; ``local_step`` counts from its start.
        local_step: steps since the subtask started.
        description: the subtask's description.
        executor: name of the executor that acts at this step.
        observation: summary of the live scene, ``{entity: (x, y, z, yaw)}``.
        robot: ``ee_position``, ``ee_velocity``, ``gripper_width``, ``held``.
        signals: the signal sample ``{channel: margin}``.
        robustness: ``{label: (rho_lo, rho_hi)}`` for every active clause and ``"formula"``
            (the whole subtask formula).
        events: what happened at this step.
        invariants: ``{label: margin}`` of the whole-task invariants judged at this step
            (finished goals kept, ``"kept.<subtask>.<clause>.goal"``; objects not to disturb,
            ``"undisturbed.<object>"``; see :mod:`stepstl.runtime.invariants`), m.
    """

    step: int
    time: float
    subtask: int
    local_step: int
    description: str
    executor: str
    observation: Mapping[str, tuple[float, float, float, float]]
    robot: Mapping[str, Any]
    signals: Mapping[str, float]
    robustness: Mapping[str, tuple[float, float]]
    events: tuple[Event, ...] = ()
    invariants: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("observation", "robot", "signals", "robustness", "invariants"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step, "time": self.time, "subtask": self.subtask,
            "local_step": self.local_step, "description": self.description,
            "executor": self.executor,
            "observation": {k: list(v) for k, v in self.observation.items()},
            "robot": _plain(self.robot),
            "signals": {k: json_number(v) for k, v in self.signals.items()},
            "robustness": {k: [json_number(lo), json_number(hi)]
                           for k, (lo, hi) in self.robustness.items()},
            "events": [e.to_dict() for e in self.events],
            "invariants": {k: json_number(v) for k, v in self.invariants.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> HistoryRecord:
        """Read a record back from :meth:`to_dict` output (a JSON Lines row)."""
        return cls(
            step=int(data["step"]), time=float(data["time"]), subtask=int(data["subtask"]),
            local_step=int(data["local_step"]), description=str(data["description"]),
            executor=str(data["executor"]),
            observation={k: tuple(float(x) for x in v) for k, v in data["observation"].items()},
            robot=dict(data["robot"]),
            signals={k: from_json_number(v) for k, v in data["signals"].items()},
            robustness={k: (from_json_number(v[0]), from_json_number(v[1]))
                        for k, v in data["robustness"].items()},
            events=tuple(
                Event(EventKind(e["kind"]), int(e["step"]), int(e["subtask"]), e.get("detail", ""),
                      e.get("data", {}))
                for e in data["events"]
            ),
            invariants={k: from_json_number(v) for k, v in data.get("invariants", {}).items()},
        )


def robot_summary(state: Any) -> dict[str, Any]:
    """Plain-data summary of a numpy :class:`~stepstl.world.RobotState`."""
    import numpy as np

    return {
        "ee_position": [float(v) for v in np.asarray(state.ee_position).reshape(3)],
        "ee_velocity": [float(v) for v in np.asarray(state.ee_velocity).reshape(3)],
        "gripper_width": float(np.asarray(state.gripper_width)),
        "held": state.held,
    }


def observation_summary(scene: Scene) -> dict[str, tuple[float, float, float, float]]:
    """``{entity: (x, y, z, yaw)}`` of every entity's live pose."""
    return {e.name: (*(float(v) for v in e.pose.position), float(e.pose.yaw))
            for e in scene.entities}


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, float):
        return json_number(value)
    if hasattr(value, "item") and getattr(value, "shape", None) == ():
        return _plain(value.item())
    return value
