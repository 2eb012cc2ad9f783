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

Compaction. ``lift`` ends in ``gaussian_ops.bounded_compact`` and ``merge`` in its
incremental form ``merge_compact`` (only the voxels the new view touches): one Gaussian
per ``voxel_size`` cell (spread of the means plus the members' covariance intersection),
the cell growing while more than ``max_gaussians`` remain. Render: EWA splatting
(``splatting.splat``). Refinement (``refine=true``, optional): photometric optimisation of
the lifted Gaussians with gsplat on CUDA (``gsplat_refine``); asking for it without CUDA
and the ``gsplat`` package is a ``ConfigError``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import MapBackend, PluginConfig, Render
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics

from .gaussian_ops import (
    bounded_compact,
    empty_gaussians,
    grid_neighbour_covariances,
    grid_patch_variance,
    masked_points,
    merge_compact,
    neighbour_covariances,
    symmetrised,
)
from .gsplat_refine import gsplat_available, refine_with_gsplat
from .splatting import splat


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
        return merge_compact(existing, new, c.voxel_size, c.max_gaussians, "or", c.max_opacity)

    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render:
        return splat(gaussians, intrinsics, pose, max_radius=self.cfg.max_radius_px)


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


def _full_valid(frame: Frame) -> np.ndarray:
    d = frame.depth
    return np.isfinite(d) & (d > 0)


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="map",
        name="gaussian",
        factory=GaussianMap,
        config=GaussianMapConfig,
        description="Per-object 3D Gaussians from masked depth: footprint + neighbourhood "
                    "covariances, voxel-compacted, EWA-splatted",
    )
