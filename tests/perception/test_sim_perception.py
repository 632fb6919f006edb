"""Perception on real MuJoCo renders: RGB, depth and segmentation back-projected to poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stepstl.perception import (
    REFERENCE_COLORS,
    backproject_pixel,
    LabelChannelLabeler,
    SegmentationChannelSegmenter,
    color_name,
    detect,
    pose_errors,
    project,
    wrap_yaw,
)
from stepstl.sim import objects
from stepstl.sim.env import make_env
from stepstl.sim.scenario import scenario_from_dict


@pytest.fixture(scope="module")
def tabletop():
    env = make_env("tabletop")
    yield env
    env.close()


@pytest.mark.parametrize("seed", [0, 1])
def test_tabletop_poses_within_one_centimetre(tabletop, seed):
    tabletop.reset(seed=seed)
    truth = tabletop.observe()
    seen = tabletop.perceive("top", (256, 256))
    assert set(seen.names) == set(truth.names)  # the top camera sees every object
    errors = pose_errors(seen, truth)
    assert max(errors.values()) < 0.01, errors
    for ent in seen.entities:
        t = truth.get(ent.name)
        # names and roles from the label's words; sizes measured from the points
        assert ent.role is t.role and ent.label == t.label
        assert ent.geometry.shape == t.geometry.shape
        assert ent.geometry.radius == pytest.approx(t.geometry.radius, abs=0.003), ent.name
        assert ent.geometry.height == pytest.approx(t.geometry.height, abs=0.002), ent.name
        if ent.label.category == "cube":
            assert abs(wrap_yaw(ent.pose.yaw - t.pose.yaw, math.pi / 2)) < math.radians(6)
        if ent.label.category == "mug":  # the handle gives the yaw
            assert abs(wrap_yaw(ent.pose.yaw - t.pose.yaw)) < math.radians(5)


def test_the_oblique_front_camera_also_localizes_within_one_centimetre(tabletop):
    tabletop.reset(seed=2)
    seen = tabletop.perceive("front", (320, 240))
    errors = pose_errors(seen, tabletop.observe())
    assert len(errors) >= 8 and max(errors.values()) < 0.01, errors


def test_stacked_cubes_and_a_cube_in_a_chest():
    for name, expect in (("stacked2", {"green_cube", "blue_cube"}),
                         ("chest_obstacle", {"chest", "yellow_cube", "obstacle"})):
        env = make_env(name)
        env.reset(seed=4)
        seen = env.perceive("top", (256, 256))
        assert expect <= set(seen.names)
        errors = pose_errors(seen, env.observe())
        assert max(errors.values()) < 0.01, (name, errors)
        env.close()


def test_intrinsics_and_extrinsics_match_the_renderer(tabletop):
    tabletop.reset(seed=0)
    frame = tabletop.camera_frame("front", (160, 120))
    # The top-face centre of each cube projects into that cube's segmentation mask.
    for i, name in enumerate(tabletop.index.object_names):
        if not name.endswith("cube"):
            continue
        pos, _ = tabletop.object_pose(name)
        (u, v), = project(frame, pos + np.array([0.0, 0.0, 0.02]))
        assert frame.segmentation[int(v), int(u)] == i, name
    # Depth is planar: the pixel holding the top-face centre, back-projected through its own
    # centre with its depth, lands on the cube's top face (this holds wherever inside the pixel
    # the centre projects, unlike comparing depths, which change by mm per pixel at a grazing view).
    top = tabletop.object_pose("red_cube")[0] + np.array([0.0, 0.0, 0.02])
    (u, v), = project(frame, top)
    col, row = int(u), int(v)
    hit = backproject_pixel(frame, col + 0.5, row + 0.5, frame.depth[row, col])
    assert hit[2] == pytest.approx(top[2], abs=1e-3)
    assert np.linalg.norm(hit[:2] - top[:2]) < 0.01


ACHROMATIC = {"white", "grey", "black"}


def test_mask_colours_are_named_from_rgb():
    colours = [c for c in REFERENCE_COLORS if c in objects.COLORS]
    scenario = scenario_from_dict({"name": "colours", "objects": [
        {"name": f"cube{i}", "kind": "cube", "color": c,
         "position": [-0.25 + 0.1 * (i % 6), 0.25 + 0.12 * (i // 6)]}
        for i, c in enumerate(colours)]})
    env = make_env(scenario)
    env.reset(seed=0)
    for camera, size in (("top", (128, 128)), ("front", (160, 120))):
        frame = env.camera_frame(camera, size)
        for i, c in enumerate(colours):
            if camera == "front" and c in ACHROMATIC:
                continue  # side faces are darker: brightness alone cannot say white or grey
            assert color_name(frame.rgb, frame.segmentation == i) == c, (camera, c)
    env.close()


def test_the_arm_occludes_and_the_labeler_drops_it(tabletop):
    tabletop.reset(seed=0)
    frame = tabletop.camera_frame("front", (128, 96))
    dets = detect(frame, SegmentationChannelSegmenter(), LabelChannelLabeler(tabletop.label_texts()))
    assert all(d.label.name in tabletop.index.object_names for d in dets)
    assert (frame.segmentation == -2).any()  # the robot is in view but is not an entity


def test_regression_tray_rim_breaking_up_at_low_resolution(tabletop):
    # At 128x128 the tray's 5 mm rim is under a pixel wide; its yaw came out 27 degrees off
    # (seed 17) and the centre 4 cm off, when the rectangle's axis was taken from the rim only.
    tabletop.reset(seed=17)
    seen = tabletop.perceive("top", (128, 128))
    truth = tabletop.observe()
    assert pose_errors(seen, truth)["tray"] < 0.01
    assert abs(wrap_yaw(seen.get("tray").pose.yaw - truth.get("tray").pose.yaw, math.pi)) < 0.1


def test_sizes_come_from_the_points_not_from_the_model():
    # A scenario with non-default sizes: a perceived size that matched the kind's default
    # instead would mean the labeler copied a table, not measured.
    scenario = scenario_from_dict({"name": "sizes", "objects": [
        {"name": "red_cube", "kind": "cube", "color": "red", "size": [0.03],
         "position": [-0.1, 0.3]},
        {"name": "white_bowl", "kind": "bowl", "color": "white", "size": [0.05, 0.02],
         "position": [0.12, 0.35]}]})
    env = make_env(scenario)
    env.reset(seed=0)
    seen = env.perceive("front", (320, 240))
    env.close()
    assert seen.get("red_cube").geometry.size == pytest.approx((0.03, 0.03, 0.03), abs=1.5e-3)
    assert seen.get("white_bowl").geometry.radius == pytest.approx(0.05, abs=2.5e-3)
    assert seen.get("white_bowl").geometry.height == pytest.approx(0.04, abs=2e-3)


def test_regression_a_chest_does_not_stand_on_the_cube_inside_it():
    # The chest's centre lies over the cube in it; taking the cube's top as the chest's
    # support halved the chest's height.
    env = make_env("chest_obstacle")
    env.reset(seed=0)
    seen, truth = env.perceive("front", (320, 240)), env.observe()
    env.close()
    assert seen.get("chest").geometry.height == pytest.approx(truth.get("chest").geometry.height,
                                                              abs=2e-3)


def test_regression_the_cube_under_a_stacked_cube_from_the_front():
    # Its top face hidden, the cube shows a strip along its front edge; the square-face yaw
    # of a strip is 45 degrees off, which put the centre 2 cm off (p95 over 50 layouts).
    env = make_env("stacked2")
    worst = 0.0
    for seed in range(4):
        env.reset(seed=seed)
        truth = env.observe()
        seen = env.perceive("front", (320, 240))
        lower = [e.name for e in truth.entities if e.pose.position[2] < 0.03 and any(
            o.pose.position[2] > 0.05 and math.dist(o.pose.position[:2], e.pose.position[:2]) < 0.02
            for o in truth.entities)]
        assert lower
        worst = max(worst, max(pose_errors(seen, truth)[n] for n in lower))
    env.close()
    assert worst < 0.012
