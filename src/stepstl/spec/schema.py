"""The task specification a planner (rule-based or VLM) produces: pydantic models + JSON Schema.

A :class:`TaskSpec` is the instruction, an ordered list of :class:`Subtask` (one per atomic
skill) and optional global constraints (inserted into every subtask whose skill supports them).
Values are JSON: quantities are numbers in SI units (m, s, m/s) or strings with a unit
("8 cm", "5 s"). Unknown keys are rejected everywhere. The models check shape only; whether a
spec fits a catalog and a scene is :func:`stepstl.spec.validate`'s job.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, StrictStr, field_validator

#: A scalar quantity: a number in SI units, or a string with a unit.
Quantity = Union[StrictInt, StrictFloat, StrictStr]
#: A parameter value: an entity name, a quantity, or a 3-vector of quantities.
ParamValue = Union[StrictInt, StrictFloat, StrictStr, list[Union[StrictInt, StrictFloat, StrictStr]]]
Anchor = Literal["task", "subtask"]
Executor = Literal["mpc", "policy"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _ConstraintBase(_Model):
    applies_to: list[StrictStr] = Field(
        default_factory=list,
        description="typed roles (manipulated, support, goal_region, obstacle) or entity names "
        "the constraint is about; required for avoid and distance_band (one entity), optional for "
        "safe_height, empty otherwise",
    )
    text: StrictStr = Field("", description="the instruction words this constraint comes from")


class _Timed(_ConstraintBase):
    anchor: Anchor = Field(
        "task",
        description="'task': seconds from the start of the whole task (instruction timing); "
        "'subtask': seconds from the start of this subtask",
    )


class Avoid(_ConstraintBase):
    """Keep out of the footprint circles of the entities or roles in ``applies_to``."""

    kind: Literal["avoid"]
    margin: Quantity = Field(0.0, description="the user's distance: the gap kept between the "
                             "entity's footprint and the gripper's or carried object's (m); "
                             "0: no contact")


class TimeWindow(_Timed):
    """Reach the goal between ``start`` and ``end`` seconds."""

    kind: Literal["time_window"]
    start: Quantity = Field(description="earliest completion (s)")
    end: Quantity = Field(description="latest completion (s)")


class Deadline(_Timed):
    """Reach the goal no later than ``by`` seconds."""

    kind: Literal["deadline"]
    by: Quantity = Field(description="latest completion (s)")


class NotBefore(_Timed):
    """Do not reach the goal before ``after`` seconds."""

    kind: Literal["not_before"]
    after: Quantity = Field(description="earliest completion (s)")


class HoldFor(_ConstraintBase):
    """Keep the goal for ``duration`` seconds once reached."""

    kind: Literal["hold_for"]
    duration: Quantity = Field(description="how long the goal keeps holding (s)")


class SafeHeight(_ConstraintBase):
    """Stay beside, or ``clearance`` above, supports and objects on the way."""

    kind: Literal["safe_height"]
    clearance: Quantity = Field(0.05, description="height above their tops (m)")


class SpeedLimit(_ConstraintBase):
    """Never move the end effector faster than ``max_speed``."""

    kind: Literal["speed_limit"]
    max_speed: Quantity = Field(description="largest end-effector speed (m/s)")


class GoalPosition(_ConstraintBase):
    """Replace the skill's spatial goal with a free point target."""

    kind: Literal["goal_position"]
    point: list[Quantity] = Field(description="target [x, y, z] (m)")
    tolerance: Quantity = Field(0.01, description="allowed distance (m)")


class MaxHeight(_ConstraintBase):
    """Keep the gripper and the carried object at most ``height`` above the table."""

    kind: Literal["max_height"]
    height: Quantity = Field(description="largest height above the table (m)")


class MinLift(_ConstraintBase):
    """Raise the carried object at least ``height`` above the surface it rested on."""

    kind: Literal["min_lift"]
    height: Quantity = Field(description="smallest lift of the object's bottom (m)")


class DistanceBand(_ConstraintBase):
    """End at least ``min`` and at most ``max`` from one entity's centre (centre to centre)."""

    kind: Literal["distance_band"]
    min: Quantity | None = Field(None, description="smallest centre-to-centre distance (m); "
                                 "null: no lower bound")
    max: Quantity | None = Field(None, description="largest centre-to-centre distance (m); "
                                 "null: no upper bound")


class Region(_ConstraintBase):
    """End inside an axis-aligned box of table coordinates."""

    kind: Literal["region"]
    x: list[Quantity | None] = Field([None, None], min_length=2, max_length=2,
                                     description="[lo, hi] x bounds (m); null: open")
    y: list[Quantity | None] = Field([None, None], min_length=2, max_length=2,
                                     description="[lo, hi] y bounds (m); null: open")

    @field_validator("x", "y", mode="before")
    @classmethod
    def _open_axis(cls, value: Any) -> Any:
        """A whole axis given as null is open on both sides."""
        return [None, None] if value is None else value


Constraint = Annotated[
    Union[Avoid, TimeWindow, Deadline, NotBefore, HoldFor, SafeHeight, SpeedLimit, GoalPosition,
          MaxHeight, MinLift, DistanceBand, Region],
    Field(discriminator="kind"),
]


class Subtask(_Model):
    """One atomic skill invocation."""

    skill: StrictStr = Field(description="a skill name from the catalog")
    params: dict[StrictStr, ParamValue] = Field(
        default_factory=dict, description="parameter bindings, see the catalog"
    )
    constraints: list[Constraint] = Field(
        default_factory=list, description="constraints active only during this subtask"
    )
    description: StrictStr = Field(description="what this subtask does, in words")
    executor: Executor | None = Field(None, description="override the skill's default executor")


class Revision(_Model):
    """One targeted change a planner made while repairing a spec after a recall."""

    path: StrictStr = Field(description="JSON path, in this spec, of the changed value "
                            "(e.g. $.subtasks[0].constraints[1].clearance)")
    old: Any = Field(None, description="the value before the change (null: added)")
    new: Any = Field(None, description="the value after the change (null: removed)")
    reason: StrictStr = Field(description="why, citing the feedback (constraint, margin, step)")


class TaskSpec(_Model):
    """A whole task: ordered subtasks and global constraints."""

    instruction: StrictStr = Field(description="the user's instruction, verbatim")
    subtasks: list[Subtask] = Field(min_length=1, description="one subtask per atomic skill")
    constraints: list[Constraint] = Field(
        default_factory=list, description="global constraints, active in every subtask"
    )
    revisions: list[Revision] = Field(
        default_factory=list, description="changes made by a repair after a recall, oldest first"
    )

    def to_json(self) -> str:
        """Canonical JSON text (defaults included)."""
        return json.dumps(self.model_dump(mode="json"), indent=2)


def task_spec_json_schema(
    skills: Sequence[str] | None = None, applies_to: Sequence[str] | None = None
) -> dict[str, Any]:
    """The JSON Schema of :class:`TaskSpec`, for structured-output prompts.

    Args:
        skills: when given, ``Subtask.skill`` is restricted to these names (``catalog.names``).
        applies_to: when given, ``applies_to`` items are restricted to these values (the typed
            roles plus the scene's entity names).
    """
    schema = TaskSpec.model_json_schema()
    defs = schema["$defs"]
    if skills is not None:
        defs["Subtask"]["properties"]["skill"]["enum"] = list(skills)
    if applies_to is not None:
        for body in defs.values():
            prop = body.get("properties", {}).get("applies_to")
            if prop is not None:
                prop["items"] = {"type": "string", "enum": list(applies_to)}
    return schema
