"""Class-agnostic instances from the perception net's foreground and centre offsets.

Torch-free on purpose: serving the exported model needs onnxruntime and numpy only, so
the decoding lives apart from ``model.py`` (which imports torch to build and train).
"""

from __future__ import annotations

import numpy as np


def group_instances(foreground: np.ndarray, offsets: np.ndarray, min_pixels: int = 8, *,
                    threshold: float = 0.5, nms_size: int = 5, sigma: float = 1.0) -> np.ndarray:
    """An instance id map (h, w) int32 from foreground probabilities and centre offsets.

    ``foreground`` (h, w) holds probabilities, ``offsets`` (2, h, w) the (dx, dy) from
    each pixel to its object's centre, both on the same grid. Pixels with fg >
    ``threshold`` vote at pixel + offset; the vote histogram, blurred by ``sigma``, has
    its peaks found by an ``nms_size`` maximum filter; a peak needs ``min_pixels`` votes
    within the window. Each fg pixel joins the centre nearest its vote; instances left
    with fewer than ``min_pixels`` pixels become background. Ids 1..K follow vote mass
    (largest first), ties by position: the same input gives the same map.
    """
    from scipy import ndimage

    fg = np.asarray(foreground, dtype=np.float32)
    off = np.asarray(offsets, dtype=np.float32)
    if fg.ndim != 2 or off.shape != (2, *fg.shape):
        raise ValueError(f"foreground must be (h, w) and offsets (2, h, w); got {fg.shape} "
                         f"and {off.shape}")
    h, w = fg.shape
    out = np.zeros((h, w), dtype=np.int32)
    ys, xs = np.nonzero(fg > threshold)
    if len(ys) < max(min_pixels, 1):
        return out
    vx = xs + off[0, ys, xs]
    vy = ys + off[1, ys, xs]
    ix = np.clip(np.rint(vx), 0, w - 1).astype(np.int64)
    iy = np.clip(np.rint(vy), 0, h - 1).astype(np.int64)
    hist = np.bincount(iy * w + ix, minlength=h * w).reshape(h, w).astype(np.float64)
    blurred = ndimage.gaussian_filter(hist, sigma, mode="constant") if sigma > 0 else hist
    mass = ndimage.uniform_filter(hist, nms_size, mode="constant") * nms_size * nms_size
    peak = (blurred == ndimage.maximum_filter(blurred, nms_size, mode="constant"))
    peak &= (blurred > 0) & (mass >= min_pixels - 0.5)
    py, px = np.nonzero(peak)
    if len(py) == 0:
        return out
    # Plateaus give several equal maxima: keep the first of any within the window.
    order = np.lexsort((px, py, -mass[py, px]))
    keep: list[int] = []
    half = nms_size // 2
    for k in order:
        if all(abs(py[k] - py[j]) > half or abs(px[k] - px[j]) > half for j in keep):
            keep.append(int(k))
    cy = py[keep].astype(np.float32)
    cx = px[keep].astype(np.float32)
    d2 = (vx[:, None] - cx[None, :]) ** 2 + (vy[:, None] - cy[None, :]) ** 2
    label = np.argmin(d2, axis=1)
    counts = np.bincount(label, minlength=len(keep))
    new_id = np.zeros(len(keep), dtype=np.int32)
    nid = 0
    for k in range(len(keep)):
        if counts[k] >= min_pixels:
            nid += 1
            new_id[k] = nid
    out[ys, xs] = new_id[label]
    return out


__all__ = ["group_instances"]
