"""Per-object voxel-downsampled point clouds: the cheapest map, splatted with a z-buffer.

``lift`` back-projects the masked depth (every ``stride``-th pixel) and keeps one point
per ``voxel_size`` cell (open3d ``voxel_down_sample``: mean position and colour). Each
point is an isotropic Gaussian, ``Sigma = (sigma_scale * voxel_size)² I``, opacity
``opacity``, with the detection's feature. ``merge`` concatenates and re-downsamples;
features are averaged over the input points whose nearest output point is the same
(a KD-tree stands in for open3d's voxel membership), opacity is their maximum. Past
``max_points`` the cell grows until the cloud fits.

``render`` is z-buffer point splatting: each point covers a disc of radius
``splat_scale * voxel_size * f / z`` pixels (so neighbouring voxels leave no hole); the
nearest point wins a pixel outright (no blending), ``alpha`` is its opacity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import MapBackend, PluginConfig, Render
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics

from .gaussian_ops import empty_gaussians, masked_points
from .splatting import _empty_render, _splat_pairs


@dataclass
class PointMapConfig(PluginConfig):
    name: str = "points"
    stride: int = 1  # every n-th pixel row and column of a mask
    voxel_size: float = 0.01  # metres: downsampling cell
    opacity: float = 1.0
    sigma_scale: float = 1.0  # Gaussian std = sigma_scale * voxel_size
    splat_scale: float = 0.75  # render disc radius in voxel sizes
    max_points: int = 100000  # per object: the cell grows beyond this
    max_radius_px: int = 32


class PointMap(MapBackend):
    """Voxel-downsampled points as isotropic Gaussians; z-buffer rendering."""

    def __init__(self, cfg: PointMapConfig) -> None:
        checks = [(cfg.stride >= 1, "map.stride must be >= 1"),
                  (cfg.voxel_size > 0, "map.voxel_size must be > 0"),
                  (0 < cfg.opacity <= 1, "map.opacity must be in (0, 1]"),
                  (cfg.sigma_scale > 0 and cfg.splat_scale > 0,
                   "map.sigma_scale and map.splat_scale must be > 0"),
                  (cfg.max_points >= 1, "map.max_points must be >= 1"),
                  (cfg.max_radius_px >= 1, "map.max_radius_px must be >= 1")]
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)
        self.cfg = cfg

    def lift(self, frame: Frame, detection: Detection, feature: np.ndarray) -> Gaussians:
        c = self.cfg
        pts, _, _, valid = masked_points(frame, detection.mask, c.stride)
        feat = np.asarray(feature, np.float32).reshape(-1)
        if len(pts) == 0:
            return empty_gaussians(len(feat))
        colors = frame.rgb[:: c.stride, :: c.stride][valid].astype(np.float64) / 255.0
        n = len(pts)
        return self._downsample(pts, colors, np.full(n, c.opacity), np.repeat(feat[None], n, 0))

    def merge(self, existing: Gaussians, new: Gaussians) -> Gaussians:
        g = Gaussians.concat([existing, new])
        if len(g) == 0:
            return g
        return self._downsample(g.means.astype(np.float64), g.colors.astype(np.float64),
                                g.opacities.astype(np.float64), g.features)

    def _downsample(self, pts: np.ndarray, colors: np.ndarray, opac: np.ndarray,
                    feats: np.ndarray) -> Gaussians:
        import open3d as o3d  # here, not at the top: building the registry stays light

        voxel = self.cfg.voxel_size
        while True:
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            pcd.colors = o3d.utility.Vector3dVector(np.clip(colors, 0.0, 1.0))
            down = pcd.voxel_down_sample(voxel)
            if len(down.points) <= self.cfg.max_points:
                break
            voxel *= max(1.1, math.sqrt(len(down.points) / self.cfg.max_points))
        means = np.asarray(down.points)
        m = len(means)
        owner = cKDTree(means).query(pts, k=1)[1]  # the output point each input fell into
        count = np.bincount(owner, minlength=m).astype(np.float64)
        f = np.stack([np.bincount(owner, feats[:, j].astype(np.float64), m)
                      for j in range(feats.shape[1])], axis=1) / np.maximum(count, 1)[:, None]
        f /= np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-12)
        op = np.zeros(m)
        np.maximum.at(op, owner, opac)
        sigma2 = (self.cfg.sigma_scale * self.cfg.voxel_size) ** 2
        return Gaussians(
            means.astype(np.float32),
            np.repeat((sigma2 * np.eye(3, dtype=np.float32))[None], m, axis=0),
            op.astype(np.float32),
            np.clip(np.asarray(down.colors), 0.0, 1.0).astype(np.float32),
            f.astype(np.float32),
        )

    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render:
        return zbuffer_splat(gaussians, intrinsics, pose,
                             self.cfg.splat_scale * self.cfg.voxel_size, self.cfg.max_radius_px)


def zbuffer_splat(g: Gaussians, K: Intrinsics, pose: np.ndarray, world_radius: float,
                  max_radius: int = 32, near: float = 0.01) -> Render:
    """Nearest-point-wins rendering of discs of ``world_radius`` metres around each mean."""
    H, W, D = K.height, K.width, g.features.shape[1]
    out = _empty_render(K, D)
    if len(g) == 0:
        return out
    pose = np.asarray(pose, np.float64)
    cam = (g.means.astype(np.float64) - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    front = np.nonzero(z > near)[0]
    cam, z = cam[front], z[front]
    u = K.fx * cam[:, 0] / z + K.cx
    v = K.fy * cam[:, 1] / z + K.cy
    r_px = np.maximum(world_radius * 0.5 * (K.fx + K.fy) / z, 0.5)
    r = np.minimum(np.ceil(r_px), max_radius).astype(np.int64)
    on = (u + r >= 0) & (u - r <= W - 1) & (v + r >= 0) & (v - r <= H - 1)
    if not on.any():
        return out
    idx = np.nonzero(on)[0]
    gi, pix, dx, dy = _splat_pairs(u[idx], v[idx], r[idx], r[idx], W, H)
    disc = dx * dx + dy * dy <= r_px[idx][gi] ** 2
    gi, pix = gi[disc], pix[disc]
    if len(gi) == 0:
        return out
    zi = z[idx][gi]
    order = np.lexsort((zi, pix))
    gi, pix, zi = gi[order], pix[order], zi[order]
    first = np.r_[True, pix[1:] != pix[:-1]]
    gi, pix, zi = gi[first], pix[first], zi[first]
    src = front[idx][gi]
    a = g.opacities[src].astype(np.float32)
    out.alpha.reshape(-1)[pix] = a
    out.depth.reshape(-1)[pix] = a * zi.astype(np.float32)
    out.color.reshape(-1, 3)[pix] = a[:, None] * g.colors[src]
    out.feature.reshape(-1, D)[pix] = a[:, None] * g.features[src]
    return out


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="map",
        name="points",
        factory=PointMap,
        config=PointMapConfig,
        description="Voxel-downsampled point clouds (open3d) as isotropic Gaussians, "
                    "z-buffer point splatting",
    )
