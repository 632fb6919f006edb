"""``stepstl plan/run --planner llm`` against the local chat server: the camera image goes out
with the scene summary on the first call and on every recall, and ``--llm-check`` reports the
reviewer's findings without blocking unless ``--strict``."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest

pytest.importorskip("stepstl.sim._mujoco")
pytest.importorskip("openai")

from stepstl.cli import main
from stepstl.cli.plan import IMAGE_SIZE
from stepstl.perception import PerceivedEnv
from stepstl.planner import PlanRequest, make_planner
from stepstl.sim import make_env

from .chat_server import ChatServer, status

INSTRUCTION = "put the red cube on the plate"


@pytest.fixture
def server(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "none")
    with ChatServer() as srv:
        yield srv


@pytest.fixture(scope="module")
def rendered():
    """The front frame at reset (seed 0) and the rules planner's spec on the perceived scene."""
    env = make_env("tabletop", control="velocity")
    env.reset(seed=0)
    frame = env.camera_frame("front", IMAGE_SIZE).rgb
    penv = PerceivedEnv(env)
    penv.start()
    spec = make_planner("rules").plan(PlanRequest(INSTRUCTION, penv.observe()))
    env.close()
    return frame, spec.to_json()


def decoded(part: dict) -> np.ndarray:
    from PIL import Image

    prefix = "data:image/png;base64,"
    assert part["url"].startswith(prefix)
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(part["url"][len(prefix):]))))


def llm_args(server) -> list[str]:
    return ["--planner", "llm", "--model", "test-model", "--base-url", server.base_url]


def test_plan_sends_the_rendered_front_frame_with_the_perceived_scene(server, rendered, capsys):
    frame, spec = rendered
    server.script(spec)
    code = main(["plan", INSTRUCTION, "--scene", "tabletop", "--json", *llm_args(server)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    assert out["perception"]["mode"] == "camera" and out["perception"]["camera"] == "front"
    (got,) = server.requests
    (part,) = got.images()
    np.testing.assert_array_equal(decoded(part), frame)  # exactly the frame the camera renders
    assert "red_cube" in got.text() and "attached image" in got.text()


def test_every_recall_sends_the_camera_image_of_that_moment(server, rendered, tmp_path, capsys):
    frame, spec = rendered
    server.script(spec, spec)  # the first plan, then the answer to the one recall
    code = main(["run", INSTRUCTION, "--scene", "tabletop", "--out", str(tmp_path / "r"),
                 "--no-video", "--quiet", "--max-steps", "3", "--max-recalls", "1",
                 *llm_args(server)])
    printed = capsys.readouterr().out
    assert code == 1, printed  # every subtask times out after 3 steps
    first, recall = server.requests
    np.testing.assert_array_equal(decoded(first.images()[0]), frame)
    again = decoded(recall.images()[0])
    assert again.shape == frame.shape and not np.array_equal(again, frame)  # the arm moved
    assert "timeout" in recall.text().lower()  # it is the recall's message
    perception = json.loads((tmp_path / "r" / "perception.json").read_text())
    assert perception["mode"] == "camera" and perception["updates"]


def test_llm_check_prints_findings_and_blocks_only_when_strict(server, capsys):
    finding = {"issues": [{"subtask": 1, "message": "the plate is not named in the words",
                           "hint": "check the target"}]}
    base = ["plan", INSTRUCTION, "--llm-check", "--model", "test-model",
            "--base-url", server.base_url]
    server.script(finding)
    assert main(base) == 0
    out = capsys.readouterr().out
    assert "llm check:" in out and "the plate is not named in the words" in out
    server.script(finding)
    assert main([*base, "--strict"]) == 1
    server.script(status(400, message="no such model"))
    assert main(base) == 0  # a failed check is reported, not fatal
    assert "llm check: not run" in capsys.readouterr().err
    server.script({"issues": []})
    assert main([*base, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["llm_check"] == []
    assert len(server.requests) == 4


def test_perception_truth_is_recorded_in_the_plan_output(capsys):
    assert main(["plan", INSTRUCTION, "--scene", "tabletop", "--perception", "truth",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["perception"] == {"mode": "truth"}
