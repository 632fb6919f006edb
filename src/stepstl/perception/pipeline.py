"""The perception pipeline: RGB-D frame -> instance masks -> labels -> poses -> Scene.

The seed system's steps, with plug-in segmenter and labeler: instance masks over the
workspace, a label per mask, each mask's pixels back-projected through the intrinsics with the
depth channel to world-frame points, a pose and circular footprint estimated from them, and
the typed role attached.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.perception.camera import RGBDFrame, backproject
from stepstl.perception.estimate import EstimatorConfig, estimate_pose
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
    """

    label: MaskLabel
    pose: Pose
    geometry: Geometry
    pixels: int
    points: int
    centroid_px: tuple[float, float]

    def entity(self) -> Entity:
        """The :class:`stepstl.world.Entity` for this detection."""
        return Entity(name=self.label.name, label=self.label.label, role=self.label.role,
                      geometry=self.geometry, pose=self.pose)


def detect(frame: RGBDFrame, segmenter: Segmenter, labeler: Labeler, *,
           table_height: float = 0.0, config: EstimatorConfig | None = None) -> list[Detection]:
    """Segment, label and localize every instance in ``frame``.

    Instances the labeler drops, or with too few valid depth points, are skipped (logged at
    debug level). When two masks get the same name the larger one is kept.

    Returns:
        Detections sorted by name.
    """
    cfg = config or EstimatorConfig()
    best: dict[str, Detection] = {}
    for inst in segmenter.segment(frame):
        lab = labeler.label(frame, inst)
        if lab is None:
            continue
        pts = backproject(frame, inst.mask)
        if len(pts) < cfg.min_points:
            log.debug("dropping %s: %d depth points", lab.name, len(pts))
            continue
        pose, geom = estimate_pose(pts, lab.geometry, table_height, cfg)
        det = Detection(label=lab, pose=pose, geometry=geom, pixels=inst.pixels,
                        points=len(pts), centroid_px=inst.centroid())
        if lab.name not in best or best[lab.name].pixels < det.pixels:
            best[lab.name] = det
    return [best[k] for k in sorted(best)]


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
