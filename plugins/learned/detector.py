"""``detector=learned``: class-agnostic object instances and their category from PerceptionNet.

Why: the geometric detector cuts objects at hand-set depth and colour edges, which break
on real textures (wood grain, plaster) and say nothing about what an object is. The
learned one groups the model's foreground by its predicted centre offsets (Panoptic-
DeepLab / UOIS style, ``group_instances``), so an object is one instance however it is
textured, and names it by the category head pooled over its mask.

Label: the likeliest knowledge-base category over the mask (background left out). Where
that is the model's "other" class, or its probability is under ``label_threshold``, the
label is ``object``, which the reasoners read as "no category": the rules then decide
from size and shape instead of keeping a guess. Score: the mean foreground probability
over the mask times the category's probability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.types import Detection, Frame

from .runtime import best_class, get_runtime, resolve_model_path

__all__ = ["LearnedConfig", "LearnedDetector", "LearnedDetectorConfig", "register"]

UNLABELLED = "object"


@dataclass
class LearnedConfig(PluginConfig):
    """What every learned backend shares: the model file and onnxruntime's threads."""

    model: str = ""  # PerceptionNet ONNX export; "" = plugins/learned/models/perception.onnx
    threads: int = 0  # onnxruntime intra-op threads; 0 = its default (first backend sets it)

    def model_files(self) -> dict[str, str]:
        return {"model": str(resolve_model_path(self.model))}


@dataclass
class LearnedDetectorConfig(LearnedConfig):
    name: str = "learned"
    # fg_threshold and nms_size chosen on dev (scripts/tune_learned_detector.py,
    # docs/backends-learned.md): per-frame instance IoU 0.633 against 0.602 at 0.5 / 5
    fg_threshold: float = 0.4  # foreground probability of an object pixel
    min_cells: int = 8  # stride-4 cells an instance needs (group_instances' min_pixels)
    nms_size: int = 7  # window (cells) of the centre-vote peak search
    sigma: float = 1.0  # blur (cells) of the centre votes
    min_area_fraction: float = 0.0005  # of the frame: smaller masks are dropped
    label_threshold: float = 0.5  # category probability under which the label is "object"
    require_depth: bool = True  # keep only mask pixels with valid depth (liftable)
    max_detections: int = 100


def _check(c: LearnedDetectorConfig) -> None:
    for key in ("fg_threshold", "label_threshold", "min_area_fraction"):
        v = float(getattr(c, key))
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"detector.{key} must be in [0, 1], got {v}")
    if c.min_cells < 1:
        raise ConfigError(f"detector.min_cells must be >= 1, got {c.min_cells}")
    if c.nms_size < 1 or c.nms_size % 2 == 0:
        raise ConfigError(f"detector.nms_size must be a positive odd number, got {c.nms_size}")
    if c.sigma < 0:
        raise ConfigError(f"detector.sigma must be >= 0, got {c.sigma}")
    if c.max_detections < 1:
        raise ConfigError(f"detector.max_detections must be >= 1, got {c.max_detections}")


class LearnedDetector(Detector):
    """Instances from foreground + centre offsets; labels from the category head."""

    def __init__(self, cfg: LearnedDetectorConfig) -> None:
        _check(cfg)
        self.cfg = cfg
        self.runtime = get_runtime(cfg.model, threads=cfg.threads, key="detector.model")
        from .labels import CATEGORY_CLASSES

        self.categories = CATEGORY_CLASSES

    def label_of(self, dist: np.ndarray) -> tuple[str, float]:
        """(label, probability) from a pooled category distribution."""
        k, p = best_class(dist)
        name = self.categories[k] if 0 < k < len(self.categories) else "other"
        if name in ("background", "other") or p < self.cfg.label_threshold:
            return UNLABELLED, p
        return name, p

    def detect(self, frame: Frame) -> list[Detection]:
        c = self.cfg
        out = self.runtime.outputs(frame)
        labels = out.instance_labels(c.fg_threshold, c.min_cells, c.nms_size, c.sigma)
        if c.require_depth:
            labels = np.where(np.isfinite(frame.depth) & (frame.depth > 0), labels, 0)
        n = int(labels.max())
        if n == 0:
            return []
        H, W = frame.depth.shape
        min_area = max(1, int(np.ceil(c.min_area_fraction * H * W)))
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        categories = out.pool_labels("category", labels)  # every instance in one pass
        foreground = out.pool_labels("foreground", labels)[:, 0]
        dets: list[Detection] = []
        for k, window in enumerate(ndimage.find_objects(labels, n), start=1):
            if window is None or sizes[k] < min_area:
                continue
            mask = np.zeros((H, W), bool)
            mask[window] = labels[window] == k
            label, p = self.label_of(categories[k])
            score = float(np.clip(foreground[k] * p, 0.0, 1.0))
            ys, xs = window
            dets.append(Detection(mask, label, score, (int(xs.start), int(ys.start),
                                                       int(xs.stop), int(ys.stop))))
            if len(dets) >= c.max_detections:
                break
        return dets

def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="detector",
        name="learned",
        factory=LearnedDetector,
        config=LearnedDetectorConfig,
        requires=("onnxruntime",),
        description="PerceptionNet ONNX (EfficientNet-Lite0 RGB-D): instances from foreground "
                    "+ centre offsets, knowledge-base category per mask",
    )
