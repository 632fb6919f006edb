"""Pose estimation from points and the plug-in interfaces, on synthetic data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stepstl.errors import PerceptionError
from stepstl.perception import (
    InstanceMask,
    MaskGeneratorSegmenter,
    MaskLabel,
    RGBDFrame,
    SegmentationChannelSegmenter,
    TableLabeler,
    color_name,
    detect,
    entity_name,
    estimate_pose,
    fit_circle,
    perceive,
    wrap_yaw,
)
from stepstl.world import Geometry, Label, Platform, Role


def _box_top(centre, half, yaw, n=40):
    """Points of the top face and one visible side of a box."""
    g = np.linspace(-1, 1, n)
    u, v = np.meshgrid(g * half[0], g * half[1])
    c, s = math.cos(yaw), math.sin(yaw)
    x = centre[0] + c * u - s * v
    y = centre[1] + s * u + c * v
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, centre[2] + half[2])], axis=1)
    zs = np.linspace(centre[2] - half[2], centre[2] + half[2], 10)
    side = np.array([[centre[0] + c * half[0] - s * vv, centre[1] + s * half[0] + c * vv, z]
                     for vv in g * half[1] for z in zs])
    return np.concatenate([top, side])


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.7, 1.2])
def test_a_cube_pose_is_recovered_mod_90_degrees(yaw):
    geom = Geometry("box", (0.02, 0.02, 0.02))
    pose, g = estimate_pose(_box_top((0.1, 0.3, 0.06), (0.02, 0.02, 0.02), yaw), geom)
    np.testing.assert_allclose(pose.position, (0.1, 0.3, 0.06), atol=1e-3)
    assert abs(wrap_yaw(pose.yaw - yaw, math.pi / 2)) < math.radians(2)
    assert g is geom


def test_a_rectangle_yaw_is_recovered_mod_180_degrees():
    geom = Geometry("box", (0.09, 0.06, 0.01))
    pose, _ = estimate_pose(_box_top((-0.1, 0.4, 0.01), (0.09, 0.06, 0.01), 0.5), geom)
    assert abs(wrap_yaw(pose.yaw - 0.5, math.pi)) < math.radians(2)
    np.testing.assert_allclose(pose.position, (-0.1, 0.4, 0.01), atol=1e-3)


def test_without_a_known_geometry_a_cylinder_is_estimated_on_the_table():
    a = np.linspace(0, 2 * math.pi, 200, endpoint=False)
    ring = np.stack([0.05 * np.cos(a) + 0.2, 0.05 * np.sin(a) + 0.3, np.full(a.size, 0.08)], 1)
    pose, g = estimate_pose(ring, None, table_height=0.0)
    assert g.shape == "cylinder"
    assert g.radius == pytest.approx(0.05, abs=2e-3) and g.height == pytest.approx(0.08)
    np.testing.assert_allclose(pose.position, (0.2, 0.3, 0.04), atol=1e-3)


def test_too_few_points_is_an_error():
    with pytest.raises(PerceptionError, match="only 2 valid depth points"):
        estimate_pose(np.zeros((2, 3)), None)
    with pytest.raises(PerceptionError, match=r"shape \(M, 3\)"):
        estimate_pose(np.zeros((5, 2)), None)


def _synthetic_frame():
    """A top-down frame of a 4 cm red cube at (0, 0.3) on a table 0.8 m below the camera."""
    h = w = 64
    f = 100.0
    k = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]])
    t = np.eye(4)
    t[:3, :3] = np.diag([1.0, -1.0, -1.0])
    t[:3, 3] = (0.0, 0.3, 0.8)
    depth = np.full((h, w), 0.8)
    seg = np.full((h, w), -1)
    rgb = np.full((h, w, 3), 200, np.uint8)
    rows, cols = np.mgrid[0:h, 0:w]
    x = (cols + 0.5 - w / 2) * 0.76 / f
    y = -(rows + 0.5 - h / 2) * 0.76 / f
    on = (np.abs(x) <= 0.02) & (np.abs(y) <= 0.02)
    depth[on], seg[on] = 0.76, 0
    rgb[on] = (210, 30, 30)
    return RGBDFrame(rgb=rgb, depth=depth, intrinsics=k, extrinsics=t, segmentation=seg)


def test_pipeline_on_a_synthetic_frame():
    frame = _synthetic_frame()
    lab = MaskLabel("red_cube", Label("cube", "red"), Role.MANIPULATED,
                    Geometry("box", (0.02, 0.02, 0.02)))
    platform = Platform((-0.3, 0.15, 0.0), (0.3, 0.55, 0.3), 0.0, 0.02, home=(0.0, 0.3, 0.2))
    scene = perceive(frame, SegmentationChannelSegmenter(), TableLabeler({0: lab}), platform,
                     require=("red_cube",))
    cube = scene.get("red_cube")
    np.testing.assert_allclose(cube.pose.position, (0.0, 0.3, 0.02), atol=2e-3)
    assert cube.role is Role.MANIPULATED
    dets = detect(frame, SegmentationChannelSegmenter(), TableLabeler({}))
    assert dets == []  # the labeler drops what it does not know
    with pytest.raises(PerceptionError, match=r"did not find \['mug'\]"):
        perceive(frame, SegmentationChannelSegmenter(), TableLabeler({0: lab}), platform,
                 require=("mug",))


def test_segmenter_needs_a_segmentation_channel():
    frame = _synthetic_frame()
    bare = RGBDFrame(rgb=frame.rgb, depth=frame.depth, intrinsics=frame.intrinsics,
                     extrinsics=frame.extrinsics)
    with pytest.raises(PerceptionError, match="no segmentation channel"):
        SegmentationChannelSegmenter().segment(bare)
    masks = SegmentationChannelSegmenter(min_pixels=1).segment(frame)
    assert [m.instance_id for m in masks] == [0]
    u, v = masks[0].centroid()
    assert (u, v) == pytest.approx((32.0, 32.0), abs=0.6)
    with pytest.raises(PerceptionError, match="empty mask"):
        InstanceMask(np.zeros((2, 2), bool), 3).centroid()


def test_color_name_picks_the_dominant_colour():
    frame = _synthetic_frame()
    assert color_name(frame.rgb, frame.segmentation == 0) == "red"
    dark_blue = np.tile(np.array([[20, 40, 110]], np.uint8), (50, 1))
    assert color_name(dark_blue) == "blue"
    with pytest.raises(PerceptionError, match="no pixels"):
        color_name(frame.rgb, np.zeros(frame.shape, bool))


@pytest.mark.parametrize(("label", "name", "role"), [
    (Label("cube", "red"), "red_cube", Role.MANIPULATED),
    (Label("mug", "pink"), "pink_mug", Role.MANIPULATED),
    (Label("bowl", "white"), "white_bowl", Role.SUPPORT),
    (Label("plate", "white"), "plate", Role.SUPPORT),
    (Label("tray", "grey"), "tray", Role.GOAL_REGION),
    (Label("stove", "black"), "stove", Role.OBSTACLE),
    (Label("Coffee Can", "dark green"), "dark_green_coffee_can", Role.OBSTACLE),
])
def test_names_and_roles_follow_from_the_label_words_alone(label, name, role):
    lab = MaskLabel.from_label(label)
    assert (lab.name, lab.role, lab.geometry) == (name, role, None)
    assert entity_name(label) == name


def test_circle_fit_recovers_a_circle_and_rejects_a_line():
    a = np.linspace(0, 2 * math.pi, 30, endpoint=False)
    c, r = fit_circle(np.stack([0.3 + 0.07 * np.cos(a), -0.1 + 0.07 * np.sin(a)], 1))
    np.testing.assert_allclose(c, (0.3, -0.1), atol=1e-12)
    assert r == pytest.approx(0.07)
    with pytest.raises(PerceptionError, match="at least 3"):
        fit_circle(np.zeros((2, 2)))


def test_a_box_of_unknown_size_is_measured_from_its_top_face():
    pose, g = estimate_pose(_box_top((0.1, 0.3, 0.03), (0.06, 0.03, 0.03), 0.4), None,
                            shape="box")
    assert g.shape == "box" and g.size == pytest.approx((0.06, 0.03, 0.03), abs=1e-3)
    assert abs(wrap_yaw(pose.yaw - 0.4, math.pi)) < math.radians(2)
    np.testing.assert_allclose(pose.position, (0.1, 0.3, 0.03), atol=1e-3)
    pose, g = estimate_pose(_box_top((0.1, 0.3, 0.06), (0.02, 0.02, 0.02), 0.2), None,
                            shape="cube")  # a cube on a cube: its height is its edge
    assert g.size == pytest.approx((0.02, 0.02, 0.02), abs=1e-3)
    assert pose.position[2] == pytest.approx(0.06, abs=1e-3)
    with pytest.raises(PerceptionError, match="shape must be"):
        estimate_pose(np.zeros((10, 3)), None, shape="sphere")


class _Generator:
    """A mask generator over a synthetic frame: the table, the cube, a sliver."""

    def __init__(self, frame):
        self.frame = frame

    def generate(self, image):
        assert image is self.frame.rgb
        cube = self.frame.segmentation == 0
        sliver = np.zeros(cube.shape, bool)
        sliver[0, :3] = True
        return [{"segmentation": ~cube, "predicted_iou": 0.99},  # the table: too low
                {"segmentation": cube, "predicted_iou": 0.95},
                {"segmentation": sliver, "predicted_iou": 0.9}]


def test_a_mask_generator_segmenter_keeps_objects_on_the_table():
    frame = _synthetic_frame()
    seg = MaskGeneratorSegmenter(_Generator(frame), max_fraction=0.9)
    masks = seg.segment(frame)
    assert len(masks) == 1 and np.array_equal(masks[0].mask, frame.segmentation == 0)
    with pytest.raises(PerceptionError, match="generate"):
        MaskGeneratorSegmenter(object())
