"""Scenarios as data: loading, validation messages, deterministic sampling (no mujoco)."""

from __future__ import annotations

import math

import pytest

from stepstl.errors import ScenarioError, StepError
from stepstl.sim import objects as obj
from stepstl.sim.scenario import builtin_scenarios, load_scenario, scenario_from_dict

REQUIRED = {"tabletop", "chest_obstacle", "stack3"}


def test_the_scenes_the_evaluation_needs_ship():
    assert REQUIRED <= set(builtin_scenarios())


@pytest.mark.parametrize("name", builtin_scenarios())
def test_builtin_scenarios_sample_deterministically(name):
    sc = load_scenario(name)
    a, b = sc.sample(7), sc.sample(7)
    assert a == b
    assert set(a) == {o.name for o in sc.objects}
    randomized = any(o.randomize.x or o.randomize.y or o.randomize.yaw for o in sc.objects)
    assert (sc.sample(8) != a) == randomized


@pytest.mark.parametrize("name", builtin_scenarios())
def test_samples_stay_in_their_ranges_and_apart(name):
    sc = load_scenario(name)
    for seed in range(40):
        poses = sc.sample(seed)
        on_table = []
        for o in sc.objects:
            (x, y, z), yaw = poses[o.name]
            if o.rests_on is None:
                assert abs(x - o.position[0]) <= o.randomize.x + 1e-12
                assert abs(y - o.position[1]) <= o.randomize.y + 1e-12
                assert abs(yaw - o.yaw) <= o.randomize.yaw + 1e-12
                assert z == pytest.approx(obj.half_height(o.kind, o.size))
                on_table.append((x, y, obj.footprint_radius(o.kind, o.size)))
        for i, (x1, y1, r1) in enumerate(on_table):
            for x2, y2, r2 in on_table[i + 1:]:
                assert math.hypot(x1 - x2, y1 - y2) >= r1 + r2 + sc.min_separation - 1e-12


def test_rests_on_puts_an_object_on_top_of_another():
    sc = load_scenario("stacked2")
    poses = sc.sample(3)
    (rx, ry, rz), _ = poses["red_cube"]
    (gx, gy, gz), _ = poses["green_cube"]
    assert (gx, gy) == pytest.approx((rx, ry))
    assert gz == pytest.approx(rz + 0.04)
    chest = load_scenario("chest_obstacle").sample(0)
    assert chest["yellow_cube"][0][2] == pytest.approx(chest["chest"][0][2] - 0.032 + 0.005 + 0.02)


def _scene(**obj_overrides):
    o = {"name": "red_cube", "kind": "cube", "position": [0.0, 0.3]}
    o.update(obj_overrides)
    return {"name": "t", "objects": [o]}


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        ({"name": "t", "objekts": []}, r"unknown key\(s\) \['objekts'\].*allowed keys"),
        (_scene(colour="red"), r"unknown key\(s\) \['colour'\] in objects\[0\]"),
        (_scene(kind="teapot"), r"unknown object kind 'teapot'; expected one of .*'cube'"),
        (_scene(color="mauve"), r"color 'mauve' is not a known colour; expected one of"),
        (_scene(size=[0.02, 0.02]), r"takes size \(half_edge,\) with 1 positive number"),
        (_scene(size=[-0.02]), r"takes size \(half_edge,\)"),
        (_scene(role="target"), r"role 'target' is not a role; expected one of"),
        (_scene(rests_on="table"), r"rests_on names 'table', which is not an object listed"),
        (_scene(name="Red Cube"), r"name must be lowercase letters"),
        (_scene(name="held"), r"name must be lowercase letters.*reserved"),
        (_scene(position=[0.0]), r"position must be a list of 2 numbers"),
        (_scene(randomize={"z": 0.1}), r"unknown key\(s\) \['z'\] in objects\[0\].randomize"),
        (_scene(randomize={"x": -0.1}), r"randomize ranges must be >= 0"),
        ({"name": "t", "workspace": {"lo": [0, 0, 0], "hi": [0, 1, 1]}}, r"must be below"),
        ({"name": "t", "seed": "zero"}, r"'seed' must be an integer"),
        ([1, 2], r"must be a YAML mapping"),
    ],
)
def test_bad_scenarios_get_one_clear_error(data, pattern):
    with pytest.raises(ScenarioError, match=pattern) as info:
        scenario_from_dict(data)
    assert isinstance(info.value, StepError) and isinstance(info.value, ValueError)


def test_duplicate_names_are_rejected():
    data = {"name": "t", "objects": [{"name": "a", "kind": "cube"}, {"name": "a", "kind": "cube"}]}
    with pytest.raises(ScenarioError, match="used twice"):
        scenario_from_dict(data)


def test_impossible_placements_fail_with_advice():
    data = {"name": "crowded", "objects": [
        {"name": "a", "kind": "plate", "position": [0.0, 0.3]},
        {"name": "b", "kind": "plate", "position": [0.05, 0.3]},
    ]}
    with pytest.raises(ScenarioError, match="could not place 'b'.*reduce its randomize ranges"):
        scenario_from_dict(data).sample(0)


def test_unknown_scenario_names_list_the_builtins(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'stak3'.*'stack3'"):
        load_scenario("stak3")
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)


def test_a_yaml_file_loads(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: mine\nobjects:\n  - {name: box1, kind: cube, color: blue, "
                 "position: [0.1, 0.3]}\n")
    sc = load_scenario(p)
    assert sc.name == "mine" and sc.spec("box1").color == "blue"
    with pytest.raises(ScenarioError, match="has no object 'box2'; objects: 'box1'"):
        sc.spec("box2")
