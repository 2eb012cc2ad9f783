"""Offline visual embedder: colour + mask shape + metric size, one unit vector per mask.

Association compares a detection with the objects already mapped, by cosine. Each cue
rules out a different kind of false match:

* **colour** (``color_hist``'s hue-saturation codes, pooled per mask by area, so a
  one-pixel mask keeps its colour): separates objects of different appearance; robust to
  shading, but blind to size and shape.
* **shape** of the mask in the image: log-magnitude Hu moments (invariant to image
  translation, scale and rotation), the principal-axis aspect ratio (rotation invariant)
  and the fill ratio (mask area over its minimum-area rotated rectangle: boxes and
  tables ~1, chairs and plants much lower). Views of one object a few frames apart have
  nearly the same silhouette; two same-coloured objects rarely do.
* **metric size** from depth: the masked pixels back-projected with the frame's
  intrinsics, and the robust extents (2-98 % spread) along their two main principal
  axes. Unlike pixel size it does not change with distance, so it tells a mug from a
  same-coloured bin across views, the cue colour and shape cannot give.

Every scalar is coded as a radial-basis "population code" (Gaussian bumps over fixed
bins), so the cosine of two codes falls smoothly with the difference of the values
(about ``exp(-(dx / spacing)^2 / 4)``); a plain vector of the values would compare only
their ratios. Each part is a unit vector, scaled by ``sqrt(weight / sum(weights))``
before concatenation, so the cosine of two features is the weighted mean of the part
cosines.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.toolkit.features import l2_normalize
from physgraph_core.types import Detection, Frame

from .color_hist import ColorHistConfig, ColorHistEmbedder
from .dino import area_pool

# log10|Hu_k| ranges: Hu1 is >= 1/(2 pi) (a disc) and ~10 for a 100:1 bar; Hu2 is 0 for
# rotation-symmetric shapes; the third-order moments 3..7 vanish for symmetric shapes.
HU_RANGES = ((-0.8, 1.0), (-6.0, 1.0)) + ((-12.0, 0.0),) * 5
SIZE_RANGE = (np.log10(0.01), np.log10(5.0))  # 1 cm .. 5 m extents, log10 metres
MAX_POINTS = 20000  # back-projected points per mask used for the size (strided beyond)


@dataclass
class VisualConfig(PluginConfig):
    name: str = "visual"
    color_weight: float = 1.0
    shape_weight: float = 0.5
    size_weight: float = 1.0
    bins: int = 8  # RBF bins per shape scalar
    size_bins: int = 12  # RBF bins per log-extent (1 cm .. 5 m)
    erode_px: int = 1  # erode masks before back-projection (drops mixed-depth edge pixels)
    hue_bins: int = 12  # colour part: as color_hist
    sat_bins: int = 3
    grey_bins: int = 4
    grey_saturation: float = 0.15
    scale: float = 0.5


def rbf_code(x: float, lo: float, hi: float, bins: int) -> np.ndarray:
    """Unit Gaussian-bump code of ``x`` clipped to [lo, hi]; bump width = bin spacing."""
    centres = np.linspace(lo, hi, bins)
    spacing = (hi - lo) / max(bins - 1, 1)
    z = (np.clip(x, lo, hi) - centres) / spacing
    return l2_normalize(np.exp(-0.5 * z * z))


def shape_descriptor(mask: np.ndarray, bins: int) -> np.ndarray:
    """Unit code of the mask's Hu moments, aspect ratio and fill ratio (equal thirds)."""
    x0, y0, x1, y1 = Detection.box_of(mask)
    crop = np.ascontiguousarray(mask[y0:y1, x0:x1]).astype(np.uint8)
    m = cv2.moments(crop, binaryImage=True)
    hu = cv2.HuMoments(m).ravel()
    hu_code = np.concatenate([
        rbf_code(float(np.log10(abs(h) + 1e-30)), lo, hi, bins)
        for h, (lo, hi) in zip(hu, HU_RANGES)
    ]) / np.sqrt(len(hu))
    area = max(m["m00"], 1.0)
    mu20, mu02, mu11 = m["mu20"] / area, m["mu02"] / area, m["mu11"] / area
    spread = np.sqrt(((mu20 - mu02) / 2.0) ** 2 + mu11 ** 2)
    l1, l2 = (mu20 + mu02) / 2.0 + spread, (mu20 + mu02) / 2.0 - spread
    aspect = float(np.sqrt(max(l2, 0.0) / l1)) if l1 > 1e-12 else 1.0
    contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    (_, _), (rw, rh), _ = cv2.minAreaRect(np.concatenate(contours))
    fill = float(np.clip(area / ((rw + 1.0) * (rh + 1.0)), 0.0, 1.0))
    return np.concatenate([hu_code, rbf_code(aspect, 0.0, 1.0, bins),
                           rbf_code(fill, 0.0, 1.0, bins)]).astype(np.float32) / np.sqrt(3)


def metric_extents(frame: Frame, mask: np.ndarray, erode_px: int) -> np.ndarray | None:
    """Robust extents (m) along the two main principal axes of the mask's 3D points."""
    x0, y0, x1, y1 = Detection.box_of(mask)
    mask = mask[y0:y1, x0:x1]
    if erode_px > 0:
        kernel = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
        eroded = cv2.erode(mask.astype(np.uint8), kernel, borderValue=0).astype(bool)
        mask = eroded if eroded.any() else mask
    depth = frame.depth[y0:y1, x0:x1]
    ys, xs = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    if len(xs) == 0:
        return None
    step = max(1, len(xs) // MAX_POINTS)
    ys, xs = ys[::step], xs[::step]
    d = depth[ys, xs].astype(np.float64)
    xs, ys = xs + x0, ys + y0
    K = frame.intrinsics
    pts = np.stack([(xs - K.cx) * d / K.fx, (ys - K.cy) * d / K.fy, d], axis=1)
    pts -= pts.mean(axis=0)
    _, vecs = np.linalg.eigh(pts.T @ pts)
    proj = pts @ vecs[:, ::-1][:, :2]  # the two largest principal axes
    lo, hi = np.percentile(proj, [2.0, 98.0], axis=0)
    # A single pixel still has its footprint: about depth / focal length across.
    footprint = float(np.median(d)) / max(K.fx, K.fy)
    return np.maximum(hi - lo, footprint)


class VisualEmbedder(Embedder):
    """Weighted colour, shape and metric-size codes per mask (no weights, no GPU)."""

    def __init__(self, cfg: VisualConfig) -> None:
        weights = (cfg.color_weight, cfg.shape_weight, cfg.size_weight)
        if min(weights) < 0 or sum(weights) <= 0:
            raise ConfigError("embedder: color_weight, shape_weight and size_weight must be "
                              f">= 0 with a positive sum, got {weights}")
        if cfg.bins < 2 or cfg.size_bins < 2 or cfg.erode_px < 0:
            raise ConfigError("embedder: bins and size_bins must be >= 2, erode_px >= 0")
        self.cfg = cfg
        self.color = ColorHistEmbedder(ColorHistConfig(
            hue_bins=cfg.hue_bins, sat_bins=cfg.sat_bins, grey_bins=cfg.grey_bins,
            grey_saturation=cfg.grey_saturation, scale=cfg.scale))
        total = sum(weights)
        self.scales = [float(np.sqrt(w / total)) for w in weights]
        self.shape_dim = cfg.bins * (len(HU_RANGES) + 2)
        self.size_dim = 2 * cfg.size_bins

    @property
    def dim(self) -> int:
        return self.color.dim + self.shape_dim + self.size_dim

    def _size_code(self, frame: Frame, mask: np.ndarray) -> np.ndarray:
        ext = metric_extents(frame, mask, self.cfg.erode_px)
        if ext is None:
            return np.zeros(self.size_dim, np.float32)
        lo, hi = SIZE_RANGE
        return np.concatenate([rbf_code(float(np.log10(e)), lo, hi, self.cfg.size_bins)
                               for e in ext]) / np.sqrt(2)

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        out = np.zeros((len(detections), self.dim), np.float32)
        if not detections:
            return out
        colour = area_pool(self.color.feature_map(frame.rgb), [d.mask for d in detections])
        wc, ws, wz = self.scales
        for i, d in enumerate(detections):
            if not d.mask.any():
                continue
            out[i] = np.concatenate([wc * colour[i],
                                     ws * shape_descriptor(d.mask, self.cfg.bins),
                                     wz * self._size_code(frame, d.mask)])
        return l2_normalize(out)


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="visual",
        factory=VisualEmbedder,
        config=VisualConfig,
        description="Colour + mask shape + metric size from depth, per mask (offline)",
    )
