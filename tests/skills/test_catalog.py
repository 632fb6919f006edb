"""Skill catalog: contents, prompt text, and the bounded-horizon property of every skill."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from stepstl.compiler import compile_plan
from stepstl.errors import RegistryError
from stepstl.predicates import REGISTRY
from stepstl.skills import CONSTRAINT_KINDS, default_catalog, quantity, vector
from stepstl.skills.units import UnitProblem
from stepstl.spec import validate
from stepstl.stl import horizon, parse
from stepstl.world import RobotState, tabletop_scene

SCENE = tabletop_scene()
CATALOG = default_catalog()
REQUIRED_SKILLS = {"move_to", "pick", "place", "stack", "push", "hover", "wait", "go_home"}
REQUIRED_KINDS = {"avoid", "time_window", "deadline", "not_before", "hold_for", "safe_height",
                  "speed_limit", "goal_position"}


def test_catalog_has_the_required_skills_and_constraint_kinds() -> None:
    assert REQUIRED_SKILLS <= set(CATALOG.names)
    assert REQUIRED_KINDS <= set(CONSTRAINT_KINDS)
    for skill in CATALOG:
        assert skill.executor in ("mpc", "policy")
        assert set(skill.constraints) <= set(CONSTRAINT_KINDS)
        assert skill.template


def test_unknown_skill_lists_the_catalog() -> None:
    with pytest.raises(RegistryError, match=r"no skill named 'fly'; available skills: 'go_home'"):
        CATALOG.get("fly")


def test_describe_is_complete_for_a_prompt() -> None:
    text = CATALOG.describe()
    for skill in CATALOG:
        assert f"skill {skill.name}:" in text
        for p in skill.params:
            assert f"param {p.name}: {p.type}" in text
    for kind in CONSTRAINT_KINDS:
        assert f"constraint {kind}:" in text
    assert "+x right of the robot, +y away from it, +z up" in text
    assert "give exactly one of: target, point" in text


@pytest.mark.parametrize(
    ("value", "dimension", "expected"),
    [(0.08, "length", 0.08), ("8 cm", "length", 0.08), ("80mm", "length", 0.08),
     ("2.5 s", "duration", 2.5), ("500 ms", "duration", 0.5), ("1 min", "duration", 60.0),
     ("10 cm/s", "speed", 0.1), (3, "duration", 3.0)],
)
def test_quantities(value, dimension: str, expected: float) -> None:
    assert quantity(value, dimension) == pytest.approx(expected)


def test_quantity_problems() -> None:
    p = quantity("8 cm", "duration")
    assert isinstance(p, UnitProblem) and p.message == "'8 cm' is a length, but a duration is needed"
    assert isinstance(quantity(True, "length"), UnitProblem)
    assert isinstance(quantity(math.inf, "length"), UnitProblem)
    assert vector(["1 cm", 0, "2 mm"]) == pytest.approx((0.01, 0.0, 0.002))


# --- property: every skill compiles to a bounded-horizon formula for any valid parameters ----

def _entity(roles) -> st.SearchStrategy[str]:
    names = [e.name for e in SCENE.entities if not roles or e.role in roles]
    return st.sampled_from(names)


_length = st.one_of(st.floats(0.0, 0.2), st.integers(0, 20).map(lambda k: f"{k} cm"))
_offset = st.lists(st.floats(-0.15, 0.15), min_size=3, max_size=3)
_LO, _HI = SCENE.platform.workspace_lo, SCENE.platform.workspace_hi
# points inside the scene's workspace, 2 cm above the table at least, so few specs are discarded
_point = st.tuples(
    st.floats(_LO[0], _HI[0]), st.floats(_LO[1], _HI[1]), st.floats(max(_LO[2], 0.02), _HI[2])
).map(list)
_time = st.integers(0, 40).map(lambda k: k * 0.5)


def _value(ptype, roles):
    return {
        "entity": _entity(roles), "offset": _offset, "point": _point, "length": _length,
        "duration": st.integers(1, 20).map(lambda k: k * 0.5),
        "speed": st.floats(0.05, 0.5),
    }[ptype]


@st.composite
def _constraint(draw, kind: str):
    c: dict = {"kind": kind}
    if kind == "avoid":
        c["applies_to"] = draw(st.sampled_from([["obstacle"], ["stove"], ["stove", "plate"]]))
        c["margin"] = draw(st.floats(0.0, 0.1))
    elif kind == "time_window":
        a = draw(_time)
        c.update(start=a, end=a + draw(st.integers(1, 20)) * 0.5)
    elif kind == "deadline":
        c["by"] = draw(st.integers(1, 40).map(lambda k: k * 0.5))
    elif kind == "not_before":
        c["after"] = draw(_time)
    elif kind == "hold_for":
        c["duration"] = draw(st.integers(0, 10).map(lambda k: k * 0.5))
    elif kind == "safe_height":
        c["clearance"] = draw(_length)
    elif kind == "speed_limit":
        c["max_speed"] = draw(st.floats(0.05, 0.5))
    elif kind == "max_height":
        c["height"] = draw(st.floats(0.1, 0.4))
    elif kind == "min_lift":
        c["height"] = draw(st.floats(0.01, 0.15))
    elif kind == "distance_band":
        c["applies_to"] = draw(st.sampled_from([["pink_mug"], ["plate"], ["stove"]]))
        lo = draw(st.one_of(st.none(), st.floats(0.0, 0.2)))
        c.update(min=lo, max=draw(st.one_of(st.none(), st.floats(lo or 0.0, 0.4))))
    elif kind == "region":
        x = draw(st.floats(-0.3, 0.2))
        y = draw(st.floats(0.15, 0.45))
        c.update(x=[draw(st.sampled_from([None, x])), x + draw(st.floats(0.05, 0.3))],
                 y=[y, draw(st.sampled_from([None, y + 0.1]))])
    else:
        c["point"] = draw(_point)
    if kind in ("time_window", "deadline", "not_before"):
        c["anchor"] = draw(st.sampled_from(["task", "subtask"]))
    return c


@st.composite
def _subtask(draw):
    skill = CATALOG.get(draw(st.sampled_from(sorted(CATALOG.names))))
    params = {}
    choice = {g: draw(st.sampled_from(g)) for g in skill.one_of}
    chosen = set(choice.values())
    grouped = {n for g in skill.one_of for n in g}
    for p in skill.params:
        if p.name in grouped and p.name not in chosen:
            continue
        if p.required or p.name in chosen or draw(st.booleans()):
            params[p.name] = draw(_value(p.type, p.roles))
    kinds = draw(st.lists(st.sampled_from(skill.constraints), unique=True, max_size=4))
    timing = [k for k in kinds if k in ("time_window", "deadline", "not_before")]
    anchor = draw(st.sampled_from(["task", "subtask"]))
    constraints = []
    for k in kinds:
        c = draw(_constraint(k))
        if k in timing:
            c["anchor"] = anchor
        constraints.append(c)
    return {"skill": skill.name, "params": params, "constraints": constraints,
            "description": f"do {skill.name}"}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(sub=_subtask())
def test_every_skill_compiles_to_a_bounded_formula(sub: dict) -> None:
    spec = {"instruction": "property", "subtasks": [sub]}
    assume(validate(spec, CATALOG, SCENE) == [])
    plan = compile_plan(spec, CATALOG, SCENE)
    (compiled,) = plan.subtasks
    phi = compiled.formula
    assert math.isfinite(compiled.horizon) and compiled.horizon >= 0
    assert parse(str(phi)) == phi
    assert phi.signals() <= set(compiled.channels)
    for start in (0, 37, 10_000):
        assert horizon(compiled.formula_at(start)) <= compiled.horizon
    state = RobotState(np.array([0.0, 0.4, 0.2]), np.zeros(3), np.array(0.08))
    values = compiled.signals(state, SCENE)
    assert set(values) == set(compiled.channels)
    assert all(np.isfinite(v) for v in values.values())
    assert {inst.predicate for inst in compiled.channels.values()} <= set(REGISTRY)


def test_property_strategy_reaches_every_skill_and_constraint_kind() -> None:
    seen: set[str] = set()
    kinds: set[str] = set()

    @settings(max_examples=200, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.filter_too_much])
    @given(sub=_subtask())
    def collect(sub: dict) -> None:
        spec = {"instruction": "property", "subtasks": [sub]}
        if validate(spec, CATALOG, SCENE) == []:
            seen.add(sub["skill"])
            kinds.update(c["kind"] for c in sub["constraints"])

    collect()
    assert seen == set(CATALOG.names)
    assert kinds == set(CONSTRAINT_KINDS)


def test_pick_lifts_clear_of_the_carry_guards_chamfer_next_to_a_bowl() -> None:
    from stepstl.skills.catalog import CARRY_CLEARANCE, _lift
    from stepstl.world import Pose, tabletop_scene

    scene = tabletop_scene()
    assert _lift("red_cube", scene) == 0.02  # in the open: the default 2 cm
    bowl = scene.get("white_bowl")
    cube = scene.get("red_cube").geometry.radius
    # 2 cm beside the bowl's footprint: the chamfered zone reaches 2 x (top + 1 cm - lift)
    x = bowl.position[0] + bowl.geometry.radius + cube + 0.02
    near = scene.with_poses({"red_cube": Pose((x, bowl.position[1], 0.02))})
    need = bowl.top + CARRY_CLEARANCE - 0.02 / 0.5 + 0.012
    assert _lift("red_cube", near) == pytest.approx(need, abs=1e-4) and need > 0.03
    pick = default_catalog().get("pick")
    goal = pick.goal({"object": "red_cube"}, near)
    assert goal.conditions[1].instance.kwargs["height"] == pytest.approx(need, abs=1e-4)
