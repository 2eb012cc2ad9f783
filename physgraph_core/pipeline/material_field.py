"""Material field and mass, as the paper's equations.

1. Visibility: a Gaussian seen in a key frame (its depth agrees with ``D_k``) inside a
   part's mask takes that part's material.
2. Hidden Gaussians take the material of the most feature-similar of their k nearest
   visible neighbours.
3. The object's AABB is cut into about ``N_v`` voxels; each voxel's material
   probabilities are the Gaussian-weighted average
   ``w_j(v) = alpha_j exp(-1/2 (x_v - X_j)^T Sigma_j^-1 (x_v - X_j))``, normalised over
   the Gaussians that overlap it; its label is the argmax; mass = sum over occupied voxels
   of voxel volume x density. The mass range uses the least and most dense candidate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import project
from ..types import AABB, Frame, Gaussians, Material


@dataclass
class MaterialField:
    """Per-Gaussian material index and the voxel field built from it."""

    materials: list[Material]
    gaussian_material: np.ndarray  # (N,) index into materials
    voxel_centers: np.ndarray  # (M, 3) occupied voxels
    voxel_labels: np.ndarray  # (M,) index into materials
    voxel_volume: float

    @property
    def mass_kg(self) -> float:
        rho = np.array([m.density_kg_m3 for m in self.materials])
        return float(self.voxel_volume * rho[self.voxel_labels].sum())


def visible_part_labels(g: Gaussians, frame: Frame, part_masks: list[np.ndarray],
                        part_materials: list[int], tolerance: float) -> np.ndarray:
    """Material index of each Gaussian visible in ``frame`` inside a part mask, else -1."""
    out = np.full(len(g), -1, dtype=np.int64)
    uv, z = project(g.means, frame.intrinsics, frame.pose)
    H, W = frame.depth.shape
    ok = np.isfinite(uv).all(axis=1) & (z > 0)
    u = np.round(np.nan_to_num(uv[:, 0])).astype(np.int64)
    v = np.round(np.nan_to_num(uv[:, 1])).astype(np.int64)
    ok &= (u >= 0) & (u < W) & (v >= 0) & (v < H)
    idx = np.nonzero(ok)[0]
    d = frame.depth[v[idx], u[idx]]
    seen = (d > 0) & (np.abs(d - z[idx]) < tolerance)
    idx = idx[seen]
    for mask, mat in zip(part_masks, part_materials):
        hit = mask[v[idx], u[idx]]
        out[idx[hit]] = mat
    return out


def propagate_hidden(g: Gaussians, labels: np.ndarray, k: int, fallback: int) -> np.ndarray:
    """Hidden Gaussians copy the most feature-similar of their k nearest visible ones."""
    labels = labels.copy()
    seen = np.nonzero(labels >= 0)[0]
    hidden = np.nonzero(labels < 0)[0]
    if len(hidden) == 0:
        return labels
    if len(seen) == 0:
        labels[:] = fallback
        return labels
    tree = cKDTree(g.means[seen])
    kk = min(k, len(seen))
    _, nn = tree.query(g.means[hidden], k=kk)
    nn = nn.reshape(len(hidden), kk)
    cand = seen[nn]  # (H, k) Gaussian indices
    sim = np.einsum("hd,hkd->hk", g.features[hidden], g.features[cand])
    best = cand[np.arange(len(hidden)), np.argmax(sim, axis=1)]
    labels[hidden] = labels[best]
    return labels


def voxel_grid(aabb: AABB, n_voxels: int) -> tuple[np.ndarray, float]:
    """Centres of about ``n_voxels`` cubic voxels covering the AABB, and the voxel size."""
    ext = np.maximum(aabb.extent, 1e-3)
    size = float((np.prod(ext) / max(n_voxels, 1)) ** (1 / 3))
    counts = np.maximum(np.round(ext / size).astype(int), 1)
    size_xyz = ext / counts
    axes = [aabb.min[i] + (np.arange(counts[i]) + 0.5) * size_xyz[i] for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, float(np.prod(size_xyz))


def voxel_field(g: Gaussians, gaussian_material: np.ndarray, n_materials: int, aabb: AABB,
                n_voxels: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Occupied voxel centres, their argmax material, and the voxel volume.

    A voxel is occupied when Gaussians overlap it (a mean inside the voxel or within
    3 sigma of its centre); its probabilities are the normalised Gaussian weights.
    """
    centers, vol = voxel_grid(aabb, n_voxels)
    half = (vol ** (1 / 3)) / 2
    sigma = np.sqrt(np.maximum(np.linalg.eigvalsh(g.covariances.astype(np.float64)).max(axis=1), 1e-12))
    tree = cKDTree(g.means.astype(np.float64))
    radius = float(half * np.sqrt(3) + 3 * sigma.max())
    inv = np.linalg.inv(g.covariances.astype(np.float64) + 1e-9 * np.eye(3))
    onehot = np.eye(n_materials)[gaussian_material]
    occ_centers, occ_labels = [], []
    for x, near in zip(centers, tree.query_ball_point(centers, r=radius)):
        if not near:
            continue
        near = np.asarray(near)
        d = x - g.means[near]
        inside = np.all(np.abs(d) <= half, axis=1)
        maha = np.einsum("ni,nij,nj->n", d, inv[near], d)
        overlap = inside | (maha <= 9.0)
        if not overlap.any():
            continue
        near, maha = near[overlap], maha[overlap]
        w = g.opacities[near] * np.exp(-0.5 * maha)
        if w.sum() <= 1e-12:  # far from every centre: weight by opacity alone
            w = g.opacities[near].astype(np.float64)
        w = w / w.sum()
        omega = w @ onehot[near]
        occ_centers.append(x)
        occ_labels.append(int(np.argmax(omega)))
    if not occ_centers:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64), vol
    return np.asarray(occ_centers), np.asarray(occ_labels, dtype=np.int64), vol


def mass_range(field: MaterialField, candidates: list[list[tuple[Material, float]]]) -> tuple[float, float]:
    """Mass with each voxel at the least and at the most dense candidate of its label."""
    lo = hi = 0.0
    for label in range(len(field.materials)):
        n = int((field.voxel_labels == label).sum())
        cands = candidates[label] if label < len(candidates) and candidates[label] else \
            [(field.materials[label], 1.0)]
        rhos = [m.density_kg_m3 for m, _ in cands]
        lo += n * field.voxel_volume * min(rhos)
        hi += n * field.voxel_volume * max(rhos)
    return lo, hi
