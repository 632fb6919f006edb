"""Object pose and footprint from the back-projected points of one instance mask.

The estimator works on the visible top surface, which a camera above the table always sees:

1. ``z_top`` is a high percentile of the points' heights (robust to a few stray pixels);
2. the *top-surface points* are those within ``top_band`` of ``z_top`` - the top face of a
   cube, the rim of a mug or bowl, the face of a plate;
3. the centre in the table plane is their mean (a face or a rim is symmetric about the
   centre, unlike the side walls a perspective camera also sees);
4. the centre height is ``z_top - h / 2`` with ``h`` the known height when the labeler gives a
   geometry, else the object is taken to stand on the table (``(z_top + table) / 2``);
5. the yaw of a box comes from the 4-fold (square) or 2-fold (rectangle) angular moment of the
   top-surface points; round objects get yaw 0;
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
    """

    top_percentile: float = 97.0
    top_band: float = 0.006
    min_points: int = 5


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
    centre_xy = top[:, :2].mean(axis=0)
    yaw = 0.0
    if geometry is not None:
        z = z_top - 0.5 * geometry.height
        if geometry.shape == "box":
            yaw = _box_yaw(top[:, :2] - centre_xy, geometry.size[0], geometry.size[1])
        out_geom = geometry
    else:
        z = 0.5 * (z_top + table_height)
        d = np.linalg.norm(p[:, :2] - centre_xy, axis=1)
        radius = max(float(np.percentile(d, 95.0)), 1e-3)
        half_h = max(0.5 * (z_top - table_height), 1e-3)
        out_geom = Geometry("cylinder", (radius, half_h))
    return Pose((float(centre_xy[0]), float(centre_xy[1]), float(z)), float(yaw)), out_geom
