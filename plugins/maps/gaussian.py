"""Per-object 3D Gaussians lifted from masked depth, voxel-compacted, EWA-splatted (CPU).

Lift. Every ``stride``-th valid mask pixel ``(u, v)`` with depth ``z`` becomes a Gaussian
at its back-projected point ``X = T_wc (z r)``, ``r = ((u - cx)/fx, (v - cy)/fy, 1)``, with
the pixel colour and the detection's feature. Its covariance, with ``d = r / |r|`` the
unit ray and ``R`` the camera-to-world rotation::

    s_l  = stride * z / (2 f)                        lateral std: half the pixel footprint
    s_r² = (thickness * s_l)² + (depth_sigma z² |r|)²  along the ray: sensor noise ~ z²
    S_fp = s_l² (I - d dᵀ)                           lateral footprint
    S_nb = c_k · Cov(k nearest back-projected neighbours within 3 footprints)
    Sigma = R [s_r² d dᵀ] Rᵀ + (1 - w) R S_fp Rᵀ + w S_nb         (w = neighbour_weight)

``c_k`` rescales the neighbour covariance so a fronto-parallel patch gets exactly the
footprint covariance; on slanted surfaces ``S_nb`` stretches the Gaussian along the slope
(where the pixel grid is sparser on the surface) and keeps it thin along the normal. The
ray term is never blended away: the sensor's depth uncertainty stays. Pixels with fewer
than 3 neighbours (isolated or at a depth edge) keep the footprint alone.

Opacity is the depth confidence: ``opacity * (min_confidence + (1 - min_confidence)
|n · d|)``, with ``n`` the neighbourhood normal (depth at grazing incidence is least
reliable; isolated pixels get the floor). Merging fuses opacities per voxel as
independent evidence, ``1 - prod(1 - a_i)`` (so ``n`` observations of confidence ``a``
give ``1 - (1 - a)^n``: the running observation count), capped at ``max_opacity``.

Defaults: ``depth_sigma = 0`` because the spread term of the compaction below already
measures the real depth noise once a voxel holds several samples, and a fixed Kinect-size
term (1.5 mm z², ~1 cm at 2.5 m) on exact depth thickens every Gaussian and biases
front-to-back depth toward the camera (demo scene: 0.9 mm -> 4 mm median); set it for a
single-shot sensor model. ``neighbour_weight = 0.8``: mostly the measured surface patch.

Compaction. Gaussians falling in one ``voxel_size`` cell become one: opacity-weighted mean,
colour and (re-normalised) feature; the covariance is the weighted spread of the members'
means plus their covariance intersection (Julier & Uhlmann),
``Sigma = Cov_w(X_i) + (sum w_i Sigma_i^-1 / sum w_i)^-1``: Gaussians of one surface patch
seen along different rays (each thin across its own ray) stay thin across the surface,
where the arithmetic moment match would make a blob as thick as the widest. When more than
``max_gaussians`` remain, the cell grows until they fit, so an object's map stays bounded
however long it is seen.

Render (``splat``): EWA splatting (Zwicker et al. 2001, as in 3DGS). Each Gaussian's
camera covariance is projected with the perspective Jacobian ``J``, ``Sigma' = J W Sigma
Wᵀ Jᵀ + 0.3 I`` (a one-pixel low-pass), evaluated at every pixel within 3 sigma, and the
splats are composited front to back, ``C = sum_j c_j a_j prod_{q<j} (1 - a_q)`` for colour,
depth and feature (the paper's Eq. 1), with ``a_j = min(0.99, alpha_j exp(-delta^T Sigma'^-1
delta / 2))``. The depth a splat contributes at pixel offset
``delta`` is its conditional mean ``z + Sigma_{z,uv} Sigma'^-1 delta``, so a slanted surface
renders as a slanted surface, not a staircase of flat discs; the order is by that per-pixel
depth. ``depth`` in the ``Render`` is the accumulated ``sum w_j z_j`` (divide by ``alpha``
for the expected depth). Vectorised numpy + scipy.sparse on the CPU: about 45 ms for 3,000
Gaussians at 160x120, 0.2-0.5 s for 10-20k Gaussians at 640x480.

Refinement (``refine=true``, optional): the lifted Gaussians are optimised photometrically
against the detection's masked colour and depth with ``gsplat.rasterization`` on CUDA
(Adam on means, log-scales, quaternions, opacity and colour logits). It needs CUDA and
the ``gsplat`` package; asking for it without them is a ``ConfigError``.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import pixel_rays, valid_depth_mask
from physgraph_core.interfaces import MapBackend, PluginConfig, Render
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics


@dataclass
class GaussianMapConfig(PluginConfig):
    name: str = "gaussian"
    stride: int = 2  # use every n-th pixel row and column of a mask
    voxel_size: float = 0.01  # metres: merge compaction grid
    opacity: float = 0.9  # opacity of a lifted Gaussian seen head-on
    thickness: float = 0.3  # ray-direction std as a fraction of the footprint std (floor)
    depth_sigma: float = 0.0  # sensor depth std at 1 m (m), grows as z²; ~0.0015 for a Kinect
    neighbours: int = 8  # k nearest back-projected pixels for the local covariance; 0 = off
    neighbour_weight: float = 0.8  # blend of the neighbour covariance into the lateral part
    min_confidence: float = 0.5  # opacity factor at grazing incidence (1 = constant opacity)
    max_opacity: float = 0.99  # cap of fused opacities
    max_gaussians: int = 50000  # per object: the compaction cell grows beyond this
    max_radius_px: int = 64  # splat radius cap (a Gaussian right in front of the lens)
    refine: bool = False  # photometric refinement with gsplat (CUDA only)
    refine_iters: int = 100
    refine_lr: float = 0.002
    refine_depth_weight: float = 1.0


class GaussianMap(MapBackend):
    """The default map: per-object Gaussians with footprint + neighbourhood covariances."""

    def __init__(self, cfg: GaussianMapConfig) -> None:
        _check_config(cfg)
        self.cfg = cfg

    def lift(self, frame: Frame, detection: Detection, feature: np.ndarray) -> Gaussians:
        c = self.cfg
        pts, cam, z, valid = masked_points(frame, detection.mask, c.stride)
        colors = frame.rgb[:: c.stride, :: c.stride][valid].astype(np.float32) / 255.0
        feat = np.asarray(feature, np.float32).reshape(-1)
        if len(pts) == 0:
            return empty_gaussians(len(feat))
        covs, confidence = lift_covariances(pts, cam, z, frame, c, valid)
        opac = c.opacity * (c.min_confidence + (1.0 - c.min_confidence) * confidence)
        g = Gaussians(
            pts.astype(np.float32),
            symmetrised(covs),
            np.clip(opac, 0.0, c.max_opacity).astype(np.float32),
            colors,
            np.repeat(feat[None], len(pts), axis=0),
        )
        if c.refine:
            g = refine_with_gsplat(g, frame, detection.mask & _full_valid(frame), c)
        return bounded_compact(g, c.voxel_size, c.max_gaussians, "max", c.max_opacity)

    def merge(self, existing: Gaussians, new: Gaussians) -> Gaussians:
        c = self.cfg
        return bounded_compact(Gaussians.concat([existing, new]), c.voxel_size,
                               c.max_gaussians, "or", c.max_opacity)

    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render:
        return splat(gaussians, intrinsics, pose, max_radius=self.cfg.max_radius_px)


# --- shared helpers (the tsdf and points backends use them too) --------------------------


def lift_covariances(pts: np.ndarray, cam: np.ndarray, z: np.ndarray, frame: Frame,
                     c: GaussianMapConfig, valid: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """World covariances (N, 3, 3) of the module docstring's formula, and the confidence
    ``|n . d|`` (N,) of each pixel (0 without a neighbourhood; 1 when ``neighbours=0``)."""
    K, R = frame.intrinsics, np.asarray(frame.pose, np.float64)[:3, :3]
    spacing = c.stride * z / (0.5 * (K.fx + K.fy))
    ray_len = np.linalg.norm(cam, axis=1)
    d = (cam / ray_len[:, None]) @ R.T  # unit rays, world frame
    dd = np.einsum("ni,nj->nij", d, d)
    s_lat = 0.5 * spacing
    s_ray = np.hypot(c.thickness * s_lat, c.depth_sigma * z**2 * ray_len / z)
    lateral = (s_lat**2)[:, None, None] * (np.eye(3) - dd)
    confidence = np.full(len(pts), 1.0 if c.neighbours == 0 else 0.0)
    if c.neighbours > 0 and len(pts) >= 3:
        if valid is not None:  # pixel-grid neighbours: no KD-tree needed
            nb_cov, normal, ok = grid_neighbour_covariances(pts, valid, c.neighbours,
                                                            3.0 * spacing)
        else:
            nb_cov, normal, ok = neighbour_covariances(pts, c.neighbours, 3.0 * spacing)
        w = np.where(ok, c.neighbour_weight, 0.0)[:, None, None]
        c_k = 0.25 / grid_patch_variance(c.neighbours)
        lateral = (1.0 - w) * lateral + w * c_k * nb_cov
        confidence = np.where(ok, np.abs(np.einsum("ni,ni->n", normal, d)), 0.0)
    return (s_ray**2)[:, None, None] * dd + lateral, confidence


def _check_config(cfg: GaussianMapConfig) -> None:
    """ConfigError naming the key of the first invalid value."""
    checks = [
        (cfg.stride >= 1, "map.stride must be >= 1"),
        (cfg.voxel_size > 0, "map.voxel_size must be > 0"),
        (0 < cfg.opacity <= 1, "map.opacity must be in (0, 1]"),
        (cfg.thickness >= 0, "map.thickness must be >= 0"),
        (cfg.depth_sigma >= 0, "map.depth_sigma must be >= 0"),
        (cfg.neighbours >= 0, "map.neighbours must be >= 0"),
        (0 <= cfg.neighbour_weight <= 1, "map.neighbour_weight must be in [0, 1]"),
        (0 <= cfg.min_confidence <= 1, "map.min_confidence must be in [0, 1]"),
        (0 < cfg.max_opacity < 1, "map.max_opacity must be in (0, 1)"),
        (cfg.max_gaussians >= 1, "map.max_gaussians must be >= 1"),
        (cfg.max_radius_px >= 1, "map.max_radius_px must be >= 1"),
        (cfg.refine_iters >= 0 and cfg.refine_lr > 0,
         "map.refine_iters must be >= 0 and map.refine_lr > 0"),
    ]
    for ok, message in checks:
        if not ok:
            raise ConfigError(message)
    if cfg.refine:
        gsplat_available(raise_why=True)


def gsplat_available(raise_why: bool = False) -> bool:
    """Whether ``gsplat`` and a CUDA device can run the photometric refinement."""
    why = None
    try:
        import torch
    except ImportError:
        why = "map.refine=true needs PyTorch with CUDA and the gsplat package: torch is missing"
    else:
        if not torch.cuda.is_available():
            why = ("map.refine=true needs a CUDA GPU (gsplat rasterises on CUDA only); "
                   "torch.cuda.is_available() is False: set map.refine=false")
        elif importlib.util.find_spec("gsplat") is None:
            why = "map.refine=true needs the gsplat package: pip install gsplat"
    if why and raise_why:
        raise ConfigError(why)
    return why is None


def empty_gaussians(feature_dim: int) -> Gaussians:
    """No Gaussians, with the shapes a consumer expects (D = ``feature_dim``)."""
    z = np.zeros
    return Gaussians(z((0, 3), np.float32), z((0, 3, 3), np.float32), z(0, np.float32),
                     z((0, 3), np.float32), z((0, feature_dim), np.float32))


def _full_valid(frame: Frame) -> np.ndarray:
    d = frame.depth
    return np.isfinite(d) & (d > 0)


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
    _, vecs = np.linalg.eigh(cov)
    normal = vecs[:, :, 0]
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
    _, vecs = np.linalg.eigh(cov)
    normal = vecs[:, :, 0]
    normal[~ok] = 0.0
    return cov, normal, ok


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


def bounded_compact(g: Gaussians, voxel: float, max_count: int, fuse: str = "max",
                    max_opacity: float = 0.99) -> Gaussians:
    """``compact`` with a cell that grows (from ``voxel``) until at most ``max_count`` remain."""
    out = compact(g, voxel, fuse, max_opacity)
    while len(out) > max_count:
        voxel *= max(1.1, math.sqrt(len(out) / max_count))  # surfaces: count ~ 1 / cell²
        out = compact(g, voxel, fuse, max_opacity)
    return out


# --- EWA splatting -----------------------------------------------------------------------


def _empty_render(K: Intrinsics, D: int) -> Render:
    H, W = K.height, K.width
    return Render(np.zeros((H, W), np.float32), np.zeros((H, W, 3), np.float32),
                  np.zeros((H, W, D), np.float32), np.zeros((H, W), np.float32))


def splat(g: Gaussians, K: Intrinsics, pose: np.ndarray, *, near: float = 0.01,
          eps2d: float = 0.3, max_radius: int = 64, chunk_pairs: int = 4_000_000) -> Render:
    """Front-to-back alpha compositing of the projected 2D Gaussians (EWA splatting).

    Gaussians are taken in order of their mean depth, in chunks of about ``chunk_pairs``
    (Gaussian, pixel) pairs; inside a chunk each pixel's splats are sorted by their
    per-pixel depth, and the transmittance carries over from chunk to chunk.
    """
    H, W, D = K.height, K.width, g.features.shape[1]
    out = _empty_render(K, D)
    if len(g) == 0:
        return out
    pose = np.asarray(pose, np.float64)
    Rcw = pose[:3, :3].T
    cam = (g.means.astype(np.float64) - pose[:3, 3]) @ Rcw.T
    z = cam[:, 2]
    keep = np.nonzero(z > near)[0]
    if len(keep) == 0:
        return out
    cam, z = cam[keep], z[keep]
    lim_x = 1.3 * max(K.cx + 0.5, W - 0.5 - K.cx) / K.fx
    lim_y = 1.3 * max(K.cy + 0.5, H - 0.5 - K.cy) / K.fy
    tx = np.clip(cam[:, 0] / z, -lim_x, lim_x)
    ty = np.clip(cam[:, 1] / z, -lim_y, lim_y)
    J = np.zeros((len(z), 2, 3))
    J[:, 0, 0] = K.fx / z
    J[:, 0, 2] = -K.fx * tx / z
    J[:, 1, 1] = K.fy / z
    J[:, 1, 2] = -K.fy * ty / z
    S = np.einsum("ij,njk,lk->nil", Rcw, g.covariances[keep].astype(np.float64), Rcw)
    S2 = np.einsum("nij,njk,nlk->nil", J, S, J)
    a, b, c = S2[:, 0, 0] + eps2d, S2[:, 0, 1], S2[:, 1, 1] + eps2d
    det = a * c - b * b
    # the 3-sigma ellipse's bounding box: half-widths 3 sqrt(Sigma'_xx), 3 sqrt(Sigma'_yy)
    rx = np.minimum(np.ceil(3.0 * np.sqrt(a)), max_radius).astype(np.int64)
    ry = np.minimum(np.ceil(3.0 * np.sqrt(c)), max_radius).astype(np.int64)
    u = K.fx * cam[:, 0] / z + K.cx
    v = K.fy * cam[:, 1] / z + K.cy
    ok = (det > 1e-12) & (u + rx >= 0) & (u - rx <= W - 1) & (v + ry >= 0) & (v - ry <= H - 1)
    sel = np.nonzero(ok)[0]
    if len(sel) == 0:
        return out
    sel = sel[np.argsort(z[sel], kind="stable")]  # near to far by mean depth
    inv_det = 1.0 / det[sel]
    conic = np.stack([c[sel] * inv_det, -b[sel] * inv_det, a[sel] * inv_det], axis=1)
    cz = np.einsum("nk,njk->nj", S[sel, 2, :], J[sel])  # Cov(z, uv)
    gain = np.stack([cz[:, 0] * conic[:, 0] + cz[:, 1] * conic[:, 1],
                     cz[:, 0] * conic[:, 1] + cz[:, 1] * conic[:, 2]], axis=1)
    u, v, z, rx, ry = u[sel], v[sel], z[sel], rx[sel], ry[sel]
    src = keep[sel]  # index into g of each splat
    opac = g.opacities[src].astype(np.float64)
    values = np.concatenate([g.colors[src], g.features[src]], axis=1).astype(np.float64)
    sizes = (2 * rx + 1) * (2 * ry + 1)
    chunk_of = (np.cumsum(sizes) - sizes) // chunk_pairs
    starts = np.r_[np.nonzero(np.r_[True, chunk_of[1:] != chunk_of[:-1]])[0], len(sel)]
    log_T = np.zeros(H * W)  # log transmittance per pixel so far
    depth = np.zeros(H * W)
    alpha_acc = np.zeros(H * W)
    accum = np.zeros((H * W, 3 + D))
    for start, stop in zip(starts[:-1], starts[1:]):
        ids = np.arange(start, stop)
        gi, pix, dx, dy = _splat_pairs(u[ids], v[ids], rx[ids], ry[ids], W, H)
        gi += start
        q = conic[gi]
        power = -0.5 * (q[:, 0] * dx * dx + 2.0 * q[:, 1] * dx * dy + q[:, 2] * dy * dy)
        live = power >= -4.5  # within 3 sigma
        alpha = np.minimum(0.99, opac[gi[live]] * np.exp(power[live]))
        keep_a = alpha >= 1.0 / 255.0
        gi, pix, alpha = gi[live][keep_a], pix[live][keep_a], alpha[keep_a]
        dx, dy = dx[live][keep_a], dy[live][keep_a]
        if len(gi) == 0:
            continue
        zp = np.maximum(z[gi] + gain[gi, 0] * dx + gain[gi, 1] * dy, near)
        order = np.lexsort((zp, pix))  # per pixel, near to far by the splat's own depth
        gi, pix, zp, alpha = gi[order], pix[order], zp[order], alpha[order]
        lt = np.log1p(-alpha)
        cum = np.cumsum(lt)
        first = np.r_[True, pix[1:] != pix[:-1]]
        base = np.maximum.accumulate(np.where(first, np.arange(len(pix)), 0))
        before = cum - lt - (cum[base] - lt[base])  # exclusive prefix within the pixel
        w = alpha * np.exp(log_T[pix] + before)
        depth += np.bincount(pix, w * zp, H * W)
        alpha_acc += np.bincount(pix, w, H * W)
        accum += sparse.csr_matrix((w, (pix, gi - start)), shape=(H * W, stop - start)) \
            @ values[start:stop]
        log_T += np.bincount(pix, lt, H * W)
    return Render(
        depth.reshape(H, W).astype(np.float32),
        np.clip(accum[:, :3], 0.0, 1.0).reshape(H, W, 3).astype(np.float32),
        accum[:, 3:].reshape(H, W, D).astype(np.float32),
        np.clip(alpha_acc, 0.0, 1.0).reshape(H, W).astype(np.float32),
    )


def _splat_pairs(u: np.ndarray, v: np.ndarray, rx: np.ndarray, ry: np.ndarray, W: int, H: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(splat, pixel) pairs of each splat's box inside the image: ids, pixel, dx, dy."""
    sx, sy = 2 * rx + 1, 2 * ry + 1
    n = sx * sy
    gi = np.repeat(np.arange(len(u)), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    px = (np.round(u).astype(np.int64) - rx)[gi] + local % sx[gi]
    py = (np.round(v).astype(np.int64) - ry)[gi] + local // sx[gi]
    inside = (px >= 0) & (px < W) & (py >= 0) & (py < H)
    gi, px, py = gi[inside], px[inside], py[inside]
    return gi, py * W + px, px - u[gi], py - v[gi]


# --- optional photometric refinement (CUDA + gsplat) --------------------------------------


def refine_with_gsplat(g: Gaussians, frame: Frame, mask: np.ndarray,
                       cfg: GaussianMapConfig) -> Gaussians:
    """Optimise the lifted Gaussians against the masked frame with ``gsplat.rasterization``.

    The image is cropped to the mask's box (plus a margin) and rendered with
    ``render_mode="RGB+ED"``; the loss is ``L1(colour) + refine_depth_weight * L1(depth)``
    inside the mask plus a silhouette term ``BCE(alpha, mask)`` over the crop. Means,
    log-scales, quaternions (wxyz, gsplat's convention), opacity and colour logits are
    optimised with Adam; features are kept. Runs on CUDA only (see ``gsplat_available``).
    """
    import torch
    from gsplat import rasterization
    from scipy.spatial.transform import Rotation

    if len(g) == 0 or cfg.refine_iters == 0 or not mask.any():
        return g
    dev = torch.device("cuda")
    H, W = mask.shape
    ys, xs = np.nonzero(mask)
    m = 8
    x0, y0 = max(int(xs.min()) - m, 0), max(int(ys.min()) - m, 0)
    x1, y1 = min(int(xs.max()) + m + 1, W), min(int(ys.max()) + m + 1, H)
    K = frame.intrinsics.cropped(x0, y0, x1, y1)
    crop = (slice(y0, y1), slice(x0, x1))
    t_rgb = torch.tensor(frame.rgb[crop] / 255.0, dtype=torch.float32, device=dev)
    t_depth = torch.tensor(np.nan_to_num(frame.depth[crop]), dtype=torch.float32, device=dev)
    t_mask = torch.tensor(mask[crop], dtype=torch.bool, device=dev)

    vals, vecs = np.linalg.eigh(g.covariances.astype(np.float64))
    vecs[np.linalg.det(vecs) < 0, :, 0] *= -1.0  # proper rotations
    quat_xyzw = Rotation.from_matrix(vecs).as_quat()

    def param(x: np.ndarray) -> torch.Tensor:
        return torch.tensor(np.asarray(x, np.float32), device=dev, requires_grad=True)

    eps = 1e-4
    means = param(g.means)
    log_scales = param(0.5 * np.log(np.maximum(vals, 1e-12)))
    quats = param(quat_xyzw[:, [3, 0, 1, 2]])
    op = np.clip(g.opacities, eps, 1 - eps)
    op_logit = param(np.log(op / (1 - op)))
    col = np.clip(g.colors, eps, 1 - eps)
    col_logit = param(np.log(col / (1 - col)))
    viewmat = torch.tensor(np.linalg.inv(frame.pose), dtype=torch.float32, device=dev)[None]
    Ks = torch.tensor(K.matrix(), dtype=torch.float32, device=dev)[None]
    opt = torch.optim.Adam([means, log_scales, quats, op_logit, col_logit], lr=cfg.refine_lr)
    valid = t_mask & (t_depth > 0)
    for _ in range(cfg.refine_iters):
        out, alphas, _meta = rasterization(
            means, quats, torch.exp(log_scales), torch.sigmoid(op_logit),
            torch.sigmoid(col_logit), viewmat, Ks, K.width, K.height, render_mode="RGB+ED",
            packed=False)
        rgb, depth, alpha = out[0, ..., :3], out[0, ..., 3], alphas[0, ..., 0]
        loss = (rgb - t_rgb).abs()[t_mask].mean()
        if valid.any():
            loss = loss + cfg.refine_depth_weight * (depth - t_depth).abs()[valid].mean()
        loss = loss + 0.1 * torch.nn.functional.binary_cross_entropy(
            alpha.clamp(eps, 1 - eps), t_mask.float())
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        q = torch.nn.functional.normalize(quats, dim=1).cpu().numpy().astype(np.float64)
        Rm = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
        s2 = np.exp(2.0 * log_scales.cpu().numpy().astype(np.float64))
        covs = np.einsum("nij,nj,nkj->nik", Rm, s2, Rm)
        return Gaussians(
            means.cpu().numpy().astype(np.float32),
            symmetrised(covs),
            np.clip(torch.sigmoid(op_logit).cpu().numpy(), 0.0, cfg.max_opacity).astype(
                np.float32),
            torch.sigmoid(col_logit).cpu().numpy().astype(np.float32),
            g.features,
        )


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="map",
        name="gaussian",
        factory=GaussianMap,
        config=GaussianMapConfig,
        description="Per-object 3D Gaussians from masked depth: footprint + neighbourhood "
                    "covariances, voxel-compacted, EWA-splatted",
    )
