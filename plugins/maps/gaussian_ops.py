"""Gaussian-set operations shared by the map backends (``gaussian``, ``points``, ``tsdf``).

Masked back-projection (``masked_points``), empty sets (``empty_gaussians``), the local
covariance of each point's neighbourhood taken on the pixel grid or from a KD-tree
(``grid_neighbour_covariances``, ``neighbour_covariances``; ``grid_patch_variance`` is
the fronto-parallel reference that rescales it), batched 3x3 helpers (``symmetrised``,
``inv3``) and voxel compaction (``compact``, ``bounded_compact``).

Compaction. Gaussians falling in one ``voxel`` cell become one: opacity-weighted mean,
colour and (re-normalised) feature; the covariance is the weighted spread of the members'
means plus their covariance intersection (Julier & Uhlmann),
``Sigma = Cov_w(X_i) + (sum w_i Sigma_i^-1 / sum w_i)^-1``: Gaussians of one surface patch
seen along different rays (each thin across its own ray) stay thin across the surface,
where the arithmetic moment match would make a blob as thick as the widest. When more than
``max_count`` remain (``bounded_compact``; the ``gaussian`` backend's ``max_gaussians``),
the cell grows until they fit, so an object's map stays bounded however long it is seen.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from physgraph_core.geometry import pixel_rays, valid_depth_mask
from physgraph_core.types import Frame, Gaussians


def empty_gaussians(feature_dim: int) -> Gaussians:
    """No Gaussians, with the shapes a consumer expects (D = ``feature_dim``)."""
    z = np.zeros
    return Gaussians(z((0, 3), np.float32), z((0, 3, 3), np.float32), z(0, np.float32),
                     z((0, 3), np.float32), z((0, feature_dim), np.float32))


def masked_points(frame: Frame, mask: np.ndarray, stride: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World points, camera points, depths and the (strided) validity mask of a detection.

    NaN, inf and non-positive depths are invalid; a mask of another shape is a ValueError.
    """
    valid = valid_depth_mask(frame.depth, np.asarray(mask, bool), stride)
    z = frame.depth[::stride, ::stride][valid].astype(np.float64)
    cam = pixel_rays(frame.intrinsics)[::stride, ::stride][valid] * z[:, None]
    pose = np.asarray(frame.pose, np.float64)
    return cam @ pose[:3, :3].T + pose[:3, 3], cam, z, valid


@lru_cache(maxsize=32)
def grid_patch_variance(k: int) -> float:
    """Per-axis variance of a point and its k nearest neighbours on a unit square grid."""
    xs = np.arange(-4, 5, dtype=np.float64)
    grid = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)
    order = np.argsort(np.linalg.norm(grid, axis=1), kind="stable")[: k + 1]
    patch = grid[order]
    return float(np.mean(np.var(patch, axis=0)))


def neighbour_covariances(points: np.ndarray, k: int, radius: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Covariance of each point's k nearest neighbours (itself included) within ``radius``.

    Returns (N, 3, 3) covariances, (N, 3) unit normals (least-variance direction) and an
    (N,) flag: at least 3 points in the neighbourhood (else covariance and normal are 0).
    """
    n = len(points)
    kk = min(k + 1, n)
    dist, idx = cKDTree(points).query(points, k=kk, distance_upper_bound=float(radius.max()),
                                      workers=-1)
    dist, idx = dist.reshape(n, kk), idx.reshape(n, kk)
    w = (dist <= radius[:, None]) & (idx < n)
    P = points[np.minimum(idx, n - 1)]
    cnt = w.sum(axis=1)
    mean = (P * w[..., None]).sum(axis=1) / np.maximum(cnt, 1)[:, None]
    Q = (P - mean[:, None]) * w[..., None]
    cov = np.einsum("nki,nkj->nij", Q, Q) / np.maximum(cnt, 1)[:, None, None]
    ok = cnt >= 3
    cov[~ok] = 0.0
    normal = smallest_eigenvectors(cov)
    normal[~ok] = 0.0
    return cov, normal, ok


def grid_neighbour_covariances(points: np.ndarray, valid: np.ndarray, k: int,
                               radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``neighbour_covariances`` with the neighbours taken on the pixel grid.

    ``points`` are the back-projections of the true pixels of ``valid`` in row-major
    order (as ``masked_points`` returns them). The neighbourhood of a pixel is the
    (2r+1)² window around it with r the smallest radius holding ``k`` neighbours (r = 1
    for k <= 8: the 8 nearest grid points, as on the KD-tree's regular grid), restricted
    to points within ``radius`` in 3D, so depth edges still cut it. Linear in the pixels:
    no tree to build.
    """
    n = len(points)
    r = 1
    while (2 * r + 1) ** 2 - 1 < k:
        r += 1
    ys, xs = np.nonzero(valid)
    y0, x0 = ys.min(), xs.min()
    h, w = ys.max() - y0 + 1, xs.max() - x0 + 1
    grid = np.zeros((h + 2 * r, w + 2 * r, 3))
    occupied = np.zeros((h + 2 * r, w + 2 * r), bool)
    gy, gx = ys - y0 + r, xs - x0 + r
    grid[gy, gx] = points
    occupied[gy, gx] = True
    r2 = radius**2
    cnt = np.zeros(n)
    s1 = np.zeros((n, 3))
    s2 = np.zeros((n, 6))  # xx, yy, zz, xy, xz, yz
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            q = grid[gy + dy, gx + dx] - points  # relative: well conditioned moments
            m = occupied[gy + dy, gx + dx] & ((q * q).sum(axis=1) <= r2)
            q[~m] = 0.0
            cnt += m
            s1 += q
            s2 += np.concatenate([q * q, q[:, [0, 0, 1]] * q[:, [1, 2, 2]]], axis=1)
    c = np.maximum(cnt, 1)
    mean = s1 / c[:, None]
    m2 = s2 / c[:, None] - np.concatenate([mean * mean, mean[:, [0, 0, 1]] * mean[:, [1, 2, 2]]],
                                          axis=1)
    cov = np.empty((n, 3, 3))
    cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2] = m2[:, 0], m2[:, 1], m2[:, 2]
    cov[:, 0, 1] = cov[:, 1, 0] = m2[:, 3]
    cov[:, 0, 2] = cov[:, 2, 0] = m2[:, 4]
    cov[:, 1, 2] = cov[:, 2, 1] = m2[:, 5]
    ok = cnt >= 3
    cov[~ok] = 0.0
    normal = smallest_eigenvectors(cov)
    normal[~ok] = 0.0
    return cov, normal, ok


def smallest_eigenvectors(C: np.ndarray) -> np.ndarray:
    """Unit eigenvectors of the smallest eigenvalue of (N, 3, 3) symmetric matrices.

    Closed form, several times faster than ``np.linalg.eigh`` on many small matrices:
    the smallest eigenvalue by the trigonometric solution of the characteristic cubic,
    then the eigenvector as the largest cross product of two rows of ``C - lambda I``.
    Where the smallest eigenvalue is (numerically) repeated, ``eigh`` picks the vector.
    """
    C = np.asarray(C, np.float64)
    q = np.trace(C, axis1=1, axis2=2) / 3.0
    p1 = C[:, 0, 1] ** 2 + C[:, 0, 2] ** 2 + C[:, 1, 2] ** 2
    p2 = (C[:, 0, 0] - q) ** 2 + (C[:, 1, 1] - q) ** 2 + (C[:, 2, 2] - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    safe = np.where(p > 0, p, 1.0)
    B = (C - q[:, None, None] * np.eye(3)) / safe[:, None, None]
    r = np.clip(np.linalg.det(B) / 2.0, -1.0, 1.0)
    lam = q + 2.0 * p * np.cos(np.arccos(r) / 3.0 + 2.0 * np.pi / 3.0)
    M = C - lam[:, None, None] * np.eye(3)
    cands = np.stack([np.cross(M[:, 0], M[:, 1]), np.cross(M[:, 0], M[:, 2]),
                      np.cross(M[:, 1], M[:, 2])], axis=1)
    norms = np.linalg.norm(cands, axis=2)
    best = np.argmax(norms, axis=1)
    v = cands[np.arange(len(C)), best]
    n = norms[np.arange(len(C)), best]
    scale = np.maximum(np.abs(C).reshape(len(C), -1).max(axis=1), 1e-300)
    weak = n <= 1e-6 * scale**2  # repeated smallest eigenvalue: no unique direction
    out = v / np.where(n > 0, n, 1.0)[:, None]
    if weak.any():
        out[weak] = np.linalg.eigh(C[weak])[1][:, :, 0]
    return out


def symmetrised(covs: np.ndarray) -> np.ndarray:
    """float32 covariances, exactly symmetric."""
    return (0.5 * (covs + np.swapaxes(covs, 1, 2))).astype(np.float32)


_JITTER = 1e-10  # m²: keeps a degenerate (flat) covariance invertible


def _pack(keys: np.ndarray) -> np.ndarray:
    """Integer voxel coordinates (N, 3) as one int64 each (21 bits per axis)."""
    k = keys - keys.min(axis=0)
    if int(k.max(initial=0)) >= 1 << 21:  # a map over 20 km at 1 cm: fall back to rows
        return np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


def inv3(S: np.ndarray) -> np.ndarray:
    """Inverses of (N, 3, 3) symmetric matrices by cofactors (much faster than linalg.inv)."""
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    d, e, f = S[:, 1, 1], S[:, 1, 2], S[:, 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    out = np.empty_like(S)
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = A, B, C
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = B, a * f - c * c, b * c - a * e
    out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = C, b * c - a * e, a * d - b * b
    return out / det[:, None, None]


def compact(g: Gaussians, voxel: float, fuse: str = "max", max_opacity: float = 0.99) -> Gaussians:
    """One Gaussian per occupied voxel (see the module docstring); opacity by ``max``/``or``.

    ``fuse="max"`` suits pixels of one observation; ``fuse="or"`` treats the Gaussians
    as independent observations, ``1 - prod(1 - a_i)``.
    """
    if len(g) == 0:
        return g
    keys = np.floor(g.means.astype(np.float64) / voxel).astype(np.int64)
    _, inv, counts = np.unique(_pack(keys), return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    m, n = len(counts), len(g)
    if m == n:
        return g
    w = np.maximum(g.opacities.astype(np.float64), 1e-6)
    A = sparse.csr_matrix((w, (inv, np.arange(n))), shape=(m, n))
    W = np.asarray(A.sum(axis=1)).reshape(-1)

    def avg(x: np.ndarray) -> np.ndarray:
        flat = x.reshape(n, -1).astype(np.float64)
        return (A @ flat) / W[:, None]

    origin = keys * voxel  # a voxel corner per member keeps the moments well conditioned
    rel = g.means.astype(np.float64) - origin
    mu_rel = avg(rel)
    spread = avg(np.einsum("ni,nj->nij", rel, rel)).reshape(m, 3, 3) - np.einsum(
        "ni,nj->nij", mu_rel, mu_rel)
    info = inv3(g.covariances.astype(np.float64) + _JITTER * np.eye(3))
    cov = spread + inv3(avg(info).reshape(m, 3, 3))
    first = np.zeros(m, np.int64)
    first[inv[::-1]] = np.arange(n)[::-1]  # one member of each voxel, for its origin
    means = mu_rel + origin[first]
    if fuse == "max":
        opac = np.zeros(m)
        np.maximum.at(opac, inv, g.opacities.astype(np.float64))
    else:
        log_t = np.bincount(inv, np.log1p(-np.minimum(g.opacities.astype(np.float64), max_opacity)),
                            minlength=m)
        opac = 1.0 - np.exp(log_t)
    feats = avg(g.features)
    feats /= np.maximum(np.linalg.norm(feats, axis=1, keepdims=True), 1e-12)
    return Gaussians(
        means.astype(np.float32),
        symmetrised(cov),
        np.clip(opac, 0.0, max_opacity).astype(np.float32),
        np.clip(avg(g.colors), 0.0, 1.0).astype(np.float32),
        feats.astype(np.float32),
    )


def merge_compact(existing: Gaussians, new: Gaussians, voxel: float, max_count: int,
                  fuse: str = "or", max_opacity: float = 0.99) -> Gaussians:
    """``bounded_compact(concat(existing, new))`` without re-compacting all of ``existing``.

    ``existing`` is already one Gaussian per voxel, and compacting a lone Gaussian gives
    it back, so only the voxels ``new`` falls into change: those are compacted, the rest
    kept as they are. The cost follows the new observation, not the object's size (the
    full version re-sorts and re-fuses the whole object on every merge). Past
    ``max_count`` it falls back to the growing-cell ``bounded_compact``.
    """
    if len(existing) == 0 or len(new) == 0:
        return bounded_compact(Gaussians.concat([existing, new]), voxel, max_count, fuse,
                               max_opacity)
    keys = np.floor(np.concatenate([existing.means, new.means]).astype(np.float64)
                    / voxel).astype(np.int64)
    packed = _pack(keys)
    hit = np.isin(packed[: len(existing)], packed[len(existing):])
    touched = compact(Gaussians.concat([existing.subset(hit), new]), voxel, fuse, max_opacity)
    out = Gaussians.concat([existing.subset(~hit), touched])
    if len(out) > max_count:
        return bounded_compact(out, voxel, max_count, fuse, max_opacity)
    return out


def bounded_compact(g: Gaussians, voxel: float, max_count: int, fuse: str = "max",
                    max_opacity: float = 0.99) -> Gaussians:
    """``compact`` with a cell that grows (from ``voxel``) until at most ``max_count`` remain."""
    out = compact(g, voxel, fuse, max_opacity)
    while len(out) > max_count:
        voxel *= max(1.1, math.sqrt(len(out) / max_count))  # surfaces: count ~ 1 / cell²
        out = compact(g, voxel, fuse, max_opacity)
    return out
