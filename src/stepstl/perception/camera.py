"""RGB-D frames and the pinhole camera model (numpy only).

Conventions: OpenCV camera frame (x right, y down, z forward along the optical axis); pixel
``(row i, column j)`` has its centre at ``u = j + 0.5``, ``v = i + 0.5``; depth is planar (the
camera-frame ``z`` of the surface point, metres, 0 or non-finite where nothing was seen);
extrinsics are the camera-to-world transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stepstl.errors import PerceptionError


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """One registered RGB-D capture with its calibration.

    Attributes:
        rgb: colour image, shape (H, W, 3), uint8.
        depth: planar depth in metres, shape (H, W), float.
        intrinsics: pinhole matrix ``K``, shape (3, 3).
        extrinsics: camera-to-world transform, shape (4, 4).
        segmentation: optional instance ids, shape (H, W), int (negative = no instance); a
            simulator or an external segmenter may fill it.
        camera: name of the camera, for messages.
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    segmentation: np.ndarray | None = None
    camera: str = "camera"

    def __post_init__(self) -> None:
        rgb, depth = np.asarray(self.rgb), np.asarray(self.depth)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise PerceptionError(f"RGBDFrame.rgb must have shape (H, W, 3), got {rgb.shape}")
        if depth.shape != rgb.shape[:2]:
            raise PerceptionError(f"RGBDFrame.depth must have shape {rgb.shape[:2]} to match rgb, "
                                  f"got {depth.shape}; register depth to the colour image first")
        k = np.asarray(self.intrinsics, dtype=float)
        if k.shape != (3, 3) or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise PerceptionError(f"RGBDFrame.intrinsics must be a (3, 3) pinhole matrix with "
                                  f"positive focal lengths, got {k.tolist()}")
        t = np.asarray(self.extrinsics, dtype=float)
        if t.shape != (4, 4) or not np.allclose(t[3], [0, 0, 0, 1]):
            raise PerceptionError(f"RGBDFrame.extrinsics must be a (4, 4) rigid transform "
                                  f"(camera to world), got shape {t.shape}")
        if not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-6):
            raise PerceptionError("RGBDFrame.extrinsics rotation block is not orthonormal; pass "
                                  "the camera-to-world rigid transform")
        if self.segmentation is not None and np.asarray(self.segmentation).shape != rgb.shape[:2]:
            raise PerceptionError(f"RGBDFrame.segmentation must have shape {rgb.shape[:2]}, got "
                                  f"{np.asarray(self.segmentation).shape}")
        object.__setattr__(self, "rgb", rgb)
        object.__setattr__(self, "depth", depth.astype(float, copy=False))
        object.__setattr__(self, "intrinsics", k)
        object.__setattr__(self, "extrinsics", t)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return self.depth.shape  # type: ignore[return-value]


def backproject(frame: RGBDFrame, mask: np.ndarray | None = None) -> np.ndarray:
    """World-frame points of the pixels in ``mask`` that have valid depth.

    Args:
        frame: the capture.
        mask: boolean pixel mask, shape (H, W); ``None`` means every pixel.

    Returns:
        Points, shape (M, 3), in metres, M = masked pixels with finite positive depth.
    """
    depth = frame.depth
    sel = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise PerceptionError(f"mask shape {mask.shape} does not match the frame {depth.shape}")
        sel &= mask
    rows, cols = np.nonzero(sel)
    z = depth[rows, cols]
    k = frame.intrinsics
    x = (cols + 0.5 - k[0, 2]) * z / k[0, 0]
    y = (rows + 0.5 - k[1, 2]) * z / k[1, 1]
    cam = np.stack([x, y, z], axis=1)
    t = frame.extrinsics
    return cam @ t[:3, :3].T + t[:3, 3]


def backproject_pixel(frame: RGBDFrame, u: float, v: float, z: float) -> np.ndarray:
    """World point (3,) of pixel ``(u, v)`` (column, row; centres at +0.5) at planar depth z."""
    k = frame.intrinsics
    cam = np.array([(u - k[0, 2]) * z / k[0, 0], (v - k[1, 2]) * z / k[1, 1], z])
    t = frame.extrinsics
    return t[:3, :3] @ cam + t[:3, 3]


def project(frame: RGBDFrame, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates ``(u, v)`` of world points, shape (M, 2); inverse of back-projection.

    Args:
        frame: gives the calibration.
        points: world points, shape (M, 3).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    t = frame.extrinsics
    cam = (p - t[:3, 3]) @ t[:3, :3]
    k = frame.intrinsics
    return np.stack([k[0, 0] * cam[:, 0] / cam[:, 2] + k[0, 2],
                     k[1, 1] * cam[:, 1] / cam[:, 2] + k[1, 2]], axis=1)
