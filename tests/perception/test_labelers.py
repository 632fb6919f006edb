"""Labelers that look at the image: the colour-and-shape heuristic and a VLM behind the chat
client (here a stand-in model that reads the colour off the crop it is sent)."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest

from stepstl.errors import PerceptionError
from stepstl.perception import (
    PerceivedEnv,
    PerceptionConfig,
    SegmentationChannelSegmenter,
    color_name,
    detect,
    pose_errors,
)
from stepstl.perception.heuristic import HeuristicLabeler
from stepstl.perception.vlm import VLMLabeler, highlighted_crop
from stepstl.sim.env import make_env


@pytest.mark.parametrize(("scenario", "camera", "size"), [
    ("tabletop", "top", (256, 256)), ("stacked2", "front", (320, 240)),
    ("chest_obstacle", "front", (320, 240)), ("pick_place", "front", (320, 240)),
])
def test_the_heuristic_labeler_names_what_it_sees(scenario, camera, size):
    env = make_env(scenario)
    env.reset(seed=1)
    frame = env.camera_frame(camera, size)
    dets = detect(frame, SegmentationChannelSegmenter(), HeuristicLabeler())
    truth = env.observe()
    env.close()
    assert {d.label.name for d in dets} == set(truth.names)
    for d in dets:
        assert d.label.role is truth.get(d.label.name).role


def test_the_heuristic_labeler_drives_the_perceived_env():
    env = make_env("tabletop", control="velocity")
    penv = PerceivedEnv(env, PerceptionConfig(camera="top", image_size=(256, 256)),
                        labeler=HeuristicLabeler())
    penv.reset(seed=0)
    errors = pose_errors(penv.observe(), env.observe())
    env.close()
    assert len(errors) == 9 and max(errors.values()) < 0.01


class ColourReader:
    """A stand-in VLM: decodes the crop it is sent and names the colour of its bright pixels."""

    def __init__(self, category: str = "cube") -> None:
        self.category = category
        self.crops: list[np.ndarray] = []

    def complete(self, messages, *, response_format):
        from PIL import Image

        assert response_format["json_schema"]["schema"]["properties"]["category"]["enum"]
        (part,) = [p for p in messages[0]["content"] if p["type"] == "image_url"]
        raw = base64.b64decode(part["image_url"]["url"].split(",", 1)[1])
        crop = np.asarray(Image.open(io.BytesIO(raw)))
        self.crops.append(crop)
        value = crop.max(axis=2)
        bright = value >= 0.7 * value.max()
        if bright.mean() > 0.9:  # nothing stands out: not an object
            return json.dumps({"category": "none"})
        return json.dumps({"category": self.category, "color": color_name(crop, bright)})


def test_a_vlm_labeler_names_cubes_from_their_crops():
    env = make_env("stack3")
    env.reset(seed=0)
    frame = env.camera_frame("front", (320, 240))
    env.close()
    model = ColourReader()
    dets = detect(frame, SegmentationChannelSegmenter(), VLMLabeler(model))
    assert [d.label.name for d in dets] == ["blue_cube", "green_cube", "red_cube"]
    assert len(model.crops) == 3
    seg = frame.segmentation
    crop = highlighted_crop(frame, seg == 0)
    rows, cols = np.nonzero(seg == 0)
    assert crop.shape[:2] == (np.ptp(rows) + 17, np.ptp(cols) + 17)  # 8 px margin each side
    assert any(np.array_equal(c, crop) for c in model.crops)


def test_a_vlm_labeler_rejects_words_outside_its_lists():
    env = make_env("stack3")
    env.reset(seed=0)
    frame = env.camera_frame("front", (160, 120))
    env.close()
    (inst, *_) = SegmentationChannelSegmenter().segment(frame)
    with pytest.raises(PerceptionError, match="expected a category in"):
        VLMLabeler(ColourReader(category="spaceship")).label(frame, inst)
    with pytest.raises(PerceptionError, match="needs a ChatClient"):
        VLMLabeler(object())
