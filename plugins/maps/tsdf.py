"""Per-object TSDF volumes (open3d ``VoxelBlockGrid``) with surface Gaussians on top.

``lift`` integrates one detection's masked depth (and colour) into a fresh volume and
returns Gaussians sampled from its extracted surface: one isotropic Gaussian per surface
point, ``Sigma = (sigma_scale * voxel_size)² I``, opacity 1, the detection's feature. The
pipeline's association and AABB only see those Gaussians, so they work unchanged.

Where the volume lives. ``lift`` and ``merge`` get no object id, but the pipeline keeps
each object's current Gaussians and passes them back to ``merge``
(``physgraph_core.pipeline.perception``: ``obj.gaussians = merge(obj.gaussians, g)``),
so the backend keeps each volume in a side table keyed by the identity of the Gaussians
it returned (checked through a weak reference; a ``weakref.finalize`` drops the volume
when those Gaussians are garbage collected, so replaced maps and dropped detections free
their volumes). ``merge(a, b)`` builds a new volume holding both, voxel by voxel
``tsdf = (w_a tsdf_a + w_b tsdf_b) / (w_a + w_b)``, ``w = w_a + w_b`` (capped): the
weighted running average that integrating both sets of frames into one volume gives, so
fusion is exact; inputs are never modified. Cost: one copy of the object's volume plus the
new observation's blocks per merge (linear in the object's surface, not in the number of
frames), and memory of one volume per live object (about 10 kB per 8³ block). Features of
the fused surface come from the nearest input Gaussian. Gaussians without a volume (made
elsewhere, copied, or ``subset``) merge as a voxel union of Gaussians, without a volume.

``render`` ray-casts the volume (open3d ``VoxelBlockGrid.ray_cast``: depth, colour,
surface point; features of the nearest Gaussian; alpha 1 on a hit) when it has one and
``render_mode="raycast"``, else splats the Gaussians (``splatting.splat``). open3d's ray
marcher reads the voxel below each sample (the field it sees is the integrated one moved
by half a voxel along +x, +y, +z), which puts its surface about 0.45 voxel too far on
the synthetic cabinet; casting from a camera moved by ``+voxel_size / 2`` on each world
axis cancels that (median depth bias 4.8 mm -> 0.1 mm at 1 cm voxels, 640x480).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import backproject
from physgraph_core.interfaces import MapBackend, PluginConfig, Render
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics

from .gaussian_ops import compact, empty_gaussians
from .splatting import splat

if TYPE_CHECKING:
    import open3d as o3d
    import open3d.core as o3c

_ATTRS = ("tsdf", "weight", "color")


@dataclass
class TSDFMapConfig(PluginConfig):
    name: str = "tsdf"
    voxel_size: float = 0.01  # metres
    block_resolution: int = 8  # voxels per block edge
    trunc_voxels: float = 4.0  # truncation distance in voxels
    depth_max: float = 10.0  # metres: farther depth is ignored
    min_weight: float = 0.5  # surface extraction / ray casting: voxels with weight above this
    max_weight: float = 1000.0  # cap of the fused weight (keeps a long-seen object adaptable)
    sigma_scale: float = 1.0  # Gaussian std = sigma_scale * voxel_size
    max_gaussians: int = 100000  # per object: surface points are thinned beyond this
    render_mode: str = "raycast"  # "raycast" (volume) or "splat" (Gaussians)


class TSDFMap(MapBackend):
    """TSDF fusion per object; Gaussians sampled from the fused surface."""

    def __init__(self, cfg: TSDFMapConfig) -> None:
        checks = [(cfg.voxel_size > 0, "map.voxel_size must be > 0"),
                  (cfg.block_resolution in (4, 8, 16), "map.block_resolution must be 4, 8 or 16"),
                  (cfg.trunc_voxels > 0, "map.trunc_voxels must be > 0"),
                  (cfg.depth_max > 0, "map.depth_max must be > 0"),
                  (cfg.min_weight >= 0 and cfg.max_weight > cfg.min_weight,
                   "map.min_weight must be >= 0 and below map.max_weight"),
                  (cfg.sigma_scale > 0, "map.sigma_scale must be > 0"),
                  (cfg.max_gaussians >= 1, "map.max_gaussians must be >= 1"),
                  (cfg.render_mode in ("raycast", "splat"),
                   f"map.render_mode must be 'raycast' or 'splat', got {cfg.render_mode!r}")]
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)
        _load_open3d()
        self.cfg = cfg
        self._volumes: dict[int, tuple[weakref.ref, o3d.t.geometry.VoxelBlockGrid]] = {}

    # -- the side table of volumes ---------------------------------------------------------
    def volume(self, g: Gaussians) -> o3d.t.geometry.VoxelBlockGrid | None:
        """The TSDF volume behind Gaussians this backend returned, or None."""
        entry = self._volumes.get(id(g))
        if entry is None or entry[0]() is not g:
            return None
        return entry[1]

    def _keep(self, g: Gaussians, vbg: o3d.t.geometry.VoxelBlockGrid) -> Gaussians:
        key = id(g)
        self._volumes[key] = (weakref.ref(g), vbg)
        weakref.finalize(g, self._volumes.pop, key, None)
        return g

    @property
    def n_volumes(self) -> int:
        """Volumes held now (one per live map; for tests and memory accounting)."""
        return len(self._volumes)

    # -- MapBackend ------------------------------------------------------------------------
    def lift(self, frame: Frame, detection: Detection, feature: np.ndarray) -> Gaussians:
        feat = np.asarray(feature, np.float32).reshape(-1)
        d = frame.depth
        ok = np.asarray(detection.mask, bool) & np.isfinite(d) & (d > 0) & (d <= self.cfg.depth_max)
        depth = np.where(ok, d, 0.0).astype(np.float32)
        if not depth.any():
            return empty_gaussians(len(feat))
        vbg = self._new_grid()
        self._integrate(vbg, frame, depth)
        pts, cols = self._surface(vbg)
        if len(pts) == 0:
            return empty_gaussians(len(feat))
        g = self._gaussians(pts, cols, np.repeat(feat[None], len(pts), axis=0))
        return self._keep(g, vbg)

    def merge(self, existing: Gaussians, new: Gaussians) -> Gaussians:
        if len(new) == 0:
            return existing
        if len(existing) == 0:
            return new
        va, vb = self.volume(existing), self.volume(new)
        if va is None or vb is None:  # no volume to fuse: a voxel union of the Gaussians
            both = Gaussians.concat([existing, new])
            return compact(both, self.cfg.voxel_size, "max", 1.0)
        vbg = self._fuse(va, vb)
        pts, cols = self._surface(vbg)
        if len(pts) == 0:
            return existing
        src = Gaussians.concat([existing, new])
        near = cKDTree(src.means.astype(np.float64)).query(pts, k=1)[1]
        return self._keep(self._gaussians(pts, cols, src.features[near]), vbg)

    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render:
        vbg = self.volume(gaussians)
        if self.cfg.render_mode == "splat" or vbg is None or len(gaussians) == 0:
            return splat(gaussians, intrinsics, pose)
        return self._raycast(vbg, gaussians, intrinsics, pose)

    # -- open3d ----------------------------------------------------------------------------
    def _new_grid(self, blocks: int = 1000) -> o3d.t.geometry.VoxelBlockGrid:
        return o3d.t.geometry.VoxelBlockGrid(
            _ATTRS, (o3c.float32, o3c.float32, o3c.float32), ((1), (1), (3)),
            self.cfg.voxel_size, self.cfg.block_resolution, blocks, o3c.Device("CPU:0"))

    def _integrate(self, vbg: o3d.t.geometry.VoxelBlockGrid, frame: Frame,
                   depth: np.ndarray) -> None:
        c = self.cfg
        d = o3d.t.geometry.Image(o3c.Tensor(depth))
        rgb = o3d.t.geometry.Image(o3c.Tensor((frame.rgb.astype(np.float32) / 255.0)))
        K = o3c.Tensor(frame.intrinsics.matrix(), o3c.float64)
        T = o3c.Tensor(np.linalg.inv(np.asarray(frame.pose, np.float64)), o3c.float64)
        # blocks from the masked points themselves: the depth-image variant samples the
        # image sparsely and misses (aborts on) masks of a few pixels
        pts = backproject(depth, frame.intrinsics, frame.pose)
        cloud = o3d.t.geometry.PointCloud(o3c.Tensor(pts.astype(np.float32)))
        blocks = vbg.compute_unique_block_coordinates(cloud, c.trunc_voxels)
        vbg.integrate(blocks, d, rgb, K, T, 1.0, c.depth_max, c.trunc_voxels)

    def _surface(self, vbg: o3d.t.geometry.VoxelBlockGrid) -> tuple[np.ndarray, np.ndarray]:
        """Zero-crossing points and colours, thinned to ``max_gaussians``."""
        if vbg.hashmap().size() == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        pcd = vbg.extract_point_cloud(self.cfg.min_weight)
        if "positions" not in pcd.point or len(pcd.point.positions) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        voxel = self.cfg.voxel_size
        pcd = pcd.voxel_down_sample(voxel)  # crossings on 3 axes: about 1 point per voxel
        while len(pcd.point.positions) > self.cfg.max_gaussians:
            voxel *= max(1.1, math.sqrt(len(pcd.point.positions) / self.cfg.max_gaussians))
            pcd = pcd.voxel_down_sample(voxel)
        pts = pcd.point.positions.numpy().astype(np.float64)
        cols = pcd.point.colors.numpy() if "colors" in pcd.point else np.full_like(pts, 0.5)
        # Open3D's parallel hash map returns the points in a run-dependent order: sort them
        # so the same data gives the same Gaussians (and scene graph) every run.
        order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0]))
        return pts[order], np.clip(cols[order], 0.0, 1.0)

    def _gaussians(self, pts: np.ndarray, cols: np.ndarray, feats: np.ndarray) -> Gaussians:
        n = len(pts)
        s2 = (self.cfg.sigma_scale * self.cfg.voxel_size) ** 2
        return Gaussians(pts.astype(np.float32),
                         np.repeat((s2 * np.eye(3, dtype=np.float32))[None], n, axis=0),
                         np.ones(n, np.float32), cols.astype(np.float32),
                         np.asarray(feats, np.float32))

    def _fuse(self, a: o3d.t.geometry.VoxelBlockGrid, b: o3d.t.geometry.VoxelBlockGrid
              ) -> o3d.t.geometry.VoxelBlockGrid:
        """A new volume holding ``a`` and ``b`` fused by the weighted TSDF average.

        (``VoxelBlockGrid.to(device, copy=True)`` on the same device shares the buffers,
        so the copy is made here: a fresh grid, zeroed, into which both are averaged.)
        """
        parts = [(vbg, *_active_blocks(vbg)) for vbg in (a, b)]
        out = self._new_grid(max(1000, sum(len(k) for _, k, _ in parts)))
        attr = {k: out.attribute(k).numpy() for k in _ATTRS}  # views: writes go into ``out``
        for k in _ATTRS:
            attr[k][...] = 0.0
        ho = out.hashmap()
        for vbg, keys, buf in parts:
            ho.activate(o3c.Tensor(keys))
            dst, found = ho.find(o3c.Tensor(keys))
            if not bool(found.numpy().all()):
                raise RuntimeError("TSDF fusion: blocks missing after activation")
            dst = dst.to(o3c.int64).numpy()
            attr = {k: out.attribute(k).numpy() for k in _ATTRS}  # (re-read: may have grown)
            src = {k: vbg.attribute(k).numpy()[buf] for k in _ATTRS}
            wa, wb = attr["weight"][dst], src["weight"]
            w = wa + wb
            safe = np.where(w > 0, w, 1.0)
            attr["tsdf"][dst] = (wa * attr["tsdf"][dst] + wb * src["tsdf"]) / safe
            attr["color"][dst] = (wa * attr["color"][dst] + wb * src["color"]) / safe
            attr["weight"][dst] = np.minimum(w, self.cfg.max_weight)
        return out

    def _raycast(self, vbg: o3d.t.geometry.VoxelBlockGrid, g: Gaussians, K: Intrinsics,
                 pose: np.ndarray) -> Render:
        c = self.cfg
        H, W, D = K.height, K.width, g.features.shape[1]
        blocks = o3c.Tensor(_active_blocks(vbg)[0])
        pose = np.asarray(pose, np.float64)
        shifted = pose.copy()
        shifted[:3, 3] += 0.5 * c.voxel_size  # see the module docstring: ray-cast bias
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            r = vbg.ray_cast(blocks, o3c.Tensor(K.matrix(), o3c.float64),
                             o3c.Tensor(np.linalg.inv(shifted), o3c.float64), W, H,
                             ["depth", "color", "vertex"], 1.0, 0.01, c.depth_max,
                             c.min_weight, c.trunc_voxels, 8)
        depth = r["depth"].numpy().reshape(H, W).astype(np.float32)
        hit = np.isfinite(depth) & (depth > 0)
        alpha = hit.astype(np.float32)
        depth = np.where(hit, depth, 0.0).astype(np.float32)
        color = np.where(hit[..., None], np.clip(r["color"].numpy(), 0.0, 1.0), 0.0)
        feature = np.zeros((H, W, D), np.float32)
        if hit.any():
            world = r["vertex"].numpy()[hit].astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
            near = cKDTree(g.means.astype(np.float64)).query(world, k=1)[1]
            feature[hit] = g.features[near]
        return Render(depth, color.astype(np.float32), feature, alpha)


def _active_blocks(vbg: o3d.t.geometry.VoxelBlockGrid) -> tuple[np.ndarray, np.ndarray]:
    """Block coordinates (M, 3) int32 and buffer indices (M,) of a grid's active blocks."""
    hm = vbg.hashmap()
    buf = hm.active_buf_indices().to(o3c.int64).numpy()
    return np.ascontiguousarray(hm.key_tensor().numpy()[buf]), buf


def _load_open3d() -> None:
    """Bind ``o3d``/``o3c`` on first use: open3d takes a second to import, and building the
    registry (``physgraph plugins``, every run) must not pay it for a backend it may not use."""
    global o3d, o3c
    import open3d as o3d
    import open3d.core as o3c


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="map",
        name="tsdf",
        factory=TSDFMap,
        config=TSDFMapConfig,
        description="Per-object TSDF fusion (open3d VoxelBlockGrid); Gaussians sampled "
                    "from the fused surface; ray-cast rendering",
    )
