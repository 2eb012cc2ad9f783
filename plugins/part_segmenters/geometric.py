"""Offline part segmentation: planar patches cut at depth gaps, creases and colour edges.

Inside one object's mask, neighbouring pixels stay in one part unless the depth jumps
(the gap around a door), the surface normal turns (a cabinet's front against its top)
or the chromaticity changes (a metal handle on a wooden door).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from physgraph_core.geometry import normals_from_depth
from physgraph_core.interfaces import PartSegmenter, PluginConfig
from physgraph_core.types import Frame


@dataclass
class GeometricPartConfig(PluginConfig):
    depth_edge: float = 0.012  # relative depth jump between parts
    normal_edge_deg: float = 35.0  # crease angle between parts
    color_edge: float = 0.05  # chromaticity jump between parts
    dark_value: float = 0.1
    min_area_fraction: float = 0.004  # of the object mask
    min_area_px: int = 20


class GeometricPartSegmenter(PartSegmenter):
    def __init__(self, cfg: GeometricPartConfig) -> None:
        self.cfg = cfg

    def segment(self, frame: Frame, object_mask: np.ndarray) -> list[np.ndarray]:
        c = self.cfg
        ys, xs = np.nonzero(object_mask)
        if len(ys) == 0:
            return []
        y0, y1 = max(ys.min() - 2, 0), min(ys.max() + 3, object_mask.shape[0])
        x0, x1 = max(xs.min() - 2, 0), min(xs.max() + 3, object_mask.shape[1])
        mask = object_mask[y0:y1, x0:x1] & (frame.depth[y0:y1, x0:x1] > 0)
        depth = frame.depth[y0:y1, x0:x1].astype(np.float64)
        rgb = frame.rgb[y0:y1, x0:x1].astype(np.float32)
        normals = normals_from_depth(np.where(mask, depth, 0.0),
                                     frame.intrinsics.cropped(x0, y0, x1, y1))
        s = rgb.sum(axis=-1)
        chroma = rgb[..., :2] / np.maximum(s[..., None], 1e-6)
        bright = s / (3 * 255.0) > c.dark_value
        cos_edge = np.cos(np.deg2rad(c.normal_edge_deg))
        boundary = np.zeros(mask.shape, bool)
        for axis in (0, 1):
            a = [slice(None), slice(None)]
            b = [slice(None), slice(None)]
            a[axis], b[axis] = slice(0, -1), slice(1, None)
            A, B = tuple(a), tuple(b)
            jump = np.abs(depth[B] - depth[A]) > c.depth_edge * np.minimum(depth[A], depth[B])
            has_n = (np.abs(normals[A]).sum(-1) > 0) & (np.abs(normals[B]).sum(-1) > 0)
            crease = has_n & ((normals[A] * normals[B]).sum(-1) < cos_edge)
            colour = (np.linalg.norm(chroma[B] - chroma[A], axis=-1) > c.color_edge) & bright[A] & bright[B]
            boundary[A] |= (jump | crease | colour | (mask[A] != mask[B])) & (mask[A] | mask[B])
        labels, n = ndimage.label(mask & ~boundary)
        dist, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        fill = mask & (labels == 0) & (dist <= 2)
        labels[fill] = labels[iy[fill], ix[fill]]
        min_area = max(c.min_area_px, c.min_area_fraction * mask.sum())
        parts = []
        for k, count in enumerate(np.bincount(labels.reshape(-1), minlength=n + 1)):
            if k == 0 or count < min_area:
                continue
            full = np.zeros(object_mask.shape, bool)
            full[y0:y1, x0:x1] = labels == k
            parts.append(full)
        return parts


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="part_segmenter",
        name="geometric",
        factory=GeometricPartSegmenter,
        config=GeometricPartConfig,
        description="Parts from depth gaps, surface creases and colour edges inside the mask",
    )
