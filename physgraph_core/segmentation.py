"""Pixel-graph segmentation shared by the offline detector and part segmenter.

Neighbouring pixels belong together unless the depth jumps, the chromaticity changes
(shading-invariant colour) or, optionally, the surface normal turns. Segments are the
connected components of the pixels with no such edge; edge pixels then join a
neighbouring segment only when they lie on the same surface, so a mask never swallows
the background just behind its outline.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def chromaticity(rgb: np.ndarray, dark: float) -> tuple[np.ndarray, np.ndarray]:
    """(r, g) chromaticity (H, W, 2) and a mask of pixels bright enough to trust it."""
    f = rgb.astype(np.float32)
    s = f.sum(axis=-1, keepdims=True)
    return f[..., :2] / np.maximum(s, 1e-6), (s[..., 0] / (3 * 255.0)) > dark


def _shifted(a: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    if axis == 0:
        return a[:-1], a[1:]
    return a[:, :-1], a[:, 1:]


def edge_pixels(mask: np.ndarray, depth: np.ndarray, chroma: np.ndarray, bright: np.ndarray,
                depth_edge: float, color_edge: float, normals: np.ndarray | None = None,
                crease_cos: float = -1.0) -> np.ndarray:
    """Pixels of ``mask`` with an edge to their right or lower neighbour."""
    boundary = np.zeros(mask.shape, bool)
    for axis in (0, 1):
        d0, d1 = _shifted(depth, axis)
        c0, c1 = _shifted(chroma, axis)
        b0, b1 = _shifted(bright, axis)
        f0, f1 = _shifted(mask, axis)
        edge = np.abs(d1 - d0) > depth_edge * np.minimum(d0, d1)
        edge |= (np.linalg.norm(c1 - c0, axis=-1) > color_edge) & b0 & b1
        if normals is not None:
            n0, n1 = _shifted(normals, axis)
            has = (np.abs(n0).sum(-1) > 0) & (np.abs(n1).sum(-1) > 0)
            edge |= has & ((n0 * n1).sum(-1) < crease_cos)
        edge = (edge | (f0 != f1)) & (f0 | f1)
        if axis == 0:
            boundary[:-1] |= edge
        else:
            boundary[:, :-1] |= edge
    return boundary & mask


def segments(mask: np.ndarray, boundary: np.ndarray, depth: np.ndarray, chroma: np.ndarray,
             depth_edge: float, color_edge: float, reach: int = 2) -> np.ndarray:
    """Label image: components of ``mask & ~boundary``, edge pixels joined by similarity."""
    labels, _ = ndimage.label(mask & ~boundary)
    dist, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    cand = mask & (labels == 0) & (dist <= reach)
    ny, nx = iy[cand], ix[cand]
    same = np.abs(depth[cand] - depth[ny, nx]) <= depth_edge * np.minimum(depth[cand], depth[ny, nx])
    same &= np.linalg.norm(chroma[cand] - chroma[ny, nx], axis=-1) <= color_edge
    yy, xx = np.nonzero(cand)
    labels[yy[same], xx[same]] = labels[ny[same], nx[same]]
    return labels
