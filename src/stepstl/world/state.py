"""The robot's part of the signal z_t: end-effector position and velocity, gripper, held object.

Arrays may be numpy arrays (monitoring: one sample, shapes ``(3,)`` and ``()``) or torch tensors
(MPC: predicted traces, shapes ``(B, T, 3)`` and ``(B, T)``); every predicate evaluates either
with the same code and returns margins of the leading shape ``(...)``.

Convention for a held object: it moves rigidly with the end effector; its bounding-volume
centre is the end-effector point plus ``held_offset`` (zero by default: the tool centre point
grips objects at their centre; a simulator or a perception stack reports the measured offset,
so that a cube gripped near its top is predicted to hang lower).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from stepstl.errors import PredicateError


@dataclass(frozen=True)
class RobotState:
    """Robot state sample(s).

    Args:
        ee_position: end-effector position, metres, shape ``(..., 3)``.
        ee_velocity: end-effector velocity, m/s, shape ``(..., 3)``.
        gripper_width: gripper opening, metres, shape ``(...)``.
        held: name of the held entity, or None.
        held_offset: the held entity's centre minus the end-effector point, metres (x, y, z),
            constant over the samples.
    """

    ee_position: Any
    ee_velocity: Any
    gripper_width: Any
    held: str | None = None
    held_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        pos, vel, width = self.ee_position, self.ee_velocity, self.gripper_width
        for what, arr in (("ee_position", pos), ("ee_velocity", vel)):
            shape = tuple(getattr(arr, "shape", ()))
            if not shape or shape[-1] != 3:
                raise PredicateError(
                    f"RobotState.{what} must be an array of shape (..., 3), got shape {shape}; "
                    "pass numpy arrays or torch tensors with xyz last"
                )
        lead = tuple(pos.shape[:-1])
        if tuple(vel.shape[:-1]) != lead or tuple(getattr(width, "shape", ())) != lead:
            raise PredicateError(
                f"RobotState shapes disagree: ee_position {tuple(pos.shape)}, ee_velocity "
                f"{tuple(vel.shape)}, gripper_width {tuple(getattr(width, 'shape', ()))}; "
                f"expected (..., 3), (..., 3) and (...) with the same leading shape"
            )
        if self.held is not None and not isinstance(self.held, str):
            raise PredicateError(f"RobotState.held must be an entity name or None, got {self.held!r}")
        try:
            off = tuple(float(v) for v in self.held_offset)
        except (TypeError, ValueError):
            off = ()
        if len(off) != 3:
            raise PredicateError(
                f"RobotState.held_offset must be three numbers (x, y, z) in metres, got "
                f"{self.held_offset!r}")
        object.__setattr__(self, "held_offset", off)

    @property
    def shape(self) -> tuple[int, ...]:
        """Leading (batch, time) shape of the samples."""
        return tuple(self.ee_position.shape[:-1])
