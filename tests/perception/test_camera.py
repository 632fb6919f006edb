"""Pinhole back-projection and projection on synthetic frames (numpy only)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stepstl.errors import PerceptionError
from stepstl.perception import RGBDFrame, backproject, backproject_pixel, project


def _look_down(height: float, yaw: float = 0.0) -> np.ndarray:
    """Camera-to-world of an OpenCV camera at ``height`` looking straight down."""
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(4)
    # camera x -> world (c, s, 0); camera y (down in the image) -> world (s, -c, 0); z -> -z
    t[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    t[:3, 3] = (0.1, 0.3, height)
    return t


def _frame(depth, k=None, t=None, seg=None):
    h, w = depth.shape
    k = np.array([[80.0, 0, w / 2], [0, 80.0, h / 2], [0, 0, 1]]) if k is None else k
    return RGBDFrame(rgb=np.zeros((h, w, 3), np.uint8), depth=depth, intrinsics=k,
                     extrinsics=_look_down(0.8, 0.4) if t is None else t, segmentation=seg)


def test_a_flat_table_back_projects_to_its_height():
    f = _frame(np.full((30, 40), 0.8))
    pts = backproject(f)
    assert pts.shape == (1200, 3)
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-12)


def test_projection_inverts_back_projection():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 1.0, (24, 32))
    f = _frame(depth)
    pts = backproject(f)
    uv = project(f, pts)
    rows, cols = np.nonzero(np.ones_like(depth, bool))
    np.testing.assert_allclose(uv, np.stack([cols + 0.5, rows + 0.5], axis=1), atol=1e-9)
    p = backproject_pixel(f, 3.5, 7.5, depth[7, 3])
    np.testing.assert_allclose(p, pts[7 * 32 + 3], atol=1e-12)


def test_masks_and_invalid_depth_select_points():
    depth = np.full((10, 10), 0.8)
    depth[0, 0] = np.inf
    depth[0, 1] = 0.0
    depth[0, 2] = np.nan
    mask = np.zeros((10, 10), bool)
    mask[0, :5] = True
    assert backproject(_frame(depth), mask).shape == (2, 3)


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"rgb": np.zeros((4, 4))}, r"rgb must have shape \(H, W, 3\)"),
    ({"depth": np.zeros((4, 5))}, r"depth must have shape \(4, 4\)"),
    ({"intrinsics": np.eye(2)}, r"intrinsics must be a \(3, 3\) pinhole matrix"),
    ({"extrinsics": np.eye(3)}, r"extrinsics must be a \(4, 4\) rigid transform"),
    ({"extrinsics": np.diag([2.0, 1, 1, 1])}, "not orthonormal"),
    ({"segmentation": np.zeros((3, 3))}, r"segmentation must have shape \(4, 4\)"),
])
def test_malformed_frames_are_rejected(kwargs, pattern):
    args = {"rgb": np.zeros((4, 4, 3), np.uint8), "depth": np.ones((4, 4)),
            "intrinsics": np.array([[10.0, 0, 2], [0, 10.0, 2], [0, 0, 1]]),
            "extrinsics": np.eye(4)}
    args.update(kwargs)
    with pytest.raises(PerceptionError, match=pattern):
        RGBDFrame(**args)


def test_a_wrong_mask_shape_is_rejected():
    with pytest.raises(PerceptionError, match="mask shape"):
        backproject(_frame(np.ones((4, 4))), np.ones((3, 3), bool))
