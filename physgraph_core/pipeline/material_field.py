"""Material field and mass, as the paper's equations.

1. Visibility: a Gaussian seen in a key frame (its depth agrees with ``D_k``) inside a
   part's mask takes that part's material.
2. Hidden Gaussians take the material of the most feature-similar of their k nearest
   visible neighbours.
3. The object's AABB is cut into about ``N_v`` voxels; each voxel's material
   probabilities are the Gaussian-weighted average
   ``w_j(v) = alpha_j exp(-1/2 (x_v - X_j)^T Sigma_j^-1 (x_v - X_j))``, normalised over
   the Gaussians that overlap it; its label is the argmax; mass = sum over occupied voxels
   of voxel volume x density. The mass range spans the candidates' plausible densities.
4. Shell objects (furniture, appliances, containers: the reasoner gives a wall
   thickness ``t``) are hollow, and counting every occupied voxel as solid overestimates
   them by one to two orders of magnitude. Their mass is the seen surface area times ``t``
   times the density of the surface's material: the surface is measured as the occupied
   squares of a fine grid (``surface_cell_m``) in the local plane of each 10 cm block. A closed shell (cabinet,
   appliance, box) counts at least its box's six faces, since its back and underside are
   never seen. The range spans the thickness uncertainty and the material candidates.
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


def density_bounds(cands: list[tuple[Material, float]], share: float = 0.25) -> tuple[float, float]:
    """The ``share`` and ``1 - share`` quantiles of the candidates' density, weighted by
    their probabilities: the plausible span (a 10 % outsider such as steel among wood
    candidates does not stretch a wooden cabinet's range tenfold)."""
    rho = np.array([m.density_kg_m3 for m, _ in cands], dtype=np.float64)
    p = np.array([max(q, 0.0) for _, q in cands], dtype=np.float64)
    if p.sum() <= 0:
        p = np.ones_like(p)
    order = np.argsort(rho, kind="stable")
    rho, cum = rho[order], np.cumsum(p[order]) / p.sum()
    lo = rho[int(np.searchsorted(cum, share - 1e-9))]
    hi = rho[min(int(np.searchsorted(cum, 1.0 - share - 1e-9)), len(rho) - 1)]
    return float(lo), float(hi)


def _candidates(label: int, materials: list[Material],
                candidates: list[list[tuple[Material, float]]]) -> list[tuple[Material, float]]:
    if label < len(candidates) and candidates[label]:
        return candidates[label]
    return [(materials[label], 1.0)]


def mass_range(field: MaterialField, candidates: list[list[tuple[Material, float]]]) -> tuple[float, float]:
    """Voxel mass with each voxel's label at the low and high end of its candidates'
    density (``density_bounds``)."""
    lo = hi = 0.0
    for label in range(len(field.materials)):
        n = int((field.voxel_labels == label).sum())
        r_lo, r_hi = density_bounds(_candidates(label, field.materials, candidates))
        lo += n * field.voxel_volume * r_lo
        hi += n * field.voxel_volume * r_hi
    return lo, hi


@dataclass
class SurfaceField:
    """The seen surface of an object: area per material (m^2) on a fine grid."""

    materials: list[Material]
    area_m2: np.ndarray  # (M,) per material index

    def closed(self, aabb: AABB) -> SurfaceField:
        """The field of a closed shell: at least the area of the box's six faces (the
        back against a wall and the underside are never seen), materials in the seen
        proportions."""
        e = np.abs(aabb.extent)
        box = 2.0 * float(e[0] * e[1] + e[1] * e[2] + e[0] * e[2])
        seen = float(self.area_m2.sum())
        if seen <= 0 or box <= seen:
            return self
        return SurfaceField(self.materials, self.area_m2 * (box / seen))

    def mass_kg(self, thickness_m: float) -> float:
        rho = np.array([m.density_kg_m3 for m in self.materials])
        return float(thickness_m * (self.area_m2 * rho).sum())

    def mass_kg_each(self, thickness_m: float) -> np.ndarray:
        """Shell mass per label: area x thickness x density."""
        rho = np.array([m.density_kg_m3 for m in self.materials])
        return thickness_m * self.area_m2 * rho


def surface_field(g: Gaussians, gaussian_material: np.ndarray, materials: list[Material],
                  cell: float, block: float = 0.1) -> SurfaceField:
    """Area of the surface the Gaussians cover, per material (module docstring, 4).

    The means are cut into ``block``-sized cubes; inside each, they are projected onto
    their best-fit plane and the occupied ``cell`` squares of that plane are counted. A
    grid in the surface's own plane measures the same area whatever the surface's
    orientation (counting 3D cells would not: a slanted plane crosses more of them), and
    with cells twice the sample spacing every covered square holds a sample. A block's
    area goes to its materials in proportion to their Gaussians.
    """
    return surface_fields(g, [(gaussian_material, materials)], cell, block)[0]


def surface_fields(g: Gaussians, labelings: list[tuple[np.ndarray, list[Material]]],
                   cell: float, block: float = 0.1) -> list[SurfaceField]:
    """``surface_field`` for several labelings of the same Gaussians (materials, parts):
    the blocks' planes and covered squares, the costly part, are measured once."""
    if len(g) == 0:
        return [SurfaceField(mats, np.zeros(len(mats))) for _, mats in labelings]
    means = g.means.astype(np.float64)
    keys = np.floor(means / block).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.flatnonzero(np.diff(inverse[order])) + 1
    blocks, counts = [], []
    for idx in np.split(order, bounds):
        pts = means[idx]
        if len(pts) >= 3:
            centred = pts - pts.mean(axis=0)
            _, vecs = np.linalg.eigh(centred.T @ centred)
            uv = centred @ vecs[:, 1:]  # the two largest axes span the plane
        else:
            uv = pts[:, :2]
        _, n = np.unique(np.floor(uv / cell).astype(np.int64), axis=0, return_counts=True)
        blocks.append(idx)
        counts.append(n)
    # a square cut by a block's edge is partly covered: it counts its share of the
    # samples a fully covered square holds (the 90th percentile over the object)
    full = max(float(np.percentile(np.concatenate(counts), 90)), 1.0)
    covered = [float(np.minimum(n / full, 1.0).sum()) for n in counts]
    out = []
    for labels, mats in labelings:
        area = np.zeros(len(mats))
        for idx, c in zip(blocks, covered):
            share = np.bincount(labels[idx], minlength=len(mats)) / len(idx)
            area += c * cell * cell * share
        out.append(SurfaceField(mats, area))
    return out


def shell_mass_range(surface: SurfaceField, thickness_m: float,
                     candidates: list[list[tuple[Material, float]]],
                     factors: tuple[float, float]) -> tuple[float, float]:
    """Shell mass with the thinnest wall at the low end of the density span, and the
    thickest at the high end."""
    lo = hi = 0.0
    for label, a in enumerate(surface.area_m2):
        r_lo, r_hi = density_bounds(_candidates(label, surface.materials, candidates))
        lo += a * thickness_m * factors[0] * r_lo
        hi += a * thickness_m * factors[1] * r_hi
    return lo, hi


def split_mass(total: float, raw: np.ndarray, body: int, body_rest: bool) -> np.ndarray:
    """Parts' masses from their raw shares of the field (kg), summing to ``total``.

    ``body_rest``: a closed shell's unseen faces (back, underside) are the carcass's, so
    part ``body`` takes what the other parts' own seen surfaces leave; otherwise (or when
    the others alone exceed ``total``) the shares are scaled to ``total``; with no share
    at all, every part gets an equal one.
    """
    raw = np.maximum(np.asarray(raw, dtype=np.float64), 0.0)
    others = float(raw.sum() - raw[body])
    if body_rest and others < total:
        out = raw.copy()
        out[body] = total - others
        return out
    if raw.sum() > 0:
        return raw * (float(total) / float(raw.sum()))
    return np.full(len(raw), float(total) / len(raw))
