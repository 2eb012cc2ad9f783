"""Pooling the perception net's grid outputs over frame-resolution masks (torch-free).

Each mask pixel weighs the grid cell it falls in, so a 640x480 mask pools stride-4 or
stride-16 outputs without resizing either; the runtime (serving, onnxruntime only) and
the model module share this one implementation.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=16)  # one per frame size and grid: every pooling call uses it
def cell_index(H: int, W: int, h: int, w: int) -> np.ndarray:
    """(H, W) read-only map of frame pixel -> cell index (r * w + c) on an (h, w) grid
    (floor mapping)."""
    rows = (np.arange(H, dtype=np.int64) * h // H) * w
    cols = np.arange(W, dtype=np.int64) * w // W
    index = rows[:, None] + cols[None, :]
    index.setflags(write=False)
    return index


def cell_mean(grid: np.ndarray, mask: np.ndarray, cells: np.ndarray | None = None
              ) -> np.ndarray:
    """(C,) mean of ``grid`` (C, h, w) over the pixels of ``mask`` (H, W), each pixel
    taking its cell's value; zeros for an empty mask. ``cells``: ``cell_index`` of the
    mask's size, when the caller keeps it."""
    grid = np.asarray(grid, np.float32)
    c, h, w = grid.shape
    m = np.asarray(mask, bool)
    if cells is None:
        cells = cell_index(m.shape[0], m.shape[1], h, w)
    picked = cells[m]
    if len(picked) == 0:
        return np.zeros(c, np.float32)
    weight = np.bincount(picked, minlength=h * w).astype(np.float32)
    return (grid.reshape(c, -1) @ weight / len(picked)).astype(np.float32)


def masked_average_pool(features: np.ndarray, mask: np.ndarray,
                        cells: np.ndarray | None = None) -> np.ndarray:
    """The paper's MAP: the L2-normalised ``cell_mean`` of ``features`` (C, hf, wf) over
    ``mask``; zeros for an empty mask."""
    vec = cell_mean(features, mask, cells)
    norm = float(np.linalg.norm(vec))
    return (vec / norm).astype(np.float32) if norm > 0 else vec


__all__ = ["cell_index", "cell_mean", "masked_average_pool"]
