"""TaskSpec schema: shape rules, unknown keys, JSON Schema export for structured output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pydantic import ValidationError

from stepstl.skills import CONSTRAINT_KINDS, default_catalog
from stepstl.spec import TaskSpec, task_spec_json_schema
from stepstl.world import ROLES, tabletop_scene

EXAMPLES = sorted((Path(__file__).parents[2] / "examples" / "specs").glob("*.json"))
SEED = Path(__file__).parents[2] / "examples" / "specs" / "red_cube_left_of_mug.json"
GOLDEN = sorted((Path(__file__).parents[1] / "compiler" / "golden" / "specs").glob("*.json"))


def test_round_trip_and_defaults() -> None:
    data = json.loads(SEED.read_text())
    spec = TaskSpec.model_validate(data)
    again = TaskSpec.model_validate(json.loads(spec.to_json()))
    assert again == spec
    assert spec.subtasks[0].executor is None and spec.subtasks[0].constraints == []


def test_unknown_keys_are_rejected() -> None:
    with pytest.raises(ValidationError, match="Extra inputs are not permitted"):
        TaskSpec.model_validate({"instruction": "x", "subtasks": [], "note": 1})


def test_at_least_one_subtask() -> None:
    with pytest.raises(ValidationError, match="at least 1 item"):
        TaskSpec.model_validate({"instruction": "x", "subtasks": []})


def test_json_schema_covers_every_constraint_kind() -> None:
    schema = task_spec_json_schema()
    kinds = {body["properties"]["kind"]["const"] for name, body in schema["$defs"].items()
             if "kind" in body.get("properties", {})}
    assert kinds == set(CONSTRAINT_KINDS)
    assert all(body.get("additionalProperties") is False for body in schema["$defs"].values())
    assert schema["additionalProperties"] is False


def test_json_schema_accepts_the_examples_and_rejects_bad_ones() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    scene = tabletop_scene()
    schema = task_spec_json_schema(default_catalog().names, ROLES + scene.names)
    for path in EXAMPLES + GOLDEN:  # the broken example is well-formed JSON Schema-wise
        jsonschema.validate(json.loads(path.read_text()), schema)
    bad = json.loads(SEED.read_text())
    bad["subtasks"][0]["skill"] = "grab"
    with pytest.raises(jsonschema.ValidationError, match="'grab' is not one of"):
        jsonschema.validate(bad, schema)
    bad = json.loads(SEED.read_text())
    bad["constraints"][0]["applies_to"] = ["lava"]
    with pytest.raises(jsonschema.ValidationError, match="is not valid under any of the given schemas"):
        jsonschema.validate(bad, schema)
