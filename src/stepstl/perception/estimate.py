"""Object pose and footprint from the back-projected points of one instance mask.

The estimator works on the visible top surface, which a camera above the table always sees:

1. ``z_top`` is a high percentile of the points' heights (robust to a few stray pixels);
2. the *top-surface points* are those within ``top_band`` of ``z_top`` - the top face of a
   cube, the rim of a mug or bowl, the face of a plate;
3. the centre in the table plane is the middle of their extent along the object's axes (a
   face or a rim is symmetric about the centre, unlike the side walls a perspective camera
   also sees; the extent, unlike the mean, does not shift when a thin rim gains or loses a
   row of pixels on one side);
4. the centre height is ``z_top - h / 2`` with ``h`` the known height when the labeler gives a
   geometry, else the object is taken to stand on the table (``(z_top + table) / 2``);
5. the yaw of a box comes from the 4-fold angular moment of the top face (square) or the
   2-fold moment of all its points (rectangle); a round object's yaw points at whatever sticks
   out beyond its radius
   (a mug's handle, at +x in the mug's frame), or is 0 when nothing does;
6. without a known geometry the footprint radius is the 95th percentile of the points'
   distances from the centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.world import Geometry, Pose


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :func:`estimate_pose`.

    Attributes:
        top_percentile: percentile of point heights taken as the top (0-100).
        top_band: thickness of the top-surface band (m).
        min_points: fewer valid points than this is an error.
        protrusion_ratio: points of a round object farther than this times its radius from
            the centre count as a protrusion (a handle) that gives the yaw.
    """

    top_percentile: float = 97.0
    top_band: float = 0.006
    min_points: int = 5
    protrusion_ratio: float = 1.2


def _box_yaw(xy: np.ndarray, hx: float, hy: float) -> float:
    """Yaw of a box's top face from its points (N, 2), centred; mod pi/2 for squares."""
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    r2 = (xy**2).sum(axis=1)
    if abs(hx - hy) <= 0.1 * max(hx, hy):
        # Square: the corners (at yaw + 45 deg + k 90 deg) dominate the 4th harmonic.
        c = np.sum(r2**2 * np.exp(4j * ang))
        return float(np.angle(-c) / 4.0)
    c = np.sum(r2 * np.exp(2j * ang))  # principal axis of the face
    yaw = float(np.angle(c) / 2.0)
    return yaw if hx > hy else yaw + math.pi / 2


def _protrusion_yaw(points: np.ndarray, centre_xy: np.ndarray, radius: float,
                    cfg: EstimatorConfig) -> float:
    """Direction of what sticks out of a round object (a mug's handle), or 0 if nothing does."""
    off = points[:, :2] - centre_xy
    d = np.linalg.norm(off, axis=1)
    out = off[d > radius * cfg.protrusion_ratio]
    if len(out) < cfg.min_points:
        return 0.0
    m = out.mean(axis=0)
    return float(math.atan2(m[1], m[0]))


def wrap_yaw(yaw: float, period: float = 2 * math.pi) -> float:
    """Wrap an angle into ``[-period/2, period/2)``."""
    return (yaw + period / 2) % period - period / 2


def estimate_pose(points: np.ndarray, geometry: Geometry | None, table_height: float = 0.0,
                  config: EstimatorConfig | None = None) -> tuple[Pose, Geometry]:
    """Pose (bounding-volume centre, yaw) and geometry of one object from its points.

    Args:
        points: world-frame points of the object's mask, shape (M, 3).
        geometry: the known geometry of the object's kind, or ``None`` to estimate one.
        table_height: z of the table top (m).
        config: estimator settings.

    Returns:
        ``(pose, geometry)``; the geometry is ``geometry`` itself when given.

    Raises:
        PerceptionError: fewer than ``config.min_points`` points.
    """
    cfg = config or EstimatorConfig()
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise PerceptionError(f"points must have shape (M, 3), got {p.shape}")
    if len(p) < cfg.min_points:
        raise PerceptionError(f"only {len(p)} valid depth points on the object; need at least "
                              f"{cfg.min_points} (is it occluded or outside the view?)")
    z_top = float(np.percentile(p[:, 2], cfg.top_percentile))
    top = p[p[:, 2] >= z_top - cfg.top_band]
    centre_xy = 0.5 * (top[:, :2].min(axis=0) + top[:, :2].max(axis=0))
    yaw = 0.0
    if geometry is not None:
        z = z_top - 0.5 * geometry.height
        if geometry.shape == "box":
            hx, hy = geometry.size[0], geometry.size[1]
            # A square's yaw comes from its top face; a rectangle's principal axis from the
            # whole silhouette, which stays filled when a thin rim breaks up into pixels.
            face = top if abs(hx - hy) <= 0.1 * max(hx, hy) else p
            yaw = _box_yaw(face[:, :2] - face[:, :2].mean(axis=0), hx, hy)
            c, s = math.cos(yaw), math.sin(yaw)
            rot = np.array([[c, -s], [s, c]])
            local = top[:, :2] @ rot  # coordinates along the box's own axes
            centre_xy = rot @ (0.5 * (local.min(axis=0) + local.max(axis=0)))
        elif geometry.shape == "cylinder":
            yaw = _protrusion_yaw(p, centre_xy, geometry.radius, cfg)
        out_geom = geometry
    else:
        z = 0.5 * (z_top + table_height)
        d = np.linalg.norm(p[:, :2] - centre_xy, axis=1)
        radius = max(float(np.percentile(d, 95.0)), 1e-3)
        half_h = max(0.5 * (z_top - table_height), 1e-3)
        out_geom = Geometry("cylinder", (radius, half_h))
    return Pose((float(centre_xy[0]), float(centre_xy[1]), float(z)), float(yaw)), out_geom
