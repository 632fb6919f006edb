"""Perception: RGB-D + instance masks + labels -> a typed :class:`stepstl.world.Scene`.

numpy only; the segmenter and the labeler are plug-in interfaces (:class:`Segmenter`,
:class:`Labeler`). In simulation ``stepstl.sim`` provides frames with a segmentation channel
and a label channel (category and colour words); names and roles follow from the words
(:mod:`stepstl.perception.labels`), poses and sizes from the back-projected points.
"""

from stepstl.perception.camera import RGBDFrame, backproject, backproject_pixel, project
from stepstl.perception.estimate import EstimatorConfig, estimate_pose, fit_circle, wrap_yaw
from stepstl.perception.interfaces import (
    REFERENCE_COLORS,
    InstanceMask,
    LabelChannelLabeler,
    Labeler,
    MaskGenerator,
    MaskGeneratorSegmenter,
    MaskLabel,
    SegmentationChannelSegmenter,
    Segmenter,
    TableLabeler,
    color_name,
)
from stepstl.perception.labels import category_role, category_shape, entity_name
from stepstl.perception.tracking import (
    PERCEPTION_MODES,
    PerceivedEnv,
    PerceptionConfig,
    PerceptionUpdate,
)
from stepstl.perception.pipeline import (
    Detection,
    detect,
    occluded_fraction,
    perceive,
    pose_errors,
)

__all__ = [
    "PERCEPTION_MODES", "PerceivedEnv", "PerceptionConfig", "PerceptionUpdate",
    "REFERENCE_COLORS", "Detection", "EstimatorConfig", "InstanceMask", "LabelChannelLabeler",
    "Labeler", "MaskGenerator", "MaskGeneratorSegmenter", "MaskLabel", "RGBDFrame",
    "SegmentationChannelSegmenter", "Segmenter", "TableLabeler", "backproject",
    "backproject_pixel", "category_role", "category_shape", "color_name", "detect",
    "entity_name", "estimate_pose", "fit_circle", "occluded_fraction", "perceive",
    "pose_errors", "project", "wrap_yaw",
]
