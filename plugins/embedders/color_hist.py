"""Offline visual embedder: a hue-saturation histogram by Masked Average Pooling.

Each pixel gets a one-hot code over hue x saturation bins (grey pixels go to value
bins, so white, grey and black stay apart); MAP of those unit codes over a mask is a
colour histogram, L2-normalised, computed directly as one (``code_histograms``). Robust to shading, needs no weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.toolkit.features import code_histograms
from physgraph_core.types import Detection, Frame


@dataclass
class ColorHistConfig(PluginConfig):
    hue_bins: int = 12
    sat_bins: int = 3
    grey_bins: int = 4  # value bins for low-saturation pixels
    grey_saturation: float = 0.15  # below this saturation a pixel counts as grey
    scale: float = 0.5  # work at this fraction of the image resolution


class ColorHistEmbedder(Embedder):
    def __init__(self, cfg: ColorHistConfig) -> None:
        if cfg.hue_bins < 1 or cfg.sat_bins < 1 or cfg.grey_bins < 1 or not 0 < cfg.scale <= 1:
            raise ValueError("embedder: bins must be >= 1 and 0 < scale <= 1")
        self.cfg = cfg

    @property
    def dim(self) -> int:
        return self.cfg.hue_bins * self.cfg.sat_bins + self.cfg.grey_bins

    def codes(self, rgb: np.ndarray) -> np.ndarray:
        """(h, w) int colour code of each pixel at the working resolution."""
        c = self.cfg
        small = cv2.resize(rgb, None, fx=c.scale, fy=c.scale, interpolation=cv2.INTER_AREA)
        hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV_FULL).astype(np.float32) / 255.0
        h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        hue_bin = np.minimum((h * c.hue_bins).astype(int), c.hue_bins - 1)
        sat_rel = np.clip((s - c.grey_saturation) / (1 - c.grey_saturation), 0, 0.999)
        sat_bin = (sat_rel * c.sat_bins).astype(int)
        code = hue_bin * c.sat_bins + sat_bin
        grey = s < c.grey_saturation
        grey_bin = np.minimum((v * c.grey_bins).astype(int), c.grey_bins - 1)
        return np.where(grey, c.hue_bins * c.sat_bins + grey_bin, code)

    def feature_map(self, rgb: np.ndarray) -> np.ndarray:
        """(h, w, dim) one-hot colour codes."""
        code = self.codes(rgb)
        fmap = np.zeros(code.shape + (self.dim,), np.float32)
        np.put_along_axis(fmap, code[..., None], 1.0, axis=2)
        return fmap

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        if not detections:
            return np.zeros((0, self.dim), np.float32)
        return code_histograms(self.codes(frame.rgb), self.dim, [d.mask for d in detections])


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="color_hist",
        factory=ColorHistEmbedder,
        config=ColorHistConfig,
        description="Hue-saturation histogram per mask by masked average pooling (offline)",
    )
