"""Offline part segmentation: planar patches cut at depth gaps, creases and colour edges.

Inside one object's mask, neighbouring pixels stay in one part unless the depth jumps
(the gap around a door), the surface normal turns (a cabinet's front against its top)
or the chromaticity changes (a metal handle on a wooden door). An edge one pixel short
of closed would join the two parts it separates (a drawer front and the top above it,
where the crease fades at a corner), so the creases are extended by ``close_edges_px``
into the pixels that have no normal (the mask's outline) before the parts are labelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from physgraph_core.geometry import normals_from_depth
from physgraph_core.interfaces import PartSegmenter, PluginConfig
from physgraph_core.toolkit.segmentation import (chromaticity, crease_pixels, edge_pixels, merge_small,
                                         segments)
from physgraph_core.types import Frame


@dataclass
class GeometricPartConfig(PluginConfig):
    depth_edge: float = 0.012  # relative depth jump between parts
    normal_edge_deg: float = 35.0  # crease angle between parts
    color_edge: float = 0.05  # chromaticity jump between parts
    dark_value: float = 0.1
    min_area_fraction: float = 0.001  # of the object mask
    min_area_px: int = 20
    merge_fragments: bool = False  # join small same-coloured fragments (thin handles)
    close_edges_px: int = 1  # extend the creases this much so a 1-px gap does not join parts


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
        chroma, bright = chromaticity(rgb, c.dark_value)
        crease = float(np.cos(np.deg2rad(c.normal_edge_deg)))
        boundary = edge_pixels(mask, depth, chroma, bright, c.depth_edge, c.color_edge, normals, crease)
        if c.close_edges_px > 0:  # creases only, and only into the pixels with no normal
            #                       (the gap at the outline): widened anywhere else they
            #                       eat thin handles and faces a few pixels wide
            unknown = mask & ~normals.any(axis=-1)  # no normal: the outline
            boundary |= ndimage.binary_dilation(crease_pixels(mask, normals, crease),
                                                iterations=c.close_edges_px) & unknown
        labels = segments(mask, boundary, depth, chroma, c.depth_edge, c.color_edge,
                          reach=max(2, c.close_edges_px + 1))
        min_area = max(c.min_area_px, c.min_area_fraction * mask.sum())
        labels = merge_small(labels, depth, chroma, int(min_area), c.color_edge) if c.merge_fragments else labels
        n = int(labels.max())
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
