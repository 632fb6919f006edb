"""Object pose and geometry from the back-projected points of one instance mask.

The estimator works on the visible top surface, which a camera above the table always sees:

1. ``z_top`` is the median height of the points near a high percentile of the points'
   heights (robust to a few stray pixels and to depth noise);
2. the *top-surface points* are those within ``top_band`` of ``z_top`` - the top face of a
   cube, the rim of a mug or bowl, the face of a plate;
3. the centre in the table plane is the middle of their extent along the object's axes (a
   face or a rim is symmetric about the centre, unlike the side walls a perspective camera
   also sees; the extent, unlike the mean, does not shift when a thin rim gains or loses a
   row of pixels on one side); for a round object it is the centre of the circle fitted to
   the outline of the top surface;
4. with a known geometry the centre height is ``z_top - h / 2``; without one the object
   stands on ``support`` (the table, or the surface of the object under it, found by
   :func:`stepstl.perception.detect`) and its height is ``z_top - support``;
5. the yaw of a box comes from the 4-fold angular moment of the top face (square) or the
   2-fold moment of all its points (rectangle); a round object's yaw points at whatever sticks
   out beyond its radius (a mug's handle, at +x in the mug's frame), or is 0 when nothing does;
6. without a known geometry the sizes come from the points: a box's half-extents are half the
   top face's extent along its axes (the side walls a perspective view shows reach the true
   outline), a cube's edge is the longer of its two (so a face half hidden under a stacked
   cube still gives the edge, and the centre is moved away from the camera by the hidden
   part), a cylinder's or disc's radius is that of a circle fitted (least squares, outliers
   dropped) to the outermost top-surface point in each direction plus half a pixel (pixel
   centres lie on average half a pixel inside the true outline).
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
        outline_tolerance: outline points farther than this (m) from the fitted circle are
            dropped and the circle refitted (an occluder's edge, a handle).
        square_ratio: a top face whose spread along its major axis is at most this times
            that along its minor axis is a square (its yaw is then known mod 90 degrees).
        hidden_face_ratio: a cube's top face seen shorter than this fraction of its edge
            along one axis is partly hidden (by a cube on it).
    """

    top_percentile: float = 97.0
    top_band: float = 0.006
    min_points: int = 5
    protrusion_ratio: float = 1.2
    outline_tolerance: float = 0.003
    square_ratio: float = 1.15
    hidden_face_ratio: float = 0.8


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


def top_height(points: np.ndarray, config: EstimatorConfig | None = None) -> float:
    """Height of the top surface: the median of the points within ``top_band`` below the
    ``top_percentile`` height (the percentile alone rides up with depth noise)."""
    cfg = config or EstimatorConfig()
    z = np.asarray(points, float)[:, 2]
    hi = float(np.percentile(z, cfg.top_percentile))
    return float(np.median(z[z >= hi - cfg.top_band]))


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares (Kasa) circle through points, shape (N, 2): ``(centre (2,), radius)``.

    Raises:
        PerceptionError: fewer than 3 points, or all on a line.
    """
    p = np.asarray(xy, dtype=float)
    if len(p) < 3:
        raise PerceptionError(f"a circle needs at least 3 outline points, got {len(p)}")
    m = p.mean(axis=0)
    q = p - m
    a = np.column_stack([2.0 * q, np.ones(len(q))])
    b = (q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    c = sol[:2]
    r2 = sol[2] + c @ c
    if not np.all(np.isfinite(sol)) or r2 <= 0:
        raise PerceptionError("the outline points lie on a line; no circle fits them")
    return c + m, float(math.sqrt(r2))


def outline(xy: np.ndarray, centre: np.ndarray, bins: int = 48) -> np.ndarray:
    """The farthest point from ``centre`` in each of ``bins`` angular sectors, shape (<=bins, 2)."""
    off = xy - centre
    ang = np.floor((np.arctan2(off[:, 1], off[:, 0]) + math.pi) / (2 * math.pi) * bins)
    ang = np.clip(ang.astype(int), 0, bins - 1)
    d = (off**2).sum(axis=1)
    order = np.lexsort((-d, ang))  # by sector, farthest first
    first = np.ones(len(order), bool)
    first[1:] = ang[order][1:] != ang[order][:-1]
    return xy[order[first]]


def _round_footprint(top: np.ndarray, cfg: EstimatorConfig) -> tuple[np.ndarray, float]:
    """Centre and radius of a round top surface (a rim or a face) from its outline."""
    xy = top[:, :2]
    centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    pts = outline(xy, centre)
    if len(pts) < 3:
        return centre, max(float(np.linalg.norm(xy - centre, axis=1).max()), 1e-3)
    for _ in range(3):  # refit without the outline points an occluder or a sliver moved
        c, r = fit_circle(pts)
        res = np.abs(np.linalg.norm(pts - c, axis=1) - r)
        keep = res <= max(cfg.outline_tolerance, 2.5 * float(np.median(res)))
        if keep.all() or keep.sum() < max(6, len(pts) // 2):
            break
        pts = pts[keep]
    return c, r


def estimate_pose(points: np.ndarray, geometry: Geometry | None, table_height: float = 0.0,
                  config: EstimatorConfig | None = None, *, shape: str = "cylinder",
                  support: float | None = None, pixel: float = 0.0,
                  camera_xy: tuple[float, float] | None = None) -> tuple[Pose, Geometry]:
    """Pose (bounding-volume centre, yaw) and geometry of one object from its points.

    Args:
        points: world-frame points of the object's mask, shape (M, 3).
        geometry: the known geometry of the object's kind, or ``None`` to estimate one.
        table_height: z of the table top (m).
        config: estimator settings.
        shape: without a known geometry, the class fitted: ``cube``, ``box``, ``cylinder`` or
            ``disc``.
        support: height of the surface the object stands on (default ``table_height``);
            a cube ignores it (its height is its edge).
        pixel: size of one pixel at the object (m), added as half a pixel to fitted radii.
        camera_xy: where the camera is in the table plane; a cube whose top face is seen
            shorter along one axis than the other (something stands on it) extends away
            from the camera.

    Returns:
        ``(pose, geometry)``; the geometry is ``geometry`` itself when given.

    Raises:
        PerceptionError: fewer than ``config.min_points`` points, or an unknown ``shape``.
    """
    cfg = config or EstimatorConfig()
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise PerceptionError(f"points must have shape (M, 3), got {p.shape}")
    if len(p) < cfg.min_points:
        raise PerceptionError(f"only {len(p)} valid depth points on the object; need at least "
                              f"{cfg.min_points} (is it occluded or outside the view?)")
    if geometry is None and shape not in ("cube", "box", "cylinder", "disc"):
        raise PerceptionError(f"shape must be 'cube', 'box', 'cylinder' or 'disc', got "
                              f"{shape!r}")
    z_top = top_height(p, cfg)
    top = p[p[:, 2] >= z_top - cfg.top_band]
    centre_xy = 0.5 * (top[:, :2].min(axis=0) + top[:, :2].max(axis=0))
    yaw = 0.0
    if geometry is not None:
        z = z_top - 0.5 * geometry.height
        if geometry.shape == "box":
            hx, hy = geometry.size[0], geometry.size[1]
            yaw, centre_xy, _ = _box_fit(p, top, abs(hx - hy) <= 0.1 * max(hx, hy), hx > hy)
        elif geometry.shape == "cylinder":
            yaw = _protrusion_yaw(p, centre_xy, geometry.radius, cfg)
        return Pose((float(centre_xy[0]), float(centre_xy[1]), float(z)), float(yaw)), geometry
    base = table_height if support is None else float(support)
    half_h = max(0.5 * (z_top - base), 5e-4)
    z = base + half_h
    if shape == "cube":
        # A face seen whole is square; a face half hidden under a stacked cube shows as a
        # strip along its visible edge, whose direction is the strip's principal axis (the
        # 4-fold moment of a strip points 45 degrees off it).
        if _is_square(top[:, :2], cfg):
            yaw, centre_xy, half = _box_fit(p, top, True, True)
        else:
            yaw, centre_xy, half = _box_fit(top, top, False, True)
        a = float(max(half))
        short = int(np.argmin(half))
        if half[short] < cfg.hidden_face_ratio * a and camera_xy is not None:
            c, s = math.cos(yaw), math.sin(yaw)
            axis = np.array([c, s]) if short == 0 else np.array([-s, c])
            away = np.sign(axis @ (centre_xy - np.asarray(camera_xy, float))) or 1.0
            centre_xy = centre_xy + away * (a - float(half[short])) * axis
        a = max(a, 1e-3)
        return (Pose((float(centre_xy[0]), float(centre_xy[1]), z_top - a), float(yaw)),
                Geometry("box", (a, a, a)))
    if shape == "box":
        square = _is_square(top[:, :2], cfg)
        yaw, centre_xy, half = _box_fit(p, top, square, True)
        hx, hy = (float(v) for v in half)
        if not square and hy > hx:  # keep hx along the box's yaw the longer side
            hx, hy = hy, hx
            yaw = wrap_yaw(yaw + math.pi / 2, math.pi)
        out_geom = Geometry("box", (max(hx, 1e-3), max(hy, 1e-3), half_h))
    else:
        centre_xy, radius = _round_footprint(top, cfg)
        radius = max(radius + 0.5 * pixel, 1e-3)
        if shape == "disc":
            out_geom = Geometry("disc", (radius,))
        else:
            yaw = _protrusion_yaw(p, centre_xy, radius, cfg)
            out_geom = Geometry("cylinder", (radius, half_h))
    return Pose((float(centre_xy[0]), float(centre_xy[1]), float(z)), float(yaw)), out_geom


def _is_square(xy: np.ndarray, cfg: EstimatorConfig) -> bool:
    """Whether a top face's points spread alike along every axis (a square, or a circle)."""
    if len(xy) < 3:
        return True
    ev = np.linalg.eigvalsh(np.cov((xy - xy.mean(axis=0)).T))
    return bool(math.sqrt(max(ev[1], 1e-12) / max(ev[0], 1e-12)) <= cfg.square_ratio)


def _box_fit(p: np.ndarray, top: np.ndarray, square: bool, x_longer: bool
             ) -> tuple[float, np.ndarray, np.ndarray]:
    """Yaw, centre (2,) and half-extents (2,) of a box along its own axes."""
    # A square's yaw comes from its top face; a rectangle's principal axis from the whole
    # silhouette, which stays filled when a thin rim breaks up into pixels.
    face = top if square else p
    hx, hy = (1.0, 1.0) if square else ((2.0, 1.0) if x_longer else (1.0, 2.0))
    yaw = _box_yaw(face[:, :2] - face[:, :2].mean(axis=0), hx, hy)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    local = top[:, :2] @ rot  # coordinates along the box's own axes
    lo, hi = local.min(axis=0), local.max(axis=0)
    return yaw, rot @ (0.5 * (lo + hi)), 0.5 * (hi - lo)
