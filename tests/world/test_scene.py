"""Scene model: construction checks, lookup, poses, serialization, summary."""

from __future__ import annotations

import json
import math

import pytest

from stepstl.errors import SceneError, StepError, UnknownEntityError
from stepstl.world import (
    Entity, Geometry, Label, Platform, Pose, Role, Scene, tabletop_scene,
)


@pytest.fixture
def scene() -> Scene:
    return tabletop_scene()


def test_tabletop_has_the_seed_objects(scene: Scene) -> None:
    assert {"red_cube", "green_cube", "blue_cube", "pink_mug", "plate", "stove", "tray"} <= set(
        scene.names
    )
    assert scene.get("stove").role is Role.OBSTACLE
    assert scene.get("tray").role is Role.GOAL_REGION
    assert scene.platform.dt == 0.02
    assert scene.platform.table_height == 0.0


def test_geometry_radius_and_height() -> None:
    box = Geometry("box", (0.03, 0.04, 0.025))
    assert box.radius == pytest.approx(0.05)
    assert box.inner_radius == pytest.approx(0.03)
    assert box.height == pytest.approx(0.05)
    cyl = Geometry("cylinder", (0.04, 0.05))
    assert (cyl.radius, cyl.height) == (0.04, pytest.approx(0.1))
    disc = Geometry("disc", (0.08,))
    assert (disc.radius, disc.height) == (0.08, 0.0)


@pytest.mark.parametrize(
    ("shape", "size", "match"),
    [
        ("sphere", (0.1,), r"geometry shape must be one of 'box', 'cylinder', 'disc', got 'sphere'"),
        ("box", (0.1, 0.1), r"box size half-extents \(hx, hy, hz\) must be a list of 3 numbers"),
        ("disc", (-0.1,), r"disc size \(radius,\) must be positive, got \[-0.1\]"),
    ],
)
def test_bad_geometry(shape: str, size: tuple, match: str) -> None:
    with pytest.raises(SceneError, match=match):
        Geometry(shape, size)


def test_get_unknown_lists_valid_names(scene: Scene) -> None:
    with pytest.raises(UnknownEntityError, match=r"no entity named 'yellow_cube'.*'blue_bowl'"):
        scene.get("yellow_cube")
    with pytest.raises(KeyError):
        scene.get("yellow_cube")
    with pytest.raises(StepError):
        scene.get("yellow_cube")


def test_with_poses_returns_new_scene(scene: Scene) -> None:
    moved = scene.with_poses({"red_cube": Pose((0.1, 0.5, 0.02))})
    assert moved.get("red_cube").position == (0.1, 0.5, 0.02)
    assert scene.get("red_cube").position == (-0.15, 0.24, 0.02)
    assert moved.get("pink_mug") == scene.get("pink_mug")
    with pytest.raises(UnknownEntityError, match="no entity named 'ghost'"):
        scene.with_poses({"ghost": Pose((0, 0, 0))})


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_round_trip(scene: Scene, tmp_path, suffix: str) -> None:
    path = tmp_path / f"scene{suffix}"
    scene.save(path)
    assert Scene.load(path) == scene
    assert Scene.from_dict(scene.to_dict()) == scene


def test_unknown_keys_rejected(scene: Scene) -> None:
    data = scene.to_dict()
    data["entities"][0]["colour"] = "red"
    with pytest.raises(SceneError, match=r"entities\[0\] has unknown key\(s\) 'colour'; valid keys"):
        Scene.from_dict(data)
    data = scene.to_dict()
    data["platform"]["gravity"] = 9.8
    with pytest.raises(SceneError, match=r"platform has unknown key\(s\) 'gravity'"):
        Scene.from_dict(data)
    data = scene.to_dict()
    data["extra"] = 1
    with pytest.raises(SceneError, match=r"scene has unknown key\(s\) 'extra'"):
        Scene.from_dict(data)


def test_missing_key_and_bad_role(scene: Scene) -> None:
    data = scene.to_dict()
    del data["entities"][1]["pose"]
    with pytest.raises(SceneError, match=r"entities\[1\] is missing required key\(s\) 'pose'"):
        Scene.from_dict(data)
    data = scene.to_dict()
    data["entities"][2]["role"] = "furniture"
    with pytest.raises(SceneError, match=r"entities\[2\] \('blue_cube'\): .*role must be one of"):
        Scene.from_dict(data)


def test_bad_names_and_duplicates() -> None:
    g, p, lab = Geometry("disc", (0.1,)), Pose((0, 0.4, 0)), Label("stove")
    with pytest.raises(SceneError, match=r"entity name must be lowercase.*got 'Red Cube'"):
        Entity("Red Cube", lab, Role.OBSTACLE, g, p)
    with pytest.raises(SceneError, match=r"entity name 'end_effector' is reserved"):
        Entity("end_effector", lab, Role.OBSTACLE, g, p)
    e = Entity("stove", lab, Role.OBSTACLE, g, p)
    plat = Platform((-1, 0, 0), (1, 1, 1), 0.0, 0.02)
    with pytest.raises(SceneError, match=r"entity name 'stove' appears twice"):
        Scene((e, e), plat)


def test_platform_checks() -> None:
    with pytest.raises(SceneError, match=r"workspace_lo \[1.0, 0.0, 0.0\] must be below"):
        Platform((1, 0, 0), (1, 1, 1), 0.0, 0.02)
    with pytest.raises(SceneError, match=r"platform dt must be positive, got 0.0"):
        Platform((-1, 0, 0), (1, 1, 1), 0.0, 0.0)
    with pytest.raises(SceneError, match=r"platform home \[0.0, 2.0, 0.3\] lies outside"):
        Platform((-1, 0, 0), (1, 1, 1), 0.0, 0.02, home=(0.0, 2.0, 0.3))


def test_load_errors(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("platform: [1, 2\n")
    with pytest.raises(SceneError, match=r"is not valid YAML"):
        Scene.load(bad)
    with pytest.raises(SceneError, match=r"cannot read scene file"):
        Scene.load(tmp_path / "missing.json")
    with pytest.raises(SceneError, match=r"must end in .yaml, .yml or .json"):
        tabletop_scene().save(tmp_path / "scene.txt")


def test_summary_rounds_to_mm(scene: Scene) -> None:
    moved = scene.with_poses({"red_cube": Pose((0.123456, 0.4, 0.0204))})
    text = moved.summary()
    assert "- red_cube | manipulated | small red cube | (0.123, 0.400, 0.020)" in text
    assert "+x right of the robot, +y away from the robot, +z up" in text
    assert "dt=0.02 s" in text
    assert len(text.splitlines()) == 3 + len(scene.entities)


def test_entity_top_bottom(scene: Scene) -> None:
    cube = scene.get("red_cube")  # a 4 cm cube resting on the table
    assert cube.top == pytest.approx(0.04) and cube.bottom == pytest.approx(0.0)
    assert math.isclose(scene.get("tray").geometry.radius, math.hypot(0.09, 0.065))


def test_json_file_is_plain(scene: Scene, tmp_path) -> None:
    path = tmp_path / "s.json"
    scene.save(path)
    data = json.loads(path.read_text())
    assert data["entities"][0]["name"] == "red_cube"
