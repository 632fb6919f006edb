"""``stepstl sim view`` and ``stepstl sim demo``."""

from __future__ import annotations

import pytest

from stepstl.cli import main

TINY = "name: tiny\nobjects:\n  - {name: red_cube, kind: cube, color: red, position: [0.0, 0.3]}\n"


def test_view_renders_a_scene_file(tmp_path, capsys):
    import imageio.v3 as iio

    scene = tmp_path / "scene.yaml"
    scene.write_text(TINY)
    out = tmp_path / "frame.png"
    assert main(["sim", "view", str(scene), "--out", str(out), "--size", "64x48"]) == 0
    img = iio.imread(out)
    assert img.shape == (48, 3 * 64, 3)
    assert "wrote" in capsys.readouterr().out
    # an existing file is kept unless --force
    assert main(["sim", "view", "tabletop", "--camera", "top", "--size", "40x30",
                 "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert iio.imread(out).shape == (48, 3 * 64, 3)
    assert main(["sim", "view", "tabletop", "--camera", "top", "--size", "40x30",
                 "--out", str(out), "--force"]) == 0
    assert iio.imread(out).shape == (30, 40, 3)


def test_view_reports_a_bad_scenario(tmp_path, capsys):
    assert main(["sim", "view", "no_such_scene", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'no_such_scene'" in err and "'tabletop'" in err


def test_demo_runs_and_writes_video_and_record(tmp_path, capsys):
    import imageio.v3 as iio

    video, record = tmp_path / "out.gif", tmp_path / "demo.npz"
    code = main(["sim", "demo", "pick_place", "--seed", "0", "--video", str(video),
                 "--video-size", "64x48", "--record", str(record)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "pick_place on 'pick_place' seed 0: success" in out
    frames = iio.imread(video)
    assert frames.shape[0] > 20 and frames.shape[1:3] == (48, 128)
    assert record.stat().st_size > 1000


def test_demo_exit_code_reports_a_knocked_stack(capsys):
    code = main(["sim", "demo", "stack", "--scenario", "stacked2", "--transit-height", "0.09"])
    assert code == 1
    assert "knocked_over" in capsys.readouterr().out


def test_demo_rejects_a_bad_transit_height(capsys):
    assert main(["sim", "demo", "stack", "--transit-height", "2"]) == 2
    assert "--transit-height must be in" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sim", "demo", "juggle"])
