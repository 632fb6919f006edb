"""Demonstration files and videos."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.errors import SimError
from stepstl.sim.env import make_env
from stepstl.sim.recorder import STATE_KEYS, DemoRecorder, VideoRecorder, load_demo, save_demo
from stepstl.sim.scripted import ScriptedSkills


@pytest.fixture(scope="module")
def recorded(one_cube, tmp_path_factory):
    env = make_env(one_cube)
    obs, _ = env.reset(seed=0)
    rec = DemoRecorder(env, size=(32, 24))
    rec.start(obs)
    video = VideoRecorder(env, cameras=("front",), size=(64, 48), every=5)
    seen = []

    def hook(o, a):
        seen.append((o["ee_pos"].copy(), np.array(a)))
        rec.on_step(o, a)
        video.on_step(o, a)

    skills = ScriptedSkills(env, on_step=hook)
    skills.move_to([0.05, 0.3, 0.15], 0.0)
    path = rec.save(tmp_path_factory.mktemp("demo") / "d.npz", note="test")
    return env, seen, path, video


def test_demo_round_trips_state_images_and_actions(recorded):
    env, seen, path, _ = recorded
    demo = load_demo(path)
    t = len(seen)
    assert len(demo) == t > 10
    assert set(demo.state) == set(STATE_KEYS)
    assert demo.state["object_pos"].shape == (t, 2, 3)
    assert demo.images["front"].shape == (t, 24, 32, 3) and demo.images["front"].dtype == np.uint8
    assert demo.images["wrist"].shape == (t, 24, 32, 3)
    np.testing.assert_array_equal(demo.actions, np.stack([a for _, a in seen]))
    # The state stored with action k is the observation before it.
    np.testing.assert_array_equal(demo.state["ee_pos"][1:], np.stack([p for p, _ in seen])[:-1])
    np.testing.assert_allclose(demo.state["ee_pos"][0], env.config.home_pos, atol=2e-3)
    assert demo.meta["scenario"] == "one_cube" and demo.meta["note"] == "test"
    assert demo.meta["objects"] == ["red_cube", "plate"]


def test_video_writes_real_time_frames(recorded, tmp_path):
    import imageio.v3 as iio

    _, seen, _, video = recorded
    out = video.save(tmp_path / "v.gif")
    frames = iio.imread(out)
    assert frames.shape[0] == len(video.frames) == (len(seen) + 4) // 5
    assert frames.shape[1:3] == (48, 64)


def test_recorder_misuse_is_an_error(one_cube, tmp_path):
    env = make_env(one_cube)
    env.reset(seed=0)
    rec = DemoRecorder(env)
    with pytest.raises(SimError, match="before start"):
        rec.on_step({}, np.zeros(5))
    with pytest.raises(SimError, match="does not exist"):
        load_demo(tmp_path / "none.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(SimError, match="not a stepstl demo"):
        load_demo(tmp_path / "other.npz")


def test_saved_files_are_never_overwritten_silently(recorded, tmp_path):
    from stepstl.errors import OutputExistsError

    _, _, path, video = recorded
    before = path.read_bytes()
    with pytest.raises(OutputExistsError, match="already exists; choose another path"):
        save_demo(load_demo(path), path)
    assert path.read_bytes() == before
    target = tmp_path / "v.gif"
    target.write_bytes(b"mine")
    with pytest.raises(OutputExistsError, match="pass --force"):
        video.save(target)
    assert target.read_bytes() == b"mine"
    assert video.save(target, overwrite=True).stat().st_size > 4
