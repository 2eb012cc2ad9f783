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
    """Pixels of ``mask`` with an edge to their right or lower neighbour (the mask's own
    outline included; the creases too when ``normals`` are given)."""
    boundary = np.zeros(mask.shape, bool)
    for axis in (0, 1):
        d0, d1 = _shifted(depth, axis)
        c0, c1 = _shifted(chroma, axis)
        b0, b1 = _shifted(bright, axis)
        f0, f1 = _shifted(mask, axis)
        edge = np.abs(d1 - d0) > depth_edge * np.minimum(d0, d1)
        edge |= (np.linalg.norm(c1 - c0, axis=-1) > color_edge) & b0 & b1
        edge = (edge | (f0 != f1)) & (f0 | f1)
        if axis == 0:
            boundary[:-1] |= edge
        else:
            boundary[:, :-1] |= edge
    boundary &= mask
    if normals is not None:
        boundary |= crease_pixels(mask, normals, crease_cos)
    return boundary


def crease_pixels(mask: np.ndarray, normals: np.ndarray, crease_cos: float) -> np.ndarray:
    """Pixels of ``mask`` whose normal turns from their right or lower neighbour's by
    more than ``arccos(crease_cos)`` (both normals known)."""
    boundary = np.zeros(mask.shape, bool)
    for axis in (0, 1):
        n0, n1 = _shifted(normals, axis)
        f0, f1 = _shifted(mask, axis)
        has = (np.abs(n0).sum(-1) > 0) & (np.abs(n1).sum(-1) > 0)
        edge = has & ((n0 * n1).sum(-1) < crease_cos) & (f0 | f1)
        if axis == 0:
            boundary[:-1] |= edge
        else:
            boundary[:, :-1] |= edge
    return boundary & mask


def segments(mask: np.ndarray, boundary: np.ndarray, depth: np.ndarray, chroma: np.ndarray,
             depth_edge: float, color_edge: float, reach: int = 2) -> np.ndarray:
    """Label image: components of ``mask & ~boundary``; edge pixels join a neighbouring
    component on the same surface (else they stay unlabelled)."""
    labels, _ = ndimage.label(mask & ~boundary)
    dist, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    cand = mask & (labels == 0) & (dist <= reach)
    ny, nx = iy[cand], ix[cand]
    same = np.abs(depth[cand] - depth[ny, nx]) <= depth_edge * np.minimum(depth[cand], depth[ny, nx])
    same &= np.linalg.norm(chroma[cand] - chroma[ny, nx], axis=-1) <= color_edge
    yy, xx = np.nonzero(cand)
    labels[yy[same], xx[same]] = labels[ny[same], nx[same]]
    return labels


def adjacent_pairs(labels: np.ndarray, depth: np.ndarray) -> list[tuple[int, int, float, bool]]:
    """Neighbouring segment pairs (within 3 px): how close their depths come where they
    meet (10th percentile of |step|: a junction touches somewhere), lower id in front."""
    base = int(labels.max()) + 1
    keys, steps = [], []
    for axis in (0, 1):
        for k in (1, 2, 3):
            if axis == 0:
                la, lb, da, db = labels[:-k], labels[k:], depth[:-k], depth[k:]
            else:
                la, lb, da, db = labels[:, :-k], labels[:, k:], depth[:, :-k], depth[:, k:]
            sel = (la > 0) & (lb > 0) & (la != lb)
            a, b = la[sel].astype(np.int64), lb[sel].astype(np.int64)
            diff = (db[sel] - da[sel]).astype(np.float64)  # > 0 where a is in front
            lo = np.minimum(a, b)
            keys.append(lo * base + np.maximum(a, b))
            steps.append(np.where(a == lo, diff, -diff))  # > 0 where lo is in front
    key, step = np.concatenate(keys), np.concatenate(steps)
    if len(key) == 0:
        return []
    order = np.argsort(key, kind="stable")
    key, step = key[order], step[order]
    uniq, first, count = np.unique(key, return_index=True, return_counts=True)
    out = []
    for kk, f, cnt in zip(uniq, first, count):
        if cnt < 3:
            continue
        st = step[f:f + cnt]
        closest = float(np.percentile(np.abs(st), 10))
        out.append((int(kk // base), int(kk % base), closest, float(np.median(st)) > 0))
    return out


def merge_small(labels: np.ndarray, depth: np.ndarray, chroma: np.ndarray, min_area: int,
                color_edge: float) -> np.ndarray:
    """Join fragments smaller than ``min_area`` to same-coloured neighbours.

    A thin handle breaks into pieces at its own shading and depth steps; its pieces share
    a colour that differs from the door they stand on, so they find each other.
    """
    n = int(labels.max())
    if n == 0:
        return labels
    sizes = np.bincount(labels.reshape(-1), minlength=n + 1)
    idx = np.arange(1, n + 1)
    mean = np.stack([ndimage.mean(chroma[..., k], labels, idx) for k in range(chroma.shape[-1])], 1)
    parent = np.arange(n + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = int(parent[a])
        return a

    best: dict[int, tuple[float, int]] = {}  # each fragment joins ONE neighbour: no bridges
    for a, b, _, _ in adjacent_pairs(labels, depth):
        dist = float(np.linalg.norm(mean[a - 1] - mean[b - 1]))
        if dist >= 1.5 * color_edge:
            continue
        for small, other in ((a, b), (b, a)):
            if sizes[small] < min_area and dist < best.get(small, (np.inf, 0))[0]:
                best[small] = (dist, other)
    for small, (_, other) in sorted(best.items()):
        parent[find(small)] = find(other)
    roots = np.array([find(i) for i in range(n + 1)])
    return roots[labels] * (labels > 0)
