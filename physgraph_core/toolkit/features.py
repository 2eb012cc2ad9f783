"""Masked Average Pooling of L2-normalised per-pixel features (the paper's MAP)."""

from __future__ import annotations

import numpy as np


def l2_normalize(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Unit vectors along ``axis`` (zero vectors stay zero)."""
    n = np.linalg.norm(x, axis=axis, keepdims=True)
    return (x / np.maximum(n, 1e-12)).astype(np.float32)


def resize_mask(mask: np.ndarray, h: int, w: int) -> np.ndarray:
    """A mask sampled (nearest) onto an (h, w) feature grid."""
    if mask.shape == (h, w):
        return mask
    ys = (np.arange(h) * mask.shape[0] / h).astype(int)
    xs = (np.arange(w) * mask.shape[1] / w).astype(int)
    return mask[ys][:, xs]


def code_histograms(codes: np.ndarray, dim: int, masks: list[np.ndarray]) -> np.ndarray:
    """Masked Average Pooling of one-hot codes, done as a histogram: for a feature map
    whose pixels are one-hot (unit) vectors, the MAP of a mask is the normalised count of
    each code inside it. Same result as ``masked_average_pool`` on the one-hot map, far
    cheaper (no (h, w, D) array)."""
    h, w = codes.shape
    out = np.zeros((len(masks), dim), dtype=np.float32)
    for i, mask in enumerate(masks):
        m = resize_mask(mask, h, w).astype(bool)
        if m.any():
            out[i] = np.bincount(codes[m], minlength=dim)[:dim]
    return l2_normalize(out)


def masked_average_pool(feature_map: np.ndarray, masks: list[np.ndarray]) -> np.ndarray:
    """``f_i = sum(M_i * F / |F|) / sum(M_i)``, then L2-normalised: one row per mask.

    ``feature_map`` is (h, w, D), possibly at a lower resolution than the masks; masks are
    resized (nearest) to it. An empty mask gives a zero row.
    """
    h, w, dim = feature_map.shape
    unit = l2_normalize(feature_map.reshape(-1, dim).astype(np.float32))
    out = np.zeros((len(masks), dim), dtype=np.float32)
    for i, mask in enumerate(masks):
        m = resize_mask(mask, h, w).reshape(-1).astype(bool)
        if m.any():
            out[i] = unit[m].mean(axis=0)
    return l2_normalize(out)
