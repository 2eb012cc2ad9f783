"""Voxel occupancy and voxel IoU between point sets (instance IoU, affordance IoU).

Comparing occupied voxels instead of points makes IoU independent of how densely each
side samples a surface (OpenFunGraph voxel-downsamples both clouds before its IoU). The
grid is global and anchored at the world origin: voxel index ``floor(p / size)``.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

DEFAULT_VOXEL_M = 0.02


def voxel_keys(points: np.ndarray, size: float = DEFAULT_VOXEL_M) -> np.ndarray:
    """The distinct occupied voxels of ``points`` as rows of int64 indices, shape (V, 3)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    return np.unique(np.floor(pts / size).astype(np.int64), axis=0)


def voxel_iou(a: np.ndarray, b: np.ndarray, size: float = DEFAULT_VOXEL_M) -> float:
    """IoU of the voxels occupied by two point sets (0 when both are empty)."""
    return float(voxel_iou_matrix([a], [b], size)[0, 0])


def voxel_iou_matrix(sets_a: list[np.ndarray], sets_b: list[np.ndarray],
                     size: float = DEFAULT_VOXEL_M) -> np.ndarray:
    """(len(a), len(b)) voxel IoU of every pair, via one sparse occupancy product."""
    keys = [voxel_keys(p, size) for p in [*sets_a, *sets_b]]
    out = np.zeros((len(sets_a), len(sets_b)))
    if not sets_a or not sets_b:
        return out
    stacked = np.concatenate(keys) if keys else np.zeros((0, 3), dtype=np.int64)
    if len(stacked) == 0:
        return out
    _, column = np.unique(stacked, axis=0, return_inverse=True)
    column = column.reshape(-1)
    row = np.repeat(np.arange(len(keys)), [len(k) for k in keys])
    occ = sparse.csr_matrix((np.ones(len(row)), (row, column)),
                            shape=(len(keys), int(column.max()) + 1))
    occ_a, occ_b = occ[: len(sets_a)], occ[len(sets_a):]
    inter = (occ_a @ occ_b.T).toarray()
    size_a = np.asarray(occ_a.sum(axis=1)).reshape(-1, 1)
    size_b = np.asarray(occ_b.sum(axis=1)).reshape(1, -1)
    union = size_a + size_b - inter
    np.divide(inter, union, out=out, where=union > 0)
    return out
