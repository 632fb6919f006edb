"""The perception pipeline: RGB-D frame -> instance masks -> labels -> poses -> Scene.

The seed system's steps, with plug-in segmenter and labeler: instance masks over the
workspace, a label per mask, each mask's pixels back-projected through the intrinsics with the
depth channel to world-frame points, a pose and footprint estimated from them, and the typed
role attached (from the label's words).

Heights need to know what an object stands on: after every mask is localized, an object whose
centre lies over another object at least about as wide with a lower *surface* (the top of a cube or plate, the floor
of a hollow container such as a bowl, tray or chest, seen through its opening) stands on the
highest such surface; otherwise on the table (a cube needs none: its height is its edge). Each detection also records how much of its
outline borders something nearer to the camera (``occluded``: the arm, a stacked cube), so a
caller can hold an earlier estimate instead of trusting a partial view.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.perception.camera import RGBDFrame, backproject
from stepstl.perception.estimate import EstimatorConfig, estimate_pose, top_height
from stepstl.perception.interfaces import Labeler, MaskLabel, Segmenter
from stepstl.world import Entity, Geometry, Platform, Pose, Scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Detection:
    """One perceived entity.

    Attributes:
        label: what the labeler said (name, label, role, known geometry).
        pose: estimated pose (bounding-volume centre, yaw).
        geometry: known or estimated geometry.
        pixels: pixels in the mask.
        points: back-projected points used.
        centroid_px: mask centroid ``(u, v)`` in pixels.
        top: height of the top surface (m).
        surface: height something put on or in it would rest at (its top, or the floor of a
            hollow container) (m).
        support: height of the surface it stands on (m).
        occluded: fraction of the mask's outline next to a nearer surface (0 = fully seen).
    """

    label: MaskLabel
    pose: Pose
    geometry: Geometry
    pixels: int
    points: int
    centroid_px: tuple[float, float]
    top: float = 0.0
    surface: float = 0.0
    support: float = 0.0
    occluded: float = 0.0

    def entity(self) -> Entity:
        """The :class:`stepstl.world.Entity` for this detection."""
        return Entity(name=self.label.name, label=self.label.label, role=self.label.role,
                      geometry=self.geometry, pose=self.pose)


def occluded_fraction(frame: RGBDFrame, mask: np.ndarray, margin: float = 0.01) -> float:
    """Fraction of the mask's outline pixels with an outside neighbour nearer by ``margin`` (m).

    Args:
        frame: the capture (its depth is read).
        mask: boolean mask, shape (H, W).
        margin: how much nearer (planar depth, m) a neighbour must be to count as an occluder.
    """
    m = np.asarray(mask, bool)
    depth = np.where(np.isfinite(frame.depth) & (frame.depth > 0), frame.depth, np.inf)
    edge = np.zeros_like(m)
    hidden = np.zeros_like(m)
    for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
        nb_mask = np.roll(m, shift, axis=axis)
        nb_depth = np.roll(depth, shift, axis=axis)
        border = m & ~nb_mask
        edge |= border
        hidden |= border & (nb_depth < depth - margin)
    n = int(edge.sum())
    return float(hidden.sum()) / n if n else 0.0


def _surface(points: np.ndarray, pose: Pose, geom: Geometry, top: float, band: float) -> float:
    """The top of a solid object, or the floor of a hollow one seen through its opening."""
    inner = 0.6 * geom.inner_radius
    d = np.linalg.norm(points[:, :2] - np.asarray(pose.position[:2]), axis=1)
    inside = points[d <= inner]
    if len(inside) >= 5:
        low = inside[inside[:, 2] < top - 2 * band]
        if len(low) >= 0.3 * len(inside):  # mostly below the rim: it is open
            return float(np.percentile(low[:, 2], 50.0))
    return top


def detect(frame: RGBDFrame, segmenter: Segmenter, labeler: Labeler, *,
           table_height: float = 0.0, config: EstimatorConfig | None = None) -> list[Detection]:
    """Segment, label and localize every instance in ``frame``.

    Instances the labeler drops, or with too few valid depth points, are skipped (logged at
    debug level). When two masks get the same name the larger one is kept.

    Returns:
        Detections sorted by name.
    """
    cfg = config or EstimatorConfig()
    best: dict[str, tuple[Detection, np.ndarray, float]] = {}
    fx = float(frame.intrinsics[0, 0])
    camera_xy = tuple(frame.extrinsics[:2, 3])
    for inst in segmenter.segment(frame):
        lab = labeler.label(frame, inst)
        if lab is None:
            continue
        pts = backproject(frame, inst.mask)
        if len(pts) < cfg.min_points:
            log.debug("dropping %s: %d depth points", lab.name, len(pts))
            continue
        z = frame.depth[inst.mask]
        pixel = float(np.median(z[np.isfinite(z) & (z > 0)])) / fx
        pose, geom = estimate_pose(pts, lab.geometry, table_height, cfg, shape=lab.fit_shape,
                                   pixel=pixel, camera_xy=camera_xy)
        top = top_height(pts, cfg)
        det = Detection(label=lab, pose=pose, geometry=geom, pixels=inst.pixels,
                        points=len(pts), centroid_px=inst.centroid(), top=top,
                        surface=_surface(pts, pose, geom, top, cfg.top_band),
                        support=table_height, occluded=occluded_fraction(frame, inst.mask))
        if lab.name not in best or best[lab.name][0].pixels < det.pixels:
            best[lab.name] = (det, pts, pixel)
    dets = {k: v[0] for k, v in best.items()}
    for name, (det, pts, pixel) in best.items():
        if det.label.geometry is not None or det.label.fit_shape == "cube":
            continue
        xy = np.asarray(det.pose.position[:2])
        # it stands on a lower surface under its centre, of something at least about as wide
        under = [o.surface for o in dets.values() if o is not det
                 and o.surface < det.top - 2 * cfg.top_band
                 and o.geometry.radius >= 0.8 * det.geometry.radius
                 and np.linalg.norm(xy - np.asarray(o.pose.position[:2])) < o.geometry.inner_radius]
        if under:
            support = max(under)
            pose, geom = estimate_pose(pts, None, table_height, cfg, shape=det.label.fit_shape,
                                       support=support, pixel=pixel)
            dets[name] = replace(det, pose=pose, geometry=geom, support=support)
    return [dets[k] for k in sorted(dets)]


def perceive(frame: RGBDFrame, segmenter: Segmenter, labeler: Labeler, platform: Platform, *,
             config: EstimatorConfig | None = None, require: tuple[str, ...] = ()) -> Scene:
    """Build a :class:`stepstl.world.Scene` from one RGB-D capture.

    Args:
        frame: the capture.
        segmenter: instance masks.
        labeler: names, labels, roles and known geometry.
        platform: platform metadata for the scene (workspace, table height, dt).
        config: estimator settings.
        require: entity names that must be found.

    Raises:
        PerceptionError: an entity in ``require`` was not seen.
    """
    dets = detect(frame, segmenter, labeler, table_height=platform.table_height, config=config)
    seen = {d.label.name for d in dets}
    missing = [n for n in require if n not in seen]
    if missing:
        raise PerceptionError(
            f"perception from camera {frame.camera!r} did not find {missing}; it saw "
            f"{sorted(seen)}. Move the arm out of the view or use another camera"
        )
    return Scene(entities=tuple(d.entity() for d in dets), platform=platform)


def pose_errors(scene: Scene, truth: Scene) -> dict[str, float]:
    """Position error (m) of each entity of ``scene`` against the same entity in ``truth``."""
    return {
        e.name: float(np.linalg.norm(np.subtract(e.pose.position, truth.get(e.name).pose.position)))
        for e in scene.entities if e.name in truth
    }
