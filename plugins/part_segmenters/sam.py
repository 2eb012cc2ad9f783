"""The ``sam`` part segmenter: SAM / MobileSAM automatic masks inside the object, via ONNX.

SAM's automatic mask generator, run on the object's crop (the paper segments parts with
MobileSAMv2):

1. crop the frame to the object mask's box, grown by ``crop_padding`` of its longer side,
   and run the image encoder once on the crop;
2. prompt a ``points_per_side`` x ``points_per_side`` grid over the crop (SAM's
   ``build_point_grid``), keeping the points that fall inside the object mask, one
   foreground point per prompt, ``points_per_batch`` prompts per decoder call where the
   export allows several; each prompt yields SAM's three multimask outputs;
3. keep masks whose predicted IoU exceeds ``pred_iou_thresh`` and whose stability score
   (IoU of the mask thresholded at +-``stability_score_offset`` logits) reaches
   ``stability_score_thresh``; suppress duplicates by box NMS at ``box_nms_thresh``,
   best predicted IoU first;
4. drop masks covering more than ``max_part_fraction`` of the object (the object itself,
   not a part), cut the rest to the object mask and make them disjoint (higher score
   first, a pixel goes to the first mask that claims it), dropping parts under
   ``min_area_px``;
5. with ``keep_remainder`` the object pixels no part claimed become one more part, last:
   the body, as the ``geometric`` segmenter returns the body among the parts.

The ONNX handling (names, resize and pad, prompts, un-padding logits) is the detectors'
``sam_onnx.SamOnnx``; see docs/backends-part-segmenters.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import PartSegmenter, PluginConfig
from physgraph_core.types import Frame

from ..detectors.onnx_detector import nms, rgb_uint8
from ..detectors.sam_onnx import MASK_THRESHOLD, SamImage, SamOnnx

KEY = "part_segmenter"


@dataclass
class SamPartConfig(PluginConfig):
    name: str = "sam"
    encoder_path: str = ""  # SAM / MobileSAM image encoder ONNX
    decoder_path: str = ""  # SAM / MobileSAM mask decoder ONNX (segment_anything signature)

    def model_files(self) -> dict[str, str]:
        return {"encoder_path": self.encoder_path, "decoder_path": self.decoder_path}
    points_per_side: int = 16  # grid of point prompts over the object's crop
    points_per_batch: int = 64  # prompts per decoder call (where the export allows > 1)
    pred_iou_thresh: float = 0.88  # keep masks whose predicted IoU is above this
    stability_score_thresh: float = 0.95  # ... and whose stability score reaches this
    stability_score_offset: float = 1.0  # logit offset of the stability score
    box_nms_thresh: float = 0.7  # box IoU above which the lower-scoring mask goes
    min_area_px: int = 20  # parts (after cutting and making disjoint) below this go
    crop_padding: float = 0.1  # crop = object box grown by this fraction of its longer side
    max_part_fraction: float = 0.9  # masks covering more of the object are the whole object
    keep_remainder: bool = True  # unclaimed object pixels become one more part (the body)
    providers: list[str] = field(default_factory=lambda: ["CPUExecutionProvider"])
    threads: int = 0  # onnxruntime intra-op threads; 0 = its default


def _check(cfg: SamPartConfig) -> None:
    problems = []
    if cfg.points_per_side < 1:
        problems.append(f"points_per_side must be >= 1, got {cfg.points_per_side}")
    if cfg.points_per_batch < 1:
        problems.append(f"points_per_batch must be >= 1, got {cfg.points_per_batch}")
    for key in ("pred_iou_thresh", "stability_score_thresh", "box_nms_thresh",
                "max_part_fraction"):
        v = getattr(cfg, key)
        if not 0.0 <= v <= 1.0:
            problems.append(f"{key} must be in [0, 1], got {v}")
    if cfg.stability_score_offset < 0:
        problems.append(f"stability_score_offset must be >= 0, got {cfg.stability_score_offset}")
    if cfg.min_area_px < 1:
        problems.append(f"min_area_px must be >= 1, got {cfg.min_area_px}")
    if cfg.crop_padding < 0:
        problems.append(f"crop_padding must be >= 0, got {cfg.crop_padding}")
    if problems:
        raise ConfigError("; ".join(f"{KEY}.{p}" for p in problems))


def point_grid(n: int) -> np.ndarray:
    """SAM's ``build_point_grid``: (n * n, 2) x, y cell centres in [0, 1]."""
    offset = 1.0 / (2 * n)
    side = np.linspace(offset, 1 - offset, n)
    xs, ys = np.meshgrid(side, side)
    return np.stack([xs.reshape(-1), ys.reshape(-1)], axis=1)


def stability_score(logits: np.ndarray, threshold: float, offset: float) -> np.ndarray:
    """SAM's stability score of (K, H, W) logits: IoU of the masks at threshold +- offset."""
    inter = (logits > threshold + offset).sum(axis=(1, 2), dtype=np.int64)
    union = (logits > threshold - offset).sum(axis=(1, 2), dtype=np.int64)
    return np.where(union > 0, inter / np.maximum(union, 1), 0.0)


def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """(K, 4) pixel-extent boxes x0, y0, x1, y1 (exclusive) of non-empty (K, H, W) masks."""
    rows, cols = masks.any(axis=2), masks.any(axis=1)
    y0, y1 = rows.argmax(axis=1), masks.shape[1] - rows[:, ::-1].argmax(axis=1)
    x0, x1 = cols.argmax(axis=1), masks.shape[2] - cols[:, ::-1].argmax(axis=1)
    return np.stack([x0, y0, x1, y1], axis=1).astype(np.float64)


class SamPartSegmenter(PartSegmenter):
    """Automatic SAM masks on the object's crop, cut into disjoint parts."""

    def __init__(self, cfg: SamPartConfig) -> None:
        self.cfg = cfg
        _check(cfg)
        self.sam = SamOnnx(cfg.encoder_path, cfg.decoder_path, providers=cfg.providers,
                           threads=cfg.threads, prefix=KEY, encoder_key="encoder_path",
                           decoder_key="decoder_path")

    def segment(self, frame: Frame, object_mask: np.ndarray) -> list[np.ndarray]:
        full_mask = np.asarray(object_mask, dtype=bool)
        if not full_mask.any():
            return []
        rgb = rgb_uint8(frame)
        y0, y1, x0, x1 = self._crop(full_mask)
        mask = full_mask[y0:y1, x0:x1]
        image = self.sam.encode(np.ascontiguousarray(rgb[y0:y1, x0:x1]))
        masks, _ = self._candidates(image, self._points(mask))
        parts = self._parts(masks, mask)
        out = []
        for p in parts:
            m = np.zeros(full_mask.shape, bool)
            m[y0:y1, x0:x1] = p
            out.append(m)
        return out

    # -- steps -----------------------------------------------------------------------------
    def _crop(self, mask: np.ndarray) -> tuple[int, int, int, int]:
        ys, xs = np.nonzero(mask)
        y0, y1, x0, x1 = int(ys.min()), int(ys.max()) + 1, int(xs.min()), int(xs.max()) + 1
        pad = int(round(self.cfg.crop_padding * max(y1 - y0, x1 - x0)))
        H, W = mask.shape
        return max(y0 - pad, 0), min(y1 + pad, H), max(x0 - pad, 0), min(x1 + pad, W)

    def _points(self, mask: np.ndarray) -> np.ndarray:
        """Grid points (x, y, crop pixels) inside the mask; else its most interior pixel."""
        h, w = mask.shape
        pts = point_grid(self.cfg.points_per_side) * np.array([w, h])
        cols = np.minimum(pts[:, 0].astype(np.int64), w - 1)
        rows = np.minimum(pts[:, 1].astype(np.int64), h - 1)
        inside = pts[mask[rows, cols]]
        if len(inside):
            return inside
        dist = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
        r, c = np.unravel_index(int(np.argmax(dist)), dist.shape)
        return np.array([[c + 0.5, r + 0.5]])

    def _candidates(self, image: SamImage, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Masks (K, h, w) that pass the IoU and stability filters and NMS, best first."""
        c = self.cfg
        kept_masks, kept_scores = [], []
        for i in range(0, len(points), c.points_per_batch):
            logits, ious = self.sam.masks_for_points(image, points[i:i + c.points_per_batch],
                                                     batch=c.points_per_batch)
            logits = logits.reshape(-1, *logits.shape[-2:])
            scores = (np.ones(len(logits), np.float32) if ious is None
                      else ious.reshape(-1).astype(np.float32))
            keep = scores > c.pred_iou_thresh
            logits, scores = logits[keep], scores[keep]
            stable = stability_score(logits, MASK_THRESHOLD, c.stability_score_offset)
            keep = stable >= c.stability_score_thresh
            masks = logits[keep] > MASK_THRESHOLD
            scores = scores[keep]
            nonempty = masks.any(axis=(1, 2))
            kept_masks.append(masks[nonempty])
            kept_scores.append(scores[nonempty])
        h, w = image.orig_hw
        masks = np.concatenate(kept_masks) if kept_masks else np.zeros((0, h, w), bool)
        scores = np.concatenate(kept_scores) if kept_scores else np.zeros(0, np.float32)
        if len(masks) == 0:
            return masks, scores
        order = nms(mask_boxes(masks), scores, c.box_nms_thresh)  # best first
        return masks[order], scores[order]

    def _parts(self, masks: np.ndarray, mask: np.ndarray) -> list[np.ndarray]:
        """Cut to the object, whole-object masks dropped, disjoint, small ones dropped."""
        c = self.cfg
        area = int(mask.sum())
        taken = np.zeros(mask.shape, bool)
        parts = []
        for m in masks:  # best first: a pixel goes to the first mask that claims it
            inside = m & mask
            if inside.sum() > c.max_part_fraction * area:
                continue
            part = inside & ~taken
            if part.sum() >= c.min_area_px:
                parts.append(part)
                taken |= part
        rest = mask & ~taken
        if c.keep_remainder and rest.sum() >= c.min_area_px:
            parts.append(rest)
        return parts


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="part_segmenter",
        name="sam",
        factory=SamPartSegmenter,
        config=SamPartConfig,
        requires=("onnxruntime",),
        description="SAM / MobileSAM automatic masks (point grid) inside the object, via "
                    "ONNX Runtime (needs the encoder and decoder ONNX files)",
    )
