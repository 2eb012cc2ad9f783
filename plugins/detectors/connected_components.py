"""The ``connected_components`` detector: the plain baseline the benchmark compares with.

Valid depth split at depth discontinuities (relative jump > ``depth_edge``), connected
components of what remains, small ones dropped. No plane removal, no colour, no grouping:
the floor and walls come out as instances and touching objects merge. ``geometric`` must
beat it on class-agnostic instance IoU (``physgraph bench``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.types import Detection, Frame


@dataclass
class ConnectedComponentsConfig(PluginConfig):
    name: str = "connected_components"
    scale: float = 0.5  # work at this fraction of the resolution
    depth_edge: float = 0.04  # relative depth jump that separates two components
    min_area_fraction: float = 0.0005  # of the image


class ConnectedComponentsDetector(Detector):
    def __init__(self, cfg: ConnectedComponentsConfig | None = None) -> None:
        self.cfg = cfg or ConnectedComponentsConfig()
        if not 0 < self.cfg.scale <= 1:
            raise ValueError("detector.scale must be in (0, 1]")

    def detect(self, frame: Frame) -> list[Detection]:
        c = self.cfg
        h, w = frame.depth.shape
        small = cv2.resize(frame.depth, (max(1, int(w * c.scale)), max(1, int(h * c.scale))),
                           interpolation=cv2.INTER_NEAREST)
        valid = np.isfinite(small) & (small > 0)
        d = np.where(valid, small, 0.0).astype(np.float32)
        edge = np.zeros_like(valid)
        for axis in (0, 1):
            a = np.take(d, range(d.shape[axis] - 1), axis=axis)
            b = np.take(d, range(1, d.shape[axis]), axis=axis)
            jump = np.abs(a - b) > c.depth_edge * np.maximum(np.minimum(a, b), 1e-6)
            pad = [(0, 0), (0, 0)]
            pad[axis] = (0, 1)
            edge |= np.pad(jump, pad)
        n, labels = cv2.connectedComponents((valid & ~edge).astype(np.uint8), connectivity=4)
        min_area = c.min_area_fraction * d.size
        counts = np.bincount(labels.ravel(), minlength=n)
        out = []
        for k in range(1, n):
            if counts[k] < min_area:
                continue
            mask = cv2.resize((labels == k).astype(np.uint8), (w, h),
                              interpolation=cv2.INTER_NEAREST).astype(bool)
            out.append(Detection(mask=mask, label="object", score=1.0,
                                 box=Detection.box_of(mask)))
        return out


def register(registry) -> None:  # noqa: ANN001
    registry.register(kind="detector", name="connected_components",
                      factory=ConnectedComponentsDetector, config=ConnectedComponentsConfig,
                      description="baseline: connected components of valid depth split at "
                                  "depth edges (no planes, colour or grouping)")
