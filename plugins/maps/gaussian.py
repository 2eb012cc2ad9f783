"""Per-object 3D Gaussians lifted from masked depth (offline, CPU).

Each valid mask pixel (every ``stride``-th) becomes a Gaussian at its back-projected
point, with a covariance from the pixel footprint (wide in the image plane, thin along
the ray), the pixel colour and the detection's feature. Merging unites the sets and
compacts them on a voxel grid so an object's map stays bounded however long it is seen.
Rendering composites the Gaussians front to back per pixel (the paper's Eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physgraph_core.geometry import backproject, project, valid_depth_mask
from physgraph_core.interfaces import MapBackend, PluginConfig, Render
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics


@dataclass
class GaussianMapConfig(PluginConfig):
    stride: int = 2  # use every n-th pixel row and column of a mask
    voxel_size: float = 0.01  # metres: merge compaction grid
    opacity: float = 0.9  # initial opacity of a lifted Gaussian
    thickness: float = 0.3  # ray-direction std as a fraction of the footprint std


class GaussianMap(MapBackend):
    def __init__(self, cfg: GaussianMapConfig) -> None:
        if cfg.stride < 1 or cfg.voxel_size <= 0:
            raise ValueError("map.stride must be >= 1 and map.voxel_size > 0")
        self.cfg = cfg

    def lift(self, frame: Frame, detection: Detection, feature: np.ndarray) -> Gaussians:
        s = self.cfg.stride
        means = backproject(frame.depth, frame.intrinsics, frame.pose, detection.mask, s)
        valid = valid_depth_mask(frame.depth, detection.mask, s)
        colors = frame.rgb[::s, ::s][valid].astype(np.float32) / 255.0
        z = frame.depth[::s, ::s][valid].astype(np.float64)
        covs = self._footprint_covariances(z, frame.intrinsics, frame.pose)
        n = len(means)
        g = Gaussians(
            means.astype(np.float32),
            covs,
            np.full(n, self.cfg.opacity, dtype=np.float32),
            colors,
            np.repeat(feature[None].astype(np.float32), n, axis=0),
        )
        return self._compact(g)

    def _footprint_covariances(self, z: np.ndarray, K: Intrinsics, pose: np.ndarray) -> np.ndarray:
        """Std in the image plane = half the back-projected footprint of ``stride`` pixels."""
        sigma = 0.5 * self.cfg.stride * z / K.fx
        scales = np.stack([sigma, sigma, sigma * self.cfg.thickness], axis=1) ** 2
        R = pose[:3, :3]
        covs = np.einsum("ij,nj,kj->nik", R, scales, R)
        return covs.astype(np.float32)

    def merge(self, existing: Gaussians, new: Gaussians) -> Gaussians:
        return self._compact(Gaussians.concat([existing, new]))

    def _compact(self, g: Gaussians) -> Gaussians:
        """Average the Gaussians that fall in one voxel (keeps the map bounded)."""
        if len(g) == 0:
            return g
        keys = np.floor(g.means / self.cfg.voxel_size).astype(np.int64)
        _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        m = len(counts)

        def mean(x: np.ndarray) -> np.ndarray:
            flat = x.reshape(len(x), -1).astype(np.float64)
            out = np.zeros((m, flat.shape[1]))
            np.add.at(out, inv, flat)
            return (out / counts[:, None]).reshape((m,) + x.shape[1:]).astype(np.float32)

        opac = np.zeros(m, dtype=np.float32)
        np.maximum.at(opac, inv, g.opacities)
        feats = mean(g.features)
        feats /= np.maximum(np.linalg.norm(feats, axis=1, keepdims=True), 1e-12)
        return Gaussians(mean(g.means), mean(g.covariances), opac, mean(g.colors), feats)

    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render:
        """Front-to-back alpha compositing, one splat per Gaussian at its projected pixel."""
        H, W, D = intrinsics.height, intrinsics.width, gaussians.features.shape[1]
        depth = np.zeros((H, W), np.float32)
        color = np.zeros((H, W, 3), np.float32)
        feature = np.zeros((H, W, D), np.float32)
        alpha = np.zeros((H, W), np.float32)
        uv, z = project(gaussians.means, intrinsics, pose)
        ok = np.isfinite(uv).all(axis=1) & (z > 0)
        u = np.round(np.nan_to_num(uv[:, 0])).astype(np.int64)
        v = np.round(np.nan_to_num(uv[:, 1])).astype(np.int64)
        ok &= (u >= 0) & (u < W) & (v >= 0) & (v < H)
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            return Render(depth, color, feature, alpha)
        pix = v[idx] * W + u[idx]
        order = np.lexsort((z[idx], pix))  # by pixel, then near to far
        idx, pix = idx[order], pix[order]
        a = gaussians.opacities[idx].astype(np.float64)
        # transmittance before each splat = prod(1 - alpha) of the nearer ones on its pixel
        log_t = np.log(np.clip(1.0 - a, 1e-12, 1.0))
        cum = np.cumsum(log_t)
        start = np.r_[0, np.nonzero(np.diff(pix))[0] + 1]
        group_start_cum = np.repeat(np.r_[0.0, cum[start[1:] - 1]], np.diff(np.r_[start, len(pix)]))
        before = cum - log_t - group_start_cum
        w = (a * np.exp(before)).astype(np.float32)
        np.add.at(depth.reshape(-1), pix, w * z[idx].astype(np.float32))
        np.add.at(alpha.reshape(-1), pix, w)
        np.add.at(color.reshape(-1, 3), pix, w[:, None] * gaussians.colors[idx])
        np.add.at(feature.reshape(-1, D), pix, w[:, None] * gaussians.features[idx])
        return Render(depth, color, feature, alpha)


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="map",
        name="gaussian",
        factory=GaussianMap,
        config=GaussianMapConfig,
        description="Per-object 3D Gaussians from masked depth, voxel-compacted, alpha-composited",
    )
