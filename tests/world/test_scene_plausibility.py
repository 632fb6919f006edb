"""Scene files a tabletop cannot mean are refused with the limit and the likely slip named."""

from __future__ import annotations

import json

import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import SceneError, SpecError
from stepstl.skills import default_catalog
from stepstl.world import Scene, tabletop_scene


def scene_dict():
    return tabletop_scene().to_dict()


def entity(data, name):
    return next(e for e in data["entities"] if e["name"] == name)


@pytest.mark.parametrize("edit, message", [
    (lambda d: entity(d, "red_cube")["geometry"].update(size=[50, 50, 50]),
     r"'red_cube' is 141 m across .* larger than the whole workspace \(0\.6 m\)"),
    (lambda d: entity(d, "red_cube")["geometry"].update(size=[1e308, 0.02, 0.02]),
     "larger than the whole workspace"),
    (lambda d: entity(d, "red_cube")["geometry"].update(size=[10 ** 400, 0.02, 0.02]),
     "must be a finite number, got 1000000000"),
    (lambda d: entity(d, "stove")["pose"].update(position=[40.0, 0.3, 0.01]),
     r"'stove' at \(40\.000, 0\.300, 0\.010\) m is more than 0\.6 m"),
    (lambda d: d["platform"].update(dt=100),
     r"platform dt is 100 s, beyond the plausible limit 0\.5 s .*collapses every time window"),
    (lambda d: d["platform"].update(workspace_hi=[1e305, 0.55, 0.3]),
     "platform workspace_hi x is 1e\\+305 m"),
    (lambda d: d["platform"].update(max_speed=340.0), "max_speed is 340 m/s"),
    (lambda d: d["platform"].update(max_episode_s=1e9), "max_episode_s is 1e\\+09 s"),
    # found by bench/fuzz.py: an unhashable shape was a TypeError (exit 3)
    (lambda d: entity(d, "stove")["geometry"].update(shape=["true"]),
     r"shape must be one of 'box', 'cylinder', 'disc', got \['true'\]"),
])
def test_implausible_scenes_are_refused(edit, message):
    data = scene_dict()
    edit(data)
    with pytest.raises(SceneError, match=message):
        Scene.from_dict(data)


def test_the_built_in_scene_and_its_round_trip_are_plausible():
    scene = tabletop_scene()
    assert Scene.from_dict(scene.to_dict()) == scene
    assert scene.platform.max_episode_s == 600.0


def test_scene_files_in_other_encodings_load_or_give_one_error(tmp_path):
    text = json.dumps(scene_dict())
    for name, data in [("bom.json", b"\xef\xbb\xbf" + text.encode()),
                       ("utf16.json", text.encode("utf-16"))]:
        (tmp_path / name).write_bytes(data)
        assert Scene.load(tmp_path / name) == tabletop_scene()
    (tmp_path / "latin1.yaml").write_bytes("# caf\xe9\n".encode("latin-1") + text.encode())
    with pytest.raises(SceneError, match=r"'.*latin1\.yaml' is not UTF-8 text .*0xe9"):
        Scene.load(tmp_path / "latin1.yaml")
    (tmp_path / "deep.yaml").write_text("a: " + "[" * 3000 + "]" * 3000)
    with pytest.raises(SceneError, match="deep"):
        Scene.load(tmp_path / "deep.yaml")
    (tmp_path / "deep.json").write_text("[" * 3000 + "]" * 3000)
    with pytest.raises(SceneError, match="levels deep"):
        Scene.load(tmp_path / "deep.json")
    (tmp_path / "big.json").write_text(text.replace('"dt": 0.02', '"dt": ' + "1" * 5000))
    with pytest.raises(SceneError, match="5000 digits"):
        Scene.load(tmp_path / "big.json")


def test_load_errors_name_the_file(tmp_path):
    data = scene_dict()
    entity(data, "plate")["geometry"]["size"] = [100.0, 0.01]
    path = tmp_path / "huge_plate.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneError, match=r"huge_plate\.json.*'plate' is 200 m across"):
        Scene.load(path)


def test_a_window_shorter_than_dt_is_an_issue_not_a_silent_F00():
    data = scene_dict()
    data["platform"]["dt"] = 0.5
    scene = Scene.from_dict(data)
    spec = json.loads(open("examples/specs/red_cube_left_of_mug.json").read())
    spec["subtasks"][1]["constraints"][0].update(start=5.1, end=5.2)
    with pytest.raises(SpecError, match="window_below_resolution"):
        compile_plan(spec, default_catalog(), scene)


def test_a_yaml_alias_bomb_in_a_scene_is_one_quick_error(tmp_path):
    import time

    import yaml

    # nine anchored lists, each ten references to the one before: 10^9 leaves in a few lines,
    # defined inline where a label's category belongs
    parts = ["&a0 [" + ", ".join(["1"] * 10) + "]"]
    parts += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    text = yaml.safe_dump(scene_dict(), sort_keys=False)
    path = tmp_path / "bomb.yaml"
    path.write_text(text.replace("category: cube", "category: [" + ", ".join(parts) + "]", 1))
    start = time.perf_counter()
    with pytest.raises(SceneError, match=r"label category must be a non-empty string, got \[\["):
        Scene.load(path)
    assert time.perf_counter() - start < 5.0
