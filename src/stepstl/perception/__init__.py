"""Perception: RGB-D + instance masks + labels -> a typed :class:`stepstl.world.Scene`.

numpy only; the segmenter and the labeler are plug-in interfaces (:class:`Segmenter`,
:class:`Labeler`). In simulation ``stepstl.sim`` provides frames with a segmentation channel
and a labeler built from the model's names.
"""

from stepstl.perception.camera import RGBDFrame, backproject, backproject_pixel, project
from stepstl.perception.estimate import EstimatorConfig, estimate_pose, wrap_yaw
from stepstl.perception.interfaces import (
    REFERENCE_COLORS,
    InstanceMask,
    Labeler,
    MaskLabel,
    SegmentationChannelSegmenter,
    Segmenter,
    TableLabeler,
    color_name,
)
from stepstl.perception.pipeline import Detection, detect, perceive, pose_errors

__all__ = [
    "REFERENCE_COLORS", "Detection", "EstimatorConfig", "InstanceMask", "Labeler", "MaskLabel",
    "RGBDFrame", "SegmentationChannelSegmenter", "Segmenter", "TableLabeler", "backproject",
    "backproject_pixel", "color_name", "detect", "estimate_pose", "perceive", "pose_errors",
    "project", "wrap_yaw",
]
