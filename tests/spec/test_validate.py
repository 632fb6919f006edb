"""Static validation: one malformed spec per rule, with its pinned message."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import SpecError, StepError
from stepstl.skills import default_catalog
from stepstl.spec import Issue, TaskSpec, format_issues, validate
from stepstl.world import tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()

GOOD: dict[str, Any] = {
    "instruction": "put the red cube 8 cm left of the pink mug within 5 to 8 s, avoiding the stove",
    "subtasks": [
        {"skill": "pick", "params": {"object": "red_cube"}, "description": "pick up the red cube"},
        {
            "skill": "place",
            "params": {"object": "red_cube", "reference": "pink_mug", "offset": [-0.08, 0, 0]},
            "constraints": [{"kind": "time_window", "start": 5, "end": 8}],
            "description": "put it 8 cm left of the pink mug",
        },
    ],
    "constraints": [{"kind": "avoid", "applies_to": ["stove"], "margin": 0.05}],
}


def spec(**edits: Any) -> dict[str, Any]:
    """GOOD with edits given as {"subtasks.1.params.offset": value}; value None deletes."""
    out = copy.deepcopy(GOOD)
    for dotted, value in edits.items():
        keys = [int(k) if k.isdigit() else k for k in dotted.split("__")]
        node = out
        for k in keys[:-1]:
            node = node[k]
        if value is None:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return out


def one(data: Any) -> Issue:
    issues = validate(data, CATALOG, SCENE)
    assert len(issues) == 1, format_issues(issues)
    return issues[0]


def test_good_spec_has_no_issues() -> None:
    assert validate(GOOD, CATALOG, SCENE) == []
    assert validate(json.dumps(GOOD), CATALOG, SCENE) == []
    assert validate(TaskSpec.model_validate(GOOD), CATALOG, SCENE) == []


def test_invalid_json() -> None:
    issue = one('{"instruction": "x", ')
    assert (issue.path, issue.code) == ("$", "invalid_json")
    assert issue.message.startswith("the task spec is not valid JSON: Expecting property name")
    assert issue.hint == "return only the JSON object, without prose or code fences"


def test_not_an_object() -> None:
    issue = one([1, 2])
    assert (issue.code, issue.message, issue.received) == (
        "schema", "the task spec must be a JSON object", "list")


def test_unknown_key() -> None:
    issue = one(spec(subtasks__0__skil="pick"))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].skil", "schema", "unknown key 'skil'")
    assert issue.hint == "remove 'skil'; check the spelling against the schema"


def test_missing_key() -> None:
    issue = one(spec(subtasks__1__description=None))
    assert (issue.path, issue.message, issue.received) == (
        "$.subtasks[1].description", "required key 'description' is missing", "(missing)")


def test_wrong_json_type() -> None:
    issue = one(spec(subtasks__0__params={"object": {"name": "red_cube"}}))
    assert (issue.path, issue.message) == ("$.subtasks[0].params.object", "wrong JSON type for 'object'")
    assert issue.expected.startswith("an entity name, a quantity")
    assert issue.received == '{"name": "red_cube"}'


def test_unknown_constraint_kind() -> None:
    issue = one(spec(constraints=[{"kind": "keep_out", "applies_to": ["stove"]}]))
    assert (issue.path, issue.message) == ("$.constraints[0]", "unknown constraint kind")
    assert "'avoid', 'deadline', 'distance_band', 'goal_position'" in issue.expected


def test_unknown_skill() -> None:
    issue = one(spec(subtasks__0__skill="grab"))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].skill", "unknown_skill", "there is no skill named 'grab'")
    assert issue.expected == (
        "one of 'go_home', 'hover', 'move_to', 'pick', 'place', 'push', 'stack', 'wait'")


def test_unknown_parameter() -> None:
    issue = one(spec(subtasks__0__params={"object": "red_cube", "force": 3}))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].params.force", "unknown_parameter", "skill 'pick' has no parameter 'force'")
    assert issue.expected == "parameters 'object'"


def test_missing_parameter() -> None:
    issue = one(spec(subtasks__1__params={"object": "red_cube"}))
    assert (issue.path, issue.code) == ("$.subtasks[1].params.reference", "missing_parameter")
    assert issue.message == (
        "skill 'place' needs parameter 'reference' (entity the placement is relative to)")
    assert issue.hint == 'add "reference" to params'


def test_exactly_one_of() -> None:
    bad = {"skill": "move_to", "params": {"target": "plate", "point": [0, 0.4, 0.2]},
           "description": "go"}
    issue = one(spec(subtasks=[bad]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].params", "parameter_choice",
        "skill 'move_to' needs exactly one of target, point")


def test_entity_must_be_a_name() -> None:
    issue = one(spec(subtasks__0__params={"object": 3}))
    assert (issue.code, issue.message) == ("bad_parameter", "expected an entity name")


def test_unknown_entity() -> None:
    issue = one(spec(subtasks__1__params__reference="pink_cup"))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].params.reference", "unknown_entity",
        "there is no entity named 'pink_cup' in the scene")
    assert "'pink_mug'" in issue.expected and issue.received == '"pink_cup"'


def test_wrong_role() -> None:
    issue = one(spec(subtasks__0__params__object="stove"))
    assert (issue.code, issue.message) == ("wrong_role", "entity 'stove' has role 'obstacle'")
    assert issue.expected.startswith("an entity with role 'manipulated': 'blue_cube'")


def test_same_entity() -> None:
    issue = one(spec(subtasks__1__params__reference="red_cube"))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].params.reference", "same_entity",
        "'object' and 'reference' are both 'red_cube'")


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (["8 s", 0, 0], "vector component: '8 s' is a duration, but a length is needed"),
        ([-0.08, 0], "expected a vector of 3 lengths"),
        (["eight cm", 0, 0], "vector component: cannot read 'eight cm' as a length"),
        (["8 km", 0, 0], "vector component: unknown unit 'km' in '8 km'"),
    ],
)
def test_bad_units(value: Any, message: str) -> None:
    issue = one(spec(subtasks__1__params__offset=value))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].params.offset", "bad_value", message)


def test_bad_scalar_unit_in_constraint() -> None:
    issue = one(spec(constraints=[{"kind": "avoid", "applies_to": ["stove"], "margin": "5 s"}]))
    assert (issue.path, issue.message) == (
        "$.constraints[0].margin", "'5 s' is a duration, but a length is needed")
    assert issue.expected.startswith("a number in m or a string with a unit (m, cm, mm)")


def test_negative_time() -> None:
    issue = one(spec(subtasks__1__constraints=[{"kind": "time_window", "start": -1, "end": 8}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].constraints[0].start", "negative_time",
        "times are measured forward from the start and cannot be negative")


def test_unordered_window() -> None:
    issue = one(spec(subtasks__1__constraints=[{"kind": "time_window", "start": 8, "end": "5 s"}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].constraints[0].end", "unordered_window",
        "time window ends at 5 s, not after its start 8 s")
    assert issue.received == '"5 s"'


def test_target_outside_workspace() -> None:
    mug = SCENE.get("pink_mug").position
    lo, hi = SCENE.platform.workspace_lo, SCENE.platform.workspace_hi
    assert mug[0] + 0.5 > hi[0]
    issue = one(spec(subtasks__1__params__offset=[0.5, 0, 0]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].params", "outside_workspace",
        f"the target ({mug[0] + 0.5:.3f}, {mug[1]:.3f}) m is outside the workspace")
    assert issue.expected == (
        f"a point with x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g} (m)")


def test_point_outside_workspace() -> None:
    bad = {"skill": "move_to", "params": {"point": [0, 0.4, "80 cm"]}, "description": "up"}
    issue = one(spec(subtasks=[bad]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].params.point", "outside_workspace",
        "the target (0.000, 0.400, 0.800) m is outside the workspace")


def test_unsupported_constraint() -> None:
    issue = one(spec(subtasks__0__constraints=[{"kind": "goal_position", "point": [0, 0.4, 0.1]}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[0].constraints[0].kind", "unsupported_constraint",
        "skill 'pick' does not support constraint 'goal_position'")


def test_global_constraint_no_subtask_supports() -> None:
    data = {"instruction": "wait", "subtasks": [
        {"skill": "wait", "params": {"duration": 1}, "description": "wait"}],
        "constraints": [{"kind": "deadline", "by": 3}]}
    issue = one(data)
    assert (issue.path, issue.code, issue.message) == (
        "$.constraints[0].kind", "unsupported_constraint",
        "no subtask's skill supports the global constraint 'deadline'")


def test_applies_to_must_be_role_or_entity() -> None:
    issue = one(spec(constraints=[{"kind": "avoid", "applies_to": ["hot_things"]}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.constraints[0].applies_to[0]", "bad_applies_to",
        "'hot_things' is neither a role nor an entity in the scene")
    assert issue.expected.startswith("a role (manipulated, support, goal_region, obstacle)")


def test_applies_to_only_for_avoid_and_safe_height() -> None:
    issue = one(spec(subtasks__1__constraints=[
        {"kind": "time_window", "start": 5, "end": 8, "applies_to": ["red_cube"]}]))
    assert (issue.code, issue.message) == (
        "bad_applies_to", "constraint 'time_window' does not take applies_to")


def test_avoid_needs_applies_to() -> None:
    issue = one(spec(constraints=[{"kind": "avoid"}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.constraints[0].applies_to", "missing_applies_to",
        "an avoid constraint must say what to avoid")


def test_duplicate_constraint() -> None:
    issue = one(spec(subtasks__1__constraints=[
        {"kind": "deadline", "by": 8}, {"kind": "deadline", "by": 9}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].constraints[1]", "duplicate_constraint",
        "a second 'deadline' constraint in the same subtask")


def test_mixed_anchor() -> None:
    issue = one(spec(subtasks__1__constraints=[
        {"kind": "not_before", "after": 2, "anchor": "subtask"}, {"kind": "deadline", "by": 9}]))
    assert (issue.path, issue.code, issue.message) == (
        "$.subtasks[1].constraints[1].anchor", "mixed_anchor",
        "timing constraints of one subtask mix task and subtask anchors")


def test_wait_duration_positive() -> None:
    bad = {"skill": "wait", "params": {"duration": 0}, "description": "wait"}
    issue = one(spec(subtasks=[bad], constraints=[]))
    assert (issue.code, issue.message) == ("bad_value", "a duration here must be positive")


def test_all_issues_reported_at_once() -> None:
    data = spec(
        subtasks__0__skill="grab",
        subtasks__1__params__reference="pink_cup",
        subtasks__1__constraints=[{"kind": "time_window", "start": 8, "end": 5}],
        constraints=[{"kind": "avoid", "applies_to": ["lava"]}],
        extra=1,
    )
    issues = validate(data, CATALOG, SCENE)
    assert [i.code for i in issues] == [
        "schema", "bad_applies_to", "unknown_skill", "unknown_entity", "unordered_window"]
    text = format_issues(issues)
    assert text.startswith("5 issues found; fix all of them:\n1. $.extra: unknown key 'extra'")
    assert "  hint: use a catalog skill" in text


def test_compile_raises_with_every_issue() -> None:
    data = spec(subtasks__0__skill="grab", subtasks__1__params__reference="pink_cup")
    with pytest.raises(SpecError, match=r"(?s)does not validate.*2 issues found.*'grab'.*'pink_cup'") as info:
        compile_plan(data, CATALOG, SCENE)
    assert [i.code for i in info.value.issues] == ["unknown_skill", "unknown_entity"]
    assert isinstance(info.value, ValueError) and isinstance(info.value, StepError)


def test_issue_text_for_prompts() -> None:
    issue = one(spec(subtasks__0__skill="grab"))
    assert str(issue).splitlines() == [
        "$.subtasks[0].skill: there is no skill named 'grab' [unknown_skill]",
        "  expected: one of 'go_home', 'hover', 'move_to', 'pick', 'place', 'push', 'stack', 'wait'",
        '  received: "grab"',
        "  hint: use a catalog skill; split the step into several subtasks if no single skill "
        "does it",
    ]
    assert format_issues([]) == "ok"


def test_applies_to_role_that_no_entity_has() -> None:
    from stepstl.world import Scene

    no_obstacles = Scene(tuple(e for e in SCENE.entities if e.name != "stove"), SCENE.platform)
    issues = validate(spec(constraints=[{"kind": "avoid", "applies_to": ["obstacle"]}]),
                      CATALOG, no_obstacles)
    assert [(i.path, i.code, i.message) for i in issues] == [(
        "$.constraints[0].applies_to", "bad_applies_to", "no entity in the scene has the roles listed")]
