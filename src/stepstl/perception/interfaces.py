"""Plug-in interfaces of the perception pipeline, and the implementations that need no model.

A *segmenter* turns a frame into instance masks: :class:`SegmentationChannelSegmenter` reads
the simulator's segmentation channel; :class:`MaskGeneratorSegmenter` wraps any
Segment-Anything-style automatic mask generator (``generate(rgb) -> [{"segmentation": (H, W)
bool, "predicted_iou": float, ...}]``, the format of ``segment_anything``'s
``SamAutomaticMaskGenerator``) for a real camera.

A *labeler* says what a mask shows, as words: a :class:`stepstl.world.Label` (category and
colour). :meth:`MaskLabel.from_label` derives the entity name and role from those words alone
(:mod:`stepstl.perception.labels`); the pose and the sizes always come from the back-projected
points. Labelers: :class:`LabelChannelLabeler` (the simulator's per-instance label text),
:class:`stepstl.perception.heuristic.HeuristicLabeler` (colour and shape measured on the image
and the points) and :class:`stepstl.perception.vlm.VLMLabeler` (a vision-language model behind
the OpenAI-compatible client). :class:`TableLabeler` looks labels up by instance id, with an
optional known geometry per entry, for tests and for callers that know their objects' sizes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.perception.camera import RGBDFrame
from stepstl.perception.labels import category_role, category_shape, entity_name
from stepstl.world import Geometry, Label, Role


@dataclass(frozen=True, eq=False)
class InstanceMask:
    """One instance found by a segmenter.

    Attributes:
        mask: boolean pixel mask, shape (H, W).
        instance_id: the segmenter's id for it (stable within one frame).
        score: confidence in [0, 1].
    """

    mask: np.ndarray
    instance_id: int
    score: float = 1.0

    @property
    def pixels(self) -> int:
        """Number of pixels in the mask."""
        return int(np.count_nonzero(self.mask))

    def centroid(self) -> tuple[float, float]:
        """Pixel-space centroid ``(u, v)`` (column, row, centres at +0.5)."""
        rows, cols = np.nonzero(self.mask)
        if rows.size == 0:
            raise PerceptionError(f"instance {self.instance_id} has an empty mask")
        return float(cols.mean() + 0.5), float(rows.mean() + 0.5)


@dataclass(frozen=True)
class MaskLabel:
    """What a labeler says about one mask.

    Attributes:
        name: canonical entity name (``red_cube``).
        label: category, colour and size words.
        role: typed role of the entity.
        geometry: the known shape and size of that kind of object, or ``None`` (the usual
            case) to have the pipeline estimate one from the points.
        shape: the geometry class fitted when ``geometry`` is None (``box``, ``cylinder``,
            ``disc``); None derives it from the category.
    """

    name: str
    label: Label
    role: Role
    geometry: Geometry | None = None
    shape: str | None = None

    @classmethod
    def from_label(cls, label: Label) -> MaskLabel:
        """Name, role and shape class from the label's words alone (no known geometry)."""
        return cls(name=entity_name(label), label=label, role=category_role(label),
                   shape=category_shape(label))

    @property
    def fit_shape(self) -> str:
        """The geometry class the estimator fits (``shape``, else from the category)."""
        return self.shape or category_shape(self.label)


@runtime_checkable
class Segmenter(Protocol):
    """Finds instance masks in a frame."""

    def segment(self, frame: RGBDFrame) -> list[InstanceMask]:
        """Return the instances found in ``frame``."""
        ...


@runtime_checkable
class Labeler(Protocol):
    """Names instance masks."""

    def label(self, frame: RGBDFrame, instance: InstanceMask) -> MaskLabel | None:
        """Return the label of ``instance``, or ``None`` to drop it (not an entity)."""
        ...


class SegmentationChannelSegmenter:
    """Masks from the frame's own segmentation channel (a simulator renders one).

    Args:
        min_pixels: instances with fewer pixels are dropped (slivers behind occluders).
    """

    def __init__(self, min_pixels: int = 12) -> None:
        self.min_pixels = int(min_pixels)

    def segment(self, frame: RGBDFrame) -> list[InstanceMask]:
        """One mask per non-negative id in ``frame.segmentation``.

        Raises:
            PerceptionError: the frame has no segmentation channel.
        """
        if frame.segmentation is None:
            raise PerceptionError(
                f"frame from {frame.camera!r} has no segmentation channel; render one (the "
                f"simulator's seg image) or use a segmenter that works from RGB"
            )
        seg = np.asarray(frame.segmentation)
        out = []
        for i in np.unique(seg):
            if i < 0:
                continue
            m = seg == i
            if np.count_nonzero(m) >= self.min_pixels:
                out.append(InstanceMask(mask=m, instance_id=int(i)))
        return out


@runtime_checkable
class MaskGenerator(Protocol):
    """A Segment-Anything-style automatic mask generator (e.g. ``SamAutomaticMaskGenerator``).

    ``generate(rgb)`` takes an (H, W, 3) uint8 image and returns one dict per mask with at
    least ``"segmentation"`` (an (H, W) boolean array); ``"predicted_iou"`` or
    ``"stability_score"`` are read as the score when present.
    """

    def generate(self, image: np.ndarray) -> list[dict]:
        """Masks found in ``image``."""
        ...


class MaskGeneratorSegmenter:
    """:class:`Segmenter` over a :class:`MaskGenerator` for a real camera.

    Automatic mask generators also return the table, shadows and parts of objects; this keeps
    the masks that look like objects on the table: at least ``min_pixels`` pixels, at most
    ``max_fraction`` of the image, with a score of at least ``min_score``, and with most of
    their valid depth points at least ``min_height`` above the table (which drops the table
    and its texture). Overlapping masks are resolved largest-first by score: a pixel belongs
    to the first kept mask that claims it.

    Args:
        generator: the mask generator.
        table_height: z of the table top (m).
        min_pixels: smallest mask kept.
        max_fraction: largest mask kept, as a fraction of the image.
        min_score: lowest score kept.
        min_height: points lower than this above the table are the table (m).
    """

    def __init__(self, generator: MaskGenerator, *, table_height: float = 0.0,
                 min_pixels: int = 12, max_fraction: float = 0.25, min_score: float = 0.0,
                 min_height: float = 0.003) -> None:
        if not callable(getattr(generator, "generate", None)):
            raise PerceptionError(f"the mask generator must have generate(rgb) -> list of "
                                  f"dicts, got {type(generator).__name__}")
        self.generator = generator
        self.table_height = float(table_height)
        self.min_pixels = int(min_pixels)
        self.max_fraction = float(max_fraction)
        self.min_score = float(min_score)
        self.min_height = float(min_height)

    def segment(self, frame: RGBDFrame) -> list[InstanceMask]:
        """The generator's masks that are objects on the table, disjoint, ids 0, 1, ..."""
        from stepstl.perception.camera import backproject

        raw = self.generator.generate(frame.rgb)
        cands = []
        for i, item in enumerate(raw):
            if not isinstance(item, dict) or "segmentation" not in item:
                raise PerceptionError(f"mask generator output {i} is not a dict with a "
                                      f"'segmentation' array; got {type(item).__name__}")
            m = np.asarray(item["segmentation"], dtype=bool)
            if m.shape != frame.shape:
                raise PerceptionError(f"mask generator output {i} has shape {m.shape}, the "
                                      f"frame {frame.shape}")
            score = float(item.get("predicted_iou", item.get("stability_score", 1.0)))
            cands.append((score, int(m.sum()), m))
        cands.sort(key=lambda c: (-c[0], -c[1]))
        taken = np.zeros(frame.shape, bool)
        out: list[InstanceMask] = []
        limit = self.max_fraction * frame.shape[0] * frame.shape[1]
        for score, n, m in cands:
            m = m & ~taken
            n = int(m.sum())
            if score < self.min_score or n < self.min_pixels or n > limit:
                continue
            pts = backproject(frame, m)
            if len(pts) == 0 or np.median(pts[:, 2]) < self.table_height + self.min_height:
                continue
            taken |= m
            out.append(InstanceMask(mask=m, instance_id=len(out), score=min(max(score, 0.0), 1.0)))
        return out


class LabelChannelLabeler:
    """Label text looked up by instance id: the simulator's per-object category and colour.

    Only the words are looked up; name and role follow from them
    (:meth:`MaskLabel.from_label`) and the geometry from the points.

    Args:
        labels: ``{instance_id: Label}``; ids not in it (the robot, the table) are dropped.
    """

    def __init__(self, labels: Mapping[int, Label]) -> None:
        self.labels = {int(k): v for k, v in labels.items()}

    def label(self, frame: RGBDFrame, instance: InstanceMask) -> MaskLabel | None:
        """The :class:`MaskLabel` of the instance's label text, or ``None``."""
        lab = self.labels.get(instance.instance_id)
        return None if lab is None else MaskLabel.from_label(lab)


class TableLabeler:
    """Labels looked up by instance id (the simulator knows which body each id is).

    Args:
        table: ``{instance_id: MaskLabel}``; ids not in the table are dropped.
    """

    def __init__(self, table: Mapping[int, MaskLabel]) -> None:
        self.table = dict(table)

    def label(self, frame: RGBDFrame, instance: InstanceMask) -> MaskLabel | None:
        """The table's entry for ``instance.instance_id``, or ``None``."""
        return self.table.get(instance.instance_id)


#: Reference colours for :func:`color_name` (sRGB 0-255).
REFERENCE_COLORS: dict[str, tuple[int, int, int]] = {
    "red": (217, 31, 31), "green": (38, 178, 51), "blue": (38, 76, 217),
    "yellow": (242, 217, 38), "pink": (242, 115, 178), "orange": (242, 128, 26),
    "purple": (140, 51, 191), "white": (242, 242, 242), "black": (20, 20, 20),
    "grey": (128, 128, 133), "brown": (128, 82, 46), "cyan": (38, 191, 204),
}


def _hsv(rgb: np.ndarray) -> np.ndarray:
    """Hue (degrees), saturation and value in [0, 1] of pixels (M, 3) in 0-255."""
    a = np.asarray(rgb, dtype=float) / 255.0
    mx, mn = a.max(axis=1), a.min(axis=1)
    delta = mx - mn
    safe = np.where(delta > 1e-9, delta, 1.0)
    r, g, b = a[:, 0], a[:, 1], a[:, 2]
    hue = np.where(mx == r, ((g - b) / safe) % 6.0,
                   np.where(mx == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0)) * 60.0
    hue = np.where(delta > 1e-9, hue, 0.0)
    sat = np.where(mx > 1e-9, delta / np.where(mx > 1e-9, mx, 1.0), 0.0)
    return np.stack([hue, sat, mx], axis=1)


def color_name(rgb: np.ndarray, mask: np.ndarray | None = None,
               palette: Mapping[str, tuple[int, int, int]] = REFERENCE_COLORS,
               min_saturation: float = 0.22) -> str:
    """Name the dominant colour of the masked pixels by majority vote in HSV.

    Only the brighter half of the pixels vote (faces turned away from the light read too
    dark). Lighting changes brightness and washes out saturation but hardly moves the hue, so a
    saturated pixel votes for the palette colour of nearest hue (with saturation and value as
    weaker cues, which split red from pink and orange from brown); a pixel with saturation
    below ``min_saturation`` votes among the achromatic colours (white, grey, black) by value.

    Args:
        rgb: image, shape (H, W, 3) uint8, or pixels (M, 3).
        mask: boolean mask (H, W) selecting the pixels; ``None`` uses all.
        palette: names and reference colours (sRGB 0-255).
        min_saturation: below this a pixel counts as achromatic.

    Returns:
        The palette name with the most votes.

    White, grey and black differ only in brightness, so telling them apart needs faces lit
    about as well as the reference colours (a camera above the table); chromatic colours are
    named reliably from any view.

    Raises:
        PerceptionError: no pixels selected.
    """
    px = np.asarray(rgb, dtype=float)
    px = px[np.asarray(mask, bool)] if mask is not None else px.reshape(-1, 3)
    if px.size == 0:
        raise PerceptionError("color_name got no pixels; the mask is empty")
    names = list(palette)
    ref = _hsv(np.array([palette[n] for n in names], dtype=float))
    chromatic_ref = ref[:, 1] >= min_saturation
    f = _hsv(px)
    f = f[f[:, 2] >= np.median(f[:, 2])]  # the lit half: faces turned away read too dark
    dh = np.abs(f[:, None, 0] - ref[None, :, 0])
    dh = np.minimum(dh, 360.0 - dh) / 30.0
    ds = f[:, None, 1] - ref[None, :, 1]
    dv = f[:, None, 2] - ref[None, :, 2]
    d_chroma = dh**2 + 3.0 * ds**2 + 0.5 * dv**2
    d_achroma = 4.0 * dv**2 + ds**2
    pixel_chromatic = f[:, 1] >= min_saturation
    d = np.where(pixel_chromatic[:, None],
                 np.where(chromatic_ref[None, :], d_chroma, np.inf),
                 np.where(chromatic_ref[None, :], np.inf, d_achroma))
    votes = np.bincount(d.argmin(axis=1), minlength=len(names))
    return names[int(votes.argmax())]
